//! Binary decoding: fixed-stride columns straight from the byte buffer, and a row walker
//! for elements with list properties.

use super::column::each_variant;
use super::slot::{Slot, fill_table, slots};
use super::{Column, ElementDef, PlyError, PropertyKind, ScalarType, Table};
use std::path::Path;

/// A scalar decodable from `N` bytes at a fixed offset of a row.
trait Bin: Copy + Default {
    /// The value at `row[offset..]`, or the default when the row is too short (which the
    /// callers rule out beforehand; the fallback only keeps the hot loop panic-free).
    fn at(row: &[u8], offset: usize, big: bool) -> Self;
}

macro_rules! bin_impls {
    ($($t:ty, $n:literal);*) => {$(
        impl Bin for $t {
            #[inline(always)]
            fn at(row: &[u8], offset: usize, big: bool) -> Self {
                match row.get(offset..).and_then(|r| r.first_chunk::<$n>()) {
                    Some(b) if big => <$t>::from_be_bytes(*b),
                    Some(b) => <$t>::from_le_bytes(*b),
                    None => <$t>::default(),
                }
            }
        }
    )*};
}
bin_impls!(i8, 1; u8, 1; i16, 2; u16, 2; i32, 4; u32, 4; f32, 4; f64, 8);

/// Rows decoded per block: a block (a few tens of KB) stays in the L1/L2 cache while each
/// selected column is extracted from it, so the file bytes are streamed from memory once
/// rather than once per column.
const BLOCK_ROWS: usize = 1024;

/// Appends the value at `offset` of every `stride`-byte row of `block` to `out`.
fn extend_strided<T: Bin>(out: &mut Vec<T>, block: &[u8], stride: usize, offset: usize, big: bool) {
    // Two loops so that the byte order is not tested per value.
    if big {
        out.extend(block.chunks_exact(stride).map(|row| T::at(row, offset, true)));
    } else {
        out.extend(block.chunks_exact(stride).map(|row| T::at(row, offset, false)));
    }
}

/// Decodes the scalar columns `(offset, column)` of fixed-stride rows, block by block.
fn decode_fixed(data: &[u8], stride: usize, columns: &mut [(usize, Column)], big: bool) {
    if stride == 0 {
        return;
    }
    for block in data.chunks(BLOCK_ROWS * stride) {
        for (offset, column) in columns.iter_mut() {
            each_variant!(Column, column, v => extend_strided(v, block, stride, *offset, big));
        }
    }
}

/// Appends the value stored in `bytes` (exactly one value of the column's type).
fn push_bytes(column: &mut Column, bytes: &[u8], big: bool) {
    each_variant!(Column, column, v => v.push(Bin::at(bytes, 0, big)))
}

/// A list length prefix as a signed integer.
fn count_value(ty: ScalarType, bytes: &[u8], big: bool) -> i64 {
    match ty {
        ScalarType::I8 => i8::at(bytes, 0, big).into(),
        ScalarType::U8 => u8::at(bytes, 0, big).into(),
        ScalarType::I16 => i16::at(bytes, 0, big).into(),
        ScalarType::U16 => u16::at(bytes, 0, big).into(),
        ScalarType::I32 => i32::at(bytes, 0, big).into(),
        ScalarType::U32 => u32::at(bytes, 0, big).into(),
        // The header parser refuses float length types.
        ScalarType::F32 | ScalarType::F64 => -1,
    }
}

/// Walks the rows of an element with list properties, calling `visit(property, bytes)` with
/// the bytes of every scalar value and of every list's items (its length prefix excluded),
/// and returns the element's length in bytes.
fn walk<F>(data: &[u8], def: &ElementDef, big: bool, path: &Path, mut visit: F) -> Result<usize, PlyError>
where
    F: FnMut(usize, &[u8]),
{
    let mut pos = 0usize;
    let truncated = |row: u64, need: usize| PlyError::Truncated {
        path: path.to_path_buf(),
        element: def.name.clone(),
        row,
        expected_bytes: need as u64,
        available_bytes: data.len() as u64,
    };
    for row in 0..def.count {
        for (p, prop) in def.properties.iter().enumerate() {
            let len = match prop.kind {
                PropertyKind::Scalar(t) => t.size(),
                PropertyKind::List { count, item } => {
                    let end = pos + count.size();
                    let prefix = data.get(pos..end).ok_or_else(|| truncated(row, end))?;
                    let n = count_value(count, prefix, big);
                    if n < 0 {
                        return Err(PlyError::InvalidListLength {
                            path: path.to_path_buf(),
                            element: def.name.clone(),
                            row,
                            property: prop.name.clone(),
                            value: n,
                        });
                    }
                    pos = end;
                    // n < 2^32 and item size <= 8: no overflow on 64-bit targets.
                    (n as usize).saturating_mul(item.size())
                }
            };
            let end = pos.saturating_add(len);
            let bytes = data.get(pos..end).ok_or_else(|| truncated(row, end))?;
            visit(p, bytes);
            pos = end;
        }
    }
    Ok(pos)
}

/// Length in bytes of an element whose data starts at `data[0]` (`data` runs to the end of
/// the file), checking that it fits.
pub(crate) fn element_len(data: &[u8], def: &ElementDef, big: bool, path: &Path) -> Result<usize, PlyError> {
    match def.fixed_stride() {
        Some(stride) => {
            let need = def.count.saturating_mul(stride as u64);
            let available = data.len() as u64;
            if need > available {
                return Err(PlyError::Truncated {
                    path: path.to_path_buf(),
                    element: def.name.clone(),
                    row: available / stride as u64,
                    expected_bytes: need,
                    available_bytes: available,
                });
            }
            Ok(need as usize)
        }
        None => walk(data, def, big, path, |_, _| {}),
    }
}

/// Decodes the properties flagged in `selected` from the element bytes `data` (exactly the
/// element, as measured by [`element_len`]).
pub(crate) fn decode(
    data: &[u8],
    def: &ElementDef,
    selected: &[bool],
    big: bool,
    path: &Path,
) -> Result<Table, PlyError> {
    let rows = usize::try_from(def.count).unwrap_or(usize::MAX);
    let mut table = Table::new(def.name.clone(), rows);
    let is_selected = |p: usize| selected.get(p).copied().unwrap_or(false);
    if let Some(stride) = def.fixed_stride() {
        let mut names = Vec::new();
        let mut slots = Vec::new();
        let mut offset = 0;
        for (p, prop) in def.properties.iter().enumerate() {
            if let PropertyKind::Scalar(t) = prop.kind {
                if is_selected(p) {
                    names.push(prop.name.clone());
                    // `element_len` checked that `data` holds `rows` rows.
                    slots.push((offset, Column::with_capacity(t, rows)));
                }
                offset += t.size();
            }
        }
        decode_fixed(data, stride, &mut slots, big);
        table.columns = names.into_iter().zip(slots).map(|(name, (_, c))| (name, c)).collect();
        return Ok(table);
    }
    // Rows with lists: one pass, value by value. `walk` has already checked the layout, so
    // `rows` is at most `data.len()` (every row holds at least one length prefix).
    let mut slots = slots(def, selected, rows);
    walk(data, def, big, path, |p, bytes| match slots.get_mut(p) {
        Some(Slot::Scalar(column)) => push_bytes(column, bytes, big),
        Some(Slot::List(list)) => {
            let size = list.values.scalar_type().size();
            for item in bytes.chunks_exact(size) {
                push_bytes(&mut list.values, item, big);
            }
            list.offsets.push(list.values.len());
        }
        Some(Slot::Skip) | None => {}
    })?;
    fill_table(&mut table, def, slots);
    Ok(table)
}
