//! The network's input: a multi-level point pyramid with its neighbour, pooling and upsampling
//! indices, plus the 3D→2D pooling indices (ref §3.2 "Neighbour pyramid", §3.3).
//!
//! Plain Rust vectors, so the data pipeline can fill it on worker threads; the model turns it
//! into tensors in [`crate::SogmNet::forward`].

use rayon::prelude::*;

use crate::config::NetConfig;
use crate::error::{NetError, Result};
use crate::grid2d::Grid2d;
use crate::neighbors::{CellGrid, NONE, Rows};
use crate::subsample::{Cloud, subsample_points};

/// One level of the pyramid, all batch elements stacked.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PyramidLevel {
    /// Point positions, metres, in each cloud's sensor-centred frame.
    pub points: Vec<[f32; 3]>,
    /// Points of each batch element, in stacking order (`Σ lengths = points.len()`).
    pub lengths: Vec<usize>,
    /// Radius-r_l neighbours of each point among this level's points, sorted by distance,
    /// `points.len() × neighbors_k`, padded with the shadow index `points.len()`.
    pub neighbors: Vec<u32>,
    /// Width of `neighbors` (≤ the config's neighbour limit of the level).
    pub neighbors_k: usize,
    /// For each point of the *next* level, its radius-r_l neighbours in this level (the strided
    /// KPConv and the max-pool shortcut), `next.len() × pools_k`, shadow `points.len()`.
    /// Empty on the last level.
    pub pools: Vec<u32>,
    /// Width of `pools`.
    pub pools_k: usize,
    /// For each point of this level, its nearest point in the next level (nearest upsampling).
    /// The original stores radius-2r_l neighbours but only ever reads the closest one (ref
    /// §3.2 "nearest_upsample"), so only that one is kept. Empty on the last level.
    pub upsamples: Vec<u32>,
}

/// Everything the network reads for one batch.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InputPyramid {
    /// Levels, finest first (level 0 = the 0.12 m-subsampled input points).
    pub levels: Vec<PyramidLevel>,
    /// Level-0 input features, row-major `levels[0].points.len() × in_features`.
    pub features: Vec<f32>,
    /// Feature channels per point.
    pub in_features: usize,
    /// Batch size B.
    pub batch: usize,
    /// Cells per side of the 2D grid.
    pub grid_size: usize,
    /// For each cell (index `(b·H + row)·W + col`), the level-0 points max-pooled into it,
    /// closest first, `B·H·W × grid_pools_k`, padded with the shadow index
    /// `levels[0].points.len()` (ref §3.3).
    pub grid_pools: Vec<u32>,
    /// Width of `grid_pools` (≤ `grid.max_pools`).
    pub grid_pools_k: usize,
}

impl InputPyramid {
    /// Builds the pyramid of a batch of clouds. Each cloud must already be at level-0
    /// resolution (see [`crate::grid_subsample`] at `first_subsampling_dl_m`) and centred on its
    /// sensor; its features must have `backbone.in_features` channels.
    pub fn build(clouds: &[Cloud], config: &NetConfig) -> Result<Self> {
        config.validate()?;
        let bb = &config.backbone;
        for (b, c) in clouds.iter().enumerate() {
            if c.dim != bb.in_features || c.features.len() != c.points.len() * c.dim {
                return Err(NetError::BadPyramid {
                    level: 0,
                    field: "features",
                    expected: format!("{} channels × {} points", bb.in_features, c.points.len()),
                    found: format!("dim {} and {} values (cloud {b})", c.dim, c.features.len()),
                });
            }
            if c.points.is_empty() {
                return Err(NetError::BadPyramid {
                    level: 0,
                    field: "points",
                    expected: "a non-empty cloud".into(),
                    found: format!("cloud {b} is empty"),
                });
            }
            check_finite("points", c.points.iter().flatten().copied())?;
            check_finite("features", c.features.iter().copied())?;
        }
        let per_cloud: Vec<CloudPyramid> = clouds.par_iter().map(|c| CloudPyramid::build(&c.points, config)).collect();
        let grid = Grid2d::from_config(&config.grid);
        let grid_rows: Vec<Rows> = clouds.par_iter().map(|c| grid.pool_rows(&c.points)).collect();
        Ok(Self::stack(clouds, per_cloud, grid_rows, config))
    }

    fn stack(clouds: &[Cloud], per: Vec<CloudPyramid>, grid_rows: Vec<Rows>, config: &NetConfig) -> Self {
        let n_levels = config.backbone.num_levels;
        let mut levels = Vec::with_capacity(n_levels);
        for l in 0..n_levels {
            let lengths: Vec<usize> = per.iter().map(|p| p.points[l].len()).collect();
            let total: usize = lengths.iter().sum();
            let next_lengths: Vec<usize> =
                if l + 1 < n_levels { per.iter().map(|p| p.points[l + 1].len()).collect() } else { vec![0; per.len()] };
            let nk = per.iter().map(|p| p.neighbors[l].max_count()).max().unwrap_or(0).max(1);
            let pk = per.iter().map(|p| p.pools.get(l).map_or(0, Rows::max_count)).max().unwrap_or(0).max(1);
            let mut level = PyramidLevel { lengths: lengths.clone(), neighbors_k: nk, ..Default::default() };
            let (mut off, mut next_off) = (0u32, 0u32);
            for (b, p) in per.iter().enumerate() {
                level.points.extend_from_slice(&p.points[l]);
                pad_rows_into(&mut level.neighbors, &p.neighbors[l], nk, off, total as u32);
                if l + 1 < n_levels {
                    pad_rows_into(&mut level.pools, &p.pools[l], pk, off, total as u32);
                    level.upsamples.extend(p.upsamples[l].iter().map(|&i| i + next_off));
                }
                off += lengths[b] as u32;
                next_off += next_lengths[b] as u32;
            }
            if l + 1 < n_levels {
                level.pools_k = pk;
            }
            levels.push(level);
        }
        let n0 = levels[0].points.len() as u32;
        let gk = grid_rows.iter().map(Rows::max_count).max().unwrap_or(0).max(1);
        let mut grid_pools = Vec::new();
        let mut off = 0u32;
        for (b, rows) in grid_rows.iter().enumerate() {
            pad_rows_into(&mut grid_pools, rows, gk, off, n0);
            off += levels[0].lengths[b] as u32;
        }
        Self {
            levels,
            features: clouds.iter().flat_map(|c| c.features.iter().copied()).collect(),
            in_features: config.backbone.in_features,
            batch: clouds.len(),
            grid_size: config.grid.size_cells,
            grid_pools,
            grid_pools_k: gk,
        }
    }

    /// Number of level-0 points (all batch elements).
    pub fn num_points(&self) -> usize {
        self.levels.first().map_or(0, |l| l.points.len())
    }

    /// Checks every array against the shapes `config` implies and every index against its
    /// bound; the model calls it before touching a tensor.
    pub fn validate(&self, config: &NetConfig) -> Result<()> {
        let bad =
            |level, field, expected: String, found: String| Err(NetError::BadPyramid { level, field, expected, found });
        let nl = config.backbone.num_levels;
        if self.levels.len() != nl {
            return bad(usize::MAX, "levels", format!("{nl} levels"), self.levels.len().to_string());
        }
        if self.batch == 0 {
            return bad(usize::MAX, "batch", "≥ 1".into(), "0".into());
        }
        for (l, lv) in self.levels.iter().enumerate() {
            let n = lv.points.len();
            if lv.lengths.len() != self.batch || lv.lengths.iter().sum::<usize>() != n {
                return bad(
                    l,
                    "lengths",
                    format!("{} lengths summing to {n}", self.batch),
                    format!("{:?}", lv.lengths),
                );
            }
            if lv.neighbors_k == 0 || lv.neighbors.len() != n * lv.neighbors_k {
                return bad(l, "neighbors", format!("{n} × {}", lv.neighbors_k), lv.neighbors.len().to_string());
            }
            check_indices(l, "neighbors", &lv.neighbors, n)?;
            check_finite("points", lv.points.iter().flatten().copied())?;
            if l + 1 < nl {
                let next = self.levels[l + 1].points.len();
                if lv.pools_k == 0 || lv.pools.len() != next * lv.pools_k {
                    return bad(l, "pools", format!("{next} × {}", lv.pools_k), lv.pools.len().to_string());
                }
                check_indices(l, "pools", &lv.pools, n)?;
                if lv.upsamples.len() != n {
                    return bad(l, "upsamples", n.to_string(), lv.upsamples.len().to_string());
                }
                check_indices(l, "upsamples", &lv.upsamples, next)?;
            }
        }
        let n0 = self.num_points();
        if self.features.len() != n0 * config.backbone.in_features || self.in_features != config.backbone.in_features {
            return bad(
                0,
                "features",
                format!("{n0} × {}", config.backbone.in_features),
                self.features.len().to_string(),
            );
        }
        check_finite("features", self.features.iter().copied())?;
        let cells = self.batch * config.grid.size_cells * config.grid.size_cells;
        if self.grid_size != config.grid.size_cells || self.grid_pools.len() != cells * self.grid_pools_k {
            return bad(
                0,
                "grid_pools",
                format!("{cells} cells × {}", self.grid_pools_k),
                self.grid_pools.len().to_string(),
            );
        }
        check_indices(0, "grid_pools", &self.grid_pools, n0)
    }
}

/// The pyramid of one cloud, with local indices and [`NONE`] for missing neighbours.
struct CloudPyramid {
    points: Vec<Vec<[f32; 3]>>,
    neighbors: Vec<Rows>,
    pools: Vec<Rows>,
    upsamples: Vec<Vec<u32>>,
}

impl CloudPyramid {
    fn build(points0: &[[f32; 3]], config: &NetConfig) -> Self {
        let n_levels = config.backbone.num_levels;
        let mut points = vec![points0.to_vec()];
        for l in 1..n_levels {
            let next = subsample_points(&points[l - 1], config.level_dl_m(l));
            points.push(next);
        }
        // one cell grid per level (cells of the level's radius), used by its neighbours, the
        // pooling from it and the upsampling to the level below
        let grids: Vec<CellGrid> =
            points.iter().enumerate().map(|(l, p)| CellGrid::new(p, config.level_radius_m(l))).collect();
        let mut out = Self { neighbors: Vec::new(), pools: Vec::new(), upsamples: Vec::new(), points: Vec::new() };
        for l in 0..n_levels {
            let r = config.level_radius_m(l);
            let limit = config.backbone.neighbor_limits[l];
            out.neighbors.push(grids[l].radius(&points[l], r, limit));
            if l + 1 < n_levels {
                out.pools.push(grids[l].radius(&points[l + 1], r, limit));
                out.upsamples.push(grids[l + 1].nearest(&points[l]));
            }
        }
        out.points = points;
        out
    }
}

/// Appends the first `k` slots of each row of `rows`, offsetting indices by `offset` and
/// padding with `shadow`.
fn pad_rows_into(out: &mut Vec<u32>, rows: &Rows, k: usize, offset: u32, shadow: u32) {
    for row in rows.idx.chunks(rows.width.max(1)) {
        let used = &row[..k.min(row.len())];
        out.extend(used.iter().map(|&i| if i == NONE { shadow } else { i + offset }));
        out.extend(std::iter::repeat_n(shadow, k - used.len()));
    }
}

fn check_indices(level: usize, field: &'static str, idx: &[u32], n: usize) -> Result<()> {
    match idx.iter().position(|&i| i as usize > n) {
        None => Ok(()),
        Some(at) => Err(NetError::BadPyramid {
            level,
            field,
            expected: format!("indices ≤ {n} (shadow = {n})"),
            found: format!("{} at element {at}", idx[at]),
        }),
    }
}

fn check_finite(field: &'static str, values: impl Iterator<Item = f32>) -> Result<()> {
    let mut values = values;
    match values.position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(NetError::NonFinite { field, index }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Scene;

    #[test]
    fn pyramid_is_consistent_and_stacks_batches() {
        let config = NetConfig::tiny();
        let clouds: Vec<Cloud> = (0..2).map(|b| Scene::random(b, 0.9).cloud(1200, b + 5, &config)).collect();
        let pyr = InputPyramid::build(&clouds, &config).unwrap();
        pyr.validate(&config).unwrap();
        let single = InputPyramid::build(&clouds[1..], &config).unwrap();
        for (l, lv) in pyr.levels.iter().enumerate() {
            let n = lv.points.len();
            let r2 = config.level_radius_m(l).powi(2) * 1.0001;
            for (q, row) in lv.points.iter().zip(lv.neighbors.chunks(lv.neighbors_k)) {
                let mut last = 0.0;
                for &j in row.iter().filter(|&&j| (j as usize) < n) {
                    let p = lv.points[j as usize];
                    let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                    assert!(d2 <= r2 && d2 >= last, "level {l}: not sorted or too far");
                    last = d2;
                }
                assert!(row[0] < n as u32, "a point is its own neighbour");
            }
            // the second cloud's rows are the single-cloud rows shifted by the first cloud's length
            let off = lv.lengths[0] as u32;
            let one = &single.levels[l];
            let tail = &lv.neighbors[lv.lengths[0] * lv.neighbors_k..];
            for (a, b) in tail.chunks(lv.neighbors_k).zip(one.neighbors.chunks(one.neighbors_k)) {
                let a: Vec<u32> = a.iter().filter(|&&i| (i as usize) < n).map(|i| i - off).collect();
                let b: Vec<u32> = b.iter().copied().filter(|&i| (i as usize) < one.points.len()).collect();
                assert_eq!(a, b);
            }
        }
        let mut bad = pyr.clone();
        bad.levels[0].lengths[0] += 1;
        assert!(matches!(bad.validate(&config), Err(NetError::BadPyramid { field: "lengths", .. })));
        let mut nan = clouds[0].clone();
        nan.points[3][1] = f32::NAN;
        assert!(matches!(InputPyramid::build(&[nan], &config), Err(NetError::NonFinite { .. })));
    }
}
