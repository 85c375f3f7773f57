//! ASCII decoding: one text line per row, whitespace-separated values.

use super::column::each_variant;
use super::slot::{Slot, fill_table, slots};
use super::{Column, ElementDef, PlyError, PropertyKind, ScalarType, Table};
use std::path::Path;

/// Length in bytes of an element's `count` lines starting at `data[0]` (`data` runs to the
/// end of the file), including the last line's `\n` when present.
///
/// Like plyfile, every row takes exactly one line, even when the element has no property.
pub(crate) fn element_len(data: &[u8], def: &ElementDef, path: &Path) -> Result<usize, PlyError> {
    let mut pos = 0;
    for row in 0..def.count {
        if pos >= data.len() {
            return Err(PlyError::TooFewRows {
                path: path.to_path_buf(),
                element: def.name.clone(),
                declared: def.count,
                found: row,
            });
        }
        pos = match data.get(pos..).and_then(|rest| rest.iter().position(|&b| b == b'\n')) {
            Some(i) => pos + i + 1,
            None => data.len(),
        };
    }
    Ok(pos)
}

/// Parses `token` as the column's type and appends it; false when it does not parse.
fn push_token(column: &mut Column, token: &str) -> bool {
    each_variant!(Column, column, v => match token.parse() {
        Ok(x) => {
            v.push(x);
            true
        }
        Err(_) => false,
    })
}

/// Decodes the properties flagged in `selected` from the element's lines `data` (exactly the
/// element, as measured by [`element_len`]); `first_line` is the 1-based line number of the
/// first row, for errors.
pub(crate) fn decode(
    data: &[u8],
    first_line: usize,
    def: &ElementDef,
    selected: &[bool],
    path: &Path,
) -> Result<Table, PlyError> {
    // `element_len` has checked that there is one line per row, so `rows` is bounded by the
    // file size and the capacities below are too.
    let rows = usize::try_from(def.count).unwrap_or(usize::MAX);
    let mut slots = slots(def, selected, rows);
    let value_error = |line: usize, token: &[u8], property: &str, expected: ScalarType| PlyError::AsciiValue {
        path: path.to_path_buf(),
        line,
        token: String::from_utf8_lossy(token).into_owned(),
        property: property.to_string(),
        expected,
    };
    let row_error = |line: usize, reason: String| PlyError::AsciiRow {
        path: path.to_path_buf(),
        line,
        element: def.name.clone(),
        reason,
    };
    for (row, text) in data.split(|&b| b == b'\n').take(rows).enumerate() {
        let line = first_line + row;
        let mut tokens = text.split(u8::is_ascii_whitespace).filter(|t| !t.is_empty());
        for (prop, slot) in def.properties.iter().zip(slots.iter_mut()) {
            let mut next =
                || tokens.next().ok_or_else(|| row_error(line, format!("no value for property '{}'", prop.name)));
            match (prop.kind, slot) {
                (PropertyKind::Scalar(t), slot) => {
                    let token = next()?;
                    if let Slot::Scalar(column) = slot {
                        let ok = std::str::from_utf8(token).is_ok_and(|s| push_token(column, s));
                        if !ok {
                            return Err(value_error(line, token, &prop.name, t));
                        }
                    }
                }
                (PropertyKind::List { count, item }, slot) => {
                    let token = next()?;
                    let n = parse_count(token, count).ok_or_else(|| value_error(line, token, &prop.name, count))?;
                    if n < 0 {
                        return Err(PlyError::InvalidListLength {
                            path: path.to_path_buf(),
                            element: def.name.clone(),
                            row: row as u64,
                            property: prop.name.clone(),
                            value: n,
                        });
                    }
                    for _ in 0..n {
                        let token = next()?;
                        if let Slot::List(list) = slot {
                            let ok = std::str::from_utf8(token).is_ok_and(|s| push_token(&mut list.values, s));
                            if !ok {
                                return Err(value_error(line, token, &prop.name, item));
                            }
                        }
                    }
                    if let Slot::List(list) = slot {
                        list.offsets.push(list.values.len());
                    }
                }
            }
        }
        if tokens.next().is_some() {
            return Err(row_error(line, format!("more values than its {} properties", def.properties.len())));
        }
    }
    let mut table = Table::new(def.name.clone(), rows);
    fill_table(&mut table, def, slots);
    Ok(table)
}

/// A list length token parsed as the length type `ty` (an integer type).
fn parse_count(token: &[u8], ty: ScalarType) -> Option<i64> {
    let value: i64 = std::str::from_utf8(token).ok()?.parse().ok()?;
    let (lo, hi): (i64, i64) = match ty {
        ScalarType::I8 => (i8::MIN.into(), i8::MAX.into()),
        ScalarType::U8 => (0, u8::MAX.into()),
        ScalarType::I16 => (i16::MIN.into(), i16::MAX.into()),
        ScalarType::U16 => (0, u16::MAX.into()),
        ScalarType::I32 => (i32::MIN.into(), i32::MAX.into()),
        ScalarType::U32 => (0, u32::MAX.into()),
        ScalarType::F32 | ScalarType::F64 => return None,
    };
    (lo..=hi).contains(&value).then_some(value)
}
