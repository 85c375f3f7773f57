//! Normals of a raw lidar frame.
//!
//! - [`PolarIndex`]: neighbourhoods in the scaled polar space of the frame (ref §1.2.1–1.2.6):
//!   `r' = ln(r)·polar_r / (r_scale·ln((1+polar_r)/(1−polar_r)))`, `θ` (elevation) unscaled,
//!   `φ' = φ / h_scale`, within a per-ring radius `max(1.5·min ring gap, 0.025)`. Instead of a
//!   3-D k-d tree on the scaled coordinates we use the scan structure: points are bucketed per
//!   ring and sorted by azimuth, so a radius query is a binary search in the few rings whose
//!   elevation lies within the radius. The neighbour set is the same as the reference's radius
//!   search (same metric, same radius), found without a tree.
//! - [`knn_normals`]: k nearest neighbours in Cartesian space (kiddo), for unstructured clouds.
//!
//! Both use PCA (ascending λ0 ≤ λ1 ≤ λ2, score `1 − λ0/(λ2 + 1e-9)`, ≥ 4 neighbours) and orient
//! the normal toward the sensor (`n·p ≤ 0`).

use crate::config::PreprocessConfig;
use crate::geom::CovAccumulator;
use rayon::prelude::*;
use std::f32::consts::PI;

/// A normal and its PCA score for one query point; `score < 0` means "no normal".
pub type NormalScore = ([f32; 3], f32);

/// Ring angles detected from elevations (ref §1.2.2 `get_lidar_angles`).
///
/// Clusters the sorted elevations: a new ring starts when an elevation is `merge_rad` or more
/// above the running mean of the current ring. Returns ascending ring elevations.
pub fn detect_ring_angles(theta: &[f32], merge_rad: f32, scratch: &mut Vec<f32>) -> Vec<f32> {
    scratch.clear();
    scratch.extend_from_slice(theta);
    scratch.sort_unstable_by(f32::total_cmp);
    let mut rings = Vec::new();
    let (mut sum, mut n) = (0.0f64, 0u32);
    for &t in scratch.iter() {
        if n > 0 && t - (sum / f64::from(n)) as f32 >= merge_rad {
            rings.push((sum / f64::from(n)) as f32);
            sum = 0.0;
            n = 0;
        }
        sum += f64::from(t);
        n += 1;
    }
    if n > 0 {
        rings.push((sum / f64::from(n)) as f32);
    }
    rings
}

/// Index of the ring angle nearest `t` in ascending `angles` (non-empty).
#[inline]
pub fn nearest_ring(angles: &[f32], t: f32) -> usize {
    let i = angles.partition_point(|&a| a < t);
    if i == 0 {
        0
    } else if i == angles.len() || (t - angles[i - 1]) <= (angles[i] - t) {
        i - 1
    } else {
        i
    }
}

#[derive(Debug, Clone, Copy)]
struct RingLine {
    angle: f32,
    radius: f32,
    start: u32,
    end: u32,
}

/// Per-ring azimuth-sorted buckets of a frame, for scaled-polar radius queries. Reused across
/// frames (no allocation once warmed up).
#[derive(Debug, Default, Clone)]
pub struct PolarIndex {
    rings: Vec<RingLine>,
    order: Vec<u32>,
    phi_sorted: Vec<f32>,
    slot_of_point: Vec<u16>,
    /// elevation θ of every point, rad
    theta: Vec<f32>,
    /// azimuth φ of every point, rad, in (−π, π]
    phi: Vec<f32>,
    /// scaled log radius r' of every point
    rlog: Vec<f32>,
    h_scale: f32,
    counts: Vec<u32>,
    sums: Vec<f64>,
}

impl PolarIndex {
    /// Elevations θ = atan2(z, √(x²+y²)) of `points`, rad (ref §1.2.1).
    pub fn elevations(points: &[[f32; 3]], out: &mut Vec<f32>) {
        out.clear();
        out.extend(points.iter().map(|p| p[2].atan2((p[0] * p[0] + p[1] * p[1]).sqrt())));
    }

    /// Builds the index of `points` (sensor frame) whose ring ids are `ring` (any labelling;
    /// rings are re-ordered by mean elevation) and elevations `theta`.
    pub fn build(&mut self, points: &[[f32; 3]], theta: &[f32], ring: &[u16], cfg: &PreprocessConfig) {
        let n = points.len();
        let n_ids = ring.iter().copied().max().map_or(0, |m| m as usize + 1);
        self.counts.clear();
        self.counts.resize(n_ids, 0);
        self.sums.clear();
        self.sums.resize(n_ids, 0.0);
        for (&r, &t) in ring.iter().zip(theta) {
            self.counts[r as usize] += 1;
            self.sums[r as usize] += f64::from(t);
        }
        // ring ids sorted by mean elevation → slots
        let mut ids: Vec<usize> = (0..n_ids).filter(|&i| self.counts[i] > 0).collect();
        let mean = |i: usize| (self.sums[i] / f64::from(self.counts[i])) as f32;
        ids.sort_by(|&a, &b| mean(a).total_cmp(&mean(b)));
        let mut slot_of_id = vec![u16::MAX; n_ids];
        self.rings.clear();
        let mut start = 0u32;
        for (s, &id) in ids.iter().enumerate() {
            slot_of_id[id] = s as u16;
            let c = self.counts[id];
            self.rings.push(RingLine { angle: mean(id), radius: 0.0, start, end: start + c });
            start += c;
        }
        // per-ring radius (ref §1.2.2): 1.5 × smallest gap, at least min_theta_radius
        let nr = self.rings.len();
        for s in 0..nr {
            let up = (s + 1 < nr).then(|| self.rings[s + 1].angle - self.rings[s].angle);
            let down = (s > 0).then(|| self.rings[s].angle - self.rings[s - 1].angle);
            let gap = match (up, down) {
                (Some(a), Some(b)) => a.min(b),
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => 0.0,
            };
            self.rings[s].radius = (cfg.ring_radius_factor * gap).max(cfg.min_theta_radius_rad);
        }
        // log-radius scaling (ref §1.2.3–1.2.4)
        let angle_res = if nr > 1 {
            (self.rings[nr - 1].angle - self.rings[0].angle) / (nr - 1) as f32
        } else {
            cfg.min_theta_radius_rad
        };
        let polar_r = (cfg.polar_r_factor * angle_res).min(0.5);
        let r_factor = polar_r / (cfg.r_scale * ((1.0 + polar_r) / (1.0 - polar_r)).ln());
        self.h_scale = cfg.h_scale;
        self.theta.clear();
        self.theta.extend_from_slice(theta);
        self.phi.clear();
        self.phi.extend(points.iter().map(|p| p[1].atan2(p[0])));
        self.rlog.clear();
        self.rlog.extend(points.iter().map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt().ln() * r_factor));
        // counting sort by slot, then sort each ring by azimuth
        self.slot_of_point.clear();
        self.slot_of_point.extend(ring.iter().map(|&r| slot_of_id[r as usize]));
        let mut fill: Vec<u32> = self.rings.iter().map(|r| r.start).collect();
        self.order.clear();
        self.order.resize(n, 0);
        for (i, &s) in self.slot_of_point.iter().enumerate() {
            self.order[fill[s as usize] as usize] = i as u32;
            fill[s as usize] += 1;
        }
        let phi = &self.phi;
        let mut rest: &mut [u32] = &mut self.order;
        let mut chunks = Vec::with_capacity(nr);
        for r in &self.rings {
            let (head, tail) = rest.split_at_mut((r.end - r.start) as usize);
            chunks.push(head);
            rest = tail;
        }
        chunks.into_par_iter().for_each(|c| c.sort_unstable_by(|&a, &b| phi[a as usize].total_cmp(&phi[b as usize])));
        self.phi_sorted.clear();
        self.phi_sorted.extend(self.order.iter().map(|&i| phi[i as usize]));
    }

    /// Number of rings found.
    pub fn ring_count(&self) -> usize {
        self.rings.len()
    }

    /// Visits the neighbours of point `q` within its ring's radius in scaled polar space
    /// (the query itself included).
    #[inline]
    fn for_each_neighbor(&self, q: usize, mut f: impl FnMut(usize)) {
        let slot = self.slot_of_point[q] as usize;
        let rho = self.rings[slot].radius;
        let rho2 = rho * rho;
        let (tq, pq, rq) = (self.theta[q], self.phi[q], self.rlog[q]);
        let half = rho * self.h_scale;
        let inv_h = 1.0 / self.h_scale;
        let mut visit_ring = |s: usize| {
            let r = self.rings[s];
            let phis = &self.phi_sorted[r.start as usize..r.end as usize];
            let ids = &self.order[r.start as usize..r.end as usize];
            let mut scan = |lo: f32, hi: f32| {
                let a = phis.partition_point(|&p| p < lo);
                for k in a..phis.len() {
                    if phis[k] > hi {
                        break;
                    }
                    let j = ids[k] as usize;
                    let mut dphi = self.phi[j] - pq;
                    if dphi > PI {
                        dphi -= 2.0 * PI;
                    } else if dphi < -PI {
                        dphi += 2.0 * PI;
                    }
                    let dphi = dphi * inv_h;
                    let dt = self.theta[j] - tq;
                    let dr = self.rlog[j] - rq;
                    if dphi * dphi + dt * dt + dr * dr <= rho2 {
                        f(j);
                    }
                }
            };
            let (lo, hi) = (pq - half, pq + half);
            scan(lo.max(-PI), hi.min(PI));
            if lo < -PI {
                scan(lo + 2.0 * PI, PI);
            }
            if hi > PI {
                scan(-PI, hi - 2.0 * PI);
            }
        };
        // rings whose elevation is within the radius (plus a merge tolerance)
        let tol = 0.5 * rho;
        let mut s = slot;
        loop {
            if (self.rings[s].angle - tq).abs() <= rho + tol {
                visit_ring(s);
            } else if s != slot {
                break;
            }
            if s == 0 {
                break;
            }
            s -= 1;
        }
        for s in slot + 1..self.rings.len() {
            if (self.rings[s].angle - tq).abs() > rho + tol {
                break;
            }
            visit_ring(s);
        }
    }

    /// Normals of the `queries` (indices into the `points` given to [`PolarIndex::build`]).
    /// Parallel over queries; the output does not depend on the thread count.
    pub fn normals(&self, points: &[[f32; 3]], queries: &[u32], min_neighbors: usize, out: &mut Vec<NormalScore>) {
        out.clear();
        out.resize(queries.len(), ([0.0; 3], -1.0));
        out.par_iter_mut().zip(queries.par_iter()).with_min_len(256).for_each(|(o, &q)| {
            let q = q as usize;
            let pq = points[q];
            let mut acc = CovAccumulator::default();
            self.for_each_neighbor(q, |j| {
                let p = points[j];
                acc.add([p[0] - pq[0], p[1] - pq[1], p[2] - pq[2]]);
            });
            *o = finish_normal(&acc, pq, min_neighbors);
        });
    }
}

/// PCA result oriented toward the sensor, or score −1.
#[inline]
fn finish_normal(acc: &CovAccumulator, p: [f32; 3], min_neighbors: usize) -> NormalScore {
    if acc.count() < min_neighbors.max(3) {
        return ([0.0; 3], -1.0);
    }
    match acc.normal() {
        Some(pca) => {
            let mut n = pca.normal;
            if n.x * f64::from(p[0]) + n.y * f64::from(p[1]) + n.z * f64::from(p[2]) > 0.0 {
                n = -n;
            }
            ([n.x as f32, n.y as f32, n.z as f32], pca.score as f32)
        }
        None => ([0.0; 3], -1.0),
    }
}

/// Normals by k nearest neighbours among `points` (kiddo k-d tree), for clouds without scan
/// structure. Parallel over queries, deterministic.
pub fn knn_normals(points: &[[f32; 3]], queries: &[u32], k: usize, min_neighbors: usize, out: &mut Vec<NormalScore>) {
    out.clear();
    out.resize(queries.len(), ([0.0; 3], -1.0));
    let Ok(tree) = kiddo::ImmutableKdTree::<f32, 3>::new_from_slice(points) else {
        return;
    };
    let Some(k) = std::num::NonZero::new(k.max(3)) else {
        return;
    };
    out.par_iter_mut().zip(queries.par_iter()).with_min_len(64).for_each(|(o, &q)| {
        let pq = points[q as usize];
        let nb = tree.query(&pq).nearest_n::<kiddo::SquaredEuclidean<f32>>(k).execute();
        let mut acc = CovAccumulator::default();
        for item in &nb {
            let p = points[item.item as usize];
            acc.add([p[0] - pq[0], p[1] - pq[1], p[2] - pq[2]]);
        }
        *o = finish_normal(&acc, pq, min_neighbors);
    });
}
