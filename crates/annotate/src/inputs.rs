//! The inputs of a session: frames, lidar mount, odometry and ground truth; frame reading with
//! validation; per-frame poses at each point's time.
//!
//! Frames convention (UTIn3D / our recorder): each frame is in the sensor frame at each point's
//! firing time (`time`, s after the stamp); `loc_pose.ply` / `gt_pose.ply` hold
//! `map_from_base_link`. PointMap works with `world_from_sensor`; the lidar mount
//! `base_from_sensor` is a pure z offset read from `sim/session.toml` `[lidar] mount_height_m`
//! (else the Jackal's base_link → velodyne, [`DEFAULT_MOUNT_HEIGHT_M`]). The same rule as
//! `foresee slam` (the CLI can use [`lidar_mount_height`]).

use crate::AnnotateError;
use crate::error::io_err;
use foresee_core::{Iso3, PointCloud, Stamp, Trajectory, interpolate_pose};
use foresee_io::ply::PlyReader;
use foresee_io::{FrameEntry, Session};
use nalgebra::{Translation3, UnitQuaternion};

/// The Jackal's base_link → velodyne height, m (`jackal_calib.csv`: 0.539 + 0.0377).
pub const DEFAULT_MOUNT_HEIGHT_M: f64 = 0.5767;

/// `[lidar] mount_height_m` of `runs/<s>/sim/session.toml`: `Ok(None)` when the file is absent
/// or has no such key.
pub fn lidar_mount_height(session: &Session) -> Result<Option<f64>, AnnotateError> {
    let path = session.sim_dir().join("session.toml");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_err(&path)(e)),
    };
    let value: toml::Value = toml::from_str(&text).map_err(|e| AnnotateError::BadFrame {
        session: session.name().to_string(),
        frame: path.clone(),
        reason: format!("invalid TOML: {e}"),
    })?;
    Ok(value
        .get("lidar")
        .and_then(|l| l.get("mount_height_m"))
        .and_then(toml::Value::as_float)
        .filter(|h| h.is_finite()))
}

/// `base_from_sensor` for a lidar mounted `height_m` above base_link.
pub fn base_from_sensor(height_m: f64) -> Iso3 {
    Iso3::from_parts(Translation3::new(0.0, 0.0, height_m), UnitQuaternion::identity())
}

/// Everything read from a session before processing.
#[derive(Debug, Clone)]
pub struct SessionInputs {
    /// The session.
    pub session: Session,
    /// Its frames, sorted by stamp (non-empty).
    pub frames: Vec<FrameEntry>,
    /// The lidar mount.
    pub base_from_sensor: Iso3,
    /// `loc_pose.ply` (`map_from_base_link`, drifting odometry), if present.
    pub odometry: Option<Trajectory>,
    /// `gt_pose.ply` (simulator), if present.
    pub truth: Option<Trajectory>,
}

impl SessionInputs {
    /// Reads the frame list, the mount and the pose files. Fails when there is no frame, or
    /// when a pose file does not cover the frame stamps ("poses that don't match frames").
    pub fn load(session: Session) -> Result<SessionInputs, AnnotateError> {
        let frames = session.frames()?;
        if frames.is_empty() {
            return Err(AnnotateError::NoFrames { session: session.name().to_string(), dir: session.frames_dir() });
        }
        let mount = lidar_mount_height(&session)?.unwrap_or(DEFAULT_MOUNT_HEIGHT_M);
        let first = frames[0].stamp;
        let last = frames[frames.len() - 1].stamp;
        let read = |path: std::path::PathBuf| -> Result<Option<Trajectory>, AnnotateError> {
            if !path.exists() {
                return Ok(None);
            }
            let t = foresee_io::poses::read_poses(&path, Some(first))?;
            let (a, b) = t.span().unwrap_or((Stamp(i64::MAX), Stamp(i64::MIN)));
            // Allow half a frame of slack at both ends (odometry sampled at the stamps).
            let slack = 50_000_000;
            if a.0 > first.0 + slack || b.0 < last.0 - slack {
                return Err(AnnotateError::Poses {
                    session: session.name().to_string(),
                    path,
                    reason: format!(
                        "poses span {:.3}..{:.3} s but the frames span {:.3}..{:.3} s",
                        a.as_secs_f64(),
                        b.as_secs_f64(),
                        first.as_secs_f64(),
                        last.as_secs_f64()
                    ),
                });
            }
            Ok(Some(t))
        };
        let odometry = read(session.loc_pose_path())?;
        let truth = read(session.gt_pose_path())?;
        Ok(SessionInputs { session, frames, base_from_sensor: base_from_sensor(mount), odometry, truth })
    }

    /// The session name.
    pub fn name(&self) -> &str {
        self.session.name()
    }

    /// A base_link trajectory moved to the sensor (`world_from_sensor`).
    pub fn to_sensor(&self, t: &Trajectory) -> Trajectory {
        let poses = t.poses().iter().map(|p| p * self.base_from_sensor).collect();
        Trajectory::new(t.stamps().to_vec(), poses).unwrap_or_else(|_| t.clone())
    }

    /// A sensor trajectory moved to base_link (`world_from_base`).
    pub fn to_base(&self, t: &Trajectory) -> Trajectory {
        let inv = self.base_from_sensor.inverse();
        let poses = t.poses().iter().map(|p| p * inv).collect();
        Trajectory::new(t.stamps().to_vec(), poses).unwrap_or_else(|_| t.clone())
    }

    /// Reads frame `i`, requiring points, `ring` and `time` (PointRay and the de-skew need them).
    pub fn read_frame(&self, reader: &mut PlyReader, i: usize) -> Result<PointCloud, AnnotateError> {
        let entry = &self.frames[i];
        let cloud = reader.read_cloud(&entry.path)?;
        let bad = |reason: &str| AnnotateError::BadFrame {
            session: self.name().to_string(),
            frame: entry.path.clone(),
            reason: reason.to_string(),
        };
        if cloud.is_empty() {
            return Err(bad("no points"));
        }
        if cloud.time_s.is_none() {
            return Err(bad("no per-point 'time' field (needed for the de-skew and PointRay's slices)"));
        }
        if cloud.ring.is_none() {
            return Err(bad("no 'ring' field (needed by PointRay's frustums)"));
        }
        cloud.validate().map_err(|e| bad(&e.to_string()))?;
        Ok(cloud)
    }
}

/// The pose of a frame at each point's time: eq. 1 between the pose at the earliest point time
/// and the pose at the latest (PointMap's `world_from_start` / `world_from_end`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePose {
    /// Earliest point time, s after the stamp.
    pub t_min_s: f32,
    /// Latest point time, s after the stamp.
    pub t_max_s: f32,
    /// `world_from_sensor` at `t_min_s`.
    pub world_from_start: Iso3,
    /// `world_from_sensor` at `t_max_s`.
    pub world_from_end: Iso3,
    /// `world_from_sensor` at the stamp.
    pub world_from_sensor: Iso3,
}

impl FramePose {
    /// `world_from_sensor` at `t_s` after the stamp.
    pub fn at(&self, t_s: f32) -> Iso3 {
        let span = f64::from(self.t_max_s) - f64::from(self.t_min_s);
        if span.abs() < 1e-9 {
            return self.world_from_end;
        }
        interpolate_pose(
            &self.world_from_start,
            &self.world_from_end,
            (f64::from(t_s) - f64::from(self.t_min_s)) / span,
        )
    }

    /// Moves a frame's points to the world with each point's own time.
    pub fn to_world(&self, cloud: &PointCloud) -> Vec<[f32; 3]> {
        let times = cloud.time_s.as_deref();
        let mut out = Vec::with_capacity(cloud.len());
        let mut last_t = f32::NAN;
        let mut pose = self.world_from_end;
        for i in 0..cloud.len() {
            let t = times.map_or(0.0, |t| t[i]);
            if t != last_t {
                pose = self.at(t);
                last_t = t;
            }
            let p = pose * nalgebra::Point3::new(f64::from(cloud.x[i]), f64::from(cloud.y[i]), f64::from(cloud.z[i]));
            out.push([p.x as f32, p.y as f32, p.z as f32]);
        }
        out
    }
}

/// Earliest and latest `time` of a cloud (0, 0 without times).
pub fn time_span(cloud: &PointCloud) -> (f32, f32) {
    match cloud.time_s.as_deref() {
        Some(t) if !t.is_empty() => t.iter().fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v))),
        _ => (0.0, 0.0),
    }
}

/// Frame poses from a trajectory of `world_from_sensor` at stamps (e.g. ground truth or
/// loop-closed SLAM poses): the pose at `stamp + t` interpolated between samples, extrapolated
/// past the last one from the last two.
pub fn frame_pose_from_trajectory(traj: &Trajectory, stamp: Stamp, t_min_s: f32, t_max_s: f32) -> Option<FramePose> {
    let at = |dt: f32| -> Option<Iso3> {
        let s = stamp.offset(f64::from(dt));
        traj.at(s).or_else(|| {
            let n = traj.len();
            if n < 2 {
                return traj.poses().last().copied();
            }
            let st = traj.stamps();
            let (a, b) = if s < st[0] { (0, 1) } else { (n - 2, n - 1) };
            let alpha = s.seconds_since(st[a]) / st[b].seconds_since(st[a]);
            Some(interpolate_pose(&traj.poses()[a], &traj.poses()[b], alpha))
        })
    };
    Some(FramePose {
        t_min_s,
        t_max_s,
        world_from_start: at(t_min_s)?,
        world_from_end: at(t_max_s)?,
        world_from_sensor: at(0.0)?,
    })
}
