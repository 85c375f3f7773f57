//! Point obstacles at local maxima of the dynamic risk, used by the planner to seed
//! homotopy classes (paper §V-A last paragraph; reference network-annotation-sim.md §6.7:
//! maximum/minimum filter 5×5 on layer 15, peak − trough > 0.1).

use serde::{Deserialize, Serialize};

use crate::RiskMap;

/// Parameters of the peak extraction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PeakConfig {
    /// Prediction time of the layer searched, seconds after the stamp. Default 1.5
    /// (the original uses layer 15 at dt = 0.1 s).
    pub time_s: f64,
    /// Side of the square max/min filter window, cells (odd). Default 5 (original).
    pub window: usize,
    /// Minimal peak − trough inside the window. Default 0.1 (original).
    pub min_prominence: f32,
}

impl Default for PeakConfig {
    fn default() -> Self {
        PeakConfig { time_s: 1.5, window: 5, min_prominence: 0.1 }
    }
}

/// World positions of the local maxima of the dynamic layer nearest to `config.time_s`,
/// in raster order (deterministic). On a plateau only the first cell in raster order is kept.
pub fn risk_peaks(map: &RiskMap, config: &PeakConfig) -> Vec<[f64; 2]> {
    let depth = map.dynamic_layers();
    if depth == 0 {
        return Vec::new();
    }
    let k = ((config.time_s - map.dyn_t0_s) / map.dt_s).round().clamp(0.0, (depth - 1) as f64) as usize;
    let grid = map.layer(1 + k);
    let half = (config.window / 2) as i64;
    let (h, w) = (map.h as i64, map.w as i64);
    let mut peaks = Vec::new();
    for r in 0..h {
        for c in 0..w {
            let v = grid[(r * w + c) as usize];
            if v <= 0.0 {
                continue;
            }
            if is_peak(grid, (h, w), (r, c), half, config.min_prominence) {
                peaks.push(map.cell_center(r as usize, c as usize));
            }
        }
    }
    peaks
}

/// `(r, c)` is the maximum of its window (strictly above the cells before it in raster order)
/// and exceeds the window's minimum by `min_prominence`.
fn is_peak(grid: &[f32], (h, w): (i64, i64), (r, c): (i64, i64), half: i64, min_prominence: f32) -> bool {
    let v = grid[(r * w + c) as usize];
    let mut min = v;
    for rr in (r - half).max(0)..=(r + half).min(h - 1) {
        for cc in (c - half).max(0)..=(c + half).min(w - 1) {
            let u = grid[(rr * w + cc) as usize];
            let before = (rr, cc) < (r, c);
            if u > v || (before && u == v) {
                return false;
            }
            min = min.min(u);
        }
    }
    v - min > min_prominence
}
