//! The SOGM grid: 95 × 95 cells of 12 cm centred on the sensor (ref §3.3).
//!
//! **Centring (ref §11.1).** The original builds the cell centres with
//! `arange(−R/√2, R/√2, 0.12)`, R = 8 m, which gives 95 ticks from −5.65685 to +5.62315 m: the
//! sensor sits at index ≈ 47.14, 1.7 cm off the centre of cell 47, and the grid reaches 3.4 cm
//! further on the negative side. We keep the 95 cells and the 12 cm size but centre them
//! exactly: cell i has its centre at `(i − (L−1)/2)·dl`, so the sensor is at the centre of cell
//! (47, 47) and the grid is symmetric, which makes rotations/mirrors of the augmentation map
//! the grid onto itself and keeps the risk map unbiased. The shift is 0.14 cell, well below the
//! 0.3 m noise margin of the annotation (ref §5.1); the ground-truth rasteriser must use this
//! same [`Grid2d`] (its [`Grid2d::cell_centre`]) so targets and predictions stay aligned.
//!
//! Axes follow the original: image axis 0 (rows) is y, axis 1 (columns) is x, both increasing
//! with the index.

use crate::config::GridConfig;
use crate::neighbors::{NONE, Rows};

/// Geometry of the 2D grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid2d {
    /// Cells per side.
    pub size: usize,
    /// Cell size, metres.
    pub cell_m: f32,
    /// Most points pooled into one cell.
    pub max_pools: usize,
}

impl Grid2d {
    /// The grid of a [`GridConfig`].
    pub fn from_config(c: &GridConfig) -> Self {
        Self { size: c.size_cells, cell_m: c.cell_m, max_pools: c.max_pools }
    }

    /// Centre of cell (`row`, `col`) as (x, y) metres in the sensor-centred frame.
    pub fn cell_centre(&self, row: usize, col: usize) -> [f32; 2] {
        let h = (self.size as f32 - 1.0) / 2.0;
        [(col as f32 - h) * self.cell_m, (row as f32 - h) * self.cell_m]
    }

    /// Pooling radius: the cell's circumcircle, dl/√2 = 0.0849 m (ref §3.3).
    pub fn pool_radius_m(&self) -> f32 {
        self.cell_m * std::f32::consts::FRAC_1_SQRT_2
    }

    /// For every cell (row-major), the indices of the points whose (x, y) lie within
    /// [`Self::pool_radius_m`] of the cell centre (z ignored, ref §3.3), closest first, at most
    /// `max_pools`. Ties in distance keep the lower point index first. The rows are as wide as
    /// the fullest cell (at least one slot), padded with [`NONE`].
    ///
    /// Two passes over the points (count, then fill one flat candidate array), so nothing is
    /// allocated per cell.
    pub fn pool_rows(&self, points: &[[f32; 3]]) -> Rows {
        let cells = self.size * self.size;
        let mut start = vec![0u32; cells + 1];
        self.for_each_pool(points, |cell, _, _| start[cell + 1] += 1);
        for c in 0..cells {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut cand = vec![(0.0f32, 0u32); start[cells] as usize];
        self.for_each_pool(points, |cell, d2, i| {
            cand[fill[cell] as usize] = (d2, i);
            fill[cell] += 1;
        });
        let counts: Vec<u32> = start.windows(2).map(|w| (w[1] - w[0]).min(self.max_pools as u32)).collect();
        let width = counts.iter().copied().max().unwrap_or(0).max(1) as usize;
        let mut idx = vec![NONE; cells * width];
        for (c, w) in start.windows(2).enumerate() {
            let seg = &mut cand[w[0] as usize..w[1] as usize];
            // the points come in index order, so a stable sort on distance keeps ties by index
            seg.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (slot, &(_, i)) in idx[c * width..].iter_mut().zip(seg.iter().take(counts[c] as usize)) {
                *slot = i;
            }
        }
        Rows { width, idx, counts }
    }

    /// Calls `f(cell, squared distance, point index)` for every point and every cell whose
    /// pooling circle holds it, points in index order.
    fn for_each_pool(&self, points: &[[f32; 3]], mut f: impl FnMut(usize, f32, u32)) {
        let n = self.size as i64;
        let r2 = self.pool_radius_m().powi(2);
        let h = (self.size as f32 - 1.0) / 2.0;
        for (i, p) in points.iter().enumerate() {
            let (cu, cv) = ((p[0] / self.cell_m + h).round() as i64, (p[1] / self.cell_m + h).round() as i64);
            for row in cv.saturating_sub(1).max(0)..=cv.saturating_add(1).min(n - 1) {
                for col in cu.saturating_sub(1).max(0)..=cu.saturating_add(1).min(n - 1) {
                    let c = self.cell_centre(row as usize, col as usize);
                    let d2 = (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2);
                    if d2 <= r2 {
                        f((row * n + col) as usize, d2, i as u32);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centred_95_grid() {
        let g = Grid2d { size: 95, cell_m: 0.12, max_pools: 20 };
        assert_eq!(g.cell_centre(47, 47), [0.0, 0.0]);
        let first = g.cell_centre(0, 0);
        assert!((first[0] + 47.0 * 0.12).abs() < 1e-5 && (first[1] + 5.64).abs() < 1e-5);
        assert!((g.cell_centre(94, 94)[0] - 5.64).abs() < 1e-5);
        assert!((g.pool_radius_m() - 0.084_852_8).abs() < 1e-6);
    }

    #[test]
    fn pooling_matches_brute_force() {
        let g = Grid2d { size: 9, cell_m: 0.12, max_pools: 3 };
        let pts: Vec<[f32; 3]> = (0..200)
            .map(|i| {
                let t = i as f32 * 0.618;
                [((t * 7.3).sin()) * 0.55, ((t * 3.1).cos()) * 0.55, t % 1.0]
            })
            .collect();
        let rows = g.pool_rows(&pts);
        assert_eq!(rows.width, rows.max_count().max(1));
        for row in 0..9 {
            for col in 0..9 {
                let c = g.cell_centre(row, col);
                let mut want: Vec<(f32, u32)> = pts
                    .iter()
                    .enumerate()
                    .map(|(i, p)| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2), i as u32))
                    .filter(|(d, _)| *d <= g.pool_radius_m().powi(2))
                    .collect();
                want.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                let want: Vec<u32> = want.into_iter().take(3).map(|x| x.1).collect();
                assert_eq!(rows.row(row * 9 + col), &want[..], "cell {row},{col}");
                assert!(rows.idx[(row * 9 + col) * rows.width..][want.len()..rows.width].iter().all(|&i| i == NONE));
            }
        }
    }
}
