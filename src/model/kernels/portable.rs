//! Which code serves a tensor: the CPU kernels of this folder, or the portable composition of
//! candle's built-in ops that every other device (CUDA) runs.
//!
//! Setting `NEUROMORPH_PORTABLE_OPS=1` makes a process run the portable path on the CPU too, and
//! makes every CPU kernel refuse to run: that is how the GPU's code path is checked, op for op and
//! end to end, on a machine without a GPU (tests/model/portable.rs). A GPU build only adds
//! candle's own CUDA kernels under the same candle ops.

use std::sync::OnceLock;

use candle_core::Device;

/// The environment variable that selects the portable path on the CPU.
pub const PORTABLE_OPS_ENV: &str = "NEUROMORPH_PORTABLE_OPS";

/// Whether this process runs the portable path on the CPU (read once, at the first op).
pub fn portable_on_cpu() -> bool {
    static PORTABLE: OnceLock<bool> = OnceLock::new();
    *PORTABLE.get_or_init(|| std::env::var(PORTABLE_OPS_ENV).is_ok_and(|v| !v.is_empty() && v != "0"))
}

/// Whether the CPU kernels serve tensors on `device`.
pub fn kernels_serve(device: &Device) -> bool {
    device.is_cpu() && !portable_on_cpu()
}

/// The check at the top of every CPU kernel's `cpu_fwd`: on the portable path no CPU kernel may
/// run (on a GPU none exists), so reaching one is a bug in the dispatch, reported by op name.
pub(crate) fn cpu_kernel(op: &str) -> candle_core::Result<()> {
    if portable_on_cpu() {
        candle_core::bail!("{op}: CPU kernel reached on the portable path ({PORTABLE_OPS_ENV} is set)");
    }
    Ok(())
}
