//! Losses (ref §4.1): 3D cross-entropy, init/merged BCE and the masked propagation BCE.
//!
//! The SOGM targets are soft, in {0} ∪ (0.5, 1] (ref §5.2.6, §11.6), and burn's BCE loss wants
//! Int targets, so the logits form is written here: [`soft_bce_with_logits`].

use burn::prelude::*;
use burn::tensor::activation::{log_softmax, relu, sigmoid};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::error::{NetError, Result};
use crate::model::SogmOutput;

/// Loss weights and thresholds (ref §3.1 "Loss parameters", §4.1). `Default` = reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossConfig {
    /// Weight of each of the two init BCE terms (`power_2D_init_loss`). Default 1.0.
    pub init_weight: f32,
    /// Weight of the propagation loss (`power_2D_prop_loss`). Default 50.0.
    pub prop_weight: f32,
    /// Random negatives per positive (`neg_pos_ratio`). Default 0.5.
    pub neg_pos_ratio: f32,
    /// Per-class weights [permanent, movable, dynamic] (`power_2D_class_loss`). Default [1, 1, 2].
    pub class_weights: Vec<f32>,
    /// Time weights rise linearly from 1 to this at the last step (`factor_2D_prop_loss`).
    /// Default 2.0.
    pub time_factor: f32,
    /// A pixel is a GT positive when Σ_c GT > this. Default 0.01.
    pub gt_threshold: f32,
    /// A pixel is "active" when Σ_c sigmoid(logit) > this. Default 0.03.
    pub pred_threshold: f32,
    /// Whether to add the 3D cross-entropy (`apply_3D_loss`). Default true.
    pub apply_3d: bool,
}

impl Default for LossConfig {
    fn default() -> Self {
        Self {
            init_weight: 1.0,
            prop_weight: 50.0,
            neg_pos_ratio: 0.5,
            class_weights: vec![1.0, 1.0, 2.0],
            time_factor: 2.0,
            gt_threshold: 0.01,
            pred_threshold: 0.03,
            apply_3d: true,
        }
    }
}

/// Ground truth of one batch.
#[derive(Clone, Debug)]
pub struct SogmTargets {
    /// Level-0 point labels 0..=4; 0 (uncertain) is ignored, l ≥ 1 is class l − 1 (ref §4.1).
    pub labels_3d: Vec<u8>,
    /// GT at t = 0 `[B, 3, H, W]` (GT index 2 in the reference's 43-step tensor).
    pub now: Tensor<4>,
    /// GT at t = (k+1)·dt `[B, T, 3, H, W]`.
    pub future: Tensor<5>,
}

/// The loss terms of one batch (each a 1-element tensor).
#[derive(Clone, Debug)]
pub struct LossParts {
    /// `ce_3d + init + prop`.
    pub total: Tensor<1>,
    /// 3D cross-entropy.
    pub ce_3d: Tensor<1>,
    /// Init + merged BCE.
    pub init: Tensor<1>,
    /// Weighted masked propagation loss.
    pub prop: Tensor<1>,
}

/// Element-wise `BCEWithLogits` with soft targets: `relu(x) − x·t + log1p(exp(−|x|))`.
pub fn soft_bce_with_logits<const D: usize>(logits: Tensor<D>, targets: Tensor<D>) -> Tensor<D> {
    let softplus_neg_abs = logits.clone().abs().neg().exp().log1p();
    relu(logits.clone()) - logits * targets + softplus_neg_abs
}

/// Mean cross-entropy over the points whose label is not 0 (`ignore_index`, ref §4.1); 0 when no
/// point is labelled. `labels.len()` must equal the logits' rows.
pub fn cross_entropy_3d(logits: Tensor<2>, labels: &[u8]) -> Result<Tensor<1>> {
    let [n, c] = logits.dims();
    if labels.len() != n {
        return Err(NetError::BadTarget { field: "labels_3d", expected: vec![n], found: vec![labels.len()] });
    }
    let mut onehot = vec![0.0f32; n * c];
    let mut valid = 0usize;
    for (i, &l) in labels.iter().enumerate() {
        if l > 0 && usize::from(l) <= c {
            onehot[i * c + usize::from(l) - 1] = 1.0;
            valid += 1;
        }
    }
    let device = logits.device();
    let onehot = Tensor::<2>::from_data(TensorData::new(onehot, [n, c]), &device);
    Ok((log_softmax(logits, 1) * onehot).sum().neg().div_scalar(valid.max(1) as f32))
}

/// The merged target: `now` with its dynamic channel (2) replaced by the max of the dynamic
/// channel over t ∈ [0, T] (ref §4.1 `GT_merged`).
pub fn merged_target(now: Tensor<4>, future: Tensor<5>) -> Tensor<4> {
    let [b, _, h, w] = now.dims();
    let dyn_future = future.narrow(2, 2, 1).max_dim(1).reshape([b, 1, h, w]);
    let dyn_max = now.clone().narrow(1, 2, 1).max_pair(dyn_future);
    Tensor::cat(vec![now.narrow(1, 0, 2), dyn_max], 1)
}

/// `L_init = w·mean BCE(init, GT_0) + w·mean BCE(merged, GT_merged)` (ref §4.1).
pub fn init_loss(out: &SogmOutput, targets: &SogmTargets, cfg: &LossConfig) -> Tensor<1> {
    let merged = merged_target(targets.now.clone(), targets.future.clone());
    let a = soft_bce_with_logits(out.sogm_init.clone(), targets.now.clone()).mean();
    let b = soft_bce_with_logits(out.sogm_merged.clone(), merged).mean();
    (a + b).mul_scalar(cfg.init_weight)
}

/// The propagation loss with random negatives drawn from `rng` (ref §4.1, loss2D_version 2).
pub fn propagation_loss(logits: Tensor<5>, gt: Tensor<5>, cfg: &LossConfig, rng: &mut impl Rng) -> Tensor<1> {
    let [b, t, _, h, w] = logits.dims();
    let draws: Vec<f32> = (0..b * t * h * w).map(|_| rng.random::<f32>()).collect();
    let draws = Tensor::from_data(TensorData::new(draws, [b, t, 1, h, w]), &logits.device());
    propagation_loss_with_draws(logits, gt, draws, cfg)
}

/// [`propagation_loss`] with the uniform draws `[B, T, 1, H, W]` given:
///
/// * `pos = (Σ_c GT > 0.01) ∨ (Σ_c σ(logit) > 0.03)` (the GT mask ∪ the Active mask);
/// * `thr = min(1 − r·ρ/(1 − r), 0.99)` with r = mean(pos), ρ = `neg_pos_ratio` (thr = 0 when
///   r ≥ 0.99); `mask = pos ∨ draw > thr`, about ρ·r random negatives, at least 1 %;
/// * `err[t, c] = Σ_{b,y,x} BCE·mask / (Σ_{b,y,x} mask + 1e−9)`, the mask shared by the classes;
/// * `L = 50 · Σ_{t,c} coeff[t, c]·err[t, c]`, `coeff ∝ linspace(1, 2, T)[t] · [1, 1, 2][c]`,
///   normalised to sum 1.
pub fn propagation_loss_with_draws(logits: Tensor<5>, gt: Tensor<5>, draws: Tensor<5>, cfg: &LossConfig) -> Tensor<1> {
    let [_, t, c, _, _] = logits.dims();
    let device = logits.device();
    let gt_mask = gt.clone().sum_dim(2).greater_elem(cfg.gt_threshold);
    let pred_mask = sigmoid(logits.clone().detach()).sum_dim(2).greater_elem(cfg.pred_threshold);
    let pos = gt_mask.bool_or(pred_mask);
    let ratio: f32 = pos.clone().float().mean().into_scalar();
    let thr = if ratio >= 0.99 { 0.0 } else { (1.0 - ratio * cfg.neg_pos_ratio / (1.0 - ratio)).min(0.99) };
    let mask = pos.bool_or(draws.greater_elem(thr)).float(); // [B, T, 1, H, W]
    let err = soft_bce_with_logits(logits, gt) * mask.clone();
    let num = err.sum_dim(0).sum_dim(3).sum_dim(4); // [1, T, C, 1, 1]
    let den = mask.sum_dim(0).sum_dim(3).sum_dim(4).add_scalar(1e-9); // [1, T, 1, 1, 1]
    let coeff = Tensor::<5>::from_data(TensorData::new(coefficients(t, c, cfg), [1, t, c, 1, 1]), &device);
    (num / den * coeff).sum().mul_scalar(cfg.prop_weight)
}

/// `coeff[t, c] = lin(t)·w_c / Σ`, row-major `[T, C]` (ref §4.1).
pub fn coefficients(t: usize, c: usize, cfg: &LossConfig) -> Vec<f32> {
    let lin = |k: usize| if t > 1 { 1.0 + (cfg.time_factor - 1.0) * k as f32 / (t - 1) as f32 } else { 1.0 };
    let w = |j: usize| cfg.class_weights.get(j).copied().unwrap_or(1.0);
    let raw: Vec<f32> = (0..t * c).map(|i| lin(i / c) * w(i % c)).collect();
    let sum: f32 = raw.iter().sum();
    raw.into_iter().map(|v| v / sum).collect()
}

/// All terms for one batch: `CE_3D + L_init + L_prop` (ref §4.1 "Total").
pub fn sogm_loss(out: &SogmOutput, targets: &SogmTargets, cfg: &LossConfig, rng: &mut impl Rng) -> Result<LossParts> {
    let check = |field, want: Vec<usize>, got: Vec<usize>| {
        if want == got { Ok(()) } else { Err(NetError::BadTarget { field, expected: want, found: got }) }
    };
    check("now", out.sogm_init.dims().to_vec(), targets.now.dims().to_vec())?;
    check("future", out.sogm_future.dims().to_vec(), targets.future.dims().to_vec())?;
    let device = out.sogm_init.device();
    let ce_3d = if cfg.apply_3d {
        cross_entropy_3d(out.logits_3d.clone(), &targets.labels_3d)?
    } else {
        Tensor::zeros([1], &device)
    };
    let init = init_loss(out, targets, cfg);
    let prop = propagation_loss(out.sogm_future.clone(), targets.future.clone(), cfg, rng);
    Ok(LossParts { total: ce_3d.clone() + init.clone() + prop.clone(), ce_3d, init, prop })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dev() -> Device {
        Device::flex()
    }

    fn scalar(t: Tensor<1>) -> f64 {
        f64::from(t.into_scalar::<f32>())
    }

    #[test]
    fn soft_bce_matches_direct_formula() {
        let xs = [-30.0f32, -8.0, -1.5, -0.2, 0.0, 0.3, 2.0, 9.0, 25.0];
        let ts = [0.0f32, 0.55, 0.8, 1.0];
        for &t in &ts {
            let x = Tensor::<1>::from_data(TensorData::new(xs.to_vec(), [xs.len()]), &dev());
            let tt = Tensor::<1>::full([xs.len()], t, &dev());
            let got: Vec<f32> = soft_bce_with_logits(x, tt).into_data().iter::<f32>().collect();
            for (&x, g) in xs.iter().zip(got) {
                let (x, t) = (f64::from(x), f64::from(t));
                // −[t·ln σ(x) + (1−t)·ln(1−σ(x))] with ln σ(x) = −ln(1+e^−x), ln(1−σ(x)) = −x − ln(1+e^−x)
                let ln1pexp = |z: f64| if z > 30.0 { z } else { z.exp().ln_1p() };
                let want = t * ln1pexp(-x) + (1.0 - t) * (x + ln1pexp(-x));
                assert!((f64::from(g) - want).abs() < 1e-5 * (1.0 + want.abs()), "x={x} t={t}: {g} vs {want}");
            }
        }
    }

    #[test]
    fn propagation_loss_by_hand() {
        // B=1, T=2, C=3, H=1, W=2. Logits −10 everywhere except (t0, px0) = 0 (active: Σσ = 1.5).
        // GT 1 at (t1, px1, dynamic). pos = {(t0,px0), (t1,px1)}: ratio 0.5 → thr = 1 − 0.5·0.5/0.5
        // = 0.5. Draws: (t0,px1) = 0.7 > thr joins the mask, (t1,px0) = 0.2 does not.
        let mut logits = vec![-10.0f32; 12]; // index ((t·3 + c)·2 + px)
        for c in 0..3 {
            logits[c * 2] = 0.0;
        }
        let mut gt = vec![0.0f32; 12];
        gt[(3 + 2) * 2 + 1] = 1.0;
        let draws = vec![0.9f32, 0.7, 0.2, 0.95]; // [t][px]
        let t5 = |v: Vec<f32>, c| Tensor::<5>::from_data(TensorData::new(v, [1, 2, c, 1, 2]), &dev());
        let cfg = LossConfig::default();
        let got = scalar(propagation_loss_with_draws(t5(logits, 3), t5(gt, 3), t5(draws, 1), &cfg));
        let sp = |z: f64| z.exp().ln_1p(); // log1p(e^z)
        let e_zero = std::f64::consts::LN_2; // x = 0, t = 0
        let e_neg = sp(-10.0); // x = −10, t = 0
        let e_miss = 10.0 + sp(-10.0); // x = −10, t = 1
        // coeff = [1,1,2, 2,2,4]/12; err[t0,c] = (e_zero + e_neg)/2; err[t1,c] = e_neg, e_neg, e_miss
        let want =
            50.0 * ((1.0 + 1.0 + 2.0) / 12.0 * (e_zero + e_neg) / 2.0 + 4.0 / 12.0 * e_neg + 4.0 / 12.0 * e_miss);
        assert!((got - want).abs() < 1e-4 * want, "{got} vs {want}");
    }

    #[test]
    fn coefficients_match_reference() {
        let c = coefficients(40, 3, &LossConfig::default());
        assert!((c.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        assert!((c[0] - 0.0042).abs() < 5e-5 && (c[2] - 0.0083).abs() < 5e-5);
        assert!((c[117] - 0.0083).abs() < 5e-5 && (c[119] - 0.0167).abs() < 5e-5);
    }

    #[test]
    fn cross_entropy_ignores_label_zero() {
        let logits = Tensor::<2>::from_data(
            TensorData::new(vec![1.0f32, 2.0, 3.0, 4.0, 9.0, 9.0, 9.0, -9.0, 0.5, 0.0, 0.0, 0.0], [3, 4]),
            &dev(),
        );
        let got = scalar(cross_entropy_3d(logits, &[4, 0, 1]).unwrap());
        let lse = |r: [f64; 4]| r.iter().map(|v| v.exp()).sum::<f64>().ln();
        let want = ((lse([1.0, 2.0, 3.0, 4.0]) - 4.0) + (lse([0.5, 0.0, 0.0, 0.0]) - 0.5)) / 2.0;
        assert!((got - want).abs() < 1e-5);
        assert!(cross_entropy_3d(Tensor::zeros([2, 4], &dev()), &[1]).is_err());
    }

    #[test]
    fn merged_target_takes_dynamic_max() {
        let now = Tensor::<4>::from_data(TensorData::new(vec![0.6f32, 0.0, 0.7], [1, 3, 1, 1]), &dev());
        let future =
            Tensor::<5>::from_data(TensorData::new(vec![0.0f32, 0.0, 0.9, 0.0, 0.0, 0.55], [1, 2, 3, 1, 1]), &dev());
        let m: Vec<f32> = merged_target(now, future).into_data().iter::<f32>().collect();
        assert_eq!(m, vec![0.6, 0.0, 0.9]);
    }
}
