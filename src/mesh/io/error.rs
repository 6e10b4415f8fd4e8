//! IO errors: always the file, plus where in it (line, element, face or vertex) and why.
//!
//! Every message is one line (`<path>: <cause>`), so batch logs stay greppable: text taken from
//! the input (a bad token) is quoted with escapes and cut to a short prefix.

use std::path::{Path, PathBuf};

/// A mesh or ground-truth file that could not be read or written.
#[derive(Debug, thiserror::Error)]
#[error("{}: {kind}", path.display())]
pub struct MeshIoError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong, and where.
    pub kind: MeshIoErrorKind,
}

impl MeshIoError {
    /// Error for `path`.
    pub fn new(path: &Path, kind: MeshIoErrorKind) -> Self {
        Self { path: path.to_path_buf(), kind }
    }
}

/// The cause of a [`MeshIoError`]. Line numbers are 1-based; face and vertex numbers are 0-based
/// positions in the file's element order.
#[derive(Debug, thiserror::Error)]
pub enum MeshIoErrorKind {
    /// The extension names no supported format.
    #[error("unknown mesh format (expected .off, .obj or .ply)")]
    UnknownFormat,
    /// The operating system refused.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// Malformed content at a line (a problem no more specific variant describes).
    #[error("line {line}: {message}")]
    Parse {
        /// 1-based line in the file.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The arrays do not form a valid mesh.
    #[error("{0}")]
    Mesh(#[from] crate::mesh::MeshError),
    /// The header is missing, unsupported or malformed.
    #[error("bad header{}: {message}", at_line(*line))]
    Header {
        /// 1-based line in the file, where known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// The file ends before all declared elements were read.
    #[error("file ends after {found} of {expected} declared {element} elements{}", at_line(*line))]
    Truncated {
        /// The kind of element (vertex, face, …).
        element: String,
        /// What was expected.
        expected: u64,
        /// What was found.
        found: u64,
        /// 1-based line in the file, where known.
        line: Option<usize>,
    },
    /// A token that should be a number is not one.
    #[error("line {line}: bad number {token:?}")]
    BadNumber {
        /// 1-based line in the file.
        line: usize,
        /// The token, quoted and cut short.
        token: String,
    },
    /// A line holds fewer values than its element needs.
    #[error("line {line}: {element} needs {expected} values, found {found}")]
    TooFewValues {
        /// 1-based line in the file.
        line: usize,
        /// The kind of element (vertex, face, …).
        element: &'static str,
        /// What was expected.
        expected: usize,
        /// What was found.
        found: usize,
    },
    /// A line holds more values than allowed (one-value-a-line files).
    #[error("line {line}: expected {expected} value(s), found {found}")]
    ExtraValues {
        /// 1-based line in the file.
        line: usize,
        /// What was expected.
        expected: usize,
        /// What was found.
        found: usize,
    },
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {index}, but there are {n_vertices} vertices{}", at_line(*line))]
    FaceIndexOutOfRange {
        /// 0-based face number.
        face: usize,
        /// The index.
        index: i64,
        /// Number of vertices.
        n_vertices: usize,
        /// 1-based line in the file, where known.
        line: Option<usize>,
    },
    /// A negative vertex index (in a face, or in a ground-truth file).
    #[error("negative index {index}{}{}", face.map(|f| format!(" in face {f}")).unwrap_or_default(), at_line(*line))]
    NegativeIndex {
        /// The index.
        index: i64,
        /// 0-based face number.
        face: Option<usize>,
        /// 1-based line in the file, where known.
        line: Option<usize>,
    },
    /// A face with fewer than three corners.
    #[error("face {face} has {n} corner(s), at least 3 needed{}", at_line(*line))]
    FaceTooSmall {
        /// 0-based face number.
        face: usize,
        /// The count.
        n: u64,
        /// 1-based line in the file, where known.
        line: Option<usize>,
    },
    /// A vertex with a NaN or infinite coordinate.
    #[error("vertex {vertex} has a non-finite coordinate{}", at_line(*line))]
    NonFinite {
        /// 0-based vertex number.
        vertex: usize,
        /// 1-based line in the file, where known.
        line: Option<usize>,
    },
    /// Text that is not UTF-8 where text is expected.
    #[error("line {line}: invalid UTF-8")]
    InvalidUtf8 {
        /// 1-based line in the file.
        line: usize,
    },
    /// Text in an encoding the readers do not take (UTF-16, UTF-32).
    #[error("text encoded as {encoding}: only ASCII or UTF-8 is read (convert it, e.g. with iconv)")]
    Encoding {
        /// The encoding.
        encoding: &'static str,
    },
    /// A required element is not declared (PLY).
    #[error("no '{element}' element")]
    MissingElement {
        /// The kind of element (vertex, face, …).
        element: String,
    },
    /// A required property is not declared, or has the wrong type (PLY).
    #[error("element '{element}' has no usable '{property}' property")]
    MissingProperty {
        /// The kind of element (vertex, face, …).
        element: String,
        /// The property.
        property: String,
    },
    /// A declared count larger than 32-bit indices (or the file) allow.
    #[error("{element} count {count} exceeds the maximum {max}")]
    CountTooLarge {
        /// The kind of element (vertex, face, …).
        element: String,
        /// The count.
        count: u64,
        /// The largest allowed value.
        max: u64,
    },
    /// A 0 in a file declared one-based.
    #[error("line {line}: index 0 in a one-based file")]
    ZeroInOneBased {
        /// 1-based line in the file.
        line: usize,
    },
    /// A ground-truth index beyond the mesh it refers to.
    #[error("entry {entry} (line {}) is vertex {index}, but the mesh has {n_vertices} vertices", entry + 1)]
    IndexOutOfRange {
        /// The entry.
        entry: usize,
        /// The index.
        index: u64,
        /// Number of vertices.
        n_vertices: usize,
    },
}

fn at_line(line: Option<usize>) -> String {
    line.map(|l| format!(" (line {l})")).unwrap_or_default()
}

/// A token quoted for an error message: lossy UTF-8, at most 40 characters.
pub fn token_text(token: &[u8]) -> String {
    let s = String::from_utf8_lossy(token);
    if s.chars().count() > 40 {
        let mut t: String = s.chars().take(40).collect();
        t.push('…');
        t
    } else {
        s.into_owned()
    }
}

/// Text from a dependency's error, flattened to one line.
pub(crate) fn one_line(message: &str) -> String {
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}
