//! Frame-to-map point-to-plane ICP (Table I; ref §1.3–1.7) with the motion-distortion
//! correction of paper eq. 1 inside the iterations.
//!
//! Each iteration: draw `n_samples` points by `w_icp` without replacement (a new draw every
//! iteration), re-pose each by eq. 1 between `world_from_start` (H0, fixed) and the current
//! `world_from_end` estimate (H1), match to the single nearest map point (or to the plane
//! z = 0 for strongly ground-weighted points), reject by point-to-point and point-to-plane
//! distance, solve the weighted 6×6 system (weights = map normal scores), and left-multiply the
//! increment onto H1. Convergence uses running means of the relative motion between
//! consecutive estimates; the result is the slerp-average of the last `avg_steps` estimates.

use crate::config::IcpConfig;
use crate::geom::{PoseInterpolator, pose_delta, transform_point};
use crate::map::Map;
use crate::preprocess::PreparedFrame;
use crate::solve::PlaneSystem;
use foresee_core::Iso3;
use foresee_core::pose::pose_is_finite;
use nalgebra::{Point3, Vector3};
use rand::{Rng, RngExt};

/// Why ICP gave up; the result then keeps the initial pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IcpFailure {
    /// Fewer valid pairs than `min_matches` in some iteration.
    TooFewMatches {
        /// Valid pairs found.
        found: usize,
        /// Required.
        needed: usize,
        /// Iteration (0-based).
        iteration: usize,
    },
    /// The linear system had no finite solution.
    Degenerate {
        /// Iteration (0-based).
        iteration: usize,
    },
    /// The correction of the initial pose exceeds the divergence thresholds.
    Diverged {
        /// Translation of the correction, m.
        translation_m: f64,
        /// Rotation of the correction, rad.
        rotation_rad: f64,
    },
    /// The frame has no point with a weight above `min_sample_weight`.
    NoSamples,
}

/// Outcome of a registration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IcpStatus {
    /// Converged (Table I relative-motion test) and averaged.
    Converged,
    /// Reached `max_iterations` without meeting the test; the last estimate is kept (as the
    /// reference does, with a warning).
    NotConverged,
    /// `max_iterations == 0`: the initial pose is returned unchanged (ref §1.8).
    Skipped,
    /// Failed; the initial pose is returned.
    Failed(IcpFailure),
}

/// Result of [`Icp::register`]. The pose is always finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpResult {
    /// Estimated `world_from_sensor` at the end of the frame (H1).
    pub world_from_end: Iso3,
    /// What happened.
    pub status: IcpStatus,
    /// Iterations run.
    pub iterations: usize,
    /// Valid pairs in the last iteration.
    pub inliers: usize,
    /// Candidates drawn in the last iteration (valid or not).
    pub drawn: usize,
    /// Point-to-plane RMS of the last iteration's pairs, m.
    pub rms_pt2pl_m: f64,
    /// Point-to-point RMS of the last iteration's pairs, m.
    pub rms_pt2pt_m: f64,
    /// Pairs solved against the ground plane in the last iteration.
    pub ground_pairs: usize,
}

impl IcpResult {
    /// True when the status is [`IcpStatus::Converged`].
    pub fn converged(&self) -> bool {
        self.status == IcpStatus::Converged
    }
    /// `inliers / drawn` of the last iteration (0 when nothing was drawn).
    pub fn inlier_ratio(&self) -> f64 {
        if self.drawn == 0 { 0.0 } else { self.inliers as f64 / self.drawn as f64 }
    }
}

/// What to register.
#[derive(Debug, Clone, Copy)]
pub struct IcpInput<'a> {
    /// The preprocessed frame (sensor frame).
    pub frame: &'a PreparedFrame,
    /// Per-point fraction ω of eq. 1 between H0 and H1, or `None` for a rigid frame.
    pub omegas: Option<&'a [f32]>,
    /// H0: `world_from_sensor` at the time where ω = 0 (fixed during ICP).
    pub world_from_start: Iso3,
    /// Initial guess of H1: `world_from_sensor` where ω = 1.
    pub initial_world_from_end: Iso3,
}

/// Point-to-plane ICP with reusable scratch buffers.
#[derive(Debug, Default, Clone)]
pub struct Icp {
    candidates: Vec<u32>,
    cdf: Vec<f64>,
    drawn_mark: Vec<u32>,
    mark: u32,
    history: Vec<Iso3>,
}

struct IterStats {
    system: PlaneSystem,
    drawn: usize,
    sq_pl: f64,
    sq_pt: f64,
    ground: usize,
}

impl Icp {
    /// Registers `input.frame` on `map`. Never returns a non-finite pose.
    pub fn register<R: Rng + ?Sized>(
        &mut self,
        input: &IcpInput<'_>,
        map: &Map,
        cfg: &IcpConfig,
        rng: &mut R,
    ) -> IcpResult {
        let init = input.initial_world_from_end;
        let mut result = IcpResult {
            world_from_end: init,
            status: IcpStatus::Skipped,
            iterations: 0,
            inliers: 0,
            drawn: 0,
            rms_pt2pl_m: 0.0,
            rms_pt2pt_m: 0.0,
            ground_pairs: 0,
        };
        if cfg.max_iterations == 0 {
            return result;
        }
        let fail = |mut r: IcpResult, f: IcpFailure| {
            r.world_from_end = init;
            r.status = IcpStatus::Failed(f);
            r
        };
        self.prepare_sampling(input.frame, cfg);
        if self.candidates.is_empty() || map.is_empty() {
            return fail(result, IcpFailure::NoSamples);
        }
        let avg = cfg.avg_steps.max(1);
        let first_steps = avg / 2 + 1;
        let mut max_it = cfg.max_iterations;
        let mut stop = false;
        let (mut mean_dt, mut mean_dr) = (0.0, 0.0);
        let mut h1 = init;
        self.history.clear();
        let mut step = 0;
        while step < max_it {
            let planar = if stop {
                cfg.max_planar_dist_m / 2.0
            } else if step < first_steps {
                cfg.first_steps_factor * cfg.max_planar_dist_m
            } else {
                cfg.max_planar_dist_m
            };
            let it = self.iterate(input, map, cfg, &h1, planar, rng);
            let n = it.system.count();
            result.inliers = n;
            result.drawn = it.drawn;
            result.ground_pairs = it.ground;
            result.iterations = step + 1;
            if n < cfg.min_matches.max(6) {
                return fail(
                    result,
                    IcpFailure::TooFewMatches { found: n, needed: cfg.min_matches.max(6), iteration: step },
                );
            }
            result.rms_pt2pl_m = (it.sq_pl / n as f64).sqrt();
            result.rms_pt2pt_m = (it.sq_pt / n as f64).sqrt();
            let Some((delta, _)) = it.system.solve() else {
                return fail(result, IcpFailure::Degenerate { iteration: step });
            };
            let prev = h1;
            h1 = delta * h1;
            h1.rotation.renormalize();
            if !pose_is_finite(&h1) {
                return fail(result, IcpFailure::Degenerate { iteration: step });
            }
            if self.history.len() == avg {
                self.history.remove(0);
            }
            self.history.push(h1);
            // running means of the relative motion (ref §1.6): window 1 at the first step
            let (dt, dr) = pose_delta(&h1, &prev);
            if step == 0 {
                (mean_dt, mean_dr) = (dt, dr);
            } else {
                mean_dt += (dt - mean_dt) / avg as f64;
                mean_dr += (dr - mean_dr) / avg as f64;
            }
            if !stop && step > avg && mean_dt < cfg.trans_diff_thresh_m && mean_dr < cfg.rot_diff_thresh_rad {
                stop = true;
                max_it = (step + 1 + avg).min(cfg.max_iterations + avg);
            }
            step += 1;
        }
        if stop {
            // running slerp average of the last `avg` estimates (ref §1.6)
            let mut mean = Iso3::identity();
            for (s, h) in self.history.iter().rev().enumerate() {
                mean = foresee_core::interpolate_pose(&mean, h, 1.0 / (s as f64 + 1.0));
            }
            h1 = mean;
            result.status = IcpStatus::Converged;
        } else {
            result.status = IcpStatus::NotConverged;
        }
        let (dt, dr) = pose_delta(&h1, &init);
        if !pose_is_finite(&h1) {
            return fail(result, IcpFailure::Degenerate { iteration: step });
        }
        if dt > cfg.divergence_translation_m || dr > cfg.divergence_rotation_rad {
            return fail(result, IcpFailure::Diverged { translation_m: dt, rotation_rad: dr });
        }
        result.world_from_end = h1;
        result
    }

    /// Candidates with weight above the threshold and their cumulative weights.
    fn prepare_sampling(&mut self, frame: &PreparedFrame, cfg: &IcpConfig) {
        self.candidates.clear();
        self.cdf.clear();
        let mut acc = 0.0f64;
        for (i, &w) in frame.weights.iter().enumerate() {
            if w > cfg.min_sample_weight && w.is_finite() {
                acc += f64::from(w);
                self.candidates.push(i as u32);
                self.cdf.push(acc);
            }
        }
        self.drawn_mark.clear();
        self.drawn_mark.resize(self.candidates.len(), 0);
        self.mark = 0;
    }

    /// One association + accumulation pass at the current estimate `h1`.
    fn iterate<R: Rng + ?Sized>(
        &mut self,
        input: &IcpInput<'_>,
        map: &Map,
        cfg: &IcpConfig,
        h1: &Iso3,
        planar: f64,
        rng: &mut R,
    ) -> IterStats {
        self.mark = self.mark.wrapping_add(1);
        if self.mark == 0 {
            self.drawn_mark.iter_mut().for_each(|m| *m = 0);
            self.mark = 1;
        }
        let interp = input.omegas.map(|_| PoseInterpolator::new(&input.world_from_start, h1));
        let total = self.cdf.last().copied().unwrap_or(0.0);
        let max_d2 = cfg.max_pairing_dist_m * cfg.max_pairing_dist_m;
        let max_tries = cfg.sample_tries_factor.max(1) * cfg.n_samples;
        let frame = input.frame;
        let mut st = IterStats { system: PlaneSystem::default(), drawn: 0, sq_pl: 0.0, sq_pt: 0.0, ground: 0 };
        let mut distinct = 0usize;
        for _ in 0..max_tries {
            if st.system.count() >= cfg.n_samples || distinct >= self.candidates.len() {
                break;
            }
            let u = rng.random::<f64>() * total;
            let c = self.cdf.partition_point(|&v| v <= u).min(self.cdf.len() - 1);
            if self.drawn_mark[c] == self.mark {
                continue;
            }
            self.drawn_mark[c] = self.mark;
            distinct += 1;
            st.drawn += 1;
            let i = self.candidates[c] as usize;
            let pose = match (&interp, input.omegas) {
                (Some(it), Some(om)) => it.at(f64::from(om[i])),
                _ => *h1,
            };
            let q = transform_point(&pose, frame.points[i]);
            let is_ground = cfg.ground_heuristic && frame.weights[i] > cfg.ground_weight_thresh;
            let (reference, normal, w) = if is_ground {
                // ground-plane heuristic (ref §1.7): match to z = ground_z, n = +z, weight 1
                (Point3::new(q.x, q.y, cfg.ground_z_m), Vector3::z(), 1.0)
            } else {
                let qf = [q.x as f32, q.y as f32, q.z as f32];
                let Some(hit) = map.nearest(qf, max_d2 as f32) else {
                    continue;
                };
                let (m, n) = (hit.point, hit.normal);
                (
                    Point3::new(f64::from(m[0]), f64::from(m[1]), f64::from(m[2])),
                    Vector3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2])),
                    f64::from(hit.score),
                )
            };
            let diff = q - reference;
            let d2 = diff.norm_squared();
            let dpl = diff.dot(&normal);
            if d2 >= max_d2 || dpl.abs() >= planar {
                continue;
            }
            st.ground += usize::from(is_ground);
            st.system.add(&q, &reference, &normal, w.max(1e-6));
            st.sq_pl += dpl * dpl;
            st.sq_pt += d2;
        }
        st
    }
}
