//! The spatiotemporal risk map and its bilinear sampling (paper Fig. 9).

use foresee_core::Stamp;

/// A spatiotemporal risk map on the SOGM's grid.
///
/// Layout `data[(layer * h + row) * w + col]`: layer 0 is the static risk, layer `1 + k`
/// the dynamic risk at `dyn_t0_s + k * dt_s` seconds after `stamp`. Cell centres are at
/// `origin + (index + 0.5) * cell_m`.
#[derive(Clone, Debug, PartialEq)]
pub struct RiskMap {
    /// Stamp of the lidar frame the prediction was made from.
    pub stamp: Stamp,
    /// Rows (y).
    pub h: usize,
    /// Columns (x).
    pub w: usize,
    /// Cell size, metres.
    pub cell_m: f64,
    /// World x, y of the corner of cell (0, 0), metres.
    pub origin_xy: [f64; 2],
    /// Time between dynamic layers, seconds.
    pub dt_s: f64,
    /// Time of the first dynamic layer (layer 1) after `stamp`, seconds.
    pub dyn_t0_s: f64,
    /// Risk values in [0, 1].
    pub data: Vec<f32>,
}

/// A risk value and its spatial gradient (per metre).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RiskSample {
    /// Interpolated risk.
    pub value: f64,
    /// ∂risk/∂x, ∂risk/∂y (the exact slopes of the bilinear patch).
    pub grad_xy: [f64; 2],
}

/// How a time is mapped onto the dynamic layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeLookup {
    /// Linear interpolation between the two layers around the time, with the layers at
    /// their true times `dyn_t0_s + k·dt_s`. Before the first layer the first layer is used;
    /// past the last layer the dynamic risk is 0 (paper §V-A: "if a pose time is too far in
    /// the future, it ignores the dynamic risk").
    #[default]
    Interpolate,
    /// The original TEB edge (reference slam-ray-teb.md §4.3, §7.7): the nearest layer
    /// `round(t/dt)` of the original storage (where storage layer `l ≥ 1` held SOGM layer
    /// `l`, i.e. the prediction for `(l+1)·dt`: an off-by-one of one layer), used only when
    /// `0.9 < t/dt < depth`.
    OriginalNearest,
}

impl RiskMap {
    /// The risk map on `sogm`'s grid and times with these values (clamped to [0, 1]).
    pub fn on_grid_of(sogm: &foresee_sogm::Sogm, mut data: Vec<f32>) -> RiskMap {
        for v in &mut data {
            *v = v.clamp(0.0, 1.0);
        }
        RiskMap {
            stamp: sogm.stamp,
            h: sogm.h,
            w: sogm.w,
            cell_m: sogm.cell_m,
            origin_xy: sogm.origin_xy,
            dt_s: sogm.dt_s,
            dyn_t0_s: sogm.t0_s,
            data,
        }
    }

    /// Number of dynamic layers.
    pub fn dynamic_layers(&self) -> usize {
        (self.data.len() / (self.h * self.w)).saturating_sub(1)
    }

    /// Values of one layer (0 = static).
    pub fn layer(&self, layer: usize) -> &[f32] {
        let n = self.h * self.w;
        &self.data[layer * n..(layer + 1) * n]
    }

    /// The static risk layer.
    pub fn static_layer(&self) -> &[f32] {
        self.layer(0)
    }

    /// Time (after the stamp) of dynamic layer `k` (0-based, i.e. map layer `k + 1`).
    pub fn dynamic_time_s(&self, k: usize) -> f64 {
        self.dyn_t0_s + k as f64 * self.dt_s
    }

    /// World (x, y) of the centre of cell `(row, col)`.
    pub fn cell_center(&self, row: usize, col: usize) -> [f64; 2] {
        [self.origin_xy[0] + (col as f64 + 0.5) * self.cell_m, self.origin_xy[1] + (row as f64 + 0.5) * self.cell_m]
    }

    /// Bilinear sample of map layer `layer` at world (x, y). Zero (with zero gradient) outside
    /// the square spanned by the outermost cell centres, as in the original edge.
    pub fn sample_layer(&self, layer: usize, x: f64, y: f64) -> RiskSample {
        let u = (x - self.origin_xy[0]) / self.cell_m - 0.5;
        let v = (y - self.origin_xy[1]) / self.cell_m - 0.5;
        if !(u >= 0.0 && v >= 0.0 && u < (self.w - 1) as f64 && v < (self.h - 1) as f64) {
            return RiskSample::default();
        }
        let (c, r) = (u.floor() as usize, v.floor() as usize);
        let (tx, ty) = (u - c as f64, v - r as f64);
        let grid = self.layer(layer);
        let at = |rr: usize, cc: usize| f64::from(grid[rr * self.w + cc]);
        let (v00, v01, v10, v11) = (at(r, c), at(r, c + 1), at(r + 1, c), at(r + 1, c + 1));
        let bottom = v00 + (v01 - v00) * tx;
        let top = v10 + (v11 - v10) * tx;
        let value = bottom + (top - bottom) * ty;
        let dx = ((v01 - v00) * (1.0 - ty) + (v11 - v10) * ty) / self.cell_m;
        let dy = (top - bottom) / self.cell_m;
        RiskSample { value, grad_xy: [dx, dy] }
    }

    /// Static risk at world (x, y).
    pub fn sample_static(&self, x: f64, y: f64) -> RiskSample {
        self.sample_layer(0, x, y)
    }

    /// Dynamic risk at world (x, y) and `t_s` seconds after the map's stamp.
    pub fn sample_dynamic(&self, x: f64, y: f64, t_s: f64, lookup: TimeLookup) -> RiskSample {
        let depth = self.dynamic_layers();
        if depth == 0 || !t_s.is_finite() {
            return RiskSample::default();
        }
        match lookup {
            TimeLookup::Interpolate => {
                let u = ((t_s - self.dyn_t0_s) / self.dt_s).max(0.0);
                if u > (depth - 1) as f64 {
                    return RiskSample::default();
                }
                let k = (u.floor() as usize).min(depth - 1);
                let a = u - k as f64;
                let s0 = self.sample_layer(1 + k, x, y);
                if a == 0.0 || k + 1 >= depth {
                    return s0;
                }
                let s1 = self.sample_layer(2 + k, x, y);
                let mix = |p: f64, q: f64| p + (q - p) * a;
                RiskSample {
                    value: mix(s0.value, s1.value),
                    grad_xy: [mix(s0.grad_xy[0], s1.grad_xy[0]), mix(s0.grad_xy[1], s1.grad_xy[1])],
                }
            }
            TimeLookup::OriginalNearest => {
                let layer = t_s / self.dt_s;
                let l = layer.round() as usize;
                if !(layer > 0.9 && layer < depth as f64) || l >= depth {
                    return RiskSample::default();
                }
                self.sample_layer(1 + l, x, y)
            }
        }
    }
}
