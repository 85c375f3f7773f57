//! Per-step decision thresholds of the network's dynamic channel (not in the paper).
//!
//! The SRM calls a cell risky where its dynamic probability exceeds τ_risk = 0.4 (paper eq. 3).
//! A network trained on little data spreads its probability over the places a person may
//! go, more and more with time: ours (2 CPU cores, 170 min) falls under 0.4 after about 1.1 s
//! while it still ranks the cells well (AP 7 % at 2 s against 0.2 % for Static). Past that
//! horizon the planner sees no dynamic risk at all.
//!
//! A [`Calibration`] holds, for each future step t, the threshold τ*_t at which the dynamic
//! channel's F_β score on held-out frames is highest (the 100 thresholds of [`foresee_sogm::metrics`];
//! β = 1 by default, F1; β < 1 favours precision, so fewer false alarms and less waiting),
//! and scales the step's probabilities by the gain `τ_risk / τ*_t` (clamped to 1). A cell is
//! then risky for the SRM's fixed threshold exactly where `p > τ*_t`. Optionally the steps
//! whose best score stays under a minimum are not used at all (gain 0). It is written by
//! `foresee eval sogm --calibrate` as `calibration.json` beside the checkpoint and used by the
//! `DeepSOGM_cal` navigation method.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{NetError, Result};
use crate::eval::MethodScores;

/// Format version of `calibration.json`.
pub const FORMAT: u32 = 1;

/// The file name inside a training folder.
pub const FILE: &str = "calibration.json";

/// Classes of the network's SOGM output (`[T, 3, n, n]`); the dynamic one is the last.
const CLASSES: usize = 3;
const DYNAMIC: usize = 2;

/// The per-step thresholds of one network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Format version ([`FORMAT`]).
    pub format: u32,
    /// The SRM threshold τ_risk the gains map τ*_t onto.
    pub target: f32,
    /// Time of each step, seconds.
    pub times_s: Vec<f32>,
    /// β of the F_β score that chose the thresholds (1: F1).
    #[serde(default = "one")]
    pub beta: f64,
    /// τ*_t: the F_β-optimal threshold of each step (`target` where a step had no positive).
    pub thresholds: Vec<f32>,
    /// The F_β score at τ*_t.
    pub score: Vec<f64>,
    /// Precision at τ*_t.
    pub precision: Vec<f64>,
    /// Recall at τ*_t.
    pub recall: Vec<f64>,
    /// Precision at `target` itself (what the uncalibrated SRM sees).
    pub precision_at_target: Vec<f64>,
    /// Recall at `target` itself.
    pub recall_at_target: Vec<f64>,
    /// Steps whose F_β at τ*_t is below this get gain 0: their dynamic channel is not used
    /// (the network is not trusted that far ahead). Default 0: every step is used.
    #[serde(default)]
    pub min_score: f64,
    /// Frames the scores were computed on.
    pub frames: usize,
    /// Their sessions.
    pub sessions: Vec<String>,
}

fn one() -> f64 {
    1.0
}

/// The F_β score of a (precision, recall) pair (0 when both are 0): β = 1 is F1.
pub fn f_beta(beta: f64, precision: f64, recall: f64) -> f64 {
    let b2 = beta * beta;
    let d = b2 * precision + recall;
    if d > 0.0 { (1.0 + b2) * precision * recall / d } else { 0.0 }
}

impl Calibration {
    /// The calibration of `scores` (one method of a [`crate::eval::SogmReport`]): for each
    /// step the threshold of highest F_β on its precision–recall curve (the highest threshold
    /// among ties); a step without positives keeps `target` (gain 1).
    pub fn from_scores(
        times_s: &[f32],
        scores: &MethodScores,
        target: f32,
        beta: f64,
        frames: usize,
        sessions: Vec<String>,
    ) -> Result<Calibration> {
        if !(beta.is_finite() && beta > 0.0) {
            return Err(NetError::InvalidConfig { field: "calibration.beta", reason: format!("{beta} is not > 0") });
        }
        if !(target > 0.0 && target <= 1.0) {
            return Err(NetError::InvalidConfig {
                field: "calibration.target",
                reason: format!("{target} is not in (0, 1]"),
            });
        }
        if scores.curves.len() != times_s.len() {
            return Err(NetError::InvalidConfig {
                field: "calibration.curves",
                reason: format!("{} curves for {} steps", scores.curves.len(), times_s.len()),
            });
        }
        let mut c = Calibration {
            format: FORMAT,
            target,
            beta,
            times_s: times_s.to_vec(),
            thresholds: Vec::new(),
            score: Vec::new(),
            precision: Vec::new(),
            recall: Vec::new(),
            precision_at_target: Vec::new(),
            recall_at_target: Vec::new(),
            min_score: 0.0,
            frames,
            sessions,
        };
        for curve in &scores.curves {
            // precision 1 and recall 0 where nothing is predicted (the curves' convention)
            let at = curve.iter().find(|c| c.0 <= target + 1e-6).map_or((1.0, 0.0), |c| (c.1, c.2));
            // curves run from the highest threshold down; `>` keeps the highest among ties, and
            // the target itself where no threshold scores above 0 (no positives)
            let mut best = (target, 0.0, at.0, at.1);
            for &(th, p, r) in curve {
                let f = f_beta(beta, p, r);
                if f > best.1 {
                    best = (th, f, p, r);
                }
            }
            c.thresholds.push(best.0);
            c.score.push(best.1);
            c.precision.push(best.2);
            c.recall.push(best.3);
            c.precision_at_target.push(at.0);
            c.recall_at_target.push(at.1);
        }
        Ok(c)
    }

    /// The gain of each step: `target / τ*_t`, or 0 where its score is below `min_score`.
    pub fn gains(&self) -> Vec<f32> {
        self.thresholds
            .iter()
            .zip(&self.score)
            .map(|(&t, &f)| if f < self.min_score { 0.0 } else { self.target / t })
            .collect()
    }

    /// The same thresholds, using only the steps whose score reaches `min_score`.
    pub fn with_min_score(mut self, min_score: f64) -> Result<Calibration> {
        if !(0.0..=1.0).contains(&min_score) {
            return Err(NetError::InvalidConfig {
                field: "calibration.min_score",
                reason: format!("{min_score} is not in [0, 1]"),
            });
        }
        self.min_score = min_score;
        Ok(self)
    }

    /// Scales the dynamic channel of a network output `future` (`[T, 3, n, n]` probabilities,
    /// `plane = n·n`) step by step, clamped to 1. Steps beyond the calibration are left as
    /// they are.
    pub fn apply(&self, future: &mut [f32], plane: usize) {
        for (t, g) in self.gains().into_iter().enumerate() {
            let start = (t * CLASSES + DYNAMIC) * plane;
            let Some(layer) = future.get_mut(start..start + plane) else { break };
            layer.iter_mut().for_each(|p| *p = (*p * g).min(1.0));
        }
    }

    /// Checks the values and that the calibration has `steps` steps.
    pub fn validate(&self, path: &Path, steps: usize) -> Result<()> {
        let bad = |reason: String| NetError::BadCalibration { path: path.to_path_buf(), reason };
        if self.format != FORMAT {
            return Err(bad(format!("format v{} (this build reads v{FORMAT})", self.format)));
        }
        if !(self.target > 0.0 && self.target <= 1.0) {
            return Err(bad(format!("target {} is not in (0, 1]", self.target)));
        }
        if !(0.0..=1.0).contains(&self.min_score) {
            return Err(bad(format!("min_score {} is not in [0, 1]", self.min_score)));
        }
        if !(self.beta.is_finite() && self.beta > 0.0) {
            return Err(bad(format!("beta {} is not > 0", self.beta)));
        }
        if self.thresholds.len() != steps || self.times_s.len() != steps || self.score.len() != steps {
            return Err(bad(format!(
                "{} thresholds, {} scores and {} times for a network of {steps} steps",
                self.thresholds.len(),
                self.score.len(),
                self.times_s.len()
            )));
        }
        if let Some((t, th)) = self.thresholds.iter().enumerate().find(|(_, th)| !(**th > 0.0 && **th <= 1.0)) {
            return Err(bad(format!("threshold of step {t} is {th}, not in (0, 1]")));
        }
        Ok(())
    }

    /// Writes `path` (temporary name, then rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        let path = path.to_path_buf();
        let text =
            serde_json::to_string_pretty(self).map_err(|cause| NetError::Metadata { path: path.clone(), cause })?;
        foresee_io::atomic::write_bytes_atomic(&path, text.as_bytes())
            .map_err(|cause| NetError::Io { path: path.clone(), cause })?;
        Ok(())
    }

    /// Reads `path` and checks it against a network of `steps` steps.
    pub fn load(path: &Path, steps: usize) -> Result<Calibration> {
        Ok(Self::load_with_bytes(path, steps)?.0)
    }

    /// [`Calibration::load`], also returning the file's bytes (to fingerprint what was read).
    pub fn load_with_bytes(path: &Path, steps: usize) -> Result<(Calibration, Vec<u8>)> {
        let path = path.to_path_buf();
        let bytes = std::fs::read(&path).map_err(|cause| NetError::Io { path: path.clone(), cause })?;
        let c: Calibration =
            serde_json::from_slice(&bytes).map_err(|cause| NetError::Metadata { path: path.clone(), cause })?;
        c.validate(&path, steps)?;
        Ok((c, bytes))
    }

    /// A Markdown table: step, τ*, gain, precision/recall/F_β at τ* and at the target.
    pub fn markdown(&self) -> String {
        let pct = |v: f64| if v.is_finite() { format!("{:.1}", 100.0 * v) } else { "-".into() };
        let mut s = format!(
            "| t (s) | τ* | gain | P@τ* | R@τ* | F{1}@τ* | P@{0} | R@{0} |\n|---:|---:|---:|---:|---:|---:|---:|---:|\n",
            self.target, self.beta
        );
        for (i, g) in self.gains().into_iter().enumerate() {
            s += &format!(
                "| {:.1} | {:.2} | {g:.2} | {} | {} | {} | {} | {} |\n",
                self.times_s[i],
                self.thresholds[i],
                pct(self.precision[i]),
                pct(self.recall[i]),
                pct(self.score[i]),
                pct(self.precision_at_target[i]),
                pct(self.recall_at_target[i])
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foresee_sogm::metrics::{N_THRESHOLDS, PrCounts, threshold};

    fn scores_of(counts: &[PrCounts]) -> MethodScores {
        MethodScores {
            name: "net".into(),
            ap: counts.iter().map(PrCounts::ap).collect(),
            ap_original: counts.iter().map(PrCounts::ap_original).collect(),
            mse: counts.iter().map(PrCounts::mse).collect(),
            curves: counts.iter().map(PrCounts::curve).collect(),
        }
    }

    /// A step whose positives all score 0.2 and negatives 0.05: every threshold from 0.05 to
    /// just under 0.2 separates them perfectly; the highest, `threshold(80)` (1 − 0.8 in f32,
    /// a hair under 0.2), is chosen, F1 = 1, and its gain makes the positives (and only them)
    /// exceed 0.4. A second step with a
    /// confident network keeps a threshold above 0.4 (a gain below 1); a third without
    /// positives keeps the target.
    #[test]
    fn thresholds_separate_positives_and_gains_map_them_onto_the_target() {
        let mut a = PrCounts::default();
        a.add(&[0.2, 0.2, 0.05, 0.05, 0.05], &[1.0, 1.0, 0.0, 0.0, 0.0]);
        let mut b = PrCounts::default();
        b.add(&[0.9, 0.6], &[1.0, 0.0]);
        let mut c = PrCounts::default();
        c.add(&[0.3, 0.1], &[0.0, 0.0]);
        let cal =
            Calibration::from_scores(&[0.1, 0.2, 0.3], &scores_of(&[a, b, c]), 0.4, 1.0, 5, vec!["s".into()]).unwrap();
        assert_eq!(cal.thresholds[0], threshold(80));
        assert!((cal.thresholds[0] - 0.2).abs() < 1e-6, "{:?}", cal.thresholds);
        assert_eq!((cal.score[0], cal.precision[0], cal.recall[0]), (1.0, 1.0, 1.0));
        assert!((cal.thresholds[1] - 0.89).abs() < 1e-6, "{:?}", cal.thresholds);
        assert_eq!(cal.thresholds[2], 0.4);
        assert_eq!(cal.gains()[2], 1.0);
        // every value is finite, so the file reads back (JSON has no NaN)
        let tmp = tempfile::tempdir().unwrap();
        cal.save(&tmp.path().join(FILE)).unwrap();
        assert_eq!(Calibration::load(&tmp.path().join(FILE), 3).unwrap(), cal);
        // a minimum score drops the steps below it (the third has F1 0)
        let strict = cal.clone().with_min_score(0.5).unwrap();
        assert_eq!(strict.gains()[..2], cal.gains()[..2]);
        assert_eq!(strict.gains()[2], 0.0);
        assert!(cal.clone().with_min_score(1.5).is_err());
        // at 0.4 the first step detects nothing: recall 0
        assert_eq!(cal.recall_at_target[0], 0.0);
        // applied to a [3 steps, 3 classes, 1 × 5] output
        let plane = 5;
        let mut future = vec![0.0f32; 3 * 3 * plane];
        future[2 * plane..3 * plane].copy_from_slice(&[0.2, 0.2, 0.05, 0.05, 0.05]);
        future[(3 + 2) * plane..(3 + 2) * plane + 2].copy_from_slice(&[0.9, 0.6]);
        future[0] = 0.7; // a permanent probability: untouched
        cal.apply(&mut future, plane);
        let risky: Vec<bool> = future[2 * plane..3 * plane].iter().map(|&p| p > 0.4).collect();
        assert_eq!(risky, [true, true, false, false, false]);
        assert!(future[(3 + 2) * plane] > 0.4 && future[(3 + 2) * plane + 1] < 0.4);
        assert_eq!(future[0], 0.7);
        assert!(future.iter().all(|&p| p <= 1.0));
    }

    /// The chosen threshold is the brute-force maximum of F_β over the 100 thresholds, on
    /// random scores, for F1 and F0.5 (which chooses a higher threshold: fewer, surer cells).
    #[test]
    fn threshold_is_the_brute_force_f_beta_maximum() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let probs: Vec<f32> = (0..2000).map(|_| rng.random::<f32>().powi(3)).collect();
        let labels: Vec<f32> = probs.iter().map(|&p| f32::from(u8::from(rng.random::<f32>() < p))).collect();
        let mut counts = PrCounts::default();
        counts.add(&probs, &labels);
        let mut chosen = Vec::new();
        for beta in [1.0, 0.5] {
            let cal = Calibration::from_scores(&[1.0], &scores_of(std::slice::from_ref(&counts)), 0.4, beta, 1, vec![])
                .unwrap();
            let mut best = (0.0, 0.0f32);
            for i in 0..N_THRESHOLDS {
                let th = threshold(i);
                let tp = probs.iter().zip(&labels).filter(|(p, l)| **p > th && **l > 0.01).count() as f64;
                let pp = probs.iter().filter(|p| **p > th).count() as f64;
                let pos = labels.iter().filter(|l| **l > 0.01).count() as f64;
                let f = if pp > 0.0 { f_beta(beta, tp / pp, tp / pos) } else { 0.0 };
                if f > best.0 {
                    best = (f, th);
                }
            }
            assert_eq!(cal.thresholds[0], best.1, "β = {beta}");
            assert!((cal.score[0] - best.0).abs() < 1e-12);
            chosen.push(best.1);
        }
        assert!(chosen[1] > chosen[0], "{chosen:?}");
        assert!((f_beta(1.0, 0.5, 0.25) - 1.0 / 3.0).abs() < 1e-12);
        assert!((f_beta(0.5, 0.5, 0.25) - 1.25 * 0.125 / 0.375).abs() < 1e-12);
    }

    #[test]
    fn save_load_round_trip_and_typed_errors() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        std::fs::create_dir_all(&dir).unwrap();
        let mut a = PrCounts::default();
        a.add(&[0.3, 0.1], &[1.0, 0.0]);
        let cal = Calibration::from_scores(&[0.1], &scores_of(&[a]), 0.4, 1.0, 2, vec!["s".into()]).unwrap();
        let path = dir.join(FILE);
        cal.save(&path).unwrap();
        assert_eq!(Calibration::load(&path, 1).unwrap(), cal);
        let e = Calibration::load(&path, 40).unwrap_err().to_string();
        assert!(e.contains("calibration.json") && e.contains("40 steps"), "{e}");
        let mut bad = cal.clone();
        bad.thresholds[0] = 0.0;
        bad.save(&path).unwrap();
        let e = Calibration::load(&path, 1).unwrap_err().to_string();
        assert!(e.contains("step 0"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
        let e = Calibration::load(&path, 1).unwrap_err().to_string();
        assert!(e.contains("calibration.json"), "{e}");
        assert!(Calibration::from_scores(&[0.1], &scores_of(&[PrCounts::default()]), 0.0, 1.0, 0, vec![]).is_err());
    }
}
