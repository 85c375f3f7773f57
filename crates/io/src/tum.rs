//! The TUM trajectory format (`stamp tx ty tz qx qy qz qw`, one pose per line, `#`
//! comments), read by standard trajectory tools such as evo.

use crate::store::StoreError;
use foresee_core::{Iso3, Stamp, Trajectory};
use nalgebra::{Quaternion, Translation3, UnitQuaternion};
use std::fmt::Write as _;
use std::path::Path;

/// Formats a trajectory as TUM text (stamps in seconds with nine decimals).
pub fn to_tum_string(traj: &Trajectory) -> String {
    let mut s = String::with_capacity(traj.len() * 96);
    s.push_str("# timestamp tx ty tz qx qy qz qw\n");
    for (stamp, pose) in traj.iter() {
        let t = pose.translation.vector;
        let q = pose.rotation.coords; // (i, j, k, w)
        let secs = stamp.0.div_euclid(1_000_000_000);
        let ns = stamp.0.rem_euclid(1_000_000_000);
        let _ =
            writeln!(s, "{secs}.{ns:09} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}", t.x, t.y, t.z, q.x, q.y, q.z, q.w);
    }
    s
}

/// Writes a TUM file atomically.
pub fn write_tum(path: &Path, traj: &Trajectory) -> Result<(), StoreError> {
    crate::atomic::write_bytes_atomic(path, to_tum_string(traj).as_bytes())
        .map_err(|cause| StoreError::Io { path: path.to_path_buf(), cause })
}

/// Parses TUM text; `path` names the source in errors.
pub fn parse_tum(text: &str, path: &Path) -> Result<Trajectory, StoreError> {
    let malformed = |line: usize, reason: String| StoreError::Malformed {
        path: path.to_path_buf(),
        reason: format!("line {line}: {reason}"),
    };
    let mut stamps = Vec::new();
    let mut poses = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() != 8 {
            return Err(malformed(
                i + 1,
                format!("expected 8 values (stamp tx ty tz qx qy qz qw), found {}", fields.len()),
            ));
        }
        let stamp: Stamp = fields[0].parse().map_err(|e: foresee_core::StampError| malformed(i + 1, e.to_string()))?;
        let mut v = [0.0f64; 7];
        for (k, f) in fields[1..].iter().enumerate() {
            v[k] = f.parse().map_err(|_| malformed(i + 1, format!("'{f}' is not a number")))?;
            if !v[k].is_finite() {
                return Err(malformed(i + 1, format!("'{f}' is not finite")));
            }
        }
        let q = Quaternion::new(v[6], v[3], v[4], v[5]);
        if q.norm() < 1e-6 {
            return Err(malformed(i + 1, "zero quaternion".into()));
        }
        stamps.push(stamp);
        poses.push(Iso3::from_parts(Translation3::new(v[0], v[1], v[2]), UnitQuaternion::from_quaternion(q)));
    }
    Trajectory::new(stamps, poses)
        .map_err(|e| StoreError::Malformed { path: path.to_path_buf(), reason: e.to_string() })
}

/// Reads a TUM file.
pub fn read_tum(path: &Path) -> Result<Trajectory, StoreError> {
    let text = std::fs::read_to_string(path).map_err(|cause| StoreError::Io { path: path.to_path_buf(), cause })?;
    parse_tum(&text, path)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn round_trip() {
        let stamps = vec![Stamp(1_638_806_400_123_456_789), Stamp(1_638_806_400_223_456_789)];
        let poses = vec![
            Iso3::new(Vector3::new(1.0, 2.0, 0.5), Vector3::new(0.0, 0.0, 0.3)),
            Iso3::new(Vector3::new(-1.0, 0.25, 0.0), Vector3::new(0.1, -0.2, 2.0)),
        ];
        let traj = Trajectory::new(stamps.clone(), poses.clone()).unwrap();
        let text = to_tum_string(&traj);
        assert!(text.lines().nth(1).unwrap().starts_with("1638806400.123456789 1.000000000 2.000000000 0.500000000"));
        let back = parse_tum(&text, Path::new("t.txt")).unwrap();
        assert_eq!(back.stamps(), &stamps[..]);
        for (a, b) in back.poses().iter().zip(&poses) {
            assert!((a.to_homogeneous() - b.to_homogeneous()).norm() < 1e-8);
        }
    }

    #[test]
    fn errors_name_line() {
        let err = parse_tum("# c\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n", Path::new("x.tum")).unwrap_err();
        assert!(err.to_string().contains("x.tum: line 3: expected 8 values"), "{err}");
        let err = parse_tum("1.0 0 0 nan 0 0 0 1\n", Path::new("x.tum")).unwrap_err();
        assert!(err.to_string().contains("not finite"), "{err}");
        let err = parse_tum("2.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n", Path::new("x.tum")).unwrap_err();
        assert!(err.to_string().contains("not strictly increasing"), "{err}");
    }
}
