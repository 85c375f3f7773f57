//! The passes over a session's frames shared by map building and annotation: PointMap SLAM,
//! PointMap localization on a map (with the alignment check), and PointRay.

use crate::AnnotateError;
use crate::inputs::{FramePose, SessionInputs, frame_pose_from_trajectory, time_span};
use foresee_core::{Iso3, Trajectory};
use foresee_io::ply::PlyReader;
use foresee_ray::{Occupancy, PointRay};
use foresee_slam::{IcpStatus, Map, MapBuilder, PointMap, PointMapConfig};
use rand::SeedableRng;

/// Progress of a pass: called with the number of frames done so far.
pub type Tick<'a> = &'a (dyn Fn(usize) + Sync);

/// A session aligned on a map.
#[derive(Debug)]
pub struct Aligned {
    /// Pose of every frame at each point's time.
    pub poses: Vec<FramePose>,
    /// The secondary map (the session's own points), when asked for.
    pub secondary: Option<Map>,
    /// Mean fraction of the non-ground aligned points with a map point within 0.3 m.
    pub fitness: f32,
    /// Frames whose ICP failed.
    pub icp_failed: usize,
    /// Seconds spent in PointMap itself (the rest of the pass: reading frames, fitness).
    pub slam_s: f64,
}

/// Non-ground points (|z| above this, m) measure the alignment: the floor matches everywhere.
const FITNESS_MIN_Z_M: f32 = 0.3;
/// Distance to the map under which an aligned point is an inlier, m.
const FITNESS_DIST_M: f32 = 0.3;
/// The fitness is measured on one frame out of this many (a miss costs a full neighbourhood
/// search of the map index).
const FITNESS_EVERY: usize = 5;

/// The starting `world_from_sensor`: the first odometry pose, else the first true pose, else
/// the identity (the map frame is the mapping session's odometry frame).
pub fn initial_pose(inputs: &SessionInputs) -> Iso3 {
    let first = inputs.frames[0].stamp;
    let base = inputs
        .odometry
        .as_ref()
        .and_then(|o| o.at(first).or_else(|| o.poses().first().copied()))
        .or_else(|| inputs.truth.as_ref().and_then(|t| t.at(first)))
        .unwrap_or_else(Iso3::identity);
    base * inputs.base_from_sensor
}

/// Localizes every frame on `map` (not modified); `secondary` also accumulates the session's
/// points. Odometry (`loc_pose.ply`) gives the initial guess of each frame.
pub fn localize(
    inputs: &SessionInputs,
    cfg: &PointMapConfig,
    map: Map,
    secondary: bool,
    seed: u64,
    tick: Tick<'_>,
) -> Result<Aligned, AnnotateError> {
    let name = inputs.name().to_string();
    let slam_err = |frame: String| {
        let name = name.clone();
        move |cause| AnnotateError::Slam { session: name, frame, cause }
    };
    let odom = inputs.odometry.as_ref().map(|o| inputs.to_sensor(o));
    let mut pm = PointMap::new_localization(cfg.clone(), map, initial_pose(inputs), secondary)
        .map_err(slam_err("start".into()))?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut reader = PlyReader::new();
    let mut poses = Vec::with_capacity(inputs.frames.len());
    let (mut fit_sum, mut fit_frames, mut icp_failed, mut slam_s) = (0.0f64, 0usize, 0usize, 0.0f64);
    let max_d2 = FITNESS_DIST_M * FITNESS_DIST_M;
    for (i, entry) in inputs.frames.iter().enumerate() {
        let cloud = inputs.read_frame(&mut reader, i)?;
        let o = odom.as_ref().and_then(|t| t.at(entry.stamp));
        let r = pm.localize(&cloud, entry.stamp, o, &mut rng).map_err(slam_err(entry.path.display().to_string()))?;
        if matches!(r.icp.status, IcpStatus::Failed(_)) {
            icp_failed += 1;
        }
        slam_s += r.timings.total_s();
        let a = &r.aligned;
        let (mut n, mut inl) = (0usize, 0usize);
        for k in (0..a.len()).filter(|_| i % FITNESS_EVERY == 0) {
            if a.z[k].abs() > FITNESS_MIN_Z_M {
                n += 1;
                if pm.map().nearest([a.x[k], a.y[k], a.z[k]], max_d2).is_some() {
                    inl += 1;
                }
            }
        }
        if n > 0 {
            fit_sum += inl as f64 / n as f64;
            fit_frames += 1;
        }
        let (t_min_s, t_max_s) = time_span(&cloud);
        poses.push(FramePose {
            t_min_s,
            t_max_s,
            world_from_start: r.world_from_start,
            world_from_end: r.world_from_end,
            world_from_sensor: r.world_from_sensor,
        });
        tick(i + 1);
    }
    let fitness = if fit_frames == 0 { 0.0 } else { (fit_sum / fit_frames as f64) as f32 };
    let (_, secondary) = pm.into_maps();
    Ok(Aligned { poses, secondary, fitness, icp_failed, slam_s })
}

/// PointMap SLAM (with the config's loop closure) on a session from its first odometry pose:
/// the loop-closed `world_from_sensor` trajectory, per-frame poses and the map.
pub fn slam(
    inputs: &SessionInputs,
    cfg: &PointMapConfig,
    seed: u64,
    tick: Tick<'_>,
) -> Result<(Trajectory, Vec<FramePose>, Map), AnnotateError> {
    let name = inputs.name().to_string();
    let slam_err = |frame: String| {
        let name = name.clone();
        move |cause| AnnotateError::Slam { session: name, frame, cause }
    };
    let odom = inputs.odometry.as_ref().map(|o| inputs.to_sensor(o));
    let mut pm = PointMap::new_slam_at(cfg.clone(), initial_pose(inputs)).map_err(slam_err("start".into()))?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut reader = PlyReader::new();
    let mut spans = Vec::with_capacity(inputs.frames.len());
    for (i, entry) in inputs.frames.iter().enumerate() {
        let cloud = inputs.read_frame(&mut reader, i)?;
        let o = odom.as_ref().and_then(|t| t.at(entry.stamp));
        pm.slam(&cloud, entry.stamp, o, &mut rng).map_err(slam_err(entry.path.display().to_string()))?;
        spans.push(time_span(&cloud));
        tick(i + 1);
    }
    let traj = pm.slam_trajectory().map_err(|e| AnnotateError::Poses {
        session: name.clone(),
        path: inputs.session.frames_dir(),
        reason: format!("SLAM trajectory: {e}"),
    })?;
    let poses = frame_poses(inputs, &traj, &spans)?;
    Ok((traj, poses, pm.into_maps().0))
}

/// Frame poses from a `world_from_sensor` trajectory at the frame stamps.
fn frame_poses(
    inputs: &SessionInputs,
    traj: &Trajectory,
    spans: &[(f32, f32)],
) -> Result<Vec<FramePose>, AnnotateError> {
    inputs
        .frames
        .iter()
        .zip(spans)
        .map(|(e, &(a, b))| {
            frame_pose_from_trajectory(traj, e.stamp, a, b).ok_or_else(|| AnnotateError::Poses {
                session: inputs.name().to_string(),
                path: e.path.clone(),
                reason: "no pose for this frame".into(),
            })
        })
        .collect()
}

/// A map from known poses (`world_from_sensor` = `traj`, e.g. the ground truth with
/// `--use-gt-poses`), and the frame poses.
pub fn map_from_trajectory(
    inputs: &SessionInputs,
    cfg: &PointMapConfig,
    traj: &Trajectory,
    seed: u64,
    tick: Tick<'_>,
) -> Result<(Vec<FramePose>, Map), AnnotateError> {
    let name = inputs.name().to_string();
    let mut b = MapBuilder::new(cfg).map_err(|cause| AnnotateError::Slam {
        session: name.clone(),
        frame: "start".into(),
        cause,
    })?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut reader = PlyReader::new();
    let mut spans = Vec::with_capacity(inputs.frames.len());
    for (i, entry) in inputs.frames.iter().enumerate() {
        let cloud = inputs.read_frame(&mut reader, i)?;
        b.add_frame(&cloud, entry.stamp, traj, &mut rng).map_err(|cause| AnnotateError::Slam {
            session: name.clone(),
            frame: entry.path.display().to_string(),
            cause,
        })?;
        spans.push(time_span(&cloud));
        tick(i + 1);
    }
    Ok((frame_poses(inputs, traj, &spans)?, b.into_map()))
}

/// PointRay over the session's frames (one out of `every`), accumulating into `occupancy`.
pub fn raytrace(
    inputs: &SessionInputs,
    poses: &[FramePose],
    ray: &mut PointRay,
    occupancy: &mut Occupancy,
    every: usize,
    tick: Tick<'_>,
) -> Result<(), AnnotateError> {
    let mut reader = PlyReader::new();
    let n = inputs.frames.len().min(poses.len());
    let mut next: Option<Result<foresee_core::PointCloud, AnnotateError>> = None;
    let order: Vec<usize> = (0..n).step_by(every.max(1)).collect();
    for (k, &i) in order.iter().enumerate() {
        let cloud = match next.take() {
            Some(c) => c?,
            None => inputs.read_frame(&mut reader, i)?,
        };
        let pose = poses[i];
        let pose_at = move |t: f32| pose.at(t);
        // Read the next frame while this one is traced.
        let (res, pre) = rayon::join(
            || ray.update(occupancy, &cloud, &pose_at),
            || order.get(k + 1).map(|&j| inputs.read_frame(&mut reader, j)),
        );
        next = pre;
        res.map_err(|cause| AnnotateError::Ray {
            session: inputs.name().to_string(),
            frame: inputs.frames[i].path.display().to_string(),
            cause,
        })?;
        tick(i + 1);
    }
    Ok(())
}
