//! "Is any point of the set within `r` of `q`?" on a hash grid, the query of every morphology
//! operator.
//!
//! The cell side is `r_build / √K`, so that any two points of one cell are within `r_build`:
//! a query whose own cell is occupied is answered without a distance computation, and the
//! others scan the few cells whose box is within `r`, stopping at the first point found.
//! An exact nearest-neighbour search (what a k-d tree's `nearest_one` does) answers a harder
//! question: far from the set it must visit every leaf within the answer's distance, which on
//! dense surface maps cost 5–9 µs a query against well under 1 µs here (see the
//! `ball_index_bench` example). Any `r` may be queried; `r_build` only sets the cell size.

use crate::MorphoError;
use rayon::prelude::*;
use std::collections::HashMap;
use std::hash::BuildHasherDefault;

use foresee_core::voxel::KeyHasher as CellHasher;

/// Existence queries within a radius over a fixed point set of dimension `K` (1 to 3).
#[derive(Debug, Clone)]
pub struct BallIndex<const K: usize> {
    cell: f32,
    inv: f32,
    /// cell key → range in `points`
    cells: HashMap<u64, (u32, u32), BuildHasherDefault<CellHasher>>,
    /// the points, grouped by cell
    points: Vec<[f32; K]>,
    /// occupied cells of side `r_build` (= cell·√K): a point within `r ≤ r_build` of a query
    /// lies in one of the 3^K coarse cells around it, so an empty neighbourhood (a query in
    /// free space) is settled with at most 3^K lookups instead of 5^K
    coarse: HashMap<u64, (), BuildHasherDefault<CellHasher>>,
    coarse_side: f32,
}

impl<const K: usize> BallIndex<K> {
    /// Indexes `points` for queries of radius about `r_build` (≥ 0; 0 gives 1 cm cells).
    /// Points must be finite.
    pub fn new(points: &[[f32; K]], r_build: f32) -> Result<Self, MorphoError> {
        assert!((1..=3).contains(&K), "BallIndex supports 1 to 3 dimensions");
        if !(r_build.is_finite() && r_build >= 0.0) {
            return Err(MorphoError::Radius { name: "r", value: r_build });
        }
        if let Some(index) = points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(MorphoError::NonFinite { set: "indexed", index });
        }
        let cell = if r_build > 0.0 { r_build / (K as f32).sqrt() } else { 0.01 };
        let inv = 1.0 / cell;
        let mut keyed: Vec<(u64, u32)> =
            points.iter().enumerate().map(|(i, p)| (key(cell_of(p, inv)), i as u32)).collect();
        keyed.sort_unstable();
        let mut cells = HashMap::with_capacity_and_hasher(keyed.len() / 4 + 1, BuildHasherDefault::default());
        let mut sorted = Vec::with_capacity(points.len());
        let mut start = 0usize;
        while start < keyed.len() {
            let k = keyed[start].0;
            let mut end = start;
            while end < keyed.len() && keyed[end].0 == k {
                sorted.push(points[keyed[end].1 as usize]);
                end += 1;
            }
            cells.insert(k, (start as u32, (end - start) as u32));
            start = end;
        }
        let coarse_side = cell * (K as f32).sqrt();
        let inv_c = 1.0 / coarse_side;
        let mut coarse = HashMap::with_capacity_and_hasher(cells.len() / 4 + 1, BuildHasherDefault::default());
        for p in &sorted {
            coarse.insert(key(cell_of(p, inv_c)), ());
        }
        Ok(BallIndex { cell, inv, cells, points: sorted, coarse, coarse_side })
    }

    /// Number of points indexed.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when no point is indexed.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Is a point within `r` (inclusive) of `q`?
    pub fn any_within(&self, q: &[f32; K], r: f32) -> bool {
        if self.points.is_empty() || r.is_nan() || r < 0.0 {
            return false;
        }
        let c = cell_of(q, self.inv);
        let r2 = r * r;
        if let Some(&(s, n)) = self.cells.get(&key(c)) {
            // every point of the query's cell is within cell·√K of it
            if self.cell * self.cell * K as f32 <= r2 {
                return n > 0;
            }
            if self.scan(s, n, q, r2) {
                return true;
            }
        }
        if r <= self.coarse_side && !self.coarse_neighbourhood_occupied(q, r2) {
            return false;
        }
        let m = (r * self.inv).ceil() as i32;
        // offsets of q in its cell, for box distances
        let lo: [f32; K] = std::array::from_fn(|k| q[k] - c[k] as f32 * self.cell);
        let gap = |k: usize, d: i32| -> f32 {
            match d.cmp(&0) {
                std::cmp::Ordering::Equal => 0.0,
                std::cmp::Ordering::Greater => (self.cell - lo[k]) + (d - 1) as f32 * self.cell,
                std::cmp::Ordering::Less => lo[k] + (-d - 1) as f32 * self.cell,
            }
        };
        let mut d = [-m; K];
        loop {
            if d.iter().any(|&v| v != 0) {
                let g2: f32 = (0..K).map(|k| gap(k, d[k]).powi(2)).sum();
                if g2 <= r2 {
                    let cc: [i32; K] = std::array::from_fn(|k| c[k] + d[k]);
                    if let Some(&(s, n)) = self.cells.get(&key(cc))
                        && self.scan(s, n, q, r2)
                    {
                        return true;
                    }
                }
            }
            // odometer over [-m, m]^K
            let mut k = 0;
            loop {
                if k == K {
                    return false;
                }
                if d[k] < m {
                    d[k] += 1;
                    break;
                }
                d[k] = -m;
                k += 1;
            }
        }
    }

    /// Is any coarse cell whose box is within `√r2` of `q` occupied (`r ≤ coarse_side`)?
    fn coarse_neighbourhood_occupied(&self, q: &[f32; K], r2: f32) -> bool {
        let side = self.coarse_side;
        let c = cell_of(q, 1.0 / side);
        let lo: [f32; K] = std::array::from_fn(|k| q[k] - c[k] as f32 * side);
        let mut d = [-1i32; K];
        loop {
            let g2: f32 = (0..K)
                .map(|k| match d[k] {
                    0 => 0.0,
                    1 => (side - lo[k]).powi(2),
                    _ => lo[k].powi(2),
                })
                .sum();
            if g2 <= r2 && self.coarse.contains_key(&key::<K>(std::array::from_fn(|k| c[k] + d[k]))) {
                return true;
            }
            let mut k = 0;
            loop {
                if k == K {
                    return false;
                }
                if d[k] < 1 {
                    d[k] += 1;
                    break;
                }
                d[k] = -1;
                k += 1;
            }
        }
    }

    #[inline]
    fn scan(&self, start: u32, n: u32, q: &[f32; K], r2: f32) -> bool {
        self.points[start as usize..(start + n) as usize]
            .iter()
            .any(|p| (0..K).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>() <= r2)
    }

    /// For every query with `active[i]` (all when `None`): is a point within `r`? In parallel;
    /// the answer does not depend on the number of threads.
    pub fn near(&self, queries: &[[f32; K]], active: Option<&[bool]>, r: f32) -> Vec<bool> {
        if self.points.is_empty() {
            return vec![false; queries.len()];
        }
        queries
            .par_iter()
            .enumerate()
            .with_min_len(1024)
            .map(|(i, q)| active.is_none_or(|a| a[i]) && self.any_within(q, r))
            .collect()
    }
}

#[inline]
fn cell_of<const K: usize>(p: &[f32; K], inv: f32) -> [i32; K] {
    std::array::from_fn(|k| (p[k] * inv).floor() as i32)
}

#[inline]
fn key<const K: usize>(c: [i32; K]) -> u64 {
    foresee_core::voxel::pack_cell(c)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn brute<const K: usize>(pts: &[[f32; K]], q: &[f32; K], r: f32) -> bool {
        pts.iter().any(|p| (0..K).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>() <= r * r)
    }

    fn check<const K: usize>(seed: u64) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        // clustered points (surfaces and blobs) plus scattered ones
        let mut pts: Vec<[f32; K]> = Vec::new();
        for _ in 0..3000 {
            let mut p: [f32; K] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
            if rng.random_bool(0.5) {
                p[0] = 0.0; // an axis-aligned plane
            }
            pts.push(p);
        }
        for r_build in [0.05f32, 0.3, 0.9] {
            let idx = BallIndex::new(&pts, r_build).unwrap();
            for _ in 0..3000 {
                let q: [f32; K] = std::array::from_fn(|_| rng.random_range(-4.0..4.0));
                for r in [0.0f32, 0.02, r_build * 0.5, r_build, r_build * 2.5] {
                    assert_eq!(idx.any_within(&q, r), brute(&pts, &q, r), "K={K} r_build={r_build} r={r} q={q:?}");
                }
            }
            // points of the set are within any r ≥ 0 of themselves
            assert!(pts.iter().take(200).all(|p| idx.any_within(p, 0.0)));
        }
    }

    #[test]
    fn matches_brute_force_in_1_2_3_dimensions() {
        check::<1>(1);
        check::<2>(2);
        check::<3>(3);
    }

    #[test]
    fn empty_and_bad_inputs() {
        let idx = BallIndex::<3>::new(&[], 0.5).unwrap();
        assert!(!idx.any_within(&[0.0; 3], 10.0));
        assert_eq!(idx.near(&[[0.0; 3]; 3], None, 1.0), vec![false; 3]);
        assert!(BallIndex::<3>::new(&[[f32::NAN, 0.0, 0.0]], 0.5).is_err());
        assert!(BallIndex::<3>::new(&[[0.0; 3]], -1.0).is_err());
        let zero = BallIndex::<3>::new(&[[0.5; 3]], 0.0).unwrap();
        assert!(zero.any_within(&[0.5; 3], 0.0) && !zero.any_within(&[0.5, 0.5, 0.51], 0.0));
        let one = BallIndex::new(&[[1.0f32, 2.0]], 0.1).unwrap();
        assert_eq!(one.near(&[[1.0, 2.05], [1.0, 2.2]], Some(&[true, true]), 0.1), vec![true, false]);
        assert_eq!(one.near(&[[1.0, 2.05]], Some(&[false]), 0.1), vec![false]);
    }
}
