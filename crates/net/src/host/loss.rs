//! The three losses of [`crate::loss`] and their gradients with respect to the logits,
//! computed on the host's rows (values summed in f64).

use rand::{Rng, RngExt};
use rayon::prelude::*;

use crate::error::{NetError, Result};
use crate::fast::ROWS;
use crate::loss::{LossConfig, coefficients};

/// The loss terms of one batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossValues {
    /// `ce_3d + init + prop`.
    pub total: f32,
    /// 3D cross-entropy.
    pub ce_3d: f32,
    /// Init + merged BCE.
    pub init: f32,
    /// Weighted masked propagation loss.
    pub prop: f32,
}

/// The network's outputs in rows: 3D logits `[N0, classes]`, and per 2D head `[B·H·W, 3]`.
pub(crate) struct Logits<'a> {
    pub(crate) logits_3d: &'a [f32],
    pub(crate) init: &'a [f32],
    pub(crate) merged: &'a [f32],
    pub(crate) future: Vec<&'a [f32]>,
}

/// The gradients of the total loss with respect to each output of [`Logits`].
pub(crate) struct LogitGrads {
    pub(crate) logits_3d: Vec<f32>,
    pub(crate) init: Vec<f32>,
    pub(crate) merged: Vec<f32>,
    pub(crate) future: Vec<Vec<f32>>,
}

/// The targets: level-0 labels and the label tensor `[B, n_all, 3, H, W]` of the batch, with
/// t = 0 at index `now` and the future steps after it.
pub(crate) struct Targets<'a> {
    pub(crate) labels_3d: &'a [u8],
    pub(crate) sogm: &'a [f32],
    pub(crate) batch: usize,
    pub(crate) grid: usize,
    pub(crate) times: usize,
    pub(crate) now: usize,
}

/// `e^x` for `x ≤ 0` (0 below −87), to about 2 ulp: `2^n · p(r)` with `x = n·ln 2 + r`,
/// `|r| ≤ ln 2 / 2` and a degree-6 Taylor polynomial. Straight-line arithmetic, so loops over
/// it vectorize (libm's `expf` is a call per value).
#[inline(always)]
fn exp_neg(x: f32) -> f32 {
    let x = x.max(-87.0);
    // round to nearest by the 1.5·2^23 shift (no call to roundf)
    const SHIFT: f32 = 12_582_912.0;
    let n = (x * std::f32::consts::LOG2_E + SHIFT) - SHIFT;
    // ln 2 in two parts: n·LN2_HI is exact for |n| < 2^8
    let r = (x - n * 0.693_145_75) - n * 1.428_606_8e-6;
    let p = 1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    p * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

/// `ln(1 + e)` for `e ∈ [0, 1]`: `2·atanh(s)` with `s = e / (2 + e) ≤ 1/3`, odd series to
/// s¹³ (relative error below 1e-8, exact to first order at 0).
#[inline(always)]
fn ln_1p_unit(e: f32) -> f32 {
    let s = e / (2.0 + e);
    let s2 = s * s;
    let p =
        1.0 + s2 * (1.0 / 3.0 + s2 * (1.0 / 5.0 + s2 * (1.0 / 7.0 + s2 * (1.0 / 9.0 + s2 * (1.0 / 11.0 + s2 / 13.0)))));
    2.0 * s * p
}

/// `σ(x)` from `e = e^−|x|`: `(1 + sign(x)·(1 − e)/(1 + e)) / 2`, branch-free.
#[inline(always)]
fn sig(x: f32, e: f32) -> f32 {
    0.5 + 0.5 * ((1.0 - e) / (1.0 + e)).copysign(x)
}

/// `BCE(x, t)` with logits, `relu(x) − x·t + ln(1 + e^−|x|)`, and its derivative `σ(x) − t`.
#[inline(always)]
fn bce(x: f32, t: f32) -> (f32, f32) {
    let e = exp_neg(-x.abs());
    (x.max(0.0) - x * t + ln_1p_unit(e), sig(x, e) - t)
}

/// `Σ_i BCE(x_i, t_i)·w_i` and `d_i = (σ(x_i) − t_i)·w_i` (w carries the mask and the scale).
fn weighted_bce(x: &[f32], t: &[f32], w: &[f32], d: &mut [f32]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2 and FMA (checked just above), the features the function
        // enables.
        return unsafe { weighted_bce_avx2(x, t, w, d) };
    }
    weighted_bce_body(x, t, w, d)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn weighted_bce_avx2(x: &[f32], t: &[f32], w: &[f32], d: &mut [f32]) -> f64 {
    weighted_bce_body(x, t, w, d)
}

#[inline(always)]
fn weighted_bce_body(x: &[f32], t: &[f32], w: &[f32], d: &mut [f32]) -> f64 {
    // eight lanes of partial sums, so that the loop vectorizes (a float sum is not
    // reassociated)
    let mut acc = [0.0f32; 8];
    let n = x.len().min(t.len()).min(w.len()).min(d.len());
    let full = n - n % 8;
    for at in (0..full).step_by(8) {
        let xc: &[f32; 8] = x[at..at + 8].try_into().unwrap_or(&[0.0; 8]);
        let tc: &[f32; 8] = t[at..at + 8].try_into().unwrap_or(&[0.0; 8]);
        let wc: &[f32; 8] = w[at..at + 8].try_into().unwrap_or(&[0.0; 8]);
        let mut out = [0.0f32; 8];
        for j in 0..8 {
            let (l, g) = bce(xc[j], tc[j]);
            acc[j] += l * wc[j];
            out[j] = g * wc[j];
        }
        d[at..at + 8].copy_from_slice(&out);
    }
    let mut total: f64 = acc.iter().map(|&v| f64::from(v)).sum();
    for i in full..n {
        let (l, g) = bce(x[i], t[i]);
        total += f64::from(l * w[i]);
        d[i] = g * w[i];
    }
    total
}

/// `σ(x_i)` of every value.
fn sigmoids(x: &[f32], out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        #[allow(unsafe_code)]
        // SAFETY: as in `weighted_bce`.
        unsafe {
            sigmoids_avx2(x, out)
        };
        return;
    }
    sigmoids_body(x, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn sigmoids_avx2(x: &[f32], out: &mut [f32]) {
    sigmoids_body(x, out);
}

#[inline(always)]
fn sigmoids_body(x: &[f32], out: &mut [f32]) {
    for (o, &v) in out.iter_mut().zip(x) {
        *o = sig(v, exp_neg(-v.abs()));
    }
}

/// The losses and their gradients; the random negatives are drawn from `rng` exactly as
/// [`crate::loss::propagation_loss`] draws them. Parallel over the future steps and the cells;
/// sums in f64, in a fixed order.
pub(crate) fn losses(
    out: &Logits<'_>,
    tg: &Targets<'_>,
    cfg: &LossConfig,
    rng: &mut impl Rng,
) -> Result<(LossValues, LogitGrads)> {
    let (b, g, steps) = (tg.batch, tg.grid, out.future.len());
    let hw = g * g;
    let classes = 3;
    let cells = b * hw;
    if tg.now + 1 + steps > tg.times || tg.sogm.len() != b * tg.times * classes * hw {
        return Err(NetError::BadTarget {
            field: "future",
            expected: vec![b, tg.now + 1 + steps, classes, g, g],
            found: vec![tg.sogm.len()],
        });
    }
    // target value of class c at time index t (into the label tensor) for cell row `r`
    let target = |t: usize, r: usize, c: usize| tg.sogm[((r / hw * tg.times + t) * classes + c) * hw + r % hw];

    // 3D cross-entropy over the labelled points
    let nc = out.logits_3d.len() / tg.labels_3d.len().max(1);
    if out.logits_3d.len() != tg.labels_3d.len() * nc {
        return Err(NetError::BadTarget {
            field: "labels_3d",
            expected: vec![out.logits_3d.len() / nc.max(1)],
            found: vec![tg.labels_3d.len()],
        });
    }
    let mut d3 = vec![0.0f32; out.logits_3d.len()];
    let mut ce = 0.0f64;
    if cfg.apply_3d {
        let valid = tg.labels_3d.iter().filter(|&&l| l > 0 && usize::from(l) <= nc).count();
        let inv = 1.0 / valid.max(1) as f64;
        let parts: Vec<f64> = d3
            .par_chunks_mut(ROWS * nc)
            .zip(out.logits_3d.par_chunks(ROWS * nc))
            .zip(tg.labels_3d.par_chunks(ROWS))
            .map(|((d, x), labels)| {
                let mut sum = 0.0f64;
                for ((row, d), &l) in x.chunks_exact(nc).zip(d.chunks_exact_mut(nc)).zip(labels) {
                    if l == 0 || usize::from(l) > nc {
                        continue;
                    }
                    let max = row.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
                    let total: f64 = row.iter().map(|&v| f64::from(v - max).exp()).sum();
                    let lse = f64::from(max) + total.ln();
                    sum -= f64::from(row[usize::from(l) - 1]) - lse;
                    for (j, (dv, &v)) in d.iter_mut().zip(row).enumerate() {
                        let p = (f64::from(v) - lse).exp();
                        let y = if j + 1 == usize::from(l) { 1.0 } else { 0.0 };
                        *dv = ((p - y) * inv) as f32;
                    }
                }
                sum
            })
            .collect();
        ce = parts.iter().sum::<f64>() * inv;
    }

    // init and merged: mean BCE against t = 0 and against its dynamic channel maxed over the
    // horizon (that max taken step by step over contiguous maps)
    let slice = |bi: usize, t: usize, c: usize| &tg.sogm[((bi * tg.times + t) * classes + c) * hw..][..hw];
    let mut merged_dyn = vec![0.0f32; cells];
    merged_dyn.par_chunks_mut(hw).enumerate().for_each(|(bi, m)| {
        m.copy_from_slice(slice(bi, tg.now, 2));
        for s in 1..=steps {
            for (a, &v) in m.iter_mut().zip(slice(bi, tg.now + s, 2)) {
                *a = a.max(v);
            }
        }
    });
    let n_init = (cells * classes) as f64;
    let w = cfg.init_weight;
    let scale = (f64::from(w) / n_init) as f32;
    let mut d_init = vec![0.0f32; cells * classes];
    let mut d_merged = vec![0.0f32; cells * classes];
    let parts: Vec<(f64, f64)> = d_init
        .par_chunks_mut(ROWS * classes)
        .zip(d_merged.par_chunks_mut(ROWS * classes))
        .enumerate()
        .map(|(blk, (di, dm))| {
            let (mut li, mut lm) = (0.0f64, 0.0f64);
            for k in 0..di.len() {
                let (r, c) = (blk * ROWS + k / classes, k % classes);
                let t_now = target(tg.now, r, c);
                let t_merged = if c == 2 { merged_dyn[r] } else { t_now };
                let (a, ga) = bce(out.init[r * classes + c], t_now);
                let (bm, gb) = bce(out.merged[r * classes + c], t_merged);
                li += f64::from(a);
                lm += f64::from(bm);
                di[k] = ga * scale;
                dm[k] = gb * scale;
            }
            (li, lm)
        })
        .collect();
    let (l_init, l_merged) = parts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let init = (l_init / n_init + l_merged / n_init) * f64::from(w);

    // propagation: the GT ∪ Active mask plus random negatives, a BCE per step and class over
    // the mask: the positives per step, the threshold of the random negatives, then the masked
    // BCE (computed everywhere and multiplied by the mask: branch-free, it vectorizes)
    let draws: Vec<f32> = (0..b * steps * hw).map(|_| rng.random::<f32>()).collect();
    let pos: Vec<Vec<bool>> = (0..steps)
        .into_par_iter()
        .map(|k| {
            let mut sg = vec![0.0f32; cells * classes];
            sigmoids(out.future[k], &mut sg);
            let mut p = vec![false; cells];
            for (bi, pb) in p.chunks_mut(hw).enumerate() {
                let gts: [&[f32]; 3] = std::array::from_fn(|c| slice(bi, tg.now + 1 + k, c));
                let sb = &sg[bi * hw * classes..(bi + 1) * hw * classes];
                for (cell, (pv, s3)) in pb.iter_mut().zip(sb.chunks_exact(classes)).enumerate() {
                    let gt = gts[0][cell] + gts[1][cell] + gts[2][cell];
                    *pv = gt > cfg.gt_threshold || s3.iter().sum::<f32>() > cfg.pred_threshold;
                }
            }
            p
        })
        .collect();
    let count: usize = pos.iter().map(|p| p.iter().filter(|&&v| v).count()).sum();
    let ratio = count as f32 / (b * steps * hw).max(1) as f32;
    let thr = if ratio >= 0.99 { 0.0 } else { (1.0 - ratio * cfg.neg_pos_ratio / (1.0 - ratio)).min(0.99) };
    let coeff = coefficients(steps, classes, cfg);
    let mut d_future = vec![vec![0.0f32; cells * classes]; steps];
    let per_step: Vec<f64> = d_future
        .par_iter_mut()
        .enumerate()
        .map(|(k, dk)| {
            // the mask, then per value its target and its weight (mask × scale of its class)
            let mut on = vec![false; cells];
            for (bi, ob) in on.chunks_mut(hw).enumerate() {
                let dr = &draws[(bi * steps + k) * hw..][..hw];
                for ((o, &p), &d) in ob.iter_mut().zip(&pos[k][bi * hw..(bi + 1) * hw]).zip(dr) {
                    *o = p || d > thr;
                }
            }
            let den = on.iter().filter(|&&v| v).count() as f64 + 1e-9;
            let scales: [f32; 3] = std::array::from_fn(|c| (f64::from(coeff[k * classes + c]) / den) as f32);
            let mut t = vec![0.0f32; cells * classes];
            let mut w = vec![0.0f32; cells * classes];
            for (r, ((tr, wr), &m)) in t.chunks_exact_mut(classes).zip(w.chunks_exact_mut(classes)).zip(&on).enumerate()
            {
                let (bi, cell) = (r / hw, r % hw);
                for c in 0..classes {
                    tr[c] = slice(bi, tg.now + 1 + k, c)[cell];
                    wr[c] = if m { scales[c] * cfg.prop_weight } else { 0.0 };
                }
            }
            weighted_bce(out.future[k], &t, &w, dk)
        })
        .collect();
    let prop = per_step.iter().sum::<f64>();
    let values =
        LossValues { total: (ce + init + prop) as f32, ce_3d: ce as f32, init: init as f32, prop: prop as f32 };
    Ok((values, LogitGrads { logits_3d: d3, init: d_init, merged: d_merged, future: d_future }))
}

#[cfg(test)]
mod timing {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use std::time::Instant;

    /// `cargo test --release -p foresee-net --lib loss_timing -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn loss_timing() {
        let (g, steps, times) = (95, 40, 43);
        let cells = g * g;
        let n0 = 8000;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let l3: Vec<f32> = (0..n0 * 4).map(|_| rng.random::<f32>() * 4.0 - 2.0).collect();
        let labels: Vec<u8> = (0..n0).map(|i| (i % 5) as u8).collect();
        let heads: Vec<Vec<f32>> =
            (0..steps + 2).map(|_| (0..cells * 3).map(|_| rng.random::<f32>() * 8.0 - 6.0).collect()).collect();
        let sogm: Vec<f32> = (0..times * 3 * cells).map(|i| if i % 97 == 0 { 1.0 } else { 0.0 }).collect();
        let out = Logits {
            logits_3d: &l3,
            init: &heads[0],
            merged: &heads[1],
            future: heads[2..].iter().map(Vec::as_slice).collect(),
        };
        let tg = Targets { labels_3d: &labels, sogm: &sogm, batch: 1, grid: g, times, now: 2 };
        let cfg = LossConfig::default();
        for _ in 0..3 {
            let t = Instant::now();
            let _ = losses(&out, &tg, &cfg, &mut rng).unwrap();
            eprintln!("losses {:.2} ms", t.elapsed().as_secs_f64() * 1e3);
        }
        let t = Instant::now();
        let d: Vec<f32> = (0..steps * cells).map(|_| rng.random::<f32>()).collect();
        eprintln!("draws {:.2} ms ({})", t.elapsed().as_secs_f64() * 1e3, d.len());
    }
}
