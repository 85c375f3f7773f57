//! Flow fields to discrete goals (reference §9.1.1, `flowfield.cpp`): an obstacle-aware
//! cost per cell, a value function V (weighted distance to the goal) and the field −∇V
//! from Farid–Simoncelli derivative filters, sampled bilinearly.

use crate::grid::Grid;
use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Parameters of the costmap and flow fields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlowConfig {
    /// Cell size, m. Default 0.1 (reference §9.1.1).
    pub resolution_m: f64,
    /// Margin added around the building bounds, m. Default 1.0 (reference §9.1.1).
    pub bounds_margin_m: f64,
    /// Inflation of obstacles into the costmap, m. Default 0.2 (reference §9.1.1).
    pub inflation_m: f64,
    /// Obstacles whose bottom is below this height are rasterised (and inflated); those
    /// entirely above it do not block walking, m. Default 1.5 (reference §9.1.1).
    pub obstacle_below_m: f64,
    /// `flow_obstacle_range`: distance scale of the extra cost near obstacles, m.
    /// Default 0.8 (reference §9.1.1).
    pub obstacle_range_m: f64,
    /// `flow_obstacle_strength`: relative extra cost at an obstacle. Default 0.25.
    pub obstacle_strength: f64,
}

impl Default for FlowConfig {
    fn default() -> Self {
        FlowConfig {
            resolution_m: 0.1,
            bounds_margin_m: 1.0,
            inflation_m: 0.2,
            obstacle_below_m: 1.5,
            obstacle_range_m: 0.8,
            obstacle_strength: 0.25,
        }
    }
}

/// Farid–Simoncelli 5-tap prefilter (reference §9.1.1).
pub const FARID_K: [f64; 5] = [0.0303, 0.2497, 0.4399, 0.2497, 0.0303];
/// Farid–Simoncelli 5-tap derivative; correlating a ramp of slope 1 gives ≈ −1.
pub const FARID_D: [f64; 5] = [0.1046, 0.2923, 0.0, -0.2923, -0.1046];

/// The per-cell traversal cost in metres: `res·(1 + strength·exp(−d²/(0.25·range²)))`
/// with `d` the distance to the nearest occupied cell in metres, infinite on occupied
/// cells. The reference writes `d²·res²` because its `d` is in cells; both mean the same
/// physical Gaussian of half-width 0.5·range = 0.4 m, so V is a path length in metres
/// (1 to 1.25 m per metre walked).
pub fn cost_map(occupied: &Grid<bool>, dist_m: &Grid<f64>, cfg: &FlowConfig) -> Grid<f64> {
    let s2 = 0.25 * cfg.obstacle_range_m * cfg.obstacle_range_m;
    let data = occupied
        .data
        .iter()
        .zip(&dist_m.data)
        .map(
            |(&occ, &d)| {
                if occ { f64::INFINITY } else { occupied.res_m * (1.0 + cfg.obstacle_strength * (-d * d / s2).exp()) }
            },
        )
        .collect();
    Grid { data, ..Grid::like(occupied, 0.0) }
}

/// Value function by Dijkstra from `goal` over 8-neighbours: entering a cell costs its
/// cost (×√2 diagonally). The reference grows regions from a FIFO queue, which only
/// converges to the shortest path after re-visits; a binary-heap Dijkstra settles each
/// cell once, exactly. Unreached and occupied cells stay infinite.
pub fn value_function(cost: &Grid<f64>, goal: (usize, usize)) -> Grid<f64> {
    let mut v = Grid::like(cost, f64::INFINITY);
    let g = cost.idx(goal.0, goal.1);
    if !cost.data[g].is_finite() {
        return v;
    }
    let mut heap = BinaryHeap::new();
    v.data[g] = 0.0;
    heap.push(Reverse((0u64, g)));
    let (nx, ny) = (cost.nx as isize, cost.ny as isize);
    const NB: [(isize, isize, f64); 8] = [
        (1, 0, 1.0),
        (-1, 0, 1.0),
        (0, 1, 1.0),
        (0, -1, 1.0),
        (1, 1, std::f64::consts::SQRT_2),
        (1, -1, std::f64::consts::SQRT_2),
        (-1, 1, std::f64::consts::SQRT_2),
        (-1, -1, std::f64::consts::SQRT_2),
    ];
    while let Some(Reverse((bits, k))) = heap.pop() {
        let vk = f64::from_bits(bits);
        if vk > v.data[k] {
            continue;
        }
        let (i, j) = ((k % cost.nx) as isize, (k / cost.nx) as isize);
        for &(di, dj, w) in &NB {
            let (a, b) = (i + di, j + dj);
            if a < 0 || b < 0 || a >= nx || b >= ny {
                continue;
            }
            let n = (b * nx + a) as usize;
            let nv = vk + w * cost.data[n];
            if nv < v.data[n] {
                v.data[n] = nv;
                // Non-negative f64 bit patterns order like the values.
                heap.push(Reverse((nv.to_bits(), n)));
            }
        }
    }
    v
}

/// One goal's flow field.
#[derive(Debug, Clone)]
pub struct FlowField {
    /// The goal, world metres.
    pub goal: Point2<f64>,
    /// V, metres of weighted path to the goal; infinite where unreachable.
    pub value: Grid<f64>,
    /// V with non-finite cells next to finite ones filled slightly uphill, for filtering
    /// and interpolation across obstacle borders.
    filled: Grid<f64>,
    /// −∂V/∂x and −∂V/∂y, per metre (≈ unit length in the open).
    flow_x: Vec<f64>,
    flow_y: Vec<f64>,
}

impl FlowField {
    /// The flow field to `goal` over `cost`; `None` when the goal is outside the grid.
    pub fn new(cost: &Grid<f64>, goal: Point2<f64>) -> Option<FlowField> {
        let cell = cost.cell_of(goal)?;
        let value = value_function(cost, cell);
        let filled = fill_uphill(&value);
        let (flow_x, flow_y) = farid_gradient(&filled);
        Some(FlowField { goal, value, filled, flow_x, flow_y })
    }

    /// V at `p` by bilinear interpolation; where a corner is not finite, the smallest
    /// finite corner; infinite when `p` is not reachable.
    pub fn value_at(&self, p: Point2<f64>) -> f64 {
        let g = &self.filled;
        let Some((i0, j0, fx, fy)) = bilinear_cell(g, p) else { return f64::INFINITY };
        let c = [
            g.data[g.idx(i0, j0)],
            g.data[g.idx(i0 + 1, j0)],
            g.data[g.idx(i0, j0 + 1)],
            g.data[g.idx(i0 + 1, j0 + 1)],
        ];
        if c.iter().all(|v| v.is_finite()) {
            (c[0] * (1.0 - fx) + c[1] * fx) * (1.0 - fy) + (c[2] * (1.0 - fx) + c[3] * fx) * fy
        } else {
            c.iter().copied().fold(f64::INFINITY, f64::min)
        }
    }

    /// The flow −∇V at `p` (per metre), bilinear; zero outside the grid.
    pub fn flow_at(&self, p: Point2<f64>) -> Vector2<f64> {
        let g = &self.filled;
        let Some((i0, j0, fx, fy)) = bilinear_cell(g, p) else { return Vector2::zeros() };
        let k = [g.idx(i0, j0), g.idx(i0 + 1, j0), g.idx(i0, j0 + 1), g.idx(i0 + 1, j0 + 1)];
        let w = [(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy];
        let mut f = Vector2::zeros();
        for (k, w) in k.iter().zip(w) {
            f += Vector2::new(self.flow_x[*k], self.flow_y[*k]) * w;
        }
        f
    }
}

/// Lower-left cell centre of the bilinear stencil around `p` and the fractions.
fn bilinear_cell(g: &Grid<f64>, p: Point2<f64>) -> Option<(usize, usize, f64, f64)> {
    let fx = (p.x - g.origin.x) / g.res_m - 0.5;
    let fy = (p.y - g.origin.y) / g.res_m - 0.5;
    let (x0, y0) = (fx.floor(), fy.floor());
    if !(x0 >= 0.0 && y0 >= 0.0 && (x0 as usize) + 1 < g.nx && (y0 as usize) + 1 < g.ny) {
        return None;
    }
    Some((x0 as usize, y0 as usize, fx - x0, fy - y0))
}

/// Non-finite cells within two cells of finite ones take the largest finite value of
/// their 5×5 neighbourhood plus two cells of path, so filtering across an obstacle
/// border yields a gradient pointing away from the obstacle instead of NaN.
fn fill_uphill(v: &Grid<f64>) -> Grid<f64> {
    let mut out = v.clone();
    for j in 0..v.ny {
        for i in 0..v.nx {
            if v.data[v.idx(i, j)].is_finite() {
                continue;
            }
            let mut m = f64::NEG_INFINITY;
            for b in j.saturating_sub(2)..(j + 3).min(v.ny) {
                for a in i.saturating_sub(2)..(i + 3).min(v.nx) {
                    let x = v.data[v.idx(a, b)];
                    if x.is_finite() && x > m {
                        m = x;
                    }
                }
            }
            if m.is_finite() {
                let k = v.idx(i, j);
                out.data[k] = m + 2.0 * v.res_m;
            }
        }
    }
    out
}

/// −∇V per metre by separable Farid–Simoncelli filters: derivative along one axis,
/// prefilter along the other, edges clamped; zero where a tap is not finite.
fn farid_gradient(v: &Grid<f64>) -> (Vec<f64>, Vec<f64>) {
    let (nx, ny) = (v.nx, v.ny);
    let n = v.data.len();
    // Pass 1 along x: derivative (for ∂x) and prefilter (for ∂y).
    let mut dx = vec![0.0; n];
    let mut kx = vec![0.0; n];
    for j in 0..ny {
        let row = &v.data[j * nx..(j + 1) * nx];
        for i in 0..nx {
            let (mut d, mut k) = (0.0, 0.0);
            for t in 0..5 {
                let x = row[(i + t).saturating_sub(2).min(nx - 1)];
                d += FARID_D[t] * x;
                k += FARID_K[t] * x;
            }
            dx[j * nx + i] = d;
            kx[j * nx + i] = k;
        }
    }
    // Pass 2 along y.
    let mut fx = vec![0.0; n];
    let mut fy = vec![0.0; n];
    for j in 0..ny {
        for i in 0..nx {
            let (mut gx, mut gy) = (0.0, 0.0);
            for t in 0..5 {
                let k = (j + t).saturating_sub(2).min(ny - 1) * nx + i;
                gx += FARID_K[t] * dx[k];
                gy += FARID_D[t] * kx[k];
            }
            if gx.is_finite() && gy.is_finite() {
                fx[j * nx + i] = gx / v.res_m;
                fy[j * nx + i] = gy / v.res_m;
            }
        }
    }
    (fx, fy)
}
