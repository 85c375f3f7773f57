//! Writing: header, then binary columns interleaved into rows block by block, or ASCII lines.

use super::column::each_variant;
use super::{ColumnRef, PlyError, PlyFormat, PropertyRef, ScalarType, TableRef};
use crate::atomic::write_atomic;
use std::io::{self, Write};
use std::path::Path;

/// Rows interleaved per block in the binary fast path: bounds the scratch buffer (a few
/// hundred KB) whatever the table size.
const BLOCK_ROWS: usize = 8192;

/// Writes `tables` as a PLY file at `path`, atomically (see [`write_atomic`]).
///
/// The tables are validated first ([`PlyError::InvalidTable`]); nothing is written when they
/// are inconsistent. Each table is written as one element, its properties in order.
pub fn write_ply(path: &Path, format: PlyFormat, comments: &[&str], tables: &[TableRef<'_>]) -> Result<(), PlyError> {
    validate(comments, tables, path)?;
    write_atomic(path, |w| write_unchecked(w, format, comments, tables))
        .map_err(|cause| PlyError::Io { path: path.to_path_buf(), cause })
}

/// Writes `tables` as PLY into `writer`; errors name the path `<memory>`.
pub fn write_ply_to<W: Write>(
    writer: &mut W,
    format: PlyFormat,
    comments: &[&str],
    tables: &[TableRef<'_>],
) -> Result<(), PlyError> {
    let path = Path::new(super::MEMORY_PATH);
    validate(comments, tables, path)?;
    write_unchecked(writer, format, comments, tables).map_err(|cause| PlyError::Io { path: path.to_path_buf(), cause })
}

/// Writes `tables` as PLY into a new vector.
pub fn write_ply_to_vec(format: PlyFormat, comments: &[&str], tables: &[TableRef<'_>]) -> Result<Vec<u8>, PlyError> {
    let mut out = Vec::new();
    write_ply_to(&mut out, format, comments, tables)?;
    Ok(out)
}

fn is_token(name: &str) -> bool {
    !name.is_empty() && name.bytes().all(|b| b.is_ascii_graphic())
}

/// Largest list length storable with length type `ty`.
fn max_count(ty: ScalarType) -> Option<usize> {
    Some(match ty {
        ScalarType::I8 => i8::MAX as usize,
        ScalarType::U8 => u8::MAX as usize,
        ScalarType::I16 => i16::MAX as usize,
        ScalarType::U16 => u16::MAX as usize,
        ScalarType::I32 => i32::MAX as usize,
        ScalarType::U32 => u32::MAX as usize,
        ScalarType::F32 | ScalarType::F64 => return None,
    })
}

fn validate(comments: &[&str], tables: &[TableRef<'_>], path: &Path) -> Result<(), PlyError> {
    let invalid = |element: &str, reason: String| PlyError::InvalidTable {
        path: path.to_path_buf(),
        element: element.to_string(),
        reason,
    };
    if let Some(c) = comments.iter().find(|c| c.contains(['\n', '\r'])) {
        return Err(invalid("", format!("comment {c:?} contains a line break")));
    }
    for (i, table) in tables.iter().enumerate() {
        let element = table.element;
        if !is_token(element) {
            return Err(invalid(element, "element names must be non-empty and without blanks".into()));
        }
        if tables[..i].iter().any(|t| t.element == element) {
            return Err(invalid(element, "two elements with this name".into()));
        }
        for (j, (name, property)) in table.properties.iter().enumerate() {
            if !is_token(name) {
                return Err(invalid(element, format!("property name {name:?} is empty or has blanks")));
            }
            if table.properties[..j].iter().any(|(n, _)| n == name) {
                return Err(invalid(element, format!("two properties called '{name}'")));
            }
            let len = match property {
                PropertyRef::Scalar(c) => c.len(),
                PropertyRef::List(l) => {
                    let max = max_count(l.count_type)
                        .ok_or_else(|| invalid(element, format!("list '{name}' has a float length type")))?;
                    let bad_offsets = l.offsets.first() != Some(&0)
                        || l.offsets.last() != Some(&l.values.len())
                        || l.offsets.windows(2).any(|w| w[1] < w[0]);
                    if bad_offsets {
                        return Err(invalid(element, format!("list '{name}' has inconsistent offsets")));
                    }
                    if let Some(w) = l.offsets.windows(2).find(|w| w[1] - w[0] > max) {
                        return Err(invalid(
                            element,
                            format!(
                                "list '{name}' has a row of {} items, more than {} can count",
                                w[1] - w[0],
                                l.count_type
                            ),
                        ));
                    }
                    l.len()
                }
            };
            if len != table.len {
                return Err(invalid(element, format!("property '{name}' has {len} rows, the table {}", table.len)));
            }
        }
    }
    Ok(())
}

fn write_header<W: Write>(w: &mut W, format: PlyFormat, comments: &[&str], tables: &[TableRef<'_>]) -> io::Result<()> {
    writeln!(w, "ply\nformat {} 1.0", format.name())?;
    for c in comments {
        writeln!(w, "comment {c}")?;
    }
    for t in tables {
        writeln!(w, "element {} {}", t.element, t.len)?;
        for (name, p) in &t.properties {
            match p {
                PropertyRef::Scalar(c) => writeln!(w, "property {} {name}", c.scalar_type())?,
                PropertyRef::List(l) => {
                    writeln!(w, "property list {} {} {name}", l.count_type, l.values.scalar_type())?
                }
            }
        }
    }
    writeln!(w, "end_header")
}

/// Writes already validated tables.
fn write_unchecked<W: Write>(
    w: &mut W,
    format: PlyFormat,
    comments: &[&str],
    tables: &[TableRef<'_>],
) -> io::Result<()> {
    write_header(w, format, comments, tables)?;
    let mut buf = Vec::new();
    for t in tables {
        match format {
            PlyFormat::Ascii => write_ascii(w, t, &mut buf)?,
            PlyFormat::BinaryLittleEndian => write_binary(w, t, false, &mut buf)?,
            PlyFormat::BinaryBigEndian => write_binary(w, t, true, &mut buf)?,
        }
    }
    w.flush()
}

/// A scalar writable as bytes.
trait Enc: Copy {
    fn put(self, out: &mut [u8], big: bool);
    fn push(self, out: &mut Vec<u8>, big: bool);
}
macro_rules! enc_impls {
    ($($t:ty),*) => {$(
        impl Enc for $t {
            #[inline(always)]
            fn put(self, out: &mut [u8], big: bool) {
                let bytes = if big { self.to_be_bytes() } else { self.to_le_bytes() };
                if let Some(dst) = out.get_mut(..bytes.len()) {
                    dst.copy_from_slice(&bytes);
                }
            }
            fn push(self, out: &mut Vec<u8>, big: bool) {
                out.extend_from_slice(&if big { self.to_be_bytes() } else { self.to_le_bytes() });
            }
        }
    )*};
}
enc_impls!(i8, u8, i16, u16, i32, u32, f32, f64);

/// Fills the bytes at `offset` of each `stride`-byte row of `block` with `values`.
fn fill<T: Enc>(block: &mut [u8], stride: usize, offset: usize, values: &[T], big: bool) {
    for (row, &v) in block.chunks_exact_mut(stride).zip(values) {
        if let Some(dst) = row.get_mut(offset..) {
            v.put(dst, big);
        }
    }
}

fn push_count(out: &mut Vec<u8>, ty: ScalarType, n: usize, big: bool) {
    // `validate` checked that n fits `ty`.
    match ty {
        ScalarType::I8 => (n as i8).push(out, big),
        ScalarType::U8 => (n as u8).push(out, big),
        ScalarType::I16 => (n as i16).push(out, big),
        ScalarType::U16 => (n as u16).push(out, big),
        ScalarType::I32 => (n as i32).push(out, big),
        ScalarType::U32 | ScalarType::F32 | ScalarType::F64 => (n as u32).push(out, big),
    }
}

fn write_binary<W: Write>(w: &mut W, t: &TableRef<'_>, big: bool, buf: &mut Vec<u8>) -> io::Result<()> {
    let scalars: Option<Vec<ColumnRef<'_>>> = t
        .properties
        .iter()
        .map(|(_, p)| match p {
            PropertyRef::Scalar(c) => Some(*c),
            PropertyRef::List(_) => None,
        })
        .collect();
    if let Some(columns) = scalars {
        // Fast path: interleave whole columns into a block of rows.
        let stride: usize = columns.iter().map(|c| c.scalar_type().size()).sum();
        if stride == 0 {
            return Ok(());
        }
        let mut start = 0;
        while start < t.len {
            let rows = BLOCK_ROWS.min(t.len - start);
            buf.clear();
            buf.resize(rows * stride, 0);
            let mut offset = 0;
            for c in &columns {
                each_variant!(ColumnRef, c, v => fill(buf, stride, offset, v.get(start..start + rows).unwrap_or_default(), big));
                offset += c.scalar_type().size();
            }
            w.write_all(buf)?;
            start += rows;
        }
        return Ok(());
    }
    buf.clear();
    for row in 0..t.len {
        for (_, p) in &t.properties {
            match p {
                PropertyRef::Scalar(c) => {
                    each_variant!(ColumnRef, c, v => if let Some(x) = v.get(row) { x.push(buf, big) })
                }
                PropertyRef::List(l) => {
                    let (a, b) =
                        (l.offsets.get(row).copied().unwrap_or(0), l.offsets.get(row + 1).copied().unwrap_or(0));
                    push_count(buf, l.count_type, b.saturating_sub(a), big);
                    each_variant!(ColumnRef, &l.values, v => for x in v.get(a..b).unwrap_or_default() { x.push(buf, big) });
                }
            }
        }
        if buf.len() >= 1 << 16 {
            w.write_all(buf)?;
            buf.clear();
        }
    }
    w.write_all(buf)
}

/// Formats a value so that parsing the text gives back the same bits.
trait Text: Copy {
    fn text(self, out: &mut Vec<u8>);
}
macro_rules! text_int {
    ($($t:ty),*) => {$(
        impl Text for $t {
            fn text(self, out: &mut Vec<u8>) {
                let _ = write!(out, "{self}");
            }
        }
    )*};
}
text_int!(i8, u8, i16, u16, i32, u32);
macro_rules! text_float {
    ($($t:ty),*) => {$(
        impl Text for $t {
            fn text(self, out: &mut Vec<u8>) {
                // Rust prints the shortest text that parses back to the same value; the
                // exponent form keeps very large and very small magnitudes short.
                let a = self.abs();
                let _ = if a != 0.0 && a.is_finite() && !(1e-5..1e16).contains(&a) {
                    write!(out, "{self:e}")
                } else {
                    write!(out, "{self}")
                };
            }
        }
    )*};
}
text_float!(f32, f64);

fn write_ascii<W: Write>(w: &mut W, t: &TableRef<'_>, buf: &mut Vec<u8>) -> io::Result<()> {
    buf.clear();
    for row in 0..t.len {
        for (i, (_, p)) in t.properties.iter().enumerate() {
            if i > 0 {
                buf.push(b' ');
            }
            match p {
                PropertyRef::Scalar(c) => each_variant!(ColumnRef, c, v => if let Some(x) = v.get(row) { x.text(buf) }),
                PropertyRef::List(l) => {
                    let (a, b) =
                        (l.offsets.get(row).copied().unwrap_or(0), l.offsets.get(row + 1).copied().unwrap_or(0));
                    let _ = write!(buf, "{}", b.saturating_sub(a));
                    each_variant!(ColumnRef, &l.values, v => for x in v.get(a..b).unwrap_or_default() {
                        buf.push(b' ');
                        x.text(buf);
                    });
                }
            }
        }
        buf.push(b'\n');
        if buf.len() >= 1 << 16 {
            w.write_all(buf)?;
            buf.clear();
        }
    }
    w.write_all(buf)
}
