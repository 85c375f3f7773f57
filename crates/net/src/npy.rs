//! Writing NumPy `.npy` files (format version 1.0): the magic `\x93NUMPY`, version 1.0, a
//! little-endian u16 header length, an ASCII dict `{'descr': …, 'fortran_order': False,
//! 'shape': (…), }` padded with spaces and a newline to a multiple of 64 bytes, then the raw
//! little-endian C-order data. Read back with `numpy.load(path)`.

use std::path::Path;

/// An element type NumPy knows.
pub trait NpyElement: Copy {
    /// The `descr` string (`<f4`, `|u1` …).
    const DESCR: &'static str;
    /// Appends the little-endian bytes.
    fn put(self, out: &mut Vec<u8>);
}

impl NpyElement for f32 {
    const DESCR: &'static str = "<f4";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

impl NpyElement for u8 {
    const DESCR: &'static str = "|u1";
    fn put(self, out: &mut Vec<u8>) {
        out.push(self);
    }
}

/// The bytes of an `.npy` file holding `data` with `shape` (C order). Panics never: a length
/// mismatch is the caller's bug, reported as an error.
pub fn npy_bytes<T: NpyElement>(data: &[T], shape: &[usize]) -> Result<Vec<u8>, String> {
    let n: usize = shape.iter().product();
    if n != data.len() {
        return Err(format!("shape {shape:?} holds {n} values, data has {}", data.len()));
    }
    let dims: String = match shape {
        [d] => format!("({d},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    };
    let mut header = format!("{{'descr': '{}', 'fortran_order': False, 'shape': {dims}, }}", T::DESCR);
    let unpadded = 10 + header.len() + 1;
    header.extend(std::iter::repeat_n(' ', (64 - unpadded % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 4);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for &v in data {
        v.put(&mut out);
    }
    Ok(out)
}

/// Writes an `.npy` file atomically.
pub fn write_npy<T: NpyElement>(path: &Path, data: &[T], shape: &[usize]) -> std::io::Result<()> {
    let bytes = npy_bytes(data, shape).map_err(std::io::Error::other)?;
    foresee_io::atomic::write_bytes_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_data_follows() {
        let b = npy_bytes(&[1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0], &[2, 3]).unwrap();
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
        assert!(header.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }"), "{header}");
        assert!(header.ends_with('\n'));
        assert_eq!(&b[10 + hlen..10 + hlen + 4], &1.0f32.to_le_bytes());
        assert_eq!(b.len(), 10 + hlen + 24);
        let one = npy_bytes(&[7u8; 5], &[5]).unwrap();
        assert!(std::str::from_utf8(&one[10..]).unwrap_or("").contains("'shape': (5,)") || one.len() == 64 + 5);
        assert!(npy_bytes(&[1u8], &[2]).is_err());
    }
}
