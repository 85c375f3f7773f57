//! The three losses of [`crate::loss`] and their gradients with respect to the logits,
//! computed on the host's rows (values summed in f64).

use rand::{Rng, RngExt};

use crate::error::{NetError, Result};
use crate::fast::sigmoid;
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

/// `BCE(x, t)` with logits: `relu(x) − x·t + log(1 + e^−|x|)`.
fn bce(x: f32, t: f32) -> f64 {
    let x = f64::from(x);
    x.max(0.0) - x * f64::from(t) + (-x.abs()).exp().ln_1p()
}

/// The losses and their gradients; the random negatives are drawn from `rng` exactly as
/// [`crate::loss::propagation_loss`] draws them.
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
        for ((row, d), &l) in out.logits_3d.chunks_exact(nc).zip(d3.chunks_exact_mut(nc)).zip(tg.labels_3d) {
            if l == 0 || usize::from(l) > nc {
                continue;
            }
            let max = row.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
            let sum: f64 = row.iter().map(|&v| f64::from(v - max).exp()).sum();
            let lse = f64::from(max) + sum.ln();
            ce -= (f64::from(row[usize::from(l) - 1]) - lse) * inv;
            for (j, (dv, &v)) in d.iter_mut().zip(row).enumerate() {
                let p = (f64::from(v) - lse).exp();
                let y = if j + 1 == usize::from(l) { 1.0 } else { 0.0 };
                *dv = ((p - y) * inv) as f32;
            }
        }
    }

    // init and merged: mean BCE against t = 0 and against its dynamic channel maxed over the
    // horizon
    let n_init = (cells * classes) as f64;
    let w = f64::from(cfg.init_weight);
    let (mut l_init, mut l_merged) = (0.0f64, 0.0f64);
    let mut d_init = vec![0.0f32; cells * classes];
    let mut d_merged = vec![0.0f32; cells * classes];
    for r in 0..cells {
        for c in 0..classes {
            let t_now = target(tg.now, r, c);
            let t_merged = if c == 2 { (1..=steps).fold(t_now, |m, k| m.max(target(tg.now + k, r, c))) } else { t_now };
            let (x, y) = (out.init[r * classes + c], out.merged[r * classes + c]);
            l_init += bce(x, t_now);
            l_merged += bce(y, t_merged);
            d_init[r * classes + c] = ((f64::from(sigmoid(x)) - f64::from(t_now)) * w / n_init) as f32;
            d_merged[r * classes + c] = ((f64::from(sigmoid(y)) - f64::from(t_merged)) * w / n_init) as f32;
        }
    }
    let init = (l_init / n_init + l_merged / n_init) * w;

    // propagation: the GT ∪ Active mask plus random negatives, a BCE per step and class over
    // the mask
    let draws: Vec<f32> = (0..b * steps * hw).map(|_| rng.random::<f32>()).collect();
    let pos_at = |bi: usize, k: usize, cell: usize| -> bool {
        let r = bi * hw + cell;
        let (mut gt, mut pred) = (0.0f32, 0.0f32);
        for c in 0..classes {
            gt += target(tg.now + 1 + k, r, c);
            pred += sigmoid(out.future[k][r * classes + c]);
        }
        gt > cfg.gt_threshold || pred > cfg.pred_threshold
    };
    let mut pos = vec![false; b * steps * hw];
    for bi in 0..b {
        for k in 0..steps {
            for cell in 0..hw {
                pos[(bi * steps + k) * hw + cell] = pos_at(bi, k, cell);
            }
        }
    }
    let ratio = pos.iter().filter(|&&p| p).count() as f32 / pos.len().max(1) as f32;
    let thr = if ratio >= 0.99 { 0.0 } else { (1.0 - ratio * cfg.neg_pos_ratio / (1.0 - ratio)).min(0.99) };
    let mask: Vec<bool> = pos.iter().zip(&draws).map(|(&p, &d)| p || d > thr).collect();
    let coeff = coefficients(steps, classes, cfg);
    let mut prop = 0.0f64;
    let mut d_future = vec![vec![0.0f32; cells * classes]; steps];
    for (k, dk) in d_future.iter_mut().enumerate() {
        let on = |bi: usize, cell: usize| mask[(bi * steps + k) * hw + cell];
        let den = (0..b).map(|bi| (0..hw).filter(|&cell| on(bi, cell)).count()).sum::<usize>() as f64 + 1e-9;
        let mut num = [0.0f64; 3];
        for bi in 0..b {
            for cell in 0..hw {
                if !on(bi, cell) {
                    continue;
                }
                let r = bi * hw + cell;
                for c in 0..classes {
                    let x = out.future[k][r * classes + c];
                    let t = target(tg.now + 1 + k, r, c);
                    num[c] += bce(x, t);
                    let scale = f64::from(cfg.prop_weight) * f64::from(coeff[k * classes + c]) / den;
                    dk[r * classes + c] = ((f64::from(sigmoid(x)) - f64::from(t)) * scale) as f32;
                }
            }
        }
        for c in 0..classes {
            prop += f64::from(coeff[k * classes + c]) * num[c] / den;
        }
    }
    let prop = prop * f64::from(cfg.prop_weight);
    let values =
        LossValues { total: (ce + init + prop) as f32, ce_3d: ce as f32, init: init as f32, prop: prop as f32 };
    Ok((values, LogitGrads { logits_3d: d3, init: d_init, merged: d_merged, future: d_future }))
}
