//! The static obstacles of a world instance in the floor plane, with a bucket grid for
//! near-distance queries (actors keep 0.25 m from them, the robot 0.35 m).

use crate::geom2::Footprint;
use foresee_core::SimCategory;
use nalgebra::{Point2, Vector2};

/// One obstacle: its footprint and what it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Floor-plane footprint.
    pub footprint: Footprint,
    /// Category of its solids.
    pub category: SimCategory,
    /// Name of the world item it comes from (for error messages and contacts).
    pub name: String,
    /// Bottom height, metres.
    pub z_min_m: f64,
    /// Top height, metres.
    pub z_max_m: f64,
}

/// The nearest obstacle to a point, within the query radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    /// Index in [`Obstacles::items`].
    pub index: usize,
    /// Signed distance to it, metres (negative inside).
    pub distance_m: f64,
    /// Unit direction pointing away from it.
    pub normal: Vector2<f64>,
}

/// Obstacles with a uniform bucket grid over their bounding boxes.
#[derive(Debug, Clone)]
pub struct Obstacles {
    items: Vec<Obstacle>,
    origin: Point2<f64>,
    cell_m: f64,
    nx: usize,
    ny: usize,
    /// Start of each cell's slice in `indices` (CSR layout, `nx·ny + 1` entries).
    starts: Vec<u32>,
    indices: Vec<u32>,
    /// Radius up to which [`Obstacles::nearest`] is exact.
    reach_m: f64,
}

impl Obstacles {
    /// Indexes `items` over `[min, max]` for queries up to `reach_m` away from an obstacle.
    pub fn new(items: Vec<Obstacle>, min: Point2<f64>, max: Point2<f64>, reach_m: f64) -> Obstacles {
        let cell_m = 1.0;
        let nx = (((max.x - min.x) / cell_m).ceil() as usize).max(1);
        let ny = (((max.y - min.y) / cell_m).ceil() as usize).max(1);
        let mut per_cell: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
        for (i, o) in items.iter().enumerate() {
            let (lo, hi) = o.footprint.aabb();
            let (x0, y0) = clamp_cell(min, cell_m, nx, ny, lo - Vector2::new(reach_m, reach_m));
            let (x1, y1) = clamp_cell(min, cell_m, nx, ny, hi + Vector2::new(reach_m, reach_m));
            for y in y0..=y1 {
                for x in x0..=x1 {
                    per_cell[y * nx + x].push(i as u32);
                }
            }
        }
        let mut starts = Vec::with_capacity(nx * ny + 1);
        let mut indices = Vec::new();
        for c in &per_cell {
            starts.push(indices.len() as u32);
            indices.extend_from_slice(c);
        }
        starts.push(indices.len() as u32);
        Obstacles { items, origin: min, cell_m, nx, ny, starts, indices, reach_m }
    }

    /// All obstacles.
    pub fn items(&self) -> &[Obstacle] {
        &self.items
    }

    /// The radius within which [`Obstacles::nearest`] sees every obstacle.
    pub fn reach_m(&self) -> f64 {
        self.reach_m
    }

    /// The nearest obstacle among those within `reach_m` of `p` (exact below that
    /// distance), or `None` when none is that close.
    pub fn nearest(&self, p: Point2<f64>) -> Option<Nearest> {
        let mut best: Option<Nearest> = None;
        for &i in self.candidates(p) {
            let (d, n) = self.items[i as usize].footprint.signed_distance(p);
            if d <= self.reach_m && best.is_none_or(|b| d < b.distance_m) {
                best = Some(Nearest { index: i as usize, distance_m: d, normal: n });
            }
        }
        best
    }

    /// Exact distance to the nearest obstacle by brute force (tests and validation).
    pub fn nearest_brute(&self, p: Point2<f64>) -> Option<Nearest> {
        let mut best: Option<Nearest> = None;
        for (i, o) in self.items.iter().enumerate() {
            let (d, n) = o.footprint.signed_distance(p);
            if best.is_none_or(|b| d < b.distance_m) {
                best = Some(Nearest { index: i, distance_m: d, normal: n });
            }
        }
        best
    }

    /// Moves `p` out so that it keeps `margin_m` (≤ reach) from every obstacle, by up to
    /// four successive projections; `None` when that fails (a gap narrower than twice
    /// the margin), so the caller can keep its previous, valid position.
    pub fn project_out(&self, p: Point2<f64>, margin_m: f64) -> Option<Point2<f64>> {
        let mut q = p;
        for _ in 0..4 {
            let mut moved = false;
            for &i in self.candidates(q) {
                let (d, n) = self.items[i as usize].footprint.signed_distance(q);
                if d < margin_m {
                    q += n * (margin_m - d + 1e-9);
                    moved = true;
                }
            }
            if !moved {
                return Some(q);
            }
        }
        self.is_clear(q, margin_m - 1e-6).then_some(q)
    }

    /// True when `p` is at least `margin_m` (≤ reach) from every obstacle.
    pub fn is_clear(&self, p: Point2<f64>, margin_m: f64) -> bool {
        self.candidates(p).iter().all(|&i| self.items[i as usize].footprint.signed_distance(p).0 >= margin_m)
    }

    fn candidates(&self, p: Point2<f64>) -> &[u32] {
        let fx = (p.x - self.origin.x) / self.cell_m;
        let fy = (p.y - self.origin.y) / self.cell_m;
        if !(fx >= 0.0 && fy >= 0.0 && (fx as usize) < self.nx && (fy as usize) < self.ny) {
            return &[];
        }
        let c = fy as usize * self.nx + fx as usize;
        &self.indices[self.starts[c] as usize..self.starts[c + 1] as usize]
    }
}

fn clamp_cell(origin: Point2<f64>, cell_m: f64, nx: usize, ny: usize, p: Point2<f64>) -> (usize, usize) {
    let x = ((p.x - origin.x) / cell_m).floor().clamp(0.0, (nx - 1) as f64) as usize;
    let y = ((p.y - origin.y) / cell_m).floor().clamp(0.0, (ny - 1) as f64) as usize;
    (x, y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bucket_query_matches_brute_force_near_obstacles() {
        let items = (0..20)
            .map(|i| Obstacle {
                footprint: Footprint::Disc { center: Point2::new(i as f64 * 0.9, (i % 3) as f64), radius: 0.3 },
                category: SimCategory::Wall,
                name: format!("d{i}"),
                z_min_m: 0.0,
                z_max_m: 1.0,
            })
            .collect();
        let obs = Obstacles::new(items, Point2::new(-2.0, -2.0), Point2::new(20.0, 5.0), 0.5);
        for k in 0..400 {
            let p = Point2::new(-1.0 + (k % 40) as f64 * 0.5, -1.0 + (k / 40) as f64 * 0.4);
            let b = obs.nearest_brute(p);
            match (obs.nearest(p), b) {
                (Some(a), Some(b)) => assert!((a.distance_m - b.distance_m).abs() < 1e-12),
                (None, Some(b)) => assert!(b.distance_m > 0.5),
                _ => unreachable!(),
            }
        }
    }
}
