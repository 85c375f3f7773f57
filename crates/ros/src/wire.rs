//! The ROS 1 serialization of message payloads: little-endian scalars, `time` as two u32
//! (seconds, nanoseconds), strings and variable arrays prefixed by a u32 length, fixed arrays
//! without a prefix, nested messages inline.

use foresee_core::Stamp;

/// Why a payload cannot be decoded as the message type asked for.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The payload ends inside a field.
    #[error("payload truncated: '{field}' needs {need} bytes at offset {offset}, {left} left")]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Its offset in the payload.
        offset: usize,
        /// Bytes it needs.
        need: usize,
        /// Bytes left.
        left: usize,
    },
    /// A string is not UTF-8.
    #[error("string '{field}' at offset {offset} is not UTF-8")]
    Utf8 {
        /// The field.
        field: &'static str,
        /// Its offset.
        offset: usize,
    },
    /// A field holds a value its message does not allow.
    #[error("field '{field}': {reason}")]
    Invalid {
        /// The field.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// Bytes remain after the last field.
    #[error("{left} bytes left after the last field (payload of {len} bytes)")]
    Trailing {
        /// Bytes left.
        left: usize,
        /// The payload's length.
        len: usize,
    },
}

/// A cursor over a serialized message.
#[derive(Debug, Clone)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        Reader { buf, pos: 0 }
    }

    /// The offset of the next byte.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// `n` bytes.
    pub fn bytes(&mut self, field: &'static str, n: usize) -> Result<&'a [u8], WireError> {
        let left = self.buf.len() - self.pos;
        if n > left {
            return Err(WireError::Truncated { field, offset: self.pos, need: n, left });
        }
        let out = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], WireError> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.bytes(field, N)?);
        Ok(out)
    }

    /// A `uint8` (also `bool`).
    pub fn u8(&mut self, field: &'static str) -> Result<u8, WireError> {
        Ok(self.array::<1>(field)?[0])
    }

    /// A `uint32`.
    pub fn u32(&mut self, field: &'static str) -> Result<u32, WireError> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }

    /// A `float32`.
    pub fn f32(&mut self, field: &'static str) -> Result<f32, WireError> {
        Ok(f32::from_le_bytes(self.array(field)?))
    }

    /// A `float64`.
    pub fn f64(&mut self, field: &'static str) -> Result<f64, WireError> {
        Ok(f64::from_le_bytes(self.array(field)?))
    }

    /// `n` consecutive `float64` (a fixed array such as a covariance).
    pub fn f64s<const N: usize>(&mut self, field: &'static str) -> Result<[f64; N], WireError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }

    /// A `time`: seconds and nanoseconds, both u32.
    pub fn time(&mut self, field: &'static str) -> Result<Stamp, WireError> {
        let sec = self.u32(field)?;
        let nsec = self.u32(field)?;
        Ok(Stamp(i64::from(sec) * 1_000_000_000 + i64::from(nsec)))
    }

    /// A length prefix of a string or variable array.
    pub fn length(&mut self, field: &'static str) -> Result<usize, WireError> {
        Ok(self.u32(field)? as usize)
    }

    /// A `string`.
    pub fn string(&mut self, field: &'static str) -> Result<String, WireError> {
        let n = self.length(field)?;
        let offset = self.pos;
        let raw = self.bytes(field, n)?;
        std::str::from_utf8(raw).map(str::to_string).map_err(|_| WireError::Utf8 { field, offset })
    }

    /// A `uint8[]`, borrowed.
    pub fn byte_array(&mut self, field: &'static str) -> Result<&'a [u8], WireError> {
        let n = self.length(field)?;
        self.bytes(field, n)
    }

    /// Fails when bytes remain (a payload of another type, or a corrupt one).
    pub fn finish(&self) -> Result<(), WireError> {
        let left = self.buf.len() - self.pos;
        if left == 0 { Ok(()) } else { Err(WireError::Trailing { left, len: self.buf.len() }) }
    }
}

/// Appends ROS-serialized values to a buffer: the inverse of [`Reader`], for building
/// payloads in tests and tools.
#[derive(Debug, Clone, Default)]
pub struct Writer {
    /// The payload so far.
    pub buf: Vec<u8>,
}

impl Writer {
    /// A `uint8`.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.buf.push(v);
        self
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `uint16`.
    pub fn u16(&mut self, v: u16) -> &mut Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `float32`.
    pub fn f32(&mut self, v: f32) -> &mut Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `time` (non-negative stamps below 2³² s).
    pub fn time(&mut self, stamp: Stamp) -> &mut Self {
        let sec = stamp.0.div_euclid(1_000_000_000) as u32;
        let nsec = stamp.0.rem_euclid(1_000_000_000) as u32;
        self.u32(sec).u32(nsec)
    }

    /// A `string`.
    pub fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32);
        self.buf.extend_from_slice(s.as_bytes());
        self
    }

    /// Bytes as they are (a fixed-size array, or a blob laid out by the caller).
    pub fn raw(&mut self, v: &[u8]) -> &mut Self {
        self.buf.extend_from_slice(v);
        self
    }

    /// A `uint8[]`.
    pub fn byte_array(&mut self, v: &[u8]) -> &mut Self {
        self.u32(v.len() as u32);
        self.buf.extend_from_slice(v);
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_what_the_writer_wrote() {
        let mut w = Writer::default();
        w.u8(7).u32(0xdead_beef).f64(-1.5).time(Stamp(1_638_806_400_123_456_789)).string("odom").byte_array(&[1, 2]);
        let mut r = Reader::new(&w.buf);
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.u32("b").unwrap(), 0xdead_beef);
        assert_eq!(r.f64("c").unwrap(), -1.5);
        assert_eq!(r.time("d").unwrap(), Stamp(1_638_806_400_123_456_789));
        assert_eq!(r.string("e").unwrap(), "odom");
        assert_eq!(r.byte_array("f").unwrap(), &[1, 2]);
        r.finish().unwrap();
    }

    #[test]
    fn little_endian_layout() {
        let mut w = Writer::default();
        w.u32(1).string("ab");
        assert_eq!(w.buf, [1, 0, 0, 0, 2, 0, 0, 0, b'a', b'b']);
    }

    #[test]
    fn truncation_and_trailing_bytes_are_errors() {
        let buf = [5u8, 0, 0, 0, b'a', b'b'];
        let err = Reader::new(&buf).string("frame_id").unwrap_err();
        assert_eq!(err, WireError::Truncated { field: "frame_id", offset: 4, need: 5, left: 2 });
        assert!(err.to_string().contains("'frame_id'"), "{err}");
        let mut r = Reader::new(&buf);
        r.u32("n").unwrap();
        assert_eq!(r.finish().unwrap_err(), WireError::Trailing { left: 2, len: 6 });
        let bad = [1u8, 0, 0, 0, 0xff];
        assert_eq!(Reader::new(&bad).string("s").unwrap_err(), WireError::Utf8 { field: "s", offset: 4 });
    }
}
