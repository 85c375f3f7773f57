//! One session of a dataset root as the data pipeline sees it: its frames, the trajectory of
//! the sensor, motion-rectified frames in the map frame (paper eq. 1), labels and 2D+t points.

use std::path::{Path, PathBuf};

use foresee_core::{Iso3, Stamp, Trajectory, interpolate_pose};
use foresee_io::ply::{self, PlyReader};
use foresee_io::{Dataset, FrameEntry, Session};
use nalgebra::{Point3, Translation3, UnitQuaternion};

use super::error::{DataError, DataResult, io_err};

/// Lidar height above base_link when `sim/session.toml` does not say (the simulator's sensor).
pub const DEFAULT_MOUNT_HEIGHT_M: f64 = 0.5767;

/// Collision-point times at or above this magnitude are absolute seconds; below, relative to
/// their frame's stamp (the same rule as the pose files, `foresee_io::poses`).
pub const ABSOLUTE_TIME_LIMIT_S: f64 = 1e8;

/// A frame in the map frame.
#[derive(Clone, Debug, Default)]
pub struct MapFrame {
    /// Points in the map frame, metres (f64: map coordinates can be large).
    pub points: Vec<Point3<f64>>,
    /// Per-point labels 0..=4 (empty when not asked for).
    pub labels: Vec<u8>,
}

/// One 2D+t point in the map frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapSogmPoint {
    /// Map x, y, metres.
    pub xy: [f64; 2],
    /// Absolute time, seconds.
    pub t_s: f64,
    /// Label 2, 3 or 4.
    pub label: u8,
}

/// A session opened for training, evaluation or prediction.
#[derive(Clone, Debug)]
pub struct SessionData {
    /// The store's handle.
    pub session: Session,
    /// The raw frames, sorted by stamp.
    pub frames: Vec<FrameEntry>,
    /// base_link in the map frame.
    pub trajectory: Trajectory,
    /// The pose file read.
    pub pose_path: PathBuf,
    /// The lidar in the base_link frame.
    pub base_from_sensor: Iso3,
}

impl SessionData {
    /// Opens `name` with the corrected trajectory `annotation/<s>/correct_traj.ply` when the
    /// annotation pipeline wrote one, else `runs/<s>/loc_pose.ply`.
    pub fn open(dataset: &Dataset, name: &str) -> DataResult<Self> {
        let session = dataset.session(name)?;
        let corrected = session.annotation_dir().join("correct_traj.ply");
        let path = if corrected.exists() { corrected } else { session.loc_pose_path() };
        Self::open_with_poses(dataset, name, &path)
    }

    /// Opens `name` with the trajectory of `pose_path` (a file in the loc_pose format).
    pub fn open_with_poses(dataset: &Dataset, name: &str, pose_path: &Path) -> DataResult<Self> {
        let session = dataset.session(name)?;
        let frames = session.frames()?;
        if frames.is_empty() {
            return Err(DataError::NoFrames { what: format!("session `{name}`"), reason: "no raw frames".into() });
        }
        let trajectory = foresee_io::poses::read_poses(pose_path, Some(frames[0].stamp))?;
        let base_from_sensor = read_mount(&session.sim_dir().join("session.toml"))?;
        Ok(Self { session, frames, trajectory, pose_path: pose_path.to_path_buf(), base_from_sensor })
    }

    /// The session name.
    pub fn name(&self) -> &str {
        self.session.name()
    }

    /// The stamp of frame `i`.
    pub fn stamp(&self, i: usize) -> Stamp {
        self.frames[i].stamp
    }

    /// The sensor in the map frame at `stamp`, clamped to the trajectory's span.
    pub fn world_from_sensor(&self, stamp: Stamp) -> Iso3 {
        let stamps = self.trajectory.stamps();
        let poses = self.trajectory.poses();
        let base = match self.trajectory.at(stamp) {
            Some(p) => p,
            None if stamp < stamps[0] => poses[0],
            None => poses[poses.len() - 1],
        };
        base * self.base_from_sensor
    }

    /// An error about frame `i`.
    pub fn frame_error(&self, i: usize, reason: impl Into<String>) -> DataError {
        DataError::Frame { session: self.name().into(), stamp: self.stamp(i).to_string(), reason: reason.into() }
    }

    /// Checks that the annotation pipeline's outputs are there.
    pub fn require_annotations(&self) -> DataResult<()> {
        for (what, dir, suffix) in [
            ("annotated frames", self.session.annotated_frames_dir(), ""),
            ("SOGM points", self.session.collisions_dir(), "_2D"),
        ] {
            if Session::list_stamped(&dir, suffix)?.is_empty() {
                return Err(DataError::NotAnnotated { session: self.name().into(), what, dir });
            }
        }
        Ok(())
    }

    /// Frame `i` in the map frame, motion-rectified (paper eq. 1): each point is moved with
    /// the sensor pose at its own time, interpolated between the poses at the frame's first and
    /// last point times. With `labels`, the frame's `annotated_frames` file is read too.
    pub fn load_frame(&self, reader: &mut PlyReader, i: usize, labels: bool) -> DataResult<MapFrame> {
        let path = &self.frames[i].path;
        let cloud = reader.read_cloud(path)?;
        let n = cloud.len();
        let times = cloud.time_s.clone().unwrap_or_else(|| vec![0.0; n]);
        let (t0, t1) = times.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &t| (a.min(t), b.max(t)));
        let stamp = self.stamp(i);
        let (h0, h1) = if n > 0 && t1 > t0 {
            (self.world_from_sensor(stamp.offset(f64::from(t0))), self.world_from_sensor(stamp.offset(f64::from(t1))))
        } else {
            let h = self.world_from_sensor(stamp);
            (h, h)
        };
        let span = f64::from(t1 - t0);
        let deskew = span > 0.0 && h0 != h1;
        let points = (0..n)
            .map(|k| {
                let p = Point3::new(f64::from(cloud.x[k]), f64::from(cloud.y[k]), f64::from(cloud.z[k]));
                if deskew { interpolate_pose(&h0, &h1, f64::from(times[k] - t0) / span) * p } else { h0 * p }
            })
            .collect();
        let labels = if labels {
            let lpath = self.session.annotated_frame_path(stamp);
            if !lpath.exists() {
                return Err(self.frame_error(i, format!("no label file {}", lpath.display())));
            }
            let l: Vec<u8> = foresee_io::labels::read_labels(reader, &lpath)?.iter().map(|l| l.as_u8()).collect();
            if l.len() != n {
                return Err(self.frame_error(i, format!("{} has {} labels for {n} points", lpath.display(), l.len())));
            }
            l
        } else {
            Vec::new()
        };
        Ok(MapFrame { points, labels })
    }

    /// The 2D+t points of frame `i` (`collisions/<s>/<stamp>_2D.ply`), times made absolute.
    pub fn load_collisions(&self, i: usize) -> DataResult<Vec<MapSogmPoint>> {
        let stamp = self.stamp(i);
        let path = self.session.collisions_path(stamp);
        if !path.exists() {
            return Err(self.frame_error(i, format!("no SOGM points file {}", path.display())));
        }
        let table = ply::read_element(&path, "vertex", &["x", "y", "t", "classif"])?;
        let col = |name: &str| table.get(name).map(|c| c.to_f64_vec()).unwrap_or_default();
        let (x, y, t, c) = (col("x"), col("y"), col("t"), col("classif"));
        let base = stamp.as_secs_f64();
        let mut out = Vec::with_capacity(x.len());
        for k in 0..x.len() {
            if !(x[k].is_finite() && y[k].is_finite() && t[k].is_finite()) {
                return Err(DataError::BadFile { path, reason: format!("row {k}: non-finite x, y or t") });
            }
            let t_s = if t[k].abs() >= ABSOLUTE_TIME_LIMIT_S { t[k] } else { base + t[k] };
            out.push(MapSogmPoint { xy: [x[k], y[k]], t_s, label: c[k] as u8 });
        }
        Ok(out)
    }
}

/// The lidar mount from `sim/session.toml` (`[lidar] mount_height_m`), else the default.
fn read_mount(path: &Path) -> DataResult<Iso3> {
    let height = if path.exists() {
        let text = std::fs::read_to_string(path).map_err(io_err(path))?;
        let value: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| DataError::BadFile { path: path.into(), reason: e.to_string() })?;
        value
            .get("lidar")
            .and_then(|l| l.get("mount_height_m"))
            .and_then(|h| h.as_float())
            .unwrap_or(DEFAULT_MOUNT_HEIGHT_M)
    } else {
        DEFAULT_MOUNT_HEIGHT_M
    };
    Ok(Iso3::from_parts(Translation3::new(0.0, 0.0, height), UnitQuaternion::identity()))
}
