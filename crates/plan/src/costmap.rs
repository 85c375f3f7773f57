//! A 2D costmap of permanent obstacle points, inflated by the robot radius with an exact
//! Euclidean distance transform (Felzenszwalb & Huttenlocher's separable lower envelope).

use crate::PlanError;

/// Obstacle distances on a regular grid. Row along +y, column along +x; cell `(r, c)`
/// has its centre at `origin + (index + 0.5) * resolution`.
#[derive(Clone, Debug, PartialEq)]
pub struct Costmap {
    /// World x, y of the corner of cell (0, 0), metres.
    pub origin_xy: [f64; 2],
    /// Cell size, metres.
    pub resolution_m: f64,
    /// Rows.
    pub h: usize,
    /// Columns.
    pub w: usize,
    /// Cells whose centre is at most this far from an obstacle cell are in collision
    /// (the robot radius), metres.
    pub inflation_m: f64,
    dist_m: Vec<f32>,
}

impl Costmap {
    /// A costmap over `[min_xy, max_xy]` from obstacle points (world frame); points outside
    /// the bounds are ignored.
    pub fn from_points(
        points: &[[f64; 2]],
        resolution_m: f64,
        min_xy: [f64; 2],
        max_xy: [f64; 2],
        inflation_m: f64,
    ) -> Result<Self, PlanError> {
        let finite =
            [resolution_m, inflation_m, min_xy[0], min_xy[1], max_xy[0], max_xy[1]].iter().all(|v| v.is_finite());
        if !finite || resolution_m <= 0.0 || inflation_m < 0.0 || max_xy[0] <= min_xy[0] || max_xy[1] <= min_xy[1] {
            return Err(PlanError::InvalidInput { what: "costmap bounds, resolution or inflation".into() });
        }
        let w = ((max_xy[0] - min_xy[0]) / resolution_m).ceil() as usize;
        let h = ((max_xy[1] - min_xy[1]) / resolution_m).ceil() as usize;
        let mut map = Costmap { origin_xy: min_xy, resolution_m, h, w, inflation_m, dist_m: Vec::new() };
        let mut f = vec![f64::INFINITY; h * w];
        for p in points {
            if let Some((r, c)) = map.cell_of(p[0], p[1]) {
                f[r * w + c] = 0.0;
            }
        }
        squared_edt(&mut f, h, w);
        map.dist_m = f.iter().map(|d2| (d2.sqrt() * resolution_m) as f32).collect();
        Ok(map)
    }

    /// The cell containing world (x, y), or `None` outside.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let u = (x - self.origin_xy[0]) / self.resolution_m;
        let v = (y - self.origin_xy[1]) / self.resolution_m;
        (u >= 0.0 && v >= 0.0 && u < self.w as f64 && v < self.h as f64).then_some((v as usize, u as usize))
    }

    /// World (x, y) of the centre of cell `(r, c)`.
    pub fn cell_center(&self, r: usize, c: usize) -> [f64; 2] {
        [
            self.origin_xy[0] + (c as f64 + 0.5) * self.resolution_m,
            self.origin_xy[1] + (r as f64 + 0.5) * self.resolution_m,
        ]
    }

    /// Distance from cell `(r, c)` to the nearest obstacle cell, metres (infinite without obstacles).
    pub fn distance_m(&self, r: usize, c: usize) -> f64 {
        f64::from(self.dist_m[r * self.w + c])
    }

    /// The cell is outside the inflated obstacles.
    pub fn is_free(&self, r: usize, c: usize) -> bool {
        self.distance_m(r, c) > self.inflation_m
    }

    /// World (x, y) is inside the map and free.
    pub fn is_free_at(&self, x: f64, y: f64) -> bool {
        self.cell_of(x, y).is_some_and(|(r, c)| self.is_free(r, c))
    }
}

/// In place: `f` (0 at obstacles, ∞ elsewhere) becomes the squared distance in cells to the
/// nearest obstacle, by a 1D transform along columns then rows.
fn squared_edt(f: &mut [f64], h: usize, w: usize) {
    let mut line = vec![0.0; h.max(w)];
    let mut out = vec![0.0; h.max(w)];
    for c in 0..w {
        for r in 0..h {
            line[r] = f[r * w + c];
        }
        edt_1d(&line[..h], &mut out[..h]);
        for r in 0..h {
            f[r * w + c] = out[r];
        }
    }
    for r in 0..h {
        line[..w].copy_from_slice(&f[r * w..(r + 1) * w]);
        edt_1d(&line[..w], &mut out[..w]);
        f[r * w..(r + 1) * w].copy_from_slice(&out[..w]);
    }
}

// Index arithmetic over parabola vertices reads better with explicit indices.
#[allow(clippy::needless_range_loop)]
/// 1D squared distance transform: `d[q] = min_p (q - p)² + f[p]` (lower envelope of parabolas).
fn edt_1d(f: &[f64], d: &mut [f64]) {
    let n = f.len();
    let mut v = vec![0usize; n];
    let mut z = vec![0.0f64; n + 1];
    let Some(first) = f.iter().position(|x| x.is_finite()) else {
        d.fill(f64::INFINITY);
        return;
    };
    let mut k = 0;
    v[0] = first;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    let inter =
        |q: usize, p: usize| ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
    for q in first + 1..n {
        if !f[q].is_finite() {
            continue;
        }
        let mut s = inter(q, v[k]);
        while s <= z[k] {
            k -= 1;
            s = inter(q, v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let dx = q as f64 - v[k] as f64;
        *dq = dx * dx + f[v[k]];
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn distance_transform_matches_brute_force() {
        let pts = [[0.31, 0.12], [1.77, 1.41], [0.95, 1.9], [1.2, 0.3]];
        let map = Costmap::from_points(&pts, 0.1, [0.0, 0.0], [2.0, 2.1], 0.35).unwrap();
        let cells: Vec<(usize, usize)> = pts.iter().map(|p| map.cell_of(p[0], p[1]).unwrap()).collect();
        for r in 0..map.h {
            for c in 0..map.w {
                let brute = cells
                    .iter()
                    .map(|&(rr, cc)| ((r as f64 - rr as f64).powi(2) + (c as f64 - cc as f64).powi(2)).sqrt() * 0.1)
                    .fold(f64::INFINITY, f64::min);
                assert!((map.distance_m(r, c) - brute).abs() < 1e-5, "({r},{c})");
            }
        }
    }
}
