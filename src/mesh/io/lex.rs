//! Byte-level line and token scanning shared by the text readers: no per-line allocation, numbers
//! parsed straight from the slice, line numbers tracked for error messages.

use super::error::token_text;
use super::MeshIoErrorKind;

/// Lines of a byte buffer with 1-based line numbers; the `\n` (and a trailing `\r`) removed.
pub(crate) struct Lines<'a> {
    rest: &'a [u8],
    line: usize,
}

impl<'a> Lines<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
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
    pub(crate) fn next_line(&mut self) -> Option<(usize, &'a [u8])> {
        if self.rest.is_empty() {
            return None;
        }
        self.line += 1;
        let (mut l, rest) = match memchr_nl(self.rest) {
            Some(i) => (&self.rest[..i], &self.rest[i + 1..]),
            None => (self.rest, &self.rest[self.rest.len()..]),
        };
        self.rest = rest;
        if let [head @ .., b'\r'] = l {
            l = head;
        }
        Some((self.line, l))
    }

    /// Next line that holds a token once `#` comments are cut, as (number, content before `#`).
    pub(crate) fn next_content(&mut self) -> Option<(usize, &'a [u8])> {
        while let Some((n, l)) = self.next_line() {
            let l = strip_comment(l);
            if l.iter().any(|b| !is_space(*b)) {
                return Some((n, l));
            }
        }
        None
    }
}

fn memchr_nl(s: &[u8]) -> Option<usize> {
    memchr::memchr(b'\n', s)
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
pub(crate) fn tokens(l: &[u8]) -> Tokens<'_> {
    Tokens { rest: l }
}

/// Iterator of [`tokens`].
pub(crate) struct Tokens<'a> {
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
pub(crate) fn parse_f64(tok: &[u8], line: usize) -> Result<f64, MeshIoErrorKind> {
    let s = std::str::from_utf8(tok).map_err(|_| MeshIoErrorKind::InvalidUtf8 { line })?;
    s.parse::<f64>().map_err(|_| MeshIoErrorKind::BadNumber { line, token: token_text(tok) })
}

/// A decimal integer token with optional sign. Magnitudes beyond `i64` saturate, so callers
/// report them as out of range rather than as malformed.
pub(crate) fn parse_int(tok: &[u8], line: usize) -> Result<i64, MeshIoErrorKind> {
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
pub(crate) fn parse_count(tok: &[u8], line: usize) -> Result<u64, MeshIoErrorKind> {
    let v = parse_int(tok, line)?;
    u64::try_from(v).map_err(|_| MeshIoErrorKind::BadNumber { line, token: token_text(tok) })
}

/// Capacity to reserve for `count` declared items when each needs at least `min_bytes` of the
/// `remaining` input: never more than the input could hold, so a declared 10^12 allocates nothing.
pub(crate) fn capped_capacity(count: u64, remaining: usize, min_bytes: usize) -> usize {
    let fit = (remaining / min_bytes.max(1)) as u64;
    count.min(fit).min(1 << 24) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_numbers_and_comments() {
        let mut l = Lines::new(b"a\r\n\n# c\n b # x\nlast");
        assert_eq!(l.next_content(), Some((1, &b"a"[..])));
        assert_eq!(l.next_content(), Some((4, &b" b "[..])));
        assert_eq!(l.next_content(), Some((5, &b"last"[..])));
        assert_eq!(l.next_content(), None);
    }

    #[test]
    fn integers() {
        assert_eq!(parse_int(b"-12", 1).unwrap(), -12);
        assert_eq!(parse_int(b"+7", 1).unwrap(), 7);
        assert_eq!(parse_int(b"99999999999999999999999", 1).unwrap(), i64::MAX);
        assert!(matches!(parse_int(b"1.0", 3), Err(MeshIoErrorKind::BadNumber { line: 3, .. })));
        assert!(matches!(parse_int(b"-", 3), Err(MeshIoErrorKind::BadNumber { .. })));
        assert!(matches!(parse_int(b"\xff", 2), Err(MeshIoErrorKind::InvalidUtf8 { line: 2 })));
        assert_eq!(capped_capacity(1_000_000_000_000, 100, 6), 16);
    }
}
