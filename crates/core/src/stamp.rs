//! Timestamps: integer nanoseconds since an arbitrary epoch (ROS time for real data,
//! session start for simulated data). Integer storage makes ordering, equality and the
//! round trip through file names (`{stamp:.6f}.ply`) exact.

use std::fmt;
use std::str::FromStr;

/// A point in time, in integer nanoseconds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default, serde::Serialize, serde::Deserialize)]
pub struct Stamp(pub i64);

/// Why a string is not a stamp.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum StampError {
    /// The text is not a decimal number of seconds such as `1638806400.123456`.
    #[error("'{0}' is not a timestamp: expected seconds as a decimal number, e.g. 1638806400.123456")]
    Syntax(String),
    /// More than nine decimals or out of the i64 nanosecond range.
    #[error("'{0}' is not a representable timestamp (at most 9 decimals, |t| < 9.2e9 s)")]
    Range(String),
}

impl Stamp {
    /// From seconds (rounded to the nearest nanosecond).
    pub fn from_secs_f64(seconds: f64) -> Self {
        // Whole and fractional seconds separately: a product by 1e9 would lose up to
        // 256 ns for present-day epochs.
        let whole = seconds.floor();
        let frac_ns = ((seconds - whole) * 1e9).round() as i64;
        Stamp(whole as i64 * 1_000_000_000 + frac_ns)
    }

    /// As seconds.
    pub fn as_secs_f64(self) -> f64 {
        // Split to keep full precision for large epochs.
        let s = self.0.div_euclid(1_000_000_000);
        let ns = self.0.rem_euclid(1_000_000_000);
        s as f64 + ns as f64 * 1e-9
    }

    /// Seconds from `earlier` to `self`.
    pub fn seconds_since(self, earlier: Stamp) -> f64 {
        (self.0 - earlier.0) as f64 * 1e-9
    }

    /// This stamp shifted by `dt_s` seconds.
    pub fn offset(self, dt_s: f64) -> Stamp {
        Stamp(self.0 + (dt_s * 1e9).round() as i64)
    }

    /// The file-name form used by the UTIn3D layout: seconds with six decimals.
    pub fn file_stem(self) -> String {
        self.to_string()
    }
}

impl fmt::Display for Stamp {
    /// Seconds with six decimals (microseconds, rounded), as the dataset names its frames.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let us = (self.0 as f64 / 1000.0).round() as i64;
        let sign = if us < 0 { "-" } else { "" };
        let a = us.unsigned_abs();
        write!(f, "{sign}{}.{:06}", a / 1_000_000, a % 1_000_000)
    }
}

impl FromStr for Stamp {
    type Err = StampError;

    /// Parses `[-]seconds[.fraction]` exactly (up to nine decimals).
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let syntax = || StampError::Syntax(text.to_string());
        let (neg, body) = match text.strip_prefix('-') {
            Some(rest) => (true, rest),
            None => (false, text),
        };
        let (int_part, frac_part) = match body.split_once('.') {
            Some((i, f)) => (i, f),
            None => (body, ""),
        };
        let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
        if !digits(int_part) || !(frac_part.is_empty() || digits(frac_part)) {
            return Err(syntax());
        }
        if body.ends_with('.') {
            return Err(syntax());
        }
        if frac_part.len() > 9 {
            return Err(StampError::Range(text.to_string()));
        }
        let range = || StampError::Range(text.to_string());
        let secs: i64 = int_part.parse().map_err(|_| range())?;
        let mut frac_ns: i64 = if frac_part.is_empty() { 0 } else { frac_part.parse().map_err(|_| range())? };
        for _ in frac_part.len()..9 {
            frac_ns *= 10;
        }
        let ns = secs.checked_mul(1_000_000_000).and_then(|v| v.checked_add(frac_ns)).ok_or_else(range)?;
        Ok(Stamp(if neg { -ns } else { ns }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_file_names_exactly() {
        let s: Stamp = "1638806400.123456".parse().unwrap();
        assert_eq!(s.0, 1_638_806_400_123_456_000);
        assert_eq!(s.to_string(), "1638806400.123456");
        assert_eq!("12".parse::<Stamp>().unwrap(), Stamp(12_000_000_000));
        assert_eq!("-0.5".parse::<Stamp>().unwrap(), Stamp(-500_000_000));
        assert_eq!(Stamp(-500_000_000).to_string(), "-0.500000");
    }

    #[test]
    fn rejects_garbage() {
        for bad in ["", ".", "1.", ".5", "abc", "1.2.3", "1e9", "+1", "1.0000000001", "99999999999999999999"] {
            assert!(bad.parse::<Stamp>().is_err(), "{bad:?} should not parse");
        }
    }

    #[test]
    fn seconds_round_trip() {
        let s = Stamp::from_secs_f64(1_638_806_400.25);
        assert_eq!(s.0, 1_638_806_400_250_000_000);
        assert!((s.as_secs_f64() - 1_638_806_400.25).abs() < 1e-6);
        assert!((s.offset(0.1).seconds_since(s) - 0.1).abs() < 1e-12);
    }

    proptest::proptest! {
        #[test]
        fn display_parse_round_trip(us in -9_000_000_000_000_000i64 / 1000..9_000_000_000_000_000i64 / 1000) {
            let s = Stamp(us * 1000);
            proptest::prop_assert_eq!(s.to_string().parse::<Stamp>().unwrap(), s);
        }
    }
}
