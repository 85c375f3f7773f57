//! The one error type of the PLY module.

use super::ScalarType;
use std::path::PathBuf;

/// What went wrong while reading or writing a PLY file.
///
/// Every variant names the file (`<memory>` for in-memory data, see [`MEMORY_PATH`](super::MEMORY_PATH))
/// and says what is wrong and where (header line, element, row, field).
#[derive(Debug, thiserror::Error)]
pub enum PlyError {
    /// The operating system refused a read or write.
    #[error("{}: I/O error: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error (in the message, not a `source()`, so that a printed
        /// error chain names it once).
        cause: std::io::Error,
    },
    /// The data does not start with the `ply` magic line.
    #[error("{}: not a PLY file (it must start with the line 'ply')", path.display())]
    NotPly {
        /// The file.
        path: PathBuf,
    },
    /// The `format` line names a format or version other than ascii / binary_little_endian /
    /// binary_big_endian 1.0.
    #[error("{}: header line {line}: unknown format '{format}' (expected ascii, binary_little_endian or binary_big_endian, version 1.0)", path.display())]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// 1-based header line.
        line: usize,
        /// The format and version as written.
        format: String,
    },
    /// A header line is malformed (or the header has no `end_header`, no `format` line, …).
    #[error("{}: header line {line}: {reason}", path.display())]
    BadHeader {
        /// The file.
        path: PathBuf,
        /// 1-based header line (the line after the last one when the header is incomplete).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A property names a type that PLY does not define.
    #[error("{}: header line {line}: unknown scalar type '{name}'", path.display())]
    UnknownScalarType {
        /// The file.
        path: PathBuf,
        /// 1-based header line.
        line: usize,
        /// The type name as written.
        name: String,
    },
    /// Binary data ends inside an element.
    #[error("{}: element '{element}' is truncated at row {row}: it needs {expected_bytes} bytes but only {available_bytes} remain", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// The element.
        element: String,
        /// The first row that is incomplete (0-based).
        row: u64,
        /// Bytes the element needs from its start (for list elements: up to the end of `row`).
        expected_bytes: u64,
        /// Bytes left in the file from the element's start.
        available_bytes: u64,
    },
    /// ASCII data has fewer lines than the header declares rows.
    #[error("{}: element '{element}' declares {declared} rows but the file ends after {found}", path.display())]
    TooFewRows {
        /// The file.
        path: PathBuf,
        /// The element.
        element: String,
        /// Rows declared in the header.
        declared: u64,
        /// Rows present.
        found: u64,
    },
    /// Bytes remain after the last element (binary), or non-blank text (ASCII): the header
    /// under-declares the counts or the file is corrupt.
    #[error("{}: {bytes} bytes of trailing data after the last element, at byte offset {offset}", path.display())]
    TrailingData {
        /// The file.
        path: PathBuf,
        /// Byte offset from the start of the file where the trailing data starts.
        offset: u64,
        /// How many bytes follow.
        bytes: u64,
    },
    /// An ASCII token is not a valid value of its property's type.
    #[error("{}: line {line}: '{token}' is not a valid {expected} for property '{property}'", path.display())]
    AsciiValue {
        /// The file.
        path: PathBuf,
        /// 1-based line in the file.
        line: usize,
        /// The offending token.
        token: String,
        /// The property.
        property: String,
        /// Its type.
        expected: ScalarType,
    },
    /// An ASCII row has too few or too many values.
    #[error("{}: line {line}: element '{element}' row has {reason}", path.display())]
    AsciiRow {
        /// The file.
        path: PathBuf,
        /// 1-based line in the file.
        line: usize,
        /// The element.
        element: String,
        /// What is wrong (e.g. "no value for property 'z'").
        reason: String,
    },
    /// A list length is negative.
    #[error("{}: element '{element}' row {row}: list '{property}' has invalid length {value}", path.display())]
    InvalidListLength {
        /// The file.
        path: PathBuf,
        /// The element.
        element: String,
        /// 0-based row.
        row: u64,
        /// The list property.
        property: String,
        /// The stored length.
        value: i64,
    },
    /// The file has no element of this name.
    #[error("{}: no element '{element}' (elements: {})", path.display(), available.join(", "))]
    MissingElement {
        /// The file.
        path: PathBuf,
        /// The element asked for.
        element: String,
        /// The elements the file has.
        available: Vec<String>,
    },
    /// A required property is absent.
    #[error("{}: element '{element}' has no property '{field}' (properties: {})", path.display(), available.join(", "))]
    MissingField {
        /// The file.
        path: PathBuf,
        /// The element.
        element: String,
        /// The field asked for.
        field: String,
        /// The properties the element has.
        available: Vec<String>,
    },
    /// A property has a type the caller cannot use (e.g. an integer `x`).
    #[error("{}: element '{element}' property '{field}' is {found}, expected {expected}", path.display())]
    WrongType {
        /// The file.
        path: PathBuf,
        /// The element.
        element: String,
        /// The property.
        field: String,
        /// Its type in the file.
        found: ScalarType,
        /// What was expected, in words (e.g. "float or double").
        expected: &'static str,
    },
    /// A list property where the caller wants a scalar.
    #[error("{}: element '{element}' property '{field}' is a list, expected a scalar", path.display())]
    ListNotScalar {
        /// The file.
        path: PathBuf,
        /// The element.
        element: String,
        /// The property.
        field: String,
    },
    /// A coordinate is NaN or infinite.
    #[error("{}: element '{element}' row {row}: '{field}' is not finite", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The element.
        element: String,
        /// The coordinate.
        field: String,
        /// 0-based row (the first offending one).
        row: u64,
    },
    /// A value is out of range for what it encodes (a `classif` that is no label, a `ring` above 65535).
    #[error("{}: element '{element}' row {row}: '{field}' = {value} is invalid: {reason}", path.display())]
    InvalidValue {
        /// The file.
        path: PathBuf,
        /// The element.
        element: String,
        /// The property.
        field: String,
        /// 0-based row (the first offending one).
        row: u64,
        /// The value as text.
        value: String,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// The data given to the writer is inconsistent (column lengths, names, list lengths).
    #[error("{}: cannot write element '{element}': {reason}", path.display())]
    InvalidTable {
        /// The file.
        path: PathBuf,
        /// The element.
        element: String,
        /// What is wrong.
        reason: String,
    },
}

impl PlyError {
    /// The file the error is about.
    pub fn path(&self) -> &std::path::Path {
        match self {
            PlyError::Io { path, .. }
            | PlyError::NotPly { path }
            | PlyError::UnknownFormat { path, .. }
            | PlyError::BadHeader { path, .. }
            | PlyError::UnknownScalarType { path, .. }
            | PlyError::Truncated { path, .. }
            | PlyError::TooFewRows { path, .. }
            | PlyError::TrailingData { path, .. }
            | PlyError::AsciiValue { path, .. }
            | PlyError::AsciiRow { path, .. }
            | PlyError::InvalidListLength { path, .. }
            | PlyError::MissingElement { path, .. }
            | PlyError::MissingField { path, .. }
            | PlyError::WrongType { path, .. }
            | PlyError::ListNotScalar { path, .. }
            | PlyError::NonFinite { path, .. }
            | PlyError::InvalidValue { path, .. }
            | PlyError::InvalidTable { path, .. } => path,
        }
    }
}
