//! Pose files of a session: `runs/<s>/loc_pose.ply` (and `gt_pose.ply` for simulated
//! sessions): fields `pos_x pos_y pos_z rot_x rot_y rot_z rot_w time` (double), the
//! base_link pose in the map frame.
//!
//! The original tools wrote `time` either as absolute ROS seconds or relative to the first
//! lidar stamp of the session (slam-ray-teb.md §5). We write absolute seconds; on reading,
//! times below [`RELATIVE_TIME_LIMIT_S`] are taken as relative and shifted by the first
//! frame stamp when one is given.

use crate::ply::{self, PlyError, PlyFormat, TableRef};
use foresee_core::{Iso3, Stamp, Trajectory};
use nalgebra::{Quaternion, Translation3, UnitQuaternion};
use std::path::{Path, PathBuf};

/// Times below this (about three years in seconds) are relative to the session start.
pub const RELATIVE_TIME_LIMIT_S: f64 = 1e8;

const FIELDS: [&str; 8] = ["pos_x", "pos_y", "pos_z", "rot_x", "rot_y", "rot_z", "rot_w", "time"];

/// Why a pose file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum PoseFileError {
    /// The PLY itself.
    #[error(transparent)]
    Ply(#[from] PlyError),
    /// A row is not a valid pose.
    #[error("{path}: row {row}: {reason}")]
    BadRow {
        /// The file.
        path: PathBuf,
        /// The row.
        row: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Reads a pose file. `session_start` is the first frame stamp, used when the file's
/// times are relative. The element may be named `vertex` or `trajectory`.
pub fn read_poses(path: &Path, session_start: Option<Stamp>) -> Result<Trajectory, PoseFileError> {
    let header = ply::read_header(path)?;
    let element = if header.element("trajectory").is_some() { "trajectory" } else { "vertex" };
    let table = ply::read_element(path, element, &FIELDS)?;
    let cols: Vec<Vec<f64>> = FIELDS.iter().map(|f| table.get(f).map(|c| c.to_f64_vec()).unwrap_or_default()).collect();
    let n = table.len;
    let bad = |row: usize, reason: String| PoseFileError::BadRow { path: path.to_path_buf(), row, reason };
    let relative = cols[7].iter().all(|&t| t.abs() < RELATIVE_TIME_LIMIT_S);
    let offset = if relative { session_start.unwrap_or_default() } else { Stamp(0) };
    let mut stamps = Vec::with_capacity(n);
    let mut poses = Vec::with_capacity(n);
    for row in 0..n {
        let v: Vec<f64> = cols.iter().map(|c| c[row]).collect();
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            return Err(bad(row, format!("'{}' is not finite", FIELDS[k])));
        }
        let q = Quaternion::new(v[6], v[3], v[4], v[5]);
        if (q.norm() - 1.0).abs() > 1e-3 {
            return Err(bad(row, format!("quaternion norm {:.6} is not 1", q.norm())));
        }
        let stamp = Stamp(offset.0 + Stamp::from_secs_f64(v[7]).0);
        if stamps.last().is_some_and(|last| stamp <= *last) {
            return Err(bad(row, "time is not strictly increasing".into()));
        }
        stamps.push(stamp);
        poses.push(Iso3::from_parts(Translation3::new(v[0], v[1], v[2]), UnitQuaternion::from_quaternion(q)));
    }
    Trajectory::new(stamps, poses).map_err(|e| bad(0, e.to_string()))
}

/// Writes a pose file (absolute times, element `trajectory`), atomically.
pub fn write_poses(path: &Path, traj: &Trajectory) -> Result<(), PlyError> {
    let n = traj.len();
    let mut cols: [Vec<f64>; 8] = std::array::from_fn(|_| Vec::with_capacity(n));
    for (stamp, pose) in traj.iter() {
        let t = pose.translation.vector;
        // a unit quaternion drifts off unit norm through long chains of products: the file
        // holds the rotation it represents
        let q = pose.rotation.quaternion().normalize().coords;
        for (c, v) in cols.iter_mut().zip([t.x, t.y, t.z, q.x, q.y, q.z, q.w, stamp.as_secs_f64()]) {
            c.push(v);
        }
    }
    let mut table = TableRef::new("trajectory", n);
    for (name, c) in FIELDS.iter().zip(&cols) {
        table = table.column(name, &c[..]);
    }
    ply::write_ply(path, PlyFormat::BinaryLittleEndian, &[], &[table])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn traj() -> Trajectory {
        let stamps = vec![Stamp(1_638_806_400_100_000_000), Stamp(1_638_806_400_200_000_000)];
        let poses = vec![
            Iso3::new(Vector3::new(1.0, 2.0, 0.0), Vector3::new(0.0, 0.0, 0.5)),
            Iso3::new(Vector3::new(1.1, 2.0, 0.0), Vector3::new(0.0, 0.0, 0.6)),
        ];
        Trajectory::new(stamps, poses).unwrap()
    }

    #[test]
    fn round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("loc_pose.ply");
        let t = traj();
        write_poses(&p, &t).unwrap();
        let back = read_poses(&p, None).unwrap();
        assert_eq!(back.len(), 2);
        for ((s0, p0), (s1, p1)) in back.iter().zip(t.iter()) {
            assert!((s0.0 - s1.0).abs() < 1000, "stamps within 1 µs");
            assert!((p0.to_homogeneous() - p1.to_homogeneous()).norm() < 1e-12);
        }
    }

    /// Writes a two-row pose file whose `pos_x` column is `x` and `time` column `t`.
    fn write_two_rows(p: &Path, format: PlyFormat, x: [f64; 2], t: [f64; 2]) {
        let zeros = [0.0; 2];
        let ones = [1.0; 2];
        let columns: [&[f64]; 8] = [&x, &zeros, &zeros, &zeros, &zeros, &zeros, &ones, &t];
        let mut table = TableRef::new("vertex", 2);
        for (name, c) in FIELDS.iter().zip(columns) {
            table = table.column(name, c);
        }
        ply::write_ply(p, format, &[], &[table]).unwrap();
    }

    #[test]
    fn relative_times_are_shifted() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("loc_pose.ply");
        write_two_rows(&p, PlyFormat::Ascii, [0.0, 1.0], [0.0, 0.5]);
        let t = read_poses(&p, Some(Stamp(10_000_000_000))).unwrap();
        assert_eq!(t.stamps(), &[Stamp(10_000_000_000), Stamp(10_500_000_000)]);
    }

    #[test]
    fn bad_rows_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("loc_pose.ply");
        write_two_rows(&p, PlyFormat::BinaryLittleEndian, [0.0, f64::NAN], [0.0, 0.5]);
        let err = read_poses(&p, None).unwrap_err();
        assert!(err.to_string().contains("row 1: 'pos_x' is not finite"), "{err}");
        std::fs::write(&p, b"ply\nformat ascii 1.0\nelement vertex 1\nproperty double pos_x\nend_header\n1\n").unwrap();
        let err = read_poses(&p, None).unwrap_err();
        assert!(err.to_string().contains("pos_y"), "{err}");
    }
}
