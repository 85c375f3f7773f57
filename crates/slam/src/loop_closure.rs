//! Loop closure and pose-graph optimization.
//!
//! The paper closes loops offline with Open3D and the original code picks loop edges by hand
//! (ref §1.9). Here detection is automatic: when the estimate comes back within
//! `search_radius_m` of a frame that is at least `min_path_m` back along the path and
//! `min_elapsed_s` earlier, the frame is registered (rigidly: its points are stored
//! de-skewed) on a local map built from the earlier frames' points as they were then, the
//! registration is validated (converged, inlier ratio, point-to-plane RMS), and the edge joins
//! an SE(3) pose graph (odometry edges = the relative SLAM poses, prior on the first pose)
//! optimized by Levenberg–Marquardt with an envelope Cholesky ([`crate::pose_graph`]), the
//! first pose held fixed.

use crate::config::{IcpConfig, LoopClosureConfig, MapConfig};
use crate::icp::{Icp, IcpInput, IcpResult, IcpStatus};
use crate::map::Map;
use crate::pose_graph::{PoseEdge, optimize_poses};
use crate::preprocess::PreparedFrame;
use crate::{SlamError, geom::transform_point};
use foresee_core::{Iso3, Stamp};
use nalgebra::Vector3;
use rand::Rng;

/// A frame kept for loop closure and map rebuilding: its subsampled points, de-skewed and
/// expressed in the sensor frame at the frame stamp.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct KeyFrame {
    /// Frame stamp.
    pub stamp: Stamp,
    /// The preprocessed frame with de-skewed points (`times_s` dropped).
    pub frame: PreparedFrame,
}

/// A validated loop edge: `older_from_newer` measured by registration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopEdge {
    /// Index of the earlier frame.
    pub older: usize,
    /// Index of the later frame.
    pub newer: usize,
    /// Measured `world_from_older⁻¹ · world_from_newer`.
    pub older_from_newer: Iso3,
    /// The registration.
    pub icp: IcpResult,
}

/// Why a loop candidate was not accepted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopRejection {
    /// The local map was empty.
    EmptyLocalMap,
    /// ICP did not converge or failed.
    NotConverged(IcpStatus),
    /// Too few inliers.
    LowInlierRatio(f64),
    /// Residual too large, m.
    HighResidual(f64),
    /// Two registrations from different starts disagree by (m, rad): the pose is poorly
    /// constrained.
    Ambiguous(f64, f64),
}

/// Cumulative path length along `poses`, m.
pub fn path_lengths(poses: &[Iso3]) -> Vec<f64> {
    let mut out = Vec::with_capacity(poses.len());
    let mut acc = 0.0;
    for (k, p) in poses.iter().enumerate() {
        if k > 0 {
            acc += (p.translation.vector - poses[k - 1].translation.vector).norm();
        }
        out.push(acc);
    }
    out
}

/// The nearest earlier frame that qualifies as a loop candidate for frame `i`.
pub fn find_candidate(
    poses: &[Iso3],
    path: &[f64],
    stamps: &[Stamp],
    i: usize,
    edges: &[LoopEdge],
    cfg: &LoopClosureConfig,
) -> Option<usize> {
    let pi = poses[i].translation.vector;
    // an accepted edge from this pass into the same neighbourhood makes a candidate redundant
    let redundant = |j: usize| {
        edges.iter().any(|e| {
            path[i] - path[e.newer] < cfg.min_edge_separation_m
                && (path[e.older] - path[j]).abs() <= cfg.local_map_radius_m
        })
    };
    (0..i)
        .filter(|&j| path[i] - path[j] >= cfg.min_path_m && stamps[i].seconds_since(stamps[j]) >= cfg.min_elapsed_s)
        .filter(|&j| !redundant(j))
        .map(|j| (j, (poses[j].translation.vector - pi).norm()))
        .filter(|&(_, d)| d <= cfg.search_radius_m)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(j, _)| j)
}

/// Builds a map from key frames at the given poses (frame order, so the map is reproducible).
pub fn build_map(
    frames: &[KeyFrame],
    poses: &[Iso3],
    indices: impl IntoIterator<Item = usize>,
    cfg: &MapConfig,
) -> Map {
    let mut map = Map::new(cfg);
    let (mut pts, mut nrm) = (Vec::new(), Vec::new());
    for k in indices {
        let (f, pose) = (&frames[k].frame, &poses[k]);
        pts.clear();
        nrm.clear();
        for (p, n) in f.points.iter().zip(&f.normals) {
            let q = transform_point(pose, *p);
            let m = pose.rotation * Vector3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2]));
            pts.push([q.x as f32, q.y as f32, q.z as f32]);
            nrm.push([m.x as f32, m.y as f32, m.z as f32]);
        }
        map.update(&pts, &nrm, &f.scores, k as i32);
    }
    map
}

/// Registers frame `newer` on a local map around frame `older` and validates the result.
#[allow(clippy::too_many_arguments)]
pub fn register_loop<R: Rng + ?Sized>(
    frames: &[KeyFrame],
    poses: &[Iso3],
    path: &[f64],
    older: usize,
    newer: usize,
    cfg: &LoopClosureConfig,
    map_cfg: &MapConfig,
    icp_cfg: &IcpConfig,
    icp: &mut Icp,
    rng: &mut R,
) -> Result<LoopEdge, LoopRejection> {
    // frames around `older` along the path (not merely nearby in space: a nearby frame from a
    // later, more drifted pass would blur the local map)
    let eligible: Vec<usize> = (0..newer)
        .filter(|&k| path[newer] - path[k] >= cfg.min_path_m)
        .filter(|&k| (path[k] - path[older]).abs() <= cfg.local_map_radius_m)
        .collect();
    let stride = eligible.len().div_ceil(cfg.local_map_max_frames.max(1)).max(1);
    let local = build_map(frames, poses, eligible.iter().copied().step_by(stride), map_cfg);
    if local.is_empty() {
        return Err(LoopRejection::EmptyLocalMap);
    }
    let input = IcpInput {
        frame: &frames[newer].frame,
        omegas: None,
        world_from_start: poses[newer],
        initial_world_from_end: poses[newer],
    };
    let icp_cfg = IcpConfig { max_iterations: cfg.icp_max_iterations, ..icp_cfg.clone() };
    let res = icp.register(&input, &local, &icp_cfg, rng);
    if res.status != IcpStatus::Converged {
        return Err(LoopRejection::NotConverged(res.status));
    }
    if res.inlier_ratio() < cfg.min_inlier_ratio {
        return Err(LoopRejection::LowInlierRatio(res.inlier_ratio()));
    }
    if res.rms_pt2pl_m > cfg.max_rms_m {
        return Err(LoopRejection::HighResidual(res.rms_pt2pl_m));
    }
    let [dxy, dyaw] = cfg.check_offset;
    if dxy > 0.0 || dyaw > 0.0 {
        let nudge = Iso3::new(Vector3::new(dxy, dxy, 0.0), Vector3::new(0.0, 0.0, dyaw));
        let second =
            IcpInput { initial_world_from_end: poses[newer] * nudge, world_from_start: poses[newer] * nudge, ..input };
        let res2 = icp.register(&second, &local, &icp_cfg, rng);
        let d = res.world_from_end.inverse() * res2.world_from_end;
        let (dt, dr) = (d.translation.vector.norm(), d.rotation.angle());
        if res2.status != IcpStatus::Converged || dt > cfg.check_agreement[0] || dr > cfg.check_agreement[1] {
            return Err(LoopRejection::Ambiguous(dt, dr));
        }
    }
    Ok(LoopEdge { older, newer, older_from_newer: poses[older].inverse() * res.world_from_end, icp: res })
}

/// Optimizes the pose graph: pose 0 fixed, odometry edges between consecutive `poses`
/// (their current relative transforms), and the loop edges. Returns corrected poses.
pub fn optimize_pose_graph(
    poses: &[Iso3],
    edges: &[LoopEdge],
    cfg: &LoopClosureConfig,
) -> Result<Vec<Iso3>, SlamError> {
    if poses.is_empty() {
        return Ok(Vec::new());
    }
    let [odom_t, odom_r] = cfg.odom_sigma;
    let [loop_t, loop_r] = cfg.loop_sigma;
    let odometry = (1..poses.len()).map(|k| PoseEdge {
        i: k - 1,
        j: k,
        i_from_j: poses[k - 1].inverse() * poses[k],
        sigma_t_m: odom_t,
        sigma_r_rad: odom_r,
    });
    let loops = edges.iter().map(|e| PoseEdge {
        i: e.older,
        j: e.newer,
        i_from_j: e.older_from_newer,
        sigma_t_m: loop_t,
        sigma_r_rad: loop_r,
    });
    let graph: Vec<PoseEdge> = odometry.chain(loops).collect();
    let solution = optimize_poses(poses, &graph, cfg.max_optimizer_iterations)?;
    if !solution.poses.iter().all(foresee_core::pose::pose_is_finite) {
        return Err(SlamError::NonFinitePose { what: "pose graph result" });
    }
    Ok(solution.poses)
}

/// Offline loop closure over a whole session (ref §1.9 step 2, automated): detects and
/// registers loops in frame order (one attempt per `cooldown_frames`), then optimizes once.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopClosureOutcome {
    /// Corrected poses (`world_from_sensor` at the frame stamps).
    pub poses: Vec<Iso3>,
    /// Accepted edges.
    pub edges: Vec<LoopEdge>,
    /// Rejected candidates `(older, newer, why)`.
    pub rejected: Vec<(usize, usize, LoopRejection)>,
}

/// See [`LoopClosureOutcome`].
pub fn close_loops<R: Rng + ?Sized>(
    frames: &[KeyFrame],
    poses: &[Iso3],
    cfg: &LoopClosureConfig,
    map_cfg: &MapConfig,
    icp_cfg: &IcpConfig,
    rng: &mut R,
) -> Result<LoopClosureOutcome, SlamError> {
    if frames.len() != poses.len() {
        return Err(SlamError::LengthMismatch { frames: frames.len(), poses: poses.len() });
    }
    let path = path_lengths(poses);
    let stamps: Vec<Stamp> = frames.iter().map(|f| f.stamp).collect();
    let mut icp = Icp::default();
    let (mut edges, mut rejected) = (Vec::new(), Vec::new());
    let mut next_try = 0;
    for i in 0..frames.len() {
        if i < next_try {
            continue;
        }
        let Some(j) = find_candidate(poses, &path, &stamps, i, &edges, cfg) else {
            continue;
        };
        next_try = i + cfg.cooldown_frames.max(1);
        match register_loop(frames, poses, &path, j, i, cfg, map_cfg, icp_cfg, &mut icp, rng) {
            Ok(e) => edges.push(e),
            Err(why) => rejected.push((j, i, why)),
        }
    }
    let poses = if edges.is_empty() { poses.to_vec() } else { optimize_pose_graph(poses, &edges, cfg)? };
    Ok(LoopClosureOutcome { poses, edges, rejected })
}
