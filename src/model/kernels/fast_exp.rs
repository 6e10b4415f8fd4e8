//! exp for f32 that the compiler can vectorise, for the matcher's softmaxes.
//!
//! `f32::exp` is a call into libm per element: the two soft maps of a pair at n = 2000 are 8 M
//! calls, a visible share of the matcher's forward+backward (benches/README.md). This is the Cephes `expf`
//! scheme — x = k·ln 2 + r with |r| ≤ ln 2 / 2, a degree-7 polynomial for eʳ, 2ᵏ from the
//! exponent bits — written without branches or calls so that a loop over a slice becomes SIMD.

/// eˣ within 2 ulp of the correctly rounded value for x in [ln f32::MIN_POSITIVE, ln f32::MAX]
/// (≈ [−87.34, 88.72]); 0 below that range (results that would be subnormal are flushed, as the
/// softmaxes flush their outputs anyway), +∞ above, NaN for NaN.
#[inline(always)]
pub fn exp_f32(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split in a part exact in a few bits and a remainder (Cephes C1, C2).
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const LO: f32 = -87.336_55; // ln f32::MIN_POSITIVE
    const HI: f32 = 88.722_83; // ln f32::MAX
                               // Round to nearest by the 1.5·2²³ shift: the low mantissa bits of `t` then hold k.
    const SHIFT: f32 = 12_582_912.0;
    let xc = x.clamp(LO, HI);
    let t = xc * LOG2E + SHIFT;
    let kf = t - SHIFT;
    let k = t.to_bits() as i32 - SHIFT.to_bits() as i32;
    let r = xc - kf * LN2_HI - kf * LN2_LO;
    let p = ((((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 1.666_666_5e-1)
        * r
        + 0.5)
        * r
        * r)
        + r
        + 1.0;
    // 2ᵏ for k in [−126, 128]: k = 128 only at the top of the range, where p·2¹²⁷·2 is built in
    // two steps to stay finite as long as the true value is.
    let k1 = k.min(127);
    let scale = f32::from_bits(((k1 + 127) as u32) << 23);
    let extra = f32::from_bits(((k - k1 + 127) as u32) << 23);
    let v = p * scale * extra;
    if x < LO {
        0.0
    } else if x > HI {
        f32::INFINITY
    } else if x.is_nan() {
        x
    } else {
        v
    }
}
