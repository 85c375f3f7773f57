//! SOGM ground truth of one training example from the 2D+t points of the surrounding frames
//! (ref §5.2, `get_input_2D`): time windows, per-cell counts, permanent/movable averaged over
//! time, dynamic clipped, soft targets in {0} ∪ (0.5, 1].

use serde::{Deserialize, Serialize};

use crate::grid2d::Grid2d;

/// One 2D+t SOGM point in the example's (centred, augmented) frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SogmPoint {
    /// Position (x, y), metres, sensor-centred.
    pub xy: [f32; 2],
    /// Time relative to the example's frame stamp, seconds.
    pub t_s: f32,
    /// Label: 2 permanent, 3 movable, 4 dynamic (others are ignored).
    pub label: u8,
}

/// How the label tensor is built (ref §5.2). `Default` = reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SogmGtConfig {
    /// Half-width of the first time window around each step, seconds (ref §5.2.5: |t − τ| <
    /// 0.05). Default 0.05.
    pub window_s: f32,
    /// Window widenings when a window holds no point: the window becomes k·`window_s` for k =
    /// 2 … this (ref §5.2.5: "extension up to 5"). Default 5.
    pub max_window_factor: u32,
    /// Dynamic counts are clipped at this and divided by it (ref §5.2.6). Default 10.
    pub dynamic_clip: f32,
    /// Values above this become 0.5·(v + 1) (ref §5.2.6, §11.6). Default 0.01.
    pub soft_threshold: f32,
}

impl Default for SogmGtConfig {
    fn default() -> Self {
        Self { window_s: 0.05, max_window_factor: 5, dynamic_clip: 10.0, soft_threshold: 0.01 }
    }
}

/// The label time stamps: `n_past` past steps (−n_past·dt … −dt), t = 0, then `steps` future
/// steps dt … steps·dt (ref §5.2.4: −0.2, −0.1, 0, 0.1 … 4.0).
pub fn label_times(n_past: usize, steps: usize, dt_s: f32) -> Vec<f32> {
    (0..n_past + 1 + steps).map(|i| (i as f32 - n_past as f32) * dt_s).collect()
}

/// Builds the label tensor `[times.len(), 3, H, W]` (row-major, channels permanent, movable,
/// dynamic) from `points` (ref §5.2.5–6):
///
/// 1. for each τ, the points with |t − τ| < w, w = `window_s`, widened to 2w, 3w … up to
///    `max_window_factor`·w while the window is empty;
/// 2. each point counts in every cell whose centre is within the pooling radius dl/√2 (label
///    2 → channel 0, 3 → 1, 4 → 2);
/// 3. channels 0 and 1: the mean over all steps, the same image at every step; channel 2:
///    min(count, clip)/clip;
/// 4. a channel whose maximum exceeds 1 is divided by (max + 1e-9);
/// 5. v > `soft_threshold` becomes 0.5·(v + 1).
pub fn sogm_ground_truth(points: &[SogmPoint], times: &[f32], grid: &Grid2d, cfg: &SogmGtConfig) -> Vec<f32> {
    let n = grid.size;
    let plane = n * n;
    let nt = times.len();
    let mut counts = vec![0.0f32; nt * 3 * plane];
    let cells: Vec<Vec<usize>> = points.iter().map(|p| cells_of(grid, p.xy)).collect();
    for (k, &tau) in times.iter().enumerate() {
        for factor in 1..=cfg.max_window_factor.max(1) {
            let w = cfg.window_s * factor as f32;
            let mut any = false;
            for (p, cs) in points.iter().zip(&cells) {
                if (p.t_s - tau).abs() >= w || !(2..=4).contains(&p.label) {
                    continue;
                }
                any = true;
                let ch = usize::from(p.label - 2);
                for &c in cs {
                    counts[(k * 3 + ch) * plane + c] += 1.0;
                }
            }
            if any {
                break;
            }
        }
    }
    let mut out = counts;
    for ch in 0..2 {
        let mut mean = vec![0.0f32; plane];
        for k in 0..nt {
            for (m, v) in mean.iter_mut().zip(&out[(k * 3 + ch) * plane..(k * 3 + ch + 1) * plane]) {
                *m += v;
            }
        }
        mean.iter_mut().for_each(|m| *m /= nt.max(1) as f32);
        for k in 0..nt {
            out[(k * 3 + ch) * plane..(k * 3 + ch + 1) * plane].copy_from_slice(&mean);
        }
    }
    for k in 0..nt {
        for v in &mut out[(k * 3 + 2) * plane..(k * 3 + 3) * plane] {
            *v = v.min(cfg.dynamic_clip) / cfg.dynamic_clip;
        }
    }
    for ch in 0..3 {
        let max = (0..nt)
            .flat_map(|k| out[(k * 3 + ch) * plane..(k * 3 + ch + 1) * plane].iter())
            .fold(0.0f32, |a, &b| a.max(b));
        if max > 1.0 {
            for k in 0..nt {
                out[(k * 3 + ch) * plane..(k * 3 + ch + 1) * plane].iter_mut().for_each(|v| *v /= max + 1e-9);
            }
        }
    }
    for v in &mut out {
        if *v > cfg.soft_threshold {
            *v = 0.5 * (*v + 1.0);
        }
    }
    out
}

/// Row-major indices of the cells whose centre lies within the pooling radius of `xy`.
fn cells_of(grid: &Grid2d, xy: [f32; 2]) -> Vec<usize> {
    let n = grid.size as i64;
    let h = (grid.size as f32 - 1.0) / 2.0;
    let r2 = grid.pool_radius_m().powi(2);
    let (cu, cv) = ((xy[0] / grid.cell_m + h).round() as i64, (xy[1] / grid.cell_m + h).round() as i64);
    let mut out = Vec::new();
    for row in cv - 1..=cv + 1 {
        for col in cu - 1..=cu + 1 {
            if row < 0 || col < 0 || row >= n || col >= n {
                continue;
            }
            let c = grid.cell_centre(row as usize, col as usize);
            if (xy[0] - c[0]).powi(2) + (xy[1] - c[1]).powi(2) <= r2 {
                out.push(row as usize * grid.size + col as usize);
            }
        }
    }
    out
}
