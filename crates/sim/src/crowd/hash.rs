//! Uniform-grid spatial hash of actor positions for the actor–actor neighbour query,
//! with the brute-force search as a reference.

use nalgebra::Point2;

/// How neighbours are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NeighbourSearch {
    /// Bucket grid with cells of the query radius (3×3 cells per query).
    #[default]
    Grid,
    /// Every pair (O(n²); the baseline of `crowd_bench`).
    BruteForce,
}

/// Actor indices bucketed by cell (CSR layout, rebuilt every step).
#[derive(Debug, Clone, Default)]
pub struct SpatialHash {
    origin: Point2<f64>,
    cell_m: f64,
    nx: usize,
    ny: usize,
    starts: Vec<u32>,
    items: Vec<u32>,
    cell_of: Vec<u32>,
}

impl SpatialHash {
    /// A hash over `[min, max]` with cells of `cell_m` (positions outside are clamped in).
    pub fn new(min: Point2<f64>, max: Point2<f64>, cell_m: f64) -> SpatialHash {
        let nx = (((max.x - min.x) / cell_m).ceil() as usize).max(1);
        let ny = (((max.y - min.y) / cell_m).ceil() as usize).max(1);
        SpatialHash { origin: min, cell_m, nx, ny, starts: vec![0; nx * ny + 1], ..Default::default() }
    }

    fn cell(&self, p: Point2<f64>) -> (usize, usize) {
        let x = ((p.x - self.origin.x) / self.cell_m).floor().clamp(0.0, (self.nx - 1) as f64) as usize;
        let y = ((p.y - self.origin.y) / self.cell_m).floor().clamp(0.0, (self.ny - 1) as f64) as usize;
        (x, y)
    }

    /// Re-buckets `positions` (counting sort; stable, so indices ascend within a cell).
    pub fn rebuild(&mut self, positions: impl ExactSizeIterator<Item = Point2<f64>>) {
        self.cell_of.clear();
        self.starts.iter_mut().for_each(|s| *s = 0);
        for p in positions {
            let (x, y) = self.cell(p);
            let c = (y * self.nx + x) as u32;
            self.cell_of.push(c);
            self.starts[c as usize + 1] += 1;
        }
        for k in 1..self.starts.len() {
            self.starts[k] += self.starts[k - 1];
        }
        self.items.resize(self.cell_of.len(), 0);
        let mut fill = self.starts.clone();
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.items[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
    }

    /// Appends to `out` the indices in the 3×3 cells around `p` (a superset of those
    /// within one cell size), sorted ascending so that sums over them are in the same
    /// order as the brute-force search.
    pub fn candidates(&self, p: Point2<f64>, out: &mut Vec<u32>) {
        out.clear();
        let (cx, cy) = self.cell(p);
        for y in cy.saturating_sub(1)..(cy + 2).min(self.ny) {
            let row = y * self.nx;
            let (a, b) = (cx.saturating_sub(1), (cx + 1).min(self.nx - 1));
            let (s, e) = (self.starts[row + a] as usize, self.starts[row + b + 1] as usize);
            out.extend_from_slice(&self.items[s..e]);
        }
        out.sort_unstable();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candidates_contain_all_neighbours() {
        let pts: Vec<Point2<f64>> =
            (0..300).map(|i| Point2::new((i * 37 % 101) as f64 * 0.2, (i * 53 % 89) as f64 * 0.25)).collect();
        let mut h = SpatialHash::new(Point2::new(0.0, 0.0), Point2::new(21.0, 23.0), 3.0);
        h.rebuild(pts.iter().copied());
        let mut out = Vec::new();
        for p in &pts {
            h.candidates(*p, &mut out);
            let near: Vec<u32> = (0..pts.len() as u32).filter(|&j| (pts[j as usize] - p).norm() < 3.0).collect();
            let got: Vec<u32> = out.iter().copied().filter(|&j| (pts[j as usize] - p).norm() < 3.0).collect();
            assert_eq!(near, got);
        }
    }
}
