//! The map index: map points sorted by 2D tile, then by voxel column, then by height.
//!
//! Two queries follow the frame, not the map (paper §III-B: "only projecting map points that
//! are in the slice area"):
//! - hit lookup: the map points of the voxels within ±k voxels of a frame point (reference §2
//!   step 2, the 3×3×3 adjacency), answered by direct indexing of the tile and its column
//!   table plus a binary search on the column's heights;
//! - tile walk: the tiles a 2D segment crosses, both end tiles included (the reference's
//!   `get_ray_keys` misses them, pitfall §7.6).

use crate::RayError;

/// Largest dense tile grid accepted (cells along x times cells along y).
const MAX_TILE_CELLS: usize = 1 << 22;
/// Marks an empty tile cell.
pub(crate) const NO_TILE: u32 = u32::MAX;

/// Map points in tile order with their lookup tables. Internal index = position in this order.
#[derive(Debug, Clone)]
pub(crate) struct MapIndex {
    /// Voxel size, metres.
    pub dl: f32,
    /// Tile side in voxels.
    pub tile_voxels: i32,
    /// Positions (map frame), internal order.
    pub pos: Vec<[f32; 3]>,
    /// Unit normals (or zero), internal order.
    pub nrm: Vec<[f32; 3]>,
    /// Voxel z key, internal order (sorted within each column).
    vz: Vec<i32>,
    /// Caller's index of each internal point.
    pub orig: Vec<u32>,
    /// Tile coordinates of grid cell (0, 0).
    tile_x0: i32,
    tile_y0: i32,
    /// Dense grid size in tiles.
    tiles_w: usize,
    tiles_h: usize,
    /// Grid cell → tile id, or [`NO_TILE`].
    tile_of_cell: Vec<u32>,
    /// Per tile: `tile_voxels² + 1` absolute offsets of its columns into the internal arrays.
    col_offsets: Vec<u32>,
}

impl MapIndex {
    /// Sorts the map into tiles. `pos` and `nrm` are already validated (same length, finite,
    /// non-empty, under `u32::MAX` points).
    pub fn build(pos: &[[f32; 3]], nrm: &[[f32; 3]], dl: f32, tile_voxels: u32) -> Result<MapIndex, RayError> {
        let t = tile_voxels as i32;
        let key = |p: &[f32; 3]| -> [i32; 3] { [0, 1, 2].map(|a| (p[a] / dl).floor() as i32) };
        let keys: Vec<[i32; 3]> = pos.iter().map(key).collect();
        let (mut tx0, mut ty0, mut tx1, mut ty1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
        for k in &keys {
            let (tx, ty) = (k[0].div_euclid(t), k[1].div_euclid(t));
            tx0 = tx0.min(tx);
            ty0 = ty0.min(ty);
            tx1 = tx1.max(tx);
            ty1 = ty1.max(ty);
        }
        let tiles_w = (i64::from(tx1) - i64::from(tx0) + 1) as usize;
        let tiles_h = (i64::from(ty1) - i64::from(ty0) + 1) as usize;
        if tiles_w.saturating_mul(tiles_h) > MAX_TILE_CELLS {
            return Err(RayError::MapTooLarge { tiles_x: tiles_w, tiles_y: tiles_h, limit: MAX_TILE_CELLS });
        }
        // Sort key: (grid cell, local column, vz, caller index) — deterministic, voxels contiguous.
        let cell_col = |k: &[i32; 3]| -> (usize, usize) {
            let (tx, ty) = ((k[0].div_euclid(t) - tx0) as usize, (k[1].div_euclid(t) - ty0) as usize);
            let col = (k[1].rem_euclid(t) * t + k[0].rem_euclid(t)) as usize;
            (ty * tiles_w + tx, col)
        };
        let mut order: Vec<u32> = (0..pos.len() as u32).collect();
        order.sort_unstable_by_key(|&i| {
            let k = &keys[i as usize];
            let (cell, col) = cell_col(k);
            (cell, col, k[2], i)
        });
        let cols = (t * t) as usize;
        let mut tile_of_cell = vec![NO_TILE; tiles_w * tiles_h];
        let mut col_offsets: Vec<u32> = Vec::new();
        let mut counts = vec![0u32; cols];
        let mut start = 0usize;
        while start < order.len() {
            let (cell, _) = cell_col(&keys[order[start] as usize]);
            let mut end = start;
            counts.iter_mut().for_each(|c| *c = 0);
            while end < order.len() {
                let (c2, col) = cell_col(&keys[order[end] as usize]);
                if c2 != cell {
                    break;
                }
                counts[col] += 1;
                end += 1;
            }
            tile_of_cell[cell] = (col_offsets.len() / (cols + 1)) as u32;
            let mut off = start as u32;
            for &c in &counts {
                col_offsets.push(off);
                off += c;
            }
            col_offsets.push(off);
            start = end;
        }
        let pick = |v: &[[f32; 3]]| order.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
        Ok(MapIndex {
            dl,
            tile_voxels: t,
            pos: pick(pos),
            nrm: pick(nrm),
            vz: order.iter().map(|&i| keys[i as usize][2]).collect(),
            orig: order,
            tile_x0: tx0,
            tile_y0: ty0,
            tiles_w,
            tiles_h,
            tile_of_cell,
            col_offsets,
        })
    }

    /// Number of map points.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Number of non-empty tiles.
    pub fn n_tiles(&self) -> usize {
        self.col_offsets.len() / ((self.tile_voxels * self.tile_voxels) as usize + 1)
    }

    /// Internal index range of tile `tile`.
    #[inline]
    pub fn tile_range(&self, tile: u32) -> std::ops::Range<usize> {
        let stride = (self.tile_voxels * self.tile_voxels) as usize + 1;
        let base = tile as usize * stride;
        self.col_offsets[base] as usize..self.col_offsets[base + stride - 1] as usize
    }

    /// The voxel key of a position.
    #[inline]
    pub fn voxel_of(&self, p: [f32; 3]) -> [i32; 3] {
        [0, 1, 2].map(|a| (p[a] / self.dl).floor() as i32)
    }

    /// Calls `f` with every internal index in the voxels within Chebyshev distance `k` of `v`.
    #[inline]
    pub fn for_each_near_voxel(&self, v: [i32; 3], k: i32, mut f: impl FnMut(usize)) {
        let t = self.tile_voxels;
        let stride = (t * t) as usize + 1;
        for dy in -k..=k {
            let vy = v[1].saturating_add(dy);
            let ty = vy.div_euclid(t) - self.tile_y0;
            if ty < 0 || ty as usize >= self.tiles_h {
                continue;
            }
            for dx in -k..=k {
                let vx = v[0].saturating_add(dx);
                let tx = vx.div_euclid(t) - self.tile_x0;
                if tx < 0 || tx as usize >= self.tiles_w {
                    continue;
                }
                let tile = self.tile_of_cell[ty as usize * self.tiles_w + tx as usize];
                if tile == NO_TILE {
                    continue;
                }
                let col = (vy.rem_euclid(t) * t + vx.rem_euclid(t)) as usize;
                let base = tile as usize * stride + col;
                let (a, b) = (self.col_offsets[base] as usize, self.col_offsets[base + 1] as usize);
                let zs = &self.vz[a..b];
                let lo = zs.partition_point(|&z| z < v[2].saturating_sub(k));
                for (j, &z) in zs.iter().enumerate().skip(lo) {
                    if z > v[2].saturating_add(k) {
                        break;
                    }
                    f(a + j);
                }
            }
        }
    }

    /// Calls `f` with the id of every non-empty tile the segment `a → b` (map xy, metres)
    /// crosses, both end tiles included (2D DDA, Amanatides & Woo). Tiles may repeat.
    pub fn walk_segment(&self, a: [f32; 2], b: [f32; 2], mut f: impl FnMut(u32)) {
        let side = self.dl * self.tile_voxels as f32;
        let to_grid = |p: [f32; 2]| [p[0] / side - self.tile_x0 as f32, p[1] / side - self.tile_y0 as f32];
        let (ga, gb) = (to_grid(a), to_grid(b));
        let mut cell = [ga[0].floor() as i64, ga[1].floor() as i64];
        let end = [gb[0].floor() as i64, gb[1].floor() as i64];
        let d = [gb[0] - ga[0], gb[1] - ga[1]];
        let step = [d[0].signum() as i64, d[1].signum() as i64];
        let inv = |x: f32| if x != 0.0 { 1.0 / x.abs() } else { f32::INFINITY };
        let t_delta = [inv(d[0]), inv(d[1])];
        let first = |g: f32, c: i64, s: i64, td: f32| {
            if s > 0 { ((c + 1) as f32 - g) * td } else { (g - c as f32) * td }
        };
        let mut t_max = [first(ga[0], cell[0], step[0], t_delta[0]), first(ga[1], cell[1], step[1], t_delta[1])];
        let budget = (end[0] - cell[0]).abs() + (end[1] - cell[1]).abs() + 2;
        for _ in 0..budget {
            if cell[0] >= 0 && cell[1] >= 0 && (cell[0] as usize) < self.tiles_w && (cell[1] as usize) < self.tiles_h {
                let tile = self.tile_of_cell[cell[1] as usize * self.tiles_w + cell[0] as usize];
                if tile != NO_TILE {
                    f(tile);
                }
            }
            if cell == end {
                break;
            }
            if t_max[0] < t_max[1] {
                cell[0] += step[0];
                t_max[0] += t_delta[0];
            } else {
                cell[1] += step[1];
                t_max[1] += t_delta[1];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn grid_map() -> Vec<[f32; 3]> {
        let mut v = Vec::new();
        for i in -40..40 {
            for j in -30..30 {
                v.push([i as f32 * 0.05 + 0.01, j as f32 * 0.05 + 0.01, ((i * j) % 7) as f32 * 0.03]);
            }
        }
        v
    }

    #[test]
    fn near_voxel_lookup_matches_brute_force() {
        let pos = grid_map();
        let nrm = vec![[0.0, 0.0, 1.0]; pos.len()];
        let idx = MapIndex::build(&pos, &nrm, 0.03, 8).unwrap();
        for q in [[0.0f32, 0.0, 0.0], [1.2, -0.7, 0.09], [-1.99, 1.45, 0.15], [5.0, 5.0, 0.0]] {
            let v = idx.voxel_of(q);
            let mut got: Vec<u32> = Vec::new();
            idx.for_each_near_voxel(v, 1, |j| got.push(idx.orig[j]));
            got.sort_unstable();
            let mut want: Vec<u32> = (0..pos.len() as u32)
                .filter(|&i| {
                    let w = idx.voxel_of(pos[i as usize]);
                    (0..3).all(|a| (w[a] - v[a]).abs() <= 1)
                })
                .collect();
            want.sort_unstable();
            assert_eq!(got, want, "query {q:?}");
        }
    }

    #[test]
    fn segment_walk_includes_end_tiles() {
        let pos = grid_map();
        let nrm = vec![[0.0, 0.0, 1.0]; pos.len()];
        let idx = MapIndex::build(&pos, &nrm, 0.03, 8).unwrap(); // tiles of 0.24 m
        let side = 0.24f32;
        let mut tiles = Vec::new();
        idx.walk_segment([0.01, 0.01], [0.02, 0.02], |t| tiles.push(t));
        assert_eq!(tiles.len(), 1, "a short segment inside one tile still yields it");
        tiles.clear();
        idx.walk_segment([-1.5, -1.0], [1.5, 1.2], |t| tiles.push(t));
        tiles.sort_unstable();
        tiles.dedup();
        // Every tile holding a point of the segment, sampled densely, must be walked.
        for k in 0..=1000 {
            let s = k as f32 / 1000.0;
            let p = [-1.5 + 3.0 * s, -1.0 + 2.2 * s];
            let v = [(p[0] / side).floor() as i32 * 8, (p[1] / side).floor() as i32 * 8, 0];
            let tx = v[0].div_euclid(8) - idx.tile_x0;
            let ty = v[1].div_euclid(8) - idx.tile_y0;
            let tile = idx.tile_of_cell[ty as usize * idx.tiles_w + tx as usize];
            assert!(tiles.binary_search(&tile).is_ok(), "sample {p:?} tile {tile} missed");
        }
        let total: usize = (0..idx.n_tiles() as u32).map(|t| idx.tile_range(t).len()).sum();
        assert_eq!(total, pos.len());
    }
}
