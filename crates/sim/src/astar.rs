//! A* on an 8-connected grid for the robot's tour: cells closer than the robot radius to
//! an obstacle are blocked, cells within `clearance + 0.4 m` beyond it cost more, so
//! the path keeps off furniture where there is room.

use crate::grid::Grid;
use crate::obstacles::Obstacles;
use nalgebra::Point2;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// A planning grid: per-cell traversal cost (1 in the open, up to 4 near obstacles,
/// infinite where the robot does not fit).
#[derive(Debug, Clone)]
pub struct PlanGrid {
    cost: Grid<f64>,
}

impl PlanGrid {
    /// The grid over `[lo, hi]` for a disc robot of `radius_m` wanting `clearance_m` more.
    pub fn new(
        obstacles: &Obstacles,
        lo: Point2<f64>,
        hi: Point2<f64>,
        res_m: f64,
        radius_m: f64,
        clearance_m: f64,
    ) -> PlanGrid {
        let occ = Grid::occupancy(lo, hi, res_m, obstacles, radius_m, f64::INFINITY);
        let dist = occ.distance_transform();
        let soft = clearance_m + 0.4;
        let data = occ
            .data
            .iter()
            .zip(&dist.data)
            .map(|(&o, &d)| if o { f64::INFINITY } else { 1.0 + 3.0 * ((soft - d) / soft).max(0.0) })
            .collect();
        PlanGrid { cost: Grid { data, ..Grid::like(&occ, 0.0) } }
    }

    /// The cost grid.
    pub fn cost(&self) -> &Grid<f64> {
        &self.cost
    }

    /// Cell-centre path from `a` to `b` (both ends replaced by the exact points), or
    /// `None` when no free path exists. The end cells count as free even when blocked
    /// by discretisation (their points were validated against the exact footprints).
    pub fn plan(&self, a: Point2<f64>, b: Point2<f64>) -> Option<Vec<Point2<f64>>> {
        let g = &self.cost;
        let (s, t) = (g.cell_of(a)?, g.cell_of(b)?);
        let (s, t) = (g.idx(s.0, s.1), g.idx(t.0, t.1));
        let res = g.res_m;
        let h = |k: usize| {
            let (dx, dy) =
                (((k % g.nx) as f64 - (t % g.nx) as f64).abs(), ((k / g.nx) as f64 - (t / g.nx) as f64).abs());
            res * (dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy))
        };
        let mut dist = vec![f64::INFINITY; g.data.len()];
        let mut parent = vec![usize::MAX; g.data.len()];
        let mut heap = BinaryHeap::new();
        dist[s] = 0.0;
        heap.push(Reverse((h(s).to_bits(), s)));
        while let Some(Reverse((_, k))) = heap.pop() {
            if k == t {
                break;
            }
            let (i, j) = ((k % g.nx) as isize, (k / g.nx) as isize);
            for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)] {
                let (x, y) = (i + di, j + dj);
                if x < 0 || y < 0 || x >= g.nx as isize || y >= g.ny as isize {
                    continue;
                }
                let n = y as usize * g.nx + x as usize;
                let c = if n == t { g.data[n].min(4.0) } else { g.data[n] };
                let step = if di != 0 && dj != 0 { std::f64::consts::SQRT_2 } else { 1.0 };
                let nd = dist[k] + step * res * c;
                if nd < dist[n] {
                    dist[n] = nd;
                    parent[n] = k;
                    heap.push(Reverse(((nd + h(n)).to_bits(), n)));
                }
            }
        }
        if !dist[t].is_finite() {
            return None;
        }
        let mut cells = vec![t];
        while let Some(&k) = cells.last() {
            if k == s {
                break;
            }
            cells.push(parent[k]);
        }
        cells.reverse();
        let mut path: Vec<Point2<f64>> = cells.iter().map(|&k| g.center(k % g.nx, k / g.nx)).collect();
        path[0] = a;
        if let Some(last) = path.last_mut() {
            *last = b;
        }
        Some(path)
    }
}
