//! Direct implementation of paper eqs. 3–7 (and of the original variant), written as
//! direct dense convolutions (every output cell sums its whole window, every layer its whole
//! time window), without sparsity or factorisation tricks. Slow: for tests and
//! the `srm_bench` baseline only.

use crate::diffuse::kernel_weight;
use crate::{RiskMap, SrmConfig, SrmVariant, TimePadding};
use foresee_sogm::{Sogm, SogmClass};

/// The risk map of `sogm` by direct summation (same layout as [`crate::compute_srm`]).
pub fn compute_srm_naive(sogm: &Sogm, cfg: &SrmConfig) -> RiskMap {
    let n = sogm.h * sogm.w;
    let mut data = vec![0.0f32; (1 + sogm.t_steps) * n];
    let hyst = |p: f32| hysteresis(p, cfg);
    let original = cfg.variant == SrmVariant::Original;
    // Static channels: max(permanent, movable) of layer 0.
    let s: Vec<f32> = (0..n)
        .map(|i| {
            let (a, b) = (sogm.layer(0, SogmClass::Permanent)[i], sogm.layer(0, SogmClass::Movable)[i]);
            if original { hyst(a).max(hyst(b)) } else { f32::from(u8::from(a.max(b) > cfg.risk_threshold)) }
        })
        .collect();
    let conv_s = |x: &[f32]| spatial(x, sogm, cfg.static_range_m, cfg.power);
    let eps = if original { cfg.epsilon } else { 0.0 };
    let s_norm: Vec<f32> = s.iter().zip(conv_s(&s)).map(|(&v, d)| if v > 0.0 { v / (d + eps) } else { 0.0 }).collect();
    let scale = if original { cfg.output_scale } else { 1.0 };
    for (o, v) in data[..n].iter_mut().zip(conv_s(&s_norm)) {
        *o = root(v, cfg.power) * scale;
    }
    // Dynamic channel.
    let d: Vec<Vec<f32>> = (0..sogm.t_steps)
        .map(|t| sogm.layer(t, SogmClass::Dynamic).iter().map(|&p| if original { hyst(p) } else { p }).collect())
        .collect();
    let r1: Vec<Vec<f32>> =
        d.iter().map(|l| l.iter().map(|&p| f32::from(u8::from(p > cfg.risk_threshold))).collect()).collect();
    let conv_st = |x: &[Vec<f32>]| {
        let spat: Vec<Vec<f32>> = x.iter().map(|l| spatial(l, sogm, cfg.dynamic_range_m, cfg.power)).collect();
        temporal(&spat, sogm, cfg)
    };
    let r3 = conv_st(&r1);
    let ratio: Vec<Vec<f32>> = r1
        .iter()
        .zip(&r3)
        .map(|(a, b)| a.iter().zip(b).map(|(&m, &r)| if m > 0.0 { m / (r + eps) } else { 0.0 }).collect())
        .collect();
    let r4 = conv_st(&ratio);
    let low = original.then(|| low_risk(&d, sogm, cfg));
    for t in 0..sogm.t_steps {
        for i in 0..n {
            let mut v = root(r4[t][i], cfg.power);
            if let Some(low) = &low {
                v = v.max(low[t][i]) * cfg.output_scale;
            }
            data[(1 + t) * n + i] = v;
        }
    }
    RiskMap::on_grid_of(sogm, data)
}

/// Eq. 4 as a direct dense convolution: `out_i = Σ_j C(i, j)^p x_j`, j over the square window
/// outside which `C` is exactly 0, weights tabulated once. No sparsity, no trimming.
pub fn spatial(x: &[f32], sogm: &Sogm, range_m: f64, power: f32) -> Vec<f32> {
    let (h, w) = (sogm.h as i64, sogm.w as i64);
    let k = (range_m / sogm.cell_m).ceil() as i64;
    let side = 2 * k + 1;
    let table: Vec<f64> = (0..side * side)
        .map(|i| {
            let (dr, dc) = ((i / side - k) as f64, (i % side - k) as f64);
            f64::from(kernel_weight((dr * dr + dc * dc).sqrt() * sogm.cell_m / range_m, power))
        })
        .collect();
    let mut out = vec![0.0f32; x.len()];
    for r in 0..h {
        for c in 0..w {
            let mut sum = 0.0f64;
            for rr in (r - k).max(0)..=(r + k).min(h - 1) {
                for cc in (c - k).max(0)..=(c + k).min(w - 1) {
                    let wgt = table[((rr - r + k) * side + (cc - c + k)) as usize];
                    sum += wgt * f64::from(x[(rr * w + cc) as usize]);
                }
            }
            out[(r * w + c) as usize] = sum as f32;
        }
    }
    out
}

/// Eq. 5 literally: `out_k = Σ_l C_t(k, l)^p x_l` (identity without time diffusion).
fn temporal(x: &[Vec<f32>], sogm: &Sogm, cfg: &SrmConfig) -> Vec<Vec<f32>> {
    if !cfg.time_diffusion {
        return x.to_vec();
    }
    let t_steps = x.len() as i64;
    let reach = (cfg.time_range_s / sogm.dt_s).ceil() as i64 + 1;
    (0..t_steps)
        .map(|k| {
            let mut out = vec![0.0f32; x[0].len()];
            for l in k - reach..=k + reach {
                let src = match cfg.time_padding {
                    TimePadding::Zero if !(0..t_steps).contains(&l) => continue,
                    _ => l.clamp(0, t_steps - 1) as usize,
                };
                let c = kernel_weight((k - l).abs() as f64 * sogm.dt_s / cfg.time_range_s, cfg.power);
                for (o, &v) in out.iter_mut().zip(&x[src]) {
                    *o += c * v;
                }
            }
            out
        })
        .collect()
}

/// The original's low-risk dynamic term.
fn low_risk(d: &[Vec<f32>], sogm: &Sogm, cfg: &SrmConfig) -> Vec<Vec<f32>> {
    let mut low: Vec<Vec<f32>> = d
        .iter()
        .map(|l| spatial(l, sogm, cfg.dynamic_range_m, cfg.power).into_iter().map(|v| root(v, cfg.power)).collect())
        .collect();
    let max = low.iter().flatten().fold(0.0f32, |m, &v| m.max(v));
    let scale = cfg.low_risk_max / (max + cfg.epsilon);
    low.iter_mut().flatten().for_each(|v| *v *= scale);
    low
}

fn hysteresis(p: f32, cfg: &SrmConfig) -> f32 {
    let (lo, hi) = (cfg.hysteresis_low, cfg.hysteresis_high);
    if p <= lo {
        0.0
    } else if p < hi {
        p * (1.0 - ((p - hi) / (hi - lo)).powi(2)).powi(2)
    } else {
        p
    }
}

fn root(x: f32, power: f32) -> f32 {
    if x <= 0.0 { 0.0 } else { f64::from(x).powf(1.0 / f64::from(power)) as f32 }
}
