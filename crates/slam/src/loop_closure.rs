//! Loop closure and pose-graph optimization.
//!
//! The paper closes loops offline with Open3D and the original code picks loop edges by hand
//! (ref §1.9). Here detection is automatic: when the estimate comes back within
//! `search_radius_m` of a frame that is at least `min_path_m` back along the path and
//! `min_elapsed_s` earlier, the frame is registered (rigidly: its points are stored
//! de-skewed) on a local map built from the earlier frames' points as they were then, the
//! registration is validated (converged, inlier ratio, point-to-plane RMS), and the edge joins
//! an SE(3) pose graph (odometry edges = the relative SLAM poses, prior on the first pose)
//! optimized with factrs' Levenberg–Marquardt (sparse Cholesky). factrs was chosen over a
//! hand-written Gauss–Newton because its sparse solver and SE(3) manifold were a drop-in fit.

use crate::config::{IcpConfig, LoopClosureConfig, MapConfig};
use crate::icp::{Icp, IcpInput, IcpResult, IcpStatus};
use crate::map::Map;
use crate::preprocess::PreparedFrame;
use crate::{SlamError, geom::transform_point};
use factrs::core::{BetweenResidual, GaussianNoise, Graph, LevenMarquardt, PriorResidual, SE3, SO3, Values};
use factrs::traits::Optimizer;
use foresee_core::{Iso3, Stamp};
use nalgebra::{Quaternion, Translation3, UnitQuaternion, Vector3};
use rand::Rng;

use factrs::assign_symbols;
assign_symbols!(X: SE3);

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

fn to_se3(p: &Iso3) -> SE3 {
    let q = p.rotation.quaternion();
    let t = p.translation.vector;
    SE3::from_rot_trans(SO3::from_xyzw(q.i, q.j, q.k, q.w), factrs::core::Vector3::new(t.x, t.y, t.z))
}

fn from_se3(p: &SE3) -> Iso3 {
    let r = p.rot();
    let t = p.xyz();
    let q = UnitQuaternion::from_quaternion(Quaternion::new(r.w(), r.x(), r.y(), r.z()));
    Iso3::from_parts(Translation3::new(t[0], t[1], t[2]), q)
}

/// Optimizes the pose graph: a prior on pose 0, odometry edges between consecutive `poses`
/// (their current relative transforms), and the loop edges. Returns corrected poses.
pub fn optimize_pose_graph(
    poses: &[Iso3],
    edges: &[LoopEdge],
    cfg: &LoopClosureConfig,
) -> Result<Vec<Iso3>, SlamError> {
    if poses.is_empty() {
        return Ok(Vec::new());
    }
    let mut values = Values::new();
    let mut graph = Graph::new();
    for (k, p) in poses.iter().enumerate() {
        values.insert(X(k as u32), to_se3(p));
    }
    let prior = GaussianNoise::<6>::from_split_sigma(1e-6, 1e-6);
    graph.add_factor(factrs::fac![PriorResidual::new(to_se3(&poses[0])), X(0), prior]);
    let odom = GaussianNoise::<6>::from_split_sigma(cfg.odom_sigma[1], cfg.odom_sigma[0]);
    for k in 1..poses.len() {
        let rel = poses[k - 1].inverse() * poses[k];
        let noise = odom.clone();
        graph.add_factor(factrs::fac![BetweenResidual::new(to_se3(&rel)), (X(k as u32 - 1), X(k as u32)), noise]);
    }
    let lc = GaussianNoise::<6>::from_split_sigma(cfg.loop_sigma[1], cfg.loop_sigma[0]);
    for e in edges {
        let noise = lc.clone();
        graph.add_factor(factrs::fac![
            BetweenResidual::new(to_se3(&e.older_from_newer)),
            (X(e.older as u32), X(e.newer as u32)),
            noise
        ]);
    }
    let mut params = factrs::optimizers::LevenParams::default();
    params.base.max_iterations = cfg.max_optimizer_iterations;
    let mut opt = LevenMarquardt::new(params, graph);
    let result = match opt.optimize(values) {
        Ok(v) | Err(factrs::optimizers::OptError::MaxIterations(v)) => v,
        Err(e) => return Err(SlamError::Config(format!("pose graph optimization failed: {e:?}"))),
    };
    let mut out = Vec::with_capacity(poses.len());
    for k in 0..poses.len() {
        let p = result
            .get::<_, SE3>(X(k as u32))
            .map(from_se3)
            .ok_or_else(|| SlamError::Config(format!("pose graph lost pose {k}")))?;
        if !foresee_core::pose::pose_is_finite(&p) {
            return Err(SlamError::NonFinitePose { what: "pose graph result" });
        }
        out.push(p);
    }
    Ok(out)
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
