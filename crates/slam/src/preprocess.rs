//! Frame preprocessing (ref §1.2 `preprocess_frame`): valid points → 12 cm grid subsampling →
//! normals on the raw frame's scaled polar neighbourhoods → per-frame ground plane (RANSAC) →
//! incidence-adjusted normal scores → ICP sampling weights.

use crate::SlamError;
use crate::config::{GroundConfig, NormalMethod, PreprocessConfig};
use crate::normals::{NormalScore, PolarIndex, detect_ring_angles, knn_normals, nearest_ring};
use crate::subsample::GridSubsampler;
use foresee_core::{CloudError, PointCloud};
use rand::{Rng, RngExt};
use std::f32::consts::{FRAC_PI_2, PI};
use std::time::Instant;

/// A plane `n·p + d = 0` in the sensor frame, `n` unit and pointing up (`n_z > 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: [f32; 3],
    /// Offset: the signed height of point `p` is `n·p + d`.
    pub d: f32,
}

impl Plane {
    /// Signed distance of `p` to the plane (positive above).
    #[inline]
    pub fn height(&self, p: [f32; 3]) -> f32 {
        self.normal[0] * p[0] + self.normal[1] * p[1] + self.normal[2] * p[2] + self.d
    }
}

/// Which normal estimator a frame used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NormalSource {
    /// Scaled polar neighbourhoods on this many rings.
    Polar {
        /// Ring count.
        rings: usize,
        /// True when rings came from elevations (the cloud had no `ring` field).
        detected: bool,
    },
    /// k nearest neighbours.
    Knn,
}

/// Wall-clock seconds per preprocessing stage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PreprocessTimings {
    /// Validity filter, ring detection, polar index.
    pub setup_s: f64,
    /// Grid subsampling.
    pub subsample_s: f64,
    /// Normal estimation.
    pub normals_s: f64,
    /// Ground RANSAC, scores and weights.
    pub weights_s: f64,
}

/// A subsampled frame with normals and ICP weights, in the sensor frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PreparedFrame {
    /// Subsampled points, sensor frame, m.
    pub points: Vec<[f32; 3]>,
    /// Unit normals facing the sensor.
    pub normals: Vec<[f32; 3]>,
    /// Normal scores in (0, 1] after the incidence/range adjustment (ref §1.2.8).
    pub scores: Vec<f32>,
    /// ICP sampling weights `w_icp` (ref §1.2.9; Table I "Matcher").
    pub weights: Vec<f32>,
    /// Per-point time relative to the frame stamp, s (None: the cloud had no `time_s`).
    pub times_s: Option<Vec<f32>>,
    /// Index of each kept point in the input cloud.
    pub source_index: Vec<u32>,
    /// The frame's ground plane, if RANSAC found one.
    pub ground: Option<Plane>,
    /// Normal estimator used.
    pub normal_source: Option<NormalSource>,
    /// Valid input points (finite, beyond the minimum range).
    pub valid_points: usize,
    /// Stage timings.
    pub timings: PreprocessTimings,
}

impl PreparedFrame {
    /// Number of points kept.
    pub fn len(&self) -> usize {
        self.points.len()
    }
    /// True when no point was kept.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// Frame preprocessor holding only reusable scratch buffers and the ring angles detected on the
/// first frame without a `ring` field (the reference also detects them once, ref §1.2.2).
#[derive(Debug, Default, Clone)]
pub struct Preprocessor {
    ring_angles: Option<Vec<f32>>,
    pts: Vec<[f32; 3]>,
    src: Vec<u32>,
    times: Vec<f32>,
    rings: Vec<u16>,
    theta: Vec<f32>,
    sort_scratch: Vec<f32>,
    all: Vec<u32>,
    sub: Vec<u32>,
    normals: Vec<NormalScore>,
    polar: PolarIndex,
    grid: GridSubsampler,
    ground_candidates: Vec<[f32; 3]>,
}

impl Preprocessor {
    /// Forgets the detected ring angles (for a new sensor).
    pub fn reset_rings(&mut self) {
        self.ring_angles = None;
    }

    /// Runs the whole preprocessing of one raw frame (sensor frame).
    ///
    /// Errors: inconsistent field lengths, or fewer than `min_points` valid points.
    pub fn prepare<R: Rng + ?Sized>(
        &mut self,
        cloud: &PointCloud,
        frame_index: usize,
        cfg: &PreprocessConfig,
        rng: &mut R,
    ) -> Result<PreparedFrame, SlamError> {
        let t0 = Instant::now();
        match cloud.validate() {
            Err(e @ CloudError::FieldLength { .. }) => return Err(SlamError::InvalidCloud { frame_index, cause: e }),
            Err(CloudError::NonFinite { .. }) | Ok(()) => {}
        }
        self.collect_valid(cloud, cfg);
        let n = self.pts.len();
        if n < cfg.min_points.max(4) {
            return Err(SlamError::TooFewPoints { frame_index, valid: n, total: cloud.len(), min: cfg.min_points });
        }
        let source = self.choose_normals(cloud, cfg);
        let t1 = Instant::now();
        self.all.clear();
        self.all.extend(0..n as u32);
        self.grid.subsample(&self.pts, &self.all, cfg.frame_voxel_m, &mut self.sub);
        let t2 = Instant::now();
        match source {
            NormalSource::Polar { .. } => {
                self.polar.normals(&self.pts, &self.sub, cfg.min_normal_neighbors, &mut self.normals)
            }
            NormalSource::Knn => {
                knn_normals(&self.pts, &self.sub, cfg.knn_k, cfg.min_normal_neighbors, &mut self.normals)
            }
        }
        let t3 = Instant::now();
        let mut out = self.finish(cloud.time_s.is_some(), cfg, rng);
        if out.is_empty() {
            return Err(SlamError::NoNormals { frame_index });
        }
        out.normal_source = Some(source);
        out.valid_points = n;
        out.timings = PreprocessTimings {
            setup_s: (t1 - t0).as_secs_f64(),
            subsample_s: (t2 - t1).as_secs_f64(),
            normals_s: (t3 - t2).as_secs_f64(),
            weights_s: t3.elapsed().as_secs_f64(),
        };
        Ok(out)
    }

    fn collect_valid(&mut self, cloud: &PointCloud, cfg: &PreprocessConfig) {
        self.pts.clear();
        self.src.clear();
        self.times.clear();
        self.rings.clear();
        let min2 = cfg.min_range_m * cfg.min_range_m;
        for i in 0..cloud.len() {
            let p = [cloud.x[i], cloud.y[i], cloud.z[i]];
            if !p.iter().all(|v| v.is_finite()) || p[0] * p[0] + p[1] * p[1] + p[2] * p[2] < min2.max(1e-12) {
                continue;
            }
            if let Some(t) = &cloud.time_s {
                if !t[i].is_finite() {
                    continue;
                }
                self.times.push(t[i]);
            }
            if let Some(r) = &cloud.ring {
                self.rings.push(r[i]);
            }
            self.pts.push(p);
            self.src.push(i as u32);
        }
    }

    /// Picks polar or k-NN normals and builds the polar index when needed.
    fn choose_normals(&mut self, cloud: &PointCloud, cfg: &PreprocessConfig) -> NormalSource {
        let want_polar = match cfg.normals {
            NormalMethod::Knn => false,
            NormalMethod::Polar => true,
            NormalMethod::Auto => cloud.ring.is_some() || cloud.time_s.is_some(),
        };
        if !want_polar {
            return NormalSource::Knn;
        }
        PolarIndex::elevations(&self.pts, &mut self.theta);
        let detected = cloud.ring.is_none();
        if detected {
            if self.ring_angles.is_none() {
                self.ring_angles = Some(detect_ring_angles(&self.theta, cfg.ring_merge_rad, &mut self.sort_scratch));
            }
            let angles = self.ring_angles.as_deref().unwrap_or(&[]);
            if angles.is_empty() || angles.len() > cfg.max_rings {
                self.ring_angles = None;
                return NormalSource::Knn;
            }
            self.rings.clear();
            self.rings.extend(self.theta.iter().map(|&t| nearest_ring(angles, t) as u16));
        }
        self.polar.build(&self.pts, &self.theta, &self.rings, cfg);
        if self.polar.ring_count() > cfg.max_rings {
            return NormalSource::Knn;
        }
        NormalSource::Polar { rings: self.polar.ring_count(), detected }
    }

    /// Ground plane, score adjustment, weights, and the final filter (ref §1.2.7–1.2.10).
    fn finish<R: Rng + ?Sized>(&mut self, has_time: bool, cfg: &PreprocessConfig, rng: &mut R) -> PreparedFrame {
        let g = &cfg.ground;
        self.ground_candidates.clear();
        let cos_vert = g.vertical_thresh_deg.to_radians().cos();
        for (k, &i) in self.sub.iter().enumerate() {
            let (n, s) = self.normals[k];
            let p = self.pts[i as usize];
            if s >= 0.0 && n[2].abs() > cos_vert && p[2].abs() < g.candidate_max_abs_z_m {
                self.ground_candidates.push(p);
            }
        }
        let ground = ground_ransac(&self.ground_candidates, g, rng);
        let mut out = PreparedFrame { ground, ..Default::default() };
        let mut times = has_time.then(Vec::new);
        for (k, &i) in self.sub.iter().enumerate() {
            let (n, s) = self.normals[k];
            if s < 0.0 {
                continue;
            }
            let p = self.pts[i as usize];
            let score = smart_normal_score(p, n, s);
            if score < cfg.min_score {
                continue;
            }
            let height = ground.map(|pl| pl.height(p));
            out.points.push(p);
            out.normals.push(n);
            out.scores.push(score);
            out.weights.push(smart_icp_weight(p, n, score, height, g));
            out.source_index.push(self.src[i as usize]);
            if let Some(t) = times.as_mut() {
                t.push(self.times[i as usize]);
            }
        }
        out.times_s = times;
        out
    }
}

/// Normal score adjusted by incidence angle and range (ref §1.2.8 `smart_normal_score`).
///
/// With `angle = acos(|p·n|/r)`: above 82.5° the score falls linearly to 0 at grazing
/// incidence, otherwise it is scaled by `0.4 + 0.6·exp(−0.01 (r − 4)²)`; capped at 1.
pub fn smart_normal_score(p: [f32; 3], n: [f32; 3], score: f32) -> f32 {
    let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    let c = ((p[0] * n[0] + p[1] * n[1] + p[2] * n[2]).abs() / r.max(1e-9)).min(1.0);
    let angle = c.acos();
    let a1 = FRAC_PI_2 - PI / 24.0;
    let s2 = if angle > a1 {
        (0.4 / (PI / 24.0)) * (FRAC_PI_2 - angle)
    } else {
        0.4 + 0.6 * (-(r - 4.0) * (r - 4.0) * 0.01).exp()
    };
    (score * s2).min(1.0)
}

/// ICP sampling weight (ref §1.2.9 `smart_icp_score`): range factor 1→3, ground boost up to
/// ×10 (capped at 10), and 0.01 for points out of the height band or on tables.
pub fn smart_icp_weight(p: [f32; 3], n: [f32; 3], score: f32, height: Option<f32>, g: &GroundConfig) -> f32 {
    let r2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
    let mut s = (score + 1.0) * (3.0 - 2.0 * (-(r2 / 25.0)).exp());
    if n[2] > g.vertical_thresh_deg.to_radians().cos() {
        s *= 4.5 * ((9.0 * n[2].min(0.999_999_99).acos()).cos() + 1.0) + 1.0;
        s = s.min(10.0);
    }
    if let Some(h) = height {
        if h < -g.min_height_m || h > g.max_height_m {
            s = 0.01;
        }
        if h.abs() > g.table_height_m && n[2] > g.table_normal_deg.to_radians().cos() {
            s = 0.01;
        }
    }
    s
}

/// Ground plane by RANSAC (ref §1.2.7 `plane_ransac`): random triplets (rejected if an edge is
/// under 1 mm or the triangle's smallest angle under 0.5°), vote `Σ 1 − d/(4·max_dist)` over
/// points with `d < max_dist`; normal flipped up.
pub fn ground_ransac<R: Rng + ?Sized>(pts: &[[f32; 3]], g: &GroundConfig, rng: &mut R) -> Option<Plane> {
    if pts.len() < 3 {
        return None;
    }
    let sub = |a: [f32; 3], b: [f32; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f32; 3], b: [f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let cross =
        |a: [f32; 3], b: [f32; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let sin_min = 0.5f32.to_radians().sin();
    let mut best: Option<(f32, Plane)> = None;
    for _ in 0..g.ransac_iterations {
        let idx = [0, 1, 2].map(|_| rng.random_range(0..pts.len()));
        let (a, b, c) = (pts[idx[0]], pts[idx[1]], pts[idx[2]]);
        let (u, v, w) = (sub(b, a), sub(c, a), sub(c, b));
        let (lu, lv, lw) = (dot(u, u).sqrt(), dot(v, v).sqrt(), dot(w, w).sqrt());
        if lu < 1e-3 || lv < 1e-3 || lw < 1e-3 {
            continue;
        }
        let nrm = cross(u, v);
        let ln = dot(nrm, nrm).sqrt();
        // smallest angle of the triangle: sin(angle) = |u×v| / (product of the two sides at it)
        if ln / (lu * lv) < sin_min || ln / (lu * lw) < sin_min || ln / (lv * lw) < sin_min {
            continue;
        }
        let mut n = [nrm[0] / ln, nrm[1] / ln, nrm[2] / ln];
        if n[2] < 0.0 {
            n = [-n[0], -n[1], -n[2]];
        }
        let plane = Plane { normal: n, d: -dot(n, a) };
        let vote: f32 = pts
            .iter()
            .map(|&p| {
                let d = plane.height(p).abs();
                if d < g.ransac_max_dist_m { 1.0 - d / (4.0 * g.ransac_max_dist_m) } else { 0.0 }
            })
            .sum();
        if best.is_none_or(|(bv, _)| vote > bv) {
            best = Some((vote, plane));
        }
    }
    best.map(|b| b.1)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn weights_follow_reference() {
        let g = GroundConfig::default();
        // ground point at 2 m, vertical normal: boosted to the cap 10
        let w = smart_icp_weight([2.0, 0.0, -0.7], [0.0, 0.0, 1.0], 0.9, Some(0.0), &g);
        assert_eq!(w, 10.0);
        // wall point at 10 m: (s+1)(3-2e^-4)
        let w = smart_icp_weight([10.0, 0.0, 0.0], [-1.0, 0.0, 0.0], 1.0, Some(0.7), &g);
        assert!((w - 2.0 * (3.0 - 2.0 * (-4.0f32).exp())).abs() < 1e-5);
        // too high and table
        assert_eq!(smart_icp_weight([3.0, 0.0, 1.5], [-1.0, 0.0, 0.0], 1.0, Some(2.0), &g), 0.01);
        assert_eq!(smart_icp_weight([3.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0, Some(0.7), &g), 0.01);
        // grazing incidence kills the score
        assert!(smart_normal_score([5.0, 0.0, 0.0], [0.0, 1.0, 0.0], 1.0) < 1e-6);
        assert!((smart_normal_score([4.0, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.8) - 0.8).abs() < 1e-6);
    }

    #[test]
    fn ransac_finds_tilted_floor() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                let (x, y) = (i as f32 * 0.1 - 2.0, j as f32 * 0.1 - 2.0);
                pts.push([x, y, -0.7 + 0.05 * x]);
            }
        }
        for k in 0..200 {
            pts.push([k as f32 * 0.01, 1.0, 0.3]);
        }
        let pl = ground_ransac(&pts, &GroundConfig::default(), &mut rng).unwrap();
        assert!((pl.normal[0] + 0.05 / (1.0f32 + 0.0025).sqrt()).abs() < 1e-3);
        assert!(pl.height([0.0, 0.0, -0.7]).abs() < 1e-3);
    }
}
