//! [`PlyView`]: a parsed header over a byte buffer, from which elements are decoded lazily.

use super::header::parse_header;
use super::{PlyError, PlyFormat, PlyHeader, PropertyKind, Table, ascii, binary};
use std::path::Path;

/// The path named in errors about in-memory data.
pub const MEMORY_PATH: &str = "<memory>";

/// Where one element's data lies in the buffer.
#[derive(Clone, Copy, Debug)]
struct Span {
    start: usize,
    end: usize,
    /// 1-based line number of the first row (ASCII only).
    first_line: usize,
}

/// A PLY file in memory: its header and the location of every element's data.
///
/// Building a view parses the header and checks the layout of the whole file: in binary
/// files every element must fit and no byte may follow the last one
/// ([`PlyError::Truncated`], [`PlyError::TrailingData`]); in ASCII files every row must have
/// its line ([`PlyError::TooFewRows`]) and only blank text may follow ([`PlyError::TrailingData`]).
/// Values are decoded only when an element is read, and only for the fields asked for.
#[derive(Debug)]
pub struct PlyView<'a> {
    bytes: &'a [u8],
    path: &'a Path,
    header: PlyHeader,
    spans: Vec<Span>,
}

impl<'a> PlyView<'a> {
    /// Parses in-memory data; errors name the path `<memory>`.
    pub fn parse(bytes: &'a [u8]) -> Result<PlyView<'a>, PlyError> {
        PlyView::parse_named(bytes, Path::new(MEMORY_PATH))
    }

    /// Parses data read from `path` (used only in error messages).
    pub fn parse_named(bytes: &'a [u8], path: &'a Path) -> Result<PlyView<'a>, PlyError> {
        let parsed = parse_header(bytes, path)?;
        let header = parsed.header;
        let mut spans = Vec::with_capacity(header.elements.len());
        let mut pos = parsed.data_offset;
        let mut line = parsed.lines + 1;
        for def in &header.elements {
            let rest = bytes.get(pos..).unwrap_or_default();
            let len = match header.format {
                PlyFormat::Ascii => ascii::element_len(rest, def, path)?,
                PlyFormat::BinaryLittleEndian => binary::element_len(rest, def, false, path)?,
                PlyFormat::BinaryBigEndian => binary::element_len(rest, def, true, path)?,
            };
            spans.push(Span { start: pos, end: pos + len, first_line: line });
            pos += len;
            line = line.saturating_add(usize::try_from(def.count).unwrap_or(usize::MAX));
        }
        let rest = bytes.get(pos..).unwrap_or_default();
        let trailing = match header.format {
            PlyFormat::Ascii => !rest.iter().all(u8::is_ascii_whitespace),
            _ => !rest.is_empty(),
        };
        if trailing {
            return Err(PlyError::TrailingData {
                path: path.to_path_buf(),
                offset: pos as u64,
                bytes: rest.len() as u64,
            });
        }
        Ok(PlyView { bytes, path, header, spans })
    }

    /// The header.
    pub fn header(&self) -> &PlyHeader {
        &self.header
    }

    /// The path named in errors.
    pub fn path(&self) -> &Path {
        self.path
    }

    /// Reads the fields `fields` of `element`; each must exist ([`PlyError::MissingField`]).
    ///
    /// Scalar properties land in [`Table::columns`], list properties in [`Table::lists`], in
    /// file order (not the order of `fields`).
    pub fn read(&self, element: &str, fields: &[&str]) -> Result<Table, PlyError> {
        self.read_with(element, fields, &[])
    }

    /// Reads the fields `required` (each must exist) and those of `optional` that exist.
    pub fn read_with(&self, element: &str, required: &[&str], optional: &[&str]) -> Result<Table, PlyError> {
        let index = self.element_index(element)?;
        let def = &self.header.elements[index];
        if let Some(missing) = required.iter().find(|f| def.property(f).is_none()) {
            return Err(PlyError::MissingField {
                path: self.path.to_path_buf(),
                element: element.to_string(),
                field: missing.to_string(),
                available: def.property_names(),
            });
        }
        let selected: Vec<bool> = def
            .properties
            .iter()
            .map(|p| required.contains(&p.name.as_str()) || optional.contains(&p.name.as_str()))
            .collect();
        self.decode(index, &selected)
    }

    /// Reads every property of `element`.
    pub fn read_element_all(&self, element: &str) -> Result<Table, PlyError> {
        let index = self.element_index(element)?;
        self.decode(index, &vec![true; self.header.elements[index].properties.len()])
    }

    /// Reads every property of every element, in file order.
    pub fn read_all(&self) -> Result<Vec<Table>, PlyError> {
        (0..self.header.elements.len())
            .map(|i| self.decode(i, &vec![true; self.header.elements[i].properties.len()]))
            .collect()
    }

    /// Checks that `field` of `element` is a scalar property and returns its type.
    pub fn scalar_type(&self, element: &str, field: &str) -> Result<Option<super::ScalarType>, PlyError> {
        let def = &self.header.elements[self.element_index(element)?];
        match def.property(field).map(|p| p.kind) {
            None => Ok(None),
            Some(PropertyKind::Scalar(t)) => Ok(Some(t)),
            Some(PropertyKind::List { .. }) => Err(PlyError::ListNotScalar {
                path: self.path.to_path_buf(),
                element: element.to_string(),
                field: field.to_string(),
            }),
        }
    }

    fn element_index(&self, element: &str) -> Result<usize, PlyError> {
        self.header.elements.iter().position(|e| e.name == element).ok_or_else(|| PlyError::MissingElement {
            path: self.path.to_path_buf(),
            element: element.to_string(),
            available: self.header.element_names(),
        })
    }

    fn decode(&self, index: usize, selected: &[bool]) -> Result<Table, PlyError> {
        let (Some(def), Some(span)) = (self.header.elements.get(index), self.spans.get(index)) else {
            return Err(PlyError::MissingElement {
                path: self.path.to_path_buf(),
                element: format!("#{index}"),
                available: self.header.element_names(),
            });
        };
        let data = self.bytes.get(span.start..span.end).unwrap_or_default();
        match self.header.format {
            PlyFormat::Ascii => ascii::decode(data, span.first_line, def, selected, self.path),
            PlyFormat::BinaryLittleEndian => binary::decode(data, def, selected, false, self.path),
            PlyFormat::BinaryBigEndian => binary::decode(data, def, selected, true, self.path),
        }
    }
}
