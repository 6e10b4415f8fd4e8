//! Byte-level line and token scanning shared by the text readers: no per-line allocation, numbers
//! parsed straight from the slice, line numbers tracked for error messages.

use super::error::token_text;
use super::MeshIoErrorKind;

/// Lines of a byte buffer with 1-based line numbers; the `\n` (and a trailing `\r`) removed.
pub struct Lines<'a> {
    rest: &'a [u8],
    line: usize,
}

impl<'a> Lines<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { rest: bytes, line: 0 }
    }

    /// Line number of the last line returned (0 before the first).
    pub(crate) fn line(&self) -> usize {
        self.line
    }

    /// Bytes not yet returned.
    pub(crate) fn remaining(&self) -> usize {
        self.rest.len()
    }

    /// Next line as (number, content).
    pub fn next_line(&mut self) -> Option<(usize, &'a [u8])> {
        if self.rest.is_empty() {
            return None;
        }
        self.line += 1;
        // A line ends at `\n`, `\r\n` or a lone `\r` (classic Mac OS): a file with bare CRs is
        // read line by line, not as one long line whose extra values would be ignored.
        let (l, rest) = match memchr::memchr2(b'\n', b'\r', self.rest) {
            Some(i) => {
                let skip = if self.rest[i] == b'\r' && self.rest.get(i + 1) == Some(&b'\n') { 2 } else { 1 };
                (&self.rest[..i], &self.rest[i + skip..])
            }
            None => (self.rest, &self.rest[self.rest.len()..]),
        };
        self.rest = rest;
        Some((self.line, l))
    }

    /// Next line that holds a token once `#` comments are cut, as (number, content before `#`).
    pub fn next_content(&mut self) -> Option<(usize, &'a [u8])> {
        while let Some((n, l)) = self.next_line() {
            let l = strip_comment(l);
            if l.iter().any(|b| !is_space(*b)) {
                return Some((n, l));
            }
        }
        None
    }
}

/// The text of a mesh or index file, ready for [`Lines`]: a UTF-8 byte-order mark is skipped;
/// UTF-16 and UTF-32 text (a byte-order mark, or ASCII characters alternating with NUL bytes) is
/// refused naming the encoding, instead of failing as a bad header or, in OBJ, reading as nothing.
pub fn text(bytes: &[u8]) -> Result<&[u8], MeshIoErrorKind> {
    if let Some(rest) = bytes.strip_prefix(b"\xEF\xBB\xBF") {
        return Ok(rest);
    }
    let encoding = match bytes {
        [0, 0, 0xFE, 0xFF, ..] => Some("UTF-32 (big-endian byte-order mark)"),
        [0xFF, 0xFE, 0, 0, ..] => Some("UTF-32 (little-endian byte-order mark)"),
        [0xFF, 0xFE, ..] => Some("UTF-16 (little-endian byte-order mark)"),
        [0xFE, 0xFF, ..] => Some("UTF-16 (big-endian byte-order mark)"),
        _ => utf16_without_mark(bytes),
    };
    match encoding {
        Some(encoding) => Err(MeshIoErrorKind::Encoding { encoding }),
        None => Ok(bytes),
    }
}

/// UTF-16 text without a byte-order mark: its first characters are ASCII bytes each next to a NUL.
fn utf16_without_mark(bytes: &[u8]) -> Option<&'static str> {
    let head = &bytes[..bytes.len().min(16) & !1];
    if head.len() < 4 {
        return None;
    }
    let ascii = |b: u8| b != 0 && b.is_ascii();
    if head.chunks_exact(2).all(|p| ascii(p[0]) && p[1] == 0) {
        Some("UTF-16 (little-endian, no byte-order mark)")
    } else if head.chunks_exact(2).all(|p| p[0] == 0 && ascii(p[1])) {
        Some("UTF-16 (big-endian, no byte-order mark)")
    } else {
        None
    }
}

/// The mesh format the content looks like, from its first token (for error messages about a
/// file whose extension names another format).
pub fn looks_like(bytes: &[u8]) -> Option<&'static str> {
    let (_, l) = Lines::new(bytes).next_content()?;
    let first = tokens(l).next()?;
    let off = first.strip_prefix(b"ST").unwrap_or(first);
    match first {
        b"ply" => Some("PLY"),
        b"v" | b"vn" | b"vt" | b"f" | b"o" | b"g" | b"mtllib" | b"usemtl" => Some("OBJ"),
        _ if off.ends_with(b"OFF") && off.len() <= 5 => Some("OFF"),
        _ => None,
    }
}

/// ` (the content looks like PLY: wrong extension?)` when the content is another format than
/// `expected`, else nothing.
pub fn format_hint(bytes: &[u8], expected: &str) -> String {
    match looks_like(bytes) {
        Some(f) if f != expected => format!(" (the content looks like {f}: wrong file extension?)"),
        _ => String::new(),
    }
}

/// The part of a line before a `#`.
pub(crate) fn strip_comment(l: &[u8]) -> &[u8] {
    match memchr::memchr(b'#', l) {
        Some(i) => &l[..i],
        None => l,
    }
}

#[inline]
pub(crate) fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | b'\x0b' | b'\x0c')
}

/// Whitespace-separated tokens of a line.
pub fn tokens(l: &[u8]) -> Tokens<'_> {
    Tokens { rest: l }
}

/// Iterator of [`tokens`].
pub struct Tokens<'a> {
    rest: &'a [u8],
}

impl<'a> Iterator for Tokens<'a> {
    type Item = &'a [u8];

    #[inline]
    fn next(&mut self) -> Option<&'a [u8]> {
        let start = self.rest.iter().position(|&b| !is_space(b))?;
        let r = &self.rest[start..];
        let end = r.iter().position(|&b| is_space(b)).unwrap_or(r.len());
        self.rest = &r[end..];
        Some(&r[..end])
    }
}

/// A floating-point token (Rust's shortest-round-trip-exact parser; accepts `nan`/`inf`, which
/// the callers reject as non-finite with the vertex named).
pub fn parse_f64(tok: &[u8], line: usize) -> Result<f64, MeshIoErrorKind> {
    let s = std::str::from_utf8(tok).map_err(|_| MeshIoErrorKind::InvalidUtf8 { line })?;
    s.parse::<f64>().map_err(|_| MeshIoErrorKind::BadNumber { line, token: token_text(tok) })
}

/// A decimal integer token with optional sign. Magnitudes beyond `i64` saturate, so callers
/// report them as out of range rather than as malformed.
pub fn parse_int(tok: &[u8], line: usize) -> Result<i64, MeshIoErrorKind> {
    let bad = || {
        if std::str::from_utf8(tok).is_err() {
            MeshIoErrorKind::InvalidUtf8 { line }
        } else {
            MeshIoErrorKind::BadNumber { line, token: token_text(tok) }
        }
    };
    let (neg, digits) = match tok {
        [b'-', d @ ..] => (true, d),
        [b'+', d @ ..] => (false, d),
        d => (false, d),
    };
    if digits.is_empty() {
        return Err(bad());
    }
    let mut v: i64 = 0;
    for &b in digits {
        if !b.is_ascii_digit() {
            return Err(bad());
        }
        v = v.saturating_mul(10).saturating_add(i64::from(b - b'0'));
    }
    Ok(if neg { -v } else { v })
}

/// A non-negative count token.
pub fn parse_count(tok: &[u8], line: usize) -> Result<u64, MeshIoErrorKind> {
    let v = parse_int(tok, line)?;
    u64::try_from(v).map_err(|_| MeshIoErrorKind::BadNumber { line, token: token_text(tok) })
}

/// Capacity to reserve for `count` declared items when each needs at least `min_bytes` of the
/// `remaining` input: never more than the input could hold, so a declared 10^12 allocates nothing.
pub fn capped_capacity(count: u64, remaining: usize, min_bytes: usize) -> usize {
    let fit = (remaining / min_bytes.max(1)) as u64;
    count.min(fit).min(1 << 24) as usize
}
