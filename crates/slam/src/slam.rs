//! PointMap modes (paper §III-A): localization on a prior map, mapping from known poses, and
//! SLAM (localize + map update + loop closure).

use crate::SlamError;
use crate::config::PointMapConfig;
use crate::geom::{PoseInterpolator, rotation_u_to_v, transform_point};
use crate::icp::{Icp, IcpInput, IcpResult, IcpStatus};
use crate::loop_closure::{self, KeyFrame, LoopEdge, LoopRejection};
use crate::map::Map;
use crate::preprocess::{PreparedFrame, Preprocessor};
use foresee_core::pose::pose_is_finite;
use foresee_core::{Iso3, PointCloud, Stamp, Trajectory, interpolate_pose};
use nalgebra::{Translation3, Vector3};
use rand::Rng;
use std::time::Instant;

/// Warnings attached to a processed frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameFlags {
    /// The cloud had no `time_s`: no motion-distortion correction.
    pub no_per_point_time: bool,
    /// First frame of a new map: placed by the ground plane (ref §1.7), not registered.
    pub first_frame: bool,
    /// ICP failed; the frame keeps its initial pose and did not update the map.
    pub icp_failed: bool,
    /// ICP reached `max_iterations` without converging (pose kept, map updated).
    pub not_converged: bool,
    /// A loop closure was accepted after this frame and the map was rebuilt.
    pub loop_closed: bool,
}

/// Wall-clock seconds per stage of one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimings {
    /// Filtering, ring detection, polar index.
    pub setup_s: f64,
    /// Grid subsampling.
    pub subsample_s: f64,
    /// Normals.
    pub normals_s: f64,
    /// Ground plane, scores, weights.
    pub weights_s: f64,
    /// ICP.
    pub icp_s: f64,
    /// De-skew and map update.
    pub map_update_s: f64,
    /// Loop closure (detection, registration, optimization, rebuild).
    pub loop_closure_s: f64,
}

impl StageTimings {
    /// Adds another frame's timings to these.
    pub fn accumulate(&mut self, o: &StageTimings) {
        self.setup_s += o.setup_s;
        self.subsample_s += o.subsample_s;
        self.normals_s += o.normals_s;
        self.weights_s += o.weights_s;
        self.icp_s += o.icp_s;
        self.map_update_s += o.map_update_s;
        self.loop_closure_s += o.loop_closure_s;
    }

    /// Sum of all stages.
    pub fn total_s(&self) -> f64 {
        self.setup_s
            + self.subsample_s
            + self.normals_s
            + self.weights_s
            + self.icp_s
            + self.map_update_s
            + self.loop_closure_s
    }
}

/// The result of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameResult {
    /// Index of the frame in this PointMap's session.
    pub frame_index: usize,
    /// Frame stamp.
    pub stamp: Stamp,
    /// `world_from_sensor` at the frame stamp (eq. 1 between start and end).
    pub world_from_sensor: Iso3,
    /// `world_from_sensor` at the earliest point time of the frame.
    pub world_from_start: Iso3,
    /// `world_from_sensor` at the latest point time of the frame (the ICP unknown).
    pub world_from_end: Iso3,
    /// The registration (status [`IcpStatus::Skipped`] for the first frame of a new map).
    pub icp: IcpResult,
    /// Warnings.
    pub flags: FrameFlags,
    /// The subsampled frame, de-skewed, in the map frame, with `normal`, `score` and `time_s`
    /// (what the paper sends to the network, §IV).
    pub aligned: PointCloud,
    /// Voxels added to the map (primary in SLAM, secondary in localization).
    pub new_map_points: usize,
    /// Accepted loop edge, if any.
    pub loop_edge: Option<LoopEdge>,
    /// Rejected loop candidate `(older, why)`, if any.
    pub loop_rejected: Option<(usize, LoopRejection)>,
    /// Stage timings.
    pub timings: StageTimings,
}

#[derive(Debug, Clone, Copy)]
struct MotionState {
    /// H1 of the previous frame and its time (s).
    last_end: Iso3,
    last_t_max: f64,
    /// H0 for the next frame: pose at the previous frame's earliest time.
    last_start: Iso3,
    last_t_min: f64,
    /// H1 of the frame before the previous one (constant-velocity model).
    prev_end: Option<(Iso3, f64)>,
    last_odom: Option<Iso3>,
    /// Pose at the previous frame's stamp and that stamp (s): odometry is given at stamps.
    last_stamp_pose: Iso3,
    last_stamp_s: f64,
}

/// PointMap: preprocessing + ICP + map. Holds the map(s), the motion state and scratch buffers.
#[derive(Debug)]
pub struct PointMap {
    config: PointMapConfig,
    map: Map,
    secondary: Option<Map>,
    pre: Preprocessor,
    icp: Icp,
    motion: Option<MotionState>,
    initial_pose: Iso3,
    /// Motion prior of the first frame of a new map: (start_from_later, dt_s).
    first_motion: Option<(Iso3, f64)>,
    frame_count: usize,
    keyframes: Vec<KeyFrame>,
    poses: Vec<Iso3>,
    loop_edges: Vec<LoopEdge>,
    next_loop_try: usize,
    scratch_pts: Vec<[f32; 3]>,
    scratch_nrm: Vec<[f32; 3]>,
    omegas: Vec<f32>,
}

impl PointMap {
    /// SLAM from scratch. The first frame is placed with its ground plane at z = 0 (ref §1.7)
    /// when the ground heuristic is on, at the identity otherwise.
    pub fn new_slam(config: PointMapConfig) -> Result<Self, SlamError> {
        Self::new_slam_at(config, Iso3::identity())
    }

    /// SLAM from scratch with the map frame chosen so that the first frame's sensor pose keeps
    /// the x, y and yaw of `world_from_sensor_init` (e.g. the first odometry pose, so that the
    /// SLAM trajectory starts in the odometry frame); roll, pitch and height come from the
    /// first frame's ground plane when the ground heuristic is on (ref §1.7).
    pub fn new_slam_at(config: PointMapConfig, world_from_sensor_init: Iso3) -> Result<Self, SlamError> {
        config.validate()?;
        if !pose_is_finite(&world_from_sensor_init) {
            return Err(SlamError::NonFinitePose { what: "initial pose" });
        }
        let map = Map::new(&config.map);
        Ok(Self::with_map(config, map, world_from_sensor_init))
    }

    /// Localization on a prior map, starting from `world_from_sensor_init` (ref §1.8, PS
    /// `init_translate_*`). `secondary`: also build a second map from the aligned frames that is
    /// never used for matching (paper §III-A).
    pub fn new_localization(
        config: PointMapConfig,
        map: Map,
        world_from_sensor_init: Iso3,
        secondary: bool,
    ) -> Result<Self, SlamError> {
        config.validate()?;
        if map.is_empty() {
            return Err(SlamError::EmptyMap);
        }
        if !pose_is_finite(&world_from_sensor_init) {
            return Err(SlamError::NonFinitePose { what: "initial pose" });
        }
        let mut pm = Self::with_map(config, map, world_from_sensor_init);
        pm.secondary = secondary.then(|| Map::new_unindexed(&pm.config.map));
        Ok(pm)
    }

    fn with_map(config: PointMapConfig, map: Map, initial_pose: Iso3) -> Self {
        PointMap {
            config,
            map,
            secondary: None,
            pre: Preprocessor::default(),
            icp: Icp::default(),
            motion: None,
            initial_pose,
            first_motion: None,
            frame_count: 0,
            keyframes: Vec::new(),
            poses: Vec::new(),
            loop_edges: Vec::new(),
            next_loop_try: 0,
            scratch_pts: Vec::new(),
            scratch_nrm: Vec::new(),
            omegas: Vec::new(),
        }
    }

    /// Motion prior for the first frame of a new SLAM map: `start_from_later` is the sensor's
    /// motion over `dt_s` seconds after the first frame's stamp (e.g. from odometry). The first
    /// frame is then de-skewed with it (extrapolated to the frame's last point time) instead of
    /// being taken as rigid: a rigid first frame of a moving robot seeds the map with points
    /// displaced by up to one turn's travel, and every later pose inherits that offset.
    pub fn set_first_frame_motion(&mut self, start_from_later: Iso3, dt_s: f64) {
        if pose_is_finite(&start_from_later) && dt_s.is_finite() && dt_s > 1e-6 {
            self.first_motion = Some((start_from_later, dt_s));
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PointMapConfig {
        &self.config
    }
    /// The map used for matching.
    pub fn map(&self) -> &Map {
        &self.map
    }
    /// The secondary map (localization with `secondary = true`).
    pub fn secondary_map(&self) -> Option<&Map> {
        self.secondary.as_ref()
    }
    /// Consumes the PointMap, returning `(map, secondary)`.
    pub fn into_maps(self) -> (Map, Option<Map>) {
        (self.map, self.secondary)
    }
    /// `world_from_sensor` at each SLAM frame's stamp (corrected by loop closures).
    pub fn slam_poses(&self) -> &[Iso3] {
        &self.poses
    }
    /// The stored frames (de-skewed, sensor frame at their stamps) of a SLAM session.
    pub fn keyframes(&self) -> &[KeyFrame] {
        &self.keyframes
    }
    /// Accepted loop edges so far.
    pub fn loop_edges(&self) -> &[LoopEdge] {
        &self.loop_edges
    }
    /// The SLAM trajectory (stamps of the frames and corrected poses).
    pub fn slam_trajectory(&self) -> Result<Trajectory, foresee_core::TrajectoryError> {
        Trajectory::new(self.keyframes.iter().map(|k| k.stamp).collect(), self.poses.clone())
    }

    /// Localizes a frame on the map without updating it (the secondary map, if any, is
    /// updated). `odom_from_sensor`: the robot odometry at the frame stamp, if available.
    pub fn localize<R: Rng + ?Sized>(
        &mut self,
        frame: &PointCloud,
        stamp: Stamp,
        odom_from_sensor: Option<Iso3>,
        rng: &mut R,
    ) -> Result<FrameResult, SlamError> {
        if self.map.is_empty() {
            return Err(SlamError::EmptyMap);
        }
        self.process(frame, stamp, odom_from_sensor, false, rng)
    }

    /// SLAM step: localizes the frame on the map, updates the map, and closes loops.
    pub fn slam<R: Rng + ?Sized>(
        &mut self,
        frame: &PointCloud,
        stamp: Stamp,
        odom_from_sensor: Option<Iso3>,
        rng: &mut R,
    ) -> Result<FrameResult, SlamError> {
        self.process(frame, stamp, odom_from_sensor, true, rng)
    }

    fn process<R: Rng + ?Sized>(
        &mut self,
        frame: &PointCloud,
        stamp: Stamp,
        odom: Option<Iso3>,
        update: bool,
        rng: &mut R,
    ) -> Result<FrameResult, SlamError> {
        if odom.is_some_and(|o| !pose_is_finite(&o)) {
            return Err(SlamError::NonFinitePose { what: "odometry" });
        }
        let frame_index = self.frame_count;
        let prep = self.pre.prepare(frame, frame_index, &self.config.preprocess, rng)?;
        let mut timings = StageTimings {
            setup_s: prep.timings.setup_s,
            subsample_s: prep.timings.subsample_s,
            normals_s: prep.timings.normals_s,
            weights_s: prep.timings.weights_s,
            ..Default::default()
        };
        let t_icp = Instant::now();
        let stamp_s = stamp.as_secs_f64();
        let mut flags = FrameFlags { no_per_point_time: prep.times_s.is_none(), ..Default::default() };
        // frame time span (absolute seconds)
        let (t_min, t_max) = match &prep.times_s {
            Some(t) if !t.is_empty() => {
                let (lo, hi) = t.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
                (stamp_s + f64::from(lo), stamp_s + f64::from(hi))
            }
            _ => (stamp_s, stamp_s),
        };
        let deskew = self.config.icp.motion_distortion && prep.times_s.is_some() && t_max > t_min;
        let new_map = self.motion.is_none() && update && self.map.is_empty();
        let first_deskewed = new_map && deskew && self.first_motion.is_some();
        let (h0, t0, init_end) = match &self.motion {
            None => {
                let h = if new_map { self.first_frame_pose(&prep) } else { self.initial_pose };
                match self.first_motion {
                    Some((m, dt)) if first_deskewed => {
                        let end = h * interpolate_pose(&Iso3::identity(), &m, (t_max - stamp_s) / dt);
                        (h, stamp_s, end)
                    }
                    _ => (h, t_min - (t_max - t_min), h),
                }
            }
            Some(m) => (m.last_start, m.last_t_min, self.predict(m, odom, stamp_s, t_max)),
        };
        let t0 = if t0 < t_max { t0 } else { t_max - 1e-3 };
        self.omegas.clear();
        if deskew {
            let span = t_max - t0;
            if let Some(ts) = &prep.times_s {
                self.omegas.extend(ts.iter().map(|&t| ((stamp_s + f64::from(t) - t0) / span) as f32));
            }
        }
        let icp = if new_map {
            flags.first_frame = true;
            IcpResult {
                world_from_end: init_end,
                status: IcpStatus::Skipped,
                iterations: 0,
                inliers: 0,
                drawn: 0,
                rms_pt2pl_m: 0.0,
                rms_pt2pt_m: 0.0,
                ground_pairs: 0,
            }
        } else {
            let first_of_session = self.motion.is_none();
            let input = IcpInput {
                frame: &prep,
                // the first localized frame has no motion estimate: rigid (as PS does)
                omegas: (deskew && !first_of_session).then_some(self.omegas.as_slice()),
                world_from_start: h0,
                initial_world_from_end: init_end,
            };
            self.icp.register(&input, &self.map, &self.config.icp, rng)
        };
        flags.icp_failed = matches!(icp.status, IcpStatus::Failed(_));
        flags.not_converged = icp.status == IcpStatus::NotConverged;
        let h1 = icp.world_from_end;
        let rigid = !deskew || (self.motion.is_none() && !first_deskewed);
        let interp = PoseInterpolator::new(if rigid { &h1 } else { &h0 }, &h1);
        let frac = |t: f64| if rigid { 1.0 } else { (t - t0) / (t_max - t0) };
        let world_from_start = interp.at(frac(t_min));
        let world_from_sensor = interp.at(frac(stamp_s));
        self.motion = Some(MotionState {
            last_end: h1,
            last_t_max: t_max,
            last_start: world_from_start,
            last_t_min: t_min,
            prev_end: self.motion.map(|m| (m.last_end, m.last_t_max)),
            last_odom: odom,
            last_stamp_pose: world_from_sensor,
            last_stamp_s: stamp_s,
        });
        timings.icp_s = t_icp.elapsed().as_secs_f64();

        // de-skew into the map frame, update the map(s)
        let t_map = Instant::now();
        let aligned = self.deskew(&prep, &interp, rigid);
        let mut new_map_points = 0;
        if !flags.icp_failed {
            let target = if update { Some(&mut self.map) } else { self.secondary.as_mut() };
            if let Some(m) = target {
                new_map_points = m.update(&self.scratch_pts, &self.scratch_nrm, &prep.scores, frame_index as i32);
            }
        }
        timings.map_update_s = t_map.elapsed().as_secs_f64();

        let mut result = FrameResult {
            frame_index,
            stamp,
            world_from_sensor,
            world_from_start,
            world_from_end: h1,
            icp,
            flags,
            aligned,
            new_map_points,
            loop_edge: None,
            loop_rejected: None,
            timings,
        };
        if update {
            let t_lc = Instant::now();
            self.record_keyframe(prep, stamp, world_from_sensor);
            if self.config.loop_closure.enabled {
                self.try_loop_closure(&mut result, rng)?;
            }
            result.timings.loop_closure_s = t_lc.elapsed().as_secs_f64();
        }
        self.frame_count += 1;
        Ok(result)
    }

    /// First frame of a new map: ground plane to z = 0 (ref §1.7 `rot_u_to_v`), keeping the
    /// initial pose's x, y and yaw.
    fn first_frame_pose(&self, prep: &PreparedFrame) -> Iso3 {
        match (&prep.ground, self.config.icp.ground_heuristic) {
            (Some(g), true) => {
                let n = Vector3::new(f64::from(g.normal[0]), f64::from(g.normal[1]), f64::from(g.normal[2]));
                let level = rotation_u_to_v(&n, &Vector3::z());
                let (_, _, yaw) = self.initial_pose.rotation.euler_angles();
                let rot = nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw) * level;
                let t = self.initial_pose.translation.vector;
                Iso3::from_parts(Translation3::new(t.x, t.y, self.config.icp.ground_z_m + f64::from(g.d)), rot)
            }
            _ => self.initial_pose,
        }
    }

    /// Initial H1: latest odometry increment applied to the last pose, else constant velocity
    /// (ref §1.8; the reference falls back to zero velocity). Odometry is sampled at the frame
    /// stamps while H1 is the pose at the frame's last point time, so the odometry-predicted
    /// stamp pose is extrapolated to `t_max` along the same increment.
    fn predict(&self, m: &MotionState, odom: Option<Iso3>, stamp_s: f64, t_max: f64) -> Iso3 {
        if let (Some(prev), Some(cur)) = (m.last_odom, odom) {
            let at_stamp = m.last_stamp_pose * (prev.inverse() * cur);
            let dt = stamp_s - m.last_stamp_s;
            if dt > 1e-6 {
                let alpha = (1.0 + (t_max - stamp_s) / dt).clamp(1.0, 3.0);
                let pred = interpolate_pose(&m.last_stamp_pose, &at_stamp, alpha);
                if pose_is_finite(&pred) {
                    return pred;
                }
            }
            return at_stamp;
        }
        match m.prev_end {
            Some((p, tp)) if m.last_t_max > tp => {
                let alpha = 1.0 + (t_max - m.last_t_max) / (m.last_t_max - tp);
                let pred = interpolate_pose(&p, &m.last_end, alpha.clamp(1.0, 3.0));
                if pose_is_finite(&pred) { pred } else { m.last_end }
            }
            _ => m.last_end,
        }
    }

    /// Moves the prepared points to the map frame with eq. 1 (into the scratch buffers) and
    /// returns them as a cloud.
    fn deskew(&mut self, prep: &PreparedFrame, interp: &PoseInterpolator, rigid: bool) -> PointCloud {
        self.scratch_pts.clear();
        self.scratch_nrm.clear();
        let end = interp.at(1.0);
        for (k, (p, n)) in prep.points.iter().zip(&prep.normals).enumerate() {
            let pose = if rigid || self.omegas.is_empty() { end } else { interp.at(f64::from(self.omegas[k])) };
            let q = transform_point(&pose, *p);
            let m = pose.rotation * Vector3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2]));
            self.scratch_pts.push([q.x as f32, q.y as f32, q.z as f32]);
            self.scratch_nrm.push([m.x as f32, m.y as f32, m.z as f32]);
        }
        let mut c = PointCloud::with_capacity(self.scratch_pts.len());
        for p in &self.scratch_pts {
            c.x.push(p[0]);
            c.y.push(p[1]);
            c.z.push(p[2]);
        }
        c.normal = Some(std::array::from_fn(|k| self.scratch_nrm.iter().map(|n| n[k]).collect()));
        c.score = Some(prep.scores.clone());
        c.time_s = prep.times_s.clone();
        c
    }

    /// Stores the de-skewed frame in the sensor frame at the stamp (for loop closure / rebuild).
    fn record_keyframe(&mut self, mut prep: PreparedFrame, stamp: Stamp, world_from_sensor: Iso3) {
        let inv = world_from_sensor.inverse();
        for (k, (p, n)) in self.scratch_pts.iter().zip(&self.scratch_nrm).enumerate() {
            let q = transform_point(&inv, *p);
            let m = inv.rotation * Vector3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2]));
            prep.points[k] = [q.x as f32, q.y as f32, q.z as f32];
            prep.normals[k] = [m.x as f32, m.y as f32, m.z as f32];
        }
        prep.times_s = None;
        self.keyframes.push(KeyFrame { stamp, frame: prep });
        let drift = (world_from_sensor.rotation.norm() - 1.0).abs();
        if drift > 1e-9 {
            log::debug!("frame {}: rotation quaternion norm off by {drift:.2e}, renormalized", self.frame_count);
        }
        self.poses.push(foresee_core::pose::renormalized(&world_from_sensor));
    }

    fn try_loop_closure<R: Rng + ?Sized>(&mut self, result: &mut FrameResult, rng: &mut R) -> Result<(), SlamError> {
        let i = self.poses.len() - 1;
        if i < self.next_loop_try {
            return Ok(());
        }
        let lc = &self.config.loop_closure;
        let path = loop_closure::path_lengths(&self.poses);
        let stamps: Vec<Stamp> = self.keyframes.iter().map(|k| k.stamp).collect();
        let Some(j) = loop_closure::find_candidate(&self.poses, &path, &stamps, i, &self.loop_edges, lc) else {
            return Ok(());
        };
        self.next_loop_try = i + lc.cooldown_frames.max(1);
        let edge = loop_closure::register_loop(
            &self.keyframes,
            &self.poses,
            &path,
            j,
            i,
            lc,
            &self.config.map,
            &self.config.icp,
            &mut self.icp,
            rng,
        );
        let edge = match edge {
            Ok(e) => e,
            Err(why) => {
                result.loop_rejected = Some((j, why));
                return Ok(());
            }
        };
        self.loop_edges.push(edge);
        let corrected = loop_closure::optimize_pose_graph(&self.poses, &self.loop_edges, lc)?;
        // the largest move of a pose: below a third of a map voxel the rebuilt map would be the
        // same map, and rebuilding from every keyframe at every loop is quadratic in the session
        let moved = self
            .poses
            .iter()
            .zip(&corrected)
            .map(|(a, b)| (a.translation.vector - b.translation.vector).norm())
            .fold(0.0, f64::max);
        if log::log_enabled!(log::Level::Debug) {
            let cur = self.poses[j].inverse() * self.poses[i];
            let d = cur.inverse() * edge.older_from_newer;
            log::debug!(
                "loop {j} -> {i}: edge correction {:.3} m {:.3} deg, inliers {:.2}, rms {:.3}; max pose move {moved:.3} m",
                d.translation.vector.norm(),
                d.rotation.angle().to_degrees(),
                edge.icp.inlier_ratio(),
                edge.icp.rms_pt2pl_m
            );
        }
        // move the motion state with the correction of the last frame
        let correction = corrected[i] * self.poses[i].inverse();
        if let Some(m) = self.motion.as_mut() {
            m.last_end = correction * m.last_end;
            m.last_start = correction * m.last_start;
            m.prev_end = m.prev_end.map(|(p, t)| (correction * p, t));
            m.last_stamp_pose = correction * m.last_stamp_pose;
        }
        self.poses = corrected.iter().map(foresee_core::pose::renormalized).collect();
        if moved > f64::from(self.config.map.voxel_m) / 3.0 {
            self.map = loop_closure::build_map(&self.keyframes, &self.poses, 0..self.keyframes.len(), &self.config.map);
        }
        result.world_from_sensor = self.poses[i];
        result.world_from_end = correction * result.world_from_end;
        result.world_from_start = correction * result.world_from_start;
        result.flags.loop_closed = true;
        result.loop_edge = Some(edge);
        Ok(())
    }
}

/// Builds a map from frames with known poses (ref §1.8 "`icp_max_iter = 0`": rebuild from
/// loop-closed poses). Each point is placed by `trajectory` at its own time (eq. 1 between the
/// trajectory samples around it) when the cloud has `time_s`, else at the frame stamp.
/// Frames outside the trajectory span are skipped.
pub fn map_from_poses<'a, R: Rng + ?Sized>(
    config: &PointMapConfig,
    frames: impl IntoIterator<Item = (&'a PointCloud, Stamp)>,
    trajectory: &Trajectory,
    rng: &mut R,
) -> Result<Map, SlamError> {
    let mut b = MapBuilder::new(config)?;
    for (cloud, stamp) in frames {
        b.add_frame(cloud, stamp, trajectory, rng)?;
    }
    Ok(b.into_map())
}

/// [`map_from_poses`] one frame at a time (frames need not all be in memory).
#[derive(Debug)]
pub struct MapBuilder {
    config: PointMapConfig,
    map: Map,
    pre: Preprocessor,
    frame_index: usize,
    pts: Vec<[f32; 3]>,
    nrm: Vec<[f32; 3]>,
}

impl MapBuilder {
    /// An empty map.
    pub fn new(config: &PointMapConfig) -> Result<Self, SlamError> {
        config.validate()?;
        Ok(MapBuilder {
            config: config.clone(),
            map: Map::new(&config.map),
            pre: Preprocessor::default(),
            frame_index: 0,
            pts: Vec::new(),
            nrm: Vec::new(),
        })
    }

    /// Adds a frame (sensor frame at each point's time) placed by `trajectory`
    /// (`world_from_sensor`). Returns the number of new voxels (0 when the stamp is outside the
    /// trajectory's span).
    pub fn add_frame<R: Rng + ?Sized>(
        &mut self,
        cloud: &PointCloud,
        stamp: Stamp,
        trajectory: &Trajectory,
        rng: &mut R,
    ) -> Result<usize, SlamError> {
        let k = self.frame_index;
        self.frame_index += 1;
        let prep = self.pre.prepare(cloud, k, &self.config.preprocess, rng)?;
        let Some(at_stamp) = trajectory.at(stamp) else {
            return Ok(0);
        };
        self.pts.clear();
        self.nrm.clear();
        for (i, (p, n)) in prep.points.iter().zip(&prep.normals).enumerate() {
            let pose =
                prep.times_s.as_ref().and_then(|t| trajectory.at(stamp.offset(f64::from(t[i])))).unwrap_or(at_stamp);
            let q = transform_point(&pose, *p);
            let m = pose.rotation * Vector3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2]));
            self.pts.push([q.x as f32, q.y as f32, q.z as f32]);
            self.nrm.push([m.x as f32, m.y as f32, m.z as f32]);
        }
        Ok(self.map.update(&self.pts, &self.nrm, &prep.scores, k as i32))
    }

    /// The map so far.
    pub fn map(&self) -> &Map {
        &self.map
    }

    /// The finished map.
    pub fn into_map(self) -> Map {
        self.map
    }
}

/// Registers one cloud on another (`foresee register a.ply b.ply`): the reference cloud
/// becomes a map (normals computed if missing), the source is preprocessed and registered
/// rigidly from `initial` (`reference_from_source`). Returns the ICP result.
pub fn register_clouds<R: Rng + ?Sized>(
    config: &PointMapConfig,
    reference: &PointCloud,
    source: &PointCloud,
    initial: Iso3,
    rng: &mut R,
) -> Result<IcpResult, SlamError> {
    config.validate()?;
    let map = if reference.normal.is_some() {
        Map::from_cloud(reference, &config.map)
    } else {
        let mut pre = Preprocessor::default();
        let r = pre.prepare(reference, 0, &config.preprocess, rng)?;
        let mut m = Map::new(&config.map);
        m.update(&r.points, &r.normals, &r.scores, 0);
        m
    };
    if map.is_empty() {
        return Err(SlamError::EmptyMap);
    }
    let mut pre = Preprocessor::default();
    let src = pre.prepare(source, 1, &config.preprocess, rng)?;
    let input = IcpInput { frame: &src, omegas: None, world_from_start: initial, initial_world_from_end: initial };
    let mut icp_cfg = config.icp.clone();
    icp_cfg.ground_heuristic = false;
    Ok(Icp::default().register(&input, &map, &icp_cfg, rng))
}

/// A registration of two clouds and its quality.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairRegistration {
    /// The ICP result; `world_from_end` is `reference_from_source`.
    pub icp: IcpResult,
    /// Fitness: the fraction of the preprocessed source points (grid-subsampled, with a valid
    /// normal) whose nearest reference point is within `inlier_dist_m` after the transform.
    pub fitness: f64,
    /// RMS distance of those inliers to their nearest reference point, m.
    pub inlier_rmse_m: f64,
    /// Preprocessed source points.
    pub source_points: usize,
    /// Reference map points.
    pub reference_points: usize,
}

/// Registers `source` on `reference` (`foresee register`) and scores the result. The
/// reference keeps its normals when it has them (e.g. a map), else it is preprocessed on a grid
/// of the map voxel (`config.map.voxel_m`). Frame indices in errors: 0 = reference, 1 = source.
pub fn register_pair<R: Rng + ?Sized>(
    config: &PointMapConfig,
    reference: &PointCloud,
    source: &PointCloud,
    initial: Iso3,
    inlier_dist_m: f64,
    rng: &mut R,
) -> Result<PairRegistration, SlamError> {
    config.validate()?;
    if !pose_is_finite(&initial) {
        return Err(SlamError::NonFinitePose { what: "initial transform" });
    }
    let map = if reference.normal.is_some() {
        Map::from_cloud(reference, &config.map)
    } else {
        let mut pc = config.preprocess.clone();
        pc.frame_voxel_m = config.map.voxel_m;
        let r = Preprocessor::default().prepare(reference, 0, &pc, rng)?;
        let mut m = Map::new(&config.map);
        m.update(&r.points, &r.normals, &r.scores, 0);
        m
    };
    if map.is_empty() {
        return Err(SlamError::EmptyMap);
    }
    let src = Preprocessor::default().prepare(source, 1, &config.preprocess, rng)?;
    let input = IcpInput { frame: &src, omegas: None, world_from_start: initial, initial_world_from_end: initial };
    let mut icp_cfg = config.icp.clone();
    icp_cfg.ground_heuristic = false;
    let icp = Icp::default().register(&input, &map, &icp_cfg, rng);
    let max_d2 = (inlier_dist_m * inlier_dist_m) as f32;
    let (mut inliers, mut sq) = (0usize, 0.0f64);
    for p in &src.points {
        let q = transform_point(&icp.world_from_end, *p);
        if let Some(hit) = map.nearest([q.x as f32, q.y as f32, q.z as f32], max_d2) {
            inliers += 1;
            sq += f64::from(hit.d2);
        }
    }
    Ok(PairRegistration {
        icp,
        fitness: if src.is_empty() { 0.0 } else { inliers as f64 / src.len() as f64 },
        inlier_rmse_m: if inliers == 0 { 0.0 } else { (sq / inliers as f64).sqrt() },
        source_points: src.len(),
        reference_points: map.len(),
    })
}
