//! PLY reading and writing, columnar and lazy.
//!
//! Formats `ascii 1.0`, `binary_little_endian 1.0` and `binary_big_endian 1.0`; every PLY
//! scalar type and its sized alias (`char`/`int8` … `double`/`float64`); any number of
//! elements; `comment` and `obj_info` lines; list properties (read or skipped).
//!
//! Reading decodes only the fields asked for, one [`Column`] (a typed `Vec`) per property,
//! straight from the file bytes with fixed strides in binary files:
//!
//! ```no_run
//! # fn main() -> Result<(), foresee_io::ply::PlyError> {
//! use foresee_io::ply::{self, PlyReader};
//! use std::path::Path;
//! let path = Path::new("frame.ply");
//! let table = ply::read_element(path, "vertex", &["x", "y", "z"])?;
//! let x: &[f32] = table.get("x").and_then(|c| c.as_f32()).unwrap_or_default();
//! // Many files: one reader keeps its file buffer between calls.
//! let mut reader = PlyReader::new();
//! let cloud = reader.read_cloud(path)?;
//! # let _ = (x, cloud); Ok(()) }
//! ```
//!
//! Layout checks ([`PlyView`]): a binary file must hold exactly the bytes its header
//! declares (short → [`PlyError::Truncated`], longer → [`PlyError::TrailingData`]); an ASCII
//! file one line per row (fewer → [`PlyError::TooFewRows`], non-blank text after the last
//! row → [`PlyError::TrailingData`]). These checks run before anything is allocated for the
//! rows, so a header declaring 10^12 rows fails without allocating them.
//!
//! [`read_header_checked`] does the binary size check from the header and the file size
//! alone, without reading the rows.
//!
//! Writing ([`write_ply`]) is atomic ([`write_atomic`]). Point clouds in the UTIn3D field
//! conventions: [`read_cloud`], [`write_cloud`].

mod ascii;

mod binary;
pub mod cloud;
mod column;
mod error;
mod header;
mod slot;
mod table;
mod types;
mod view;
mod write;

pub use crate::atomic::{self, write_atomic};
pub use cloud::{cloud_from_view, cloud_to_vec, parse_cloud, read_cloud, write_cloud};
pub use column::{Column, ColumnRef, ConvertError, ListColumn, ListRef, PlyScalar};
pub use error::PlyError;
pub use table::{PropertyRef, Table, TableRef};
pub use types::{ElementDef, PlyFormat, PlyHeader, PropertyDef, PropertyKind, ScalarType};
pub use view::{MEMORY_PATH, PlyView};
pub use write::{write_ply, write_ply_to, write_ply_to_vec};

use std::fs::File;
use std::io::Read;
use std::path::Path;

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> PlyError + '_ {
    move |cause| PlyError::Io { path: path.to_path_buf(), cause }
}

/// Reads only the header of the file at `path` (not the data after it).
pub fn read_header(path: &Path) -> Result<PlyHeader, PlyError> {
    let mut file = File::open(path).map_err(io_error(path))?;
    Ok(header_of(&mut file, path)?.header)
}

/// Parses the header at the start of `file`, reading no more of it than the header needs.
fn header_of(file: &mut File, path: &Path) -> Result<header::ParsedHeader, PlyError> {
    let mut buf = Vec::new();
    let mut chunk = 4096u64;
    loop {
        let got = (&mut *file).take(chunk).read_to_end(&mut buf).map_err(io_error(path))?;
        if header::header_len(&buf).is_some() || got == 0 {
            return header::parse_header(&buf, path);
        }
        chunk = chunk.saturating_mul(2).min(1 << 24);
    }
}

/// Reads the header of the file at `path` and checks the file's size against it, without
/// reading the data: a binary file whose elements all have fixed-size rows must hold
/// exactly the bytes its header declares (short → [`PlyError::Truncated`], longer →
/// [`PlyError::TrailingData`]). ASCII files and elements with list properties are not
/// checked here (their size is known only by parsing them, see [`PlyView`]).
pub fn read_header_checked(path: &Path) -> Result<PlyHeader, PlyError> {
    let mut file = File::open(path).map_err(io_error(path))?;
    let file_len = file.metadata().map_err(io_error(path))?.len();
    let parsed = header_of(&mut file, path)?;
    if parsed.header.format == PlyFormat::Ascii {
        return Ok(parsed.header);
    }
    let mut pos = parsed.data_offset as u64;
    for e in &parsed.header.elements {
        let Some(stride) = e.fixed_stride() else { return Ok(parsed.header) };
        let stride = stride as u64;
        let need = e.count.saturating_mul(stride);
        let available = file_len.saturating_sub(pos);
        if available < need {
            return Err(PlyError::Truncated {
                path: path.to_path_buf(),
                element: e.name.clone(),
                row: available.checked_div(stride).unwrap_or(0),
                expected_bytes: need,
                available_bytes: available,
            });
        }
        pos += need;
    }
    if file_len > pos {
        return Err(PlyError::TrailingData { path: path.to_path_buf(), offset: pos, bytes: file_len - pos });
    }
    Ok(parsed.header)
}

/// Parses the header at the start of in-memory data.
pub fn parse_header(bytes: &[u8]) -> Result<PlyHeader, PlyError> {
    Ok(header::parse_header(bytes, Path::new(MEMORY_PATH))?.header)
}

/// Reads the fields `fields` of `element` from the file at `path`; each field must exist
/// ([`PlyError::MissingField`] names it and lists those available).
pub fn read_element(path: &Path, element: &str, fields: &[&str]) -> Result<Table, PlyError> {
    PlyReader::new().open(path)?.read(element, fields)
}

/// Reads the fields `required` (each must exist) and those of `optional` that exist.
pub fn read_element_with(path: &Path, element: &str, required: &[&str], optional: &[&str]) -> Result<Table, PlyError> {
    PlyReader::new().open(path)?.read_with(element, required, optional)
}

/// Reads every element of the file at `path`, every property.
pub fn read_all(path: &Path) -> Result<Vec<Table>, PlyError> {
    PlyReader::new().open(path)?.read_all()
}

/// A reader that keeps its file buffer between files, for reading many frames without
/// allocating a new buffer each time (the decoded columns are new for each file).
#[derive(Debug, Default)]
pub struct PlyReader {
    buf: Vec<u8>,
}

impl PlyReader {
    /// A reader with an empty buffer.
    pub fn new() -> PlyReader {
        PlyReader::default()
    }

    /// Reads the file at `path` into the buffer and parses it.
    pub fn open<'a>(&'a mut self, path: &'a Path) -> Result<PlyView<'a>, PlyError> {
        self.buf.clear();
        let mut file = File::open(path).map_err(io_error(path))?;
        file.read_to_end(&mut self.buf).map_err(io_error(path))?;
        PlyView::parse_named(&self.buf, path)
    }

    /// Like [`read_element`], reusing the buffer.
    pub fn read_element(&mut self, path: &Path, element: &str, fields: &[&str]) -> Result<Table, PlyError> {
        self.open(path)?.read(element, fields)
    }

    /// Like [`read_cloud`], reusing the buffer.
    pub fn read_cloud(&mut self, path: &Path) -> Result<foresee_core::PointCloud, PlyError> {
        cloud_from_view(&self.open(path)?)
    }
}
