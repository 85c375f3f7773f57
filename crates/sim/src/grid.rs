//! Regular 2D grids over the floor plane: the occupancy costmap the flow fields and the
//! tour planner work on, and its Euclidean distance transform.

use crate::obstacles::Obstacles;
use nalgebra::Point2;

/// A row-major grid of `T` with square cells; cell `(i, j)` covers
/// `[origin + i·res, origin + (i+1)·res) × [...]` and has its centre half a cell further.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid<T> {
    /// World position of the corner of cell (0, 0).
    pub origin: Point2<f64>,
    /// Cell size, metres.
    pub res_m: f64,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Values, `data[j·nx + i]`.
    pub data: Vec<T>,
}

impl<T: Clone> Grid<T> {
    /// A grid covering `[min, max]` filled with `value`.
    pub fn covering(min: Point2<f64>, max: Point2<f64>, res_m: f64, value: T) -> Grid<T> {
        let nx = (((max.x - min.x) / res_m).ceil() as usize).max(1);
        let ny = (((max.y - min.y) / res_m).ceil() as usize).max(1);
        Grid { origin: min, res_m, nx, ny, data: vec![value; nx * ny] }
    }

    /// A grid of the same geometry filled with `value`.
    pub fn like<U: Clone>(other: &Grid<U>, value: T) -> Grid<T> {
        Grid {
            origin: other.origin,
            res_m: other.res_m,
            nx: other.nx,
            ny: other.ny,
            data: vec![value; other.nx * other.ny],
        }
    }
}

impl<T> Grid<T> {
    /// Flat index of cell `(i, j)`.
    #[inline]
    pub fn idx(&self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }

    /// Centre of cell `(i, j)`.
    #[inline]
    pub fn center(&self, i: usize, j: usize) -> Point2<f64> {
        Point2::new(self.origin.x + (i as f64 + 0.5) * self.res_m, self.origin.y + (j as f64 + 0.5) * self.res_m)
    }

    /// The cell containing `p`, if inside the grid.
    #[inline]
    pub fn cell_of(&self, p: Point2<f64>) -> Option<(usize, usize)> {
        let fx = (p.x - self.origin.x) / self.res_m;
        let fy = (p.y - self.origin.y) / self.res_m;
        if fx >= 0.0 && fy >= 0.0 && (fx as usize) < self.nx && (fy as usize) < self.ny {
            Some((fx as usize, fy as usize))
        } else {
            None
        }
    }
}

impl Grid<bool> {
    /// Marks as occupied (`true`) every cell whose centre lies within `inflation_m` of an
    /// obstacle that reaches below `below_z_m` (objects entirely above that height do not
    /// block walking), plus the grid's outer ring of cells so nothing leaks out.
    pub fn occupancy(
        min: Point2<f64>,
        max: Point2<f64>,
        res_m: f64,
        obstacles: &Obstacles,
        inflation_m: f64,
        below_z_m: f64,
    ) -> Grid<bool> {
        let mut g = Grid::covering(min, max, res_m, false);
        for o in obstacles.items().iter().filter(|o| o.z_min_m < below_z_m) {
            let (lo, hi) = o.footprint.aabb();
            let (i0, j0) = g.clamped_cell(Point2::new(lo.x - inflation_m, lo.y - inflation_m));
            let (i1, j1) = g.clamped_cell(Point2::new(hi.x + inflation_m, hi.y + inflation_m));
            for j in j0..=j1 {
                for i in i0..=i1 {
                    if o.footprint.signed_distance(g.center(i, j)).0 <= inflation_m {
                        let k = g.idx(i, j);
                        g.data[k] = true;
                    }
                }
            }
        }
        let (nx, ny) = (g.nx, g.ny);
        for i in 0..nx {
            g.data[i] = true;
            g.data[(ny - 1) * nx + i] = true;
        }
        for j in 0..ny {
            g.data[j * nx] = true;
            g.data[j * nx + nx - 1] = true;
        }
        g
    }

    fn clamped_cell(&self, p: Point2<f64>) -> (usize, usize) {
        let i = ((p.x - self.origin.x) / self.res_m).floor().clamp(0.0, (self.nx - 1) as f64) as usize;
        let j = ((p.y - self.origin.y) / self.res_m).floor().clamp(0.0, (self.ny - 1) as f64) as usize;
        (i, j)
    }

    /// Exact Euclidean distance (metres, between cell centres) from each cell to the
    /// nearest occupied cell; 0 on occupied cells (Felzenszwalb–Huttenlocher transform).
    pub fn distance_transform(&self) -> Grid<f64> {
        let big = 1e20;
        let mut sq: Vec<f64> = self.data.iter().map(|&o| if o { 0.0 } else { big }).collect();
        let (nx, ny) = (self.nx, self.ny);
        let mut line = vec![0.0; nx.max(ny)];
        let mut out = vec![0.0; nx.max(ny)];
        for j in 0..ny {
            line[..nx].copy_from_slice(&sq[j * nx..(j + 1) * nx]);
            edt_1d(&line[..nx], &mut out[..nx]);
            sq[j * nx..(j + 1) * nx].copy_from_slice(&out[..nx]);
        }
        for i in 0..nx {
            for j in 0..ny {
                line[j] = sq[j * nx + i];
            }
            edt_1d(&line[..ny], &mut out[..ny]);
            for j in 0..ny {
                sq[j * nx + i] = out[j];
            }
        }
        let r = self.res_m;
        Grid { origin: self.origin, res_m: r, nx, ny, data: sq.into_iter().map(|s| s.sqrt() * r).collect() }
    }

    /// Labels 4-connected free components; occupied cells get `u32::MAX`.
    pub fn components(&self) -> Grid<u32> {
        let mut lab = Grid::like(self, u32::MAX);
        let mut next = 0;
        let mut stack = Vec::new();
        for start in 0..self.data.len() {
            if self.data[start] || lab.data[start] != u32::MAX {
                continue;
            }
            lab.data[start] = next;
            stack.push(start);
            while let Some(k) = stack.pop() {
                let (i, j) = (k % self.nx, k / self.nx);
                let mut visit = |n: usize| {
                    if !self.data[n] && lab.data[n] == u32::MAX {
                        lab.data[n] = next;
                        stack.push(n);
                    }
                };
                if i > 0 {
                    visit(k - 1);
                }
                if i + 1 < self.nx {
                    visit(k + 1);
                }
                if j > 0 {
                    visit(k - self.nx);
                }
                if j + 1 < self.ny {
                    visit(k + self.nx);
                }
            }
            next += 1;
        }
        lab
    }
}

/// 1D squared distance transform of a sampled function (lower envelope of parabolas).
fn edt_1d(f: &[f64], d: &mut [f64]) {
    let n = f.len();
    let mut v = vec![0usize; n];
    let mut z = vec![0.0f64; n + 1];
    let mut k = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        loop {
            let p = v[k];
            let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= z[k] && k > 0 {
                k -= 1;
            } else {
                k += 1;
                v[k] = q;
                z[k] = s;
                z[k + 1] = f64::INFINITY;
                break;
            }
        }
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate().take(n) {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        *dq = (q as f64 - p as f64).powi(2) + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_transform_matches_brute_force() {
        let mut g = Grid::covering(Point2::origin(), Point2::new(3.0, 2.0), 0.1, false);
        for &(i, j) in &[(3usize, 4usize), (20, 15), (29, 0)] {
            let k = g.idx(i, j);
            g.data[k] = true;
        }
        let d = g.distance_transform();
        for j in 0..g.ny {
            for i in 0..g.nx {
                let b = [(3.0, 4.0), (20.0, 15.0), (29.0, 0.0)]
                    .iter()
                    .map(|&(a, c): &(f64, f64)| ((i as f64 - a).powi(2) + (j as f64 - c).powi(2)).sqrt() * 0.1)
                    .fold(f64::INFINITY, f64::min);
                assert!((d.data[g.idx(i, j)] - b).abs() < 1e-9);
            }
        }
    }
}
