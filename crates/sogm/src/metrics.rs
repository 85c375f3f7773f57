//! SOGM precision–recall and average precision of the dynamic channel (ref §7.1).
//!
//! Pixels whose label exceeds 0.01 are positives; a prediction is positive at threshold τ
//! when p > τ, for the 100 thresholds 1.00, 0.99, …, 0.01. TP/FP/FN are summed over all
//! evaluated frames, one curve per time step (the ICRA tables' way; the T-RO tables average
//! per-frame APs instead).
//!
//! Two APs per curve:
//! * [`PrCounts::ap`]: the standard step-wise AP, Σ_k (R_k − R_{k−1})·P_k over decreasing
//!   thresholds with R_0 = 0 — scikit-learn's `average_precision_score` restricted to the 100
//!   thresholds (equal to it when no two scores share a threshold bin, see the tests);
//! * [`PrCounts::ap_original`]: the original code's variant, where the names precision and
//!   recall are swapped: with `pre` = TP/(TP+FN+1e-6) and `rec` = TP/(TP+FP+1e-6) in increasing
//!   threshold order, `rec` set to 1 where it is below 0.01 among the 10 highest thresholds, and
//!   (pre, rec) = (1, 0) prepended, AP = Σ (rec_k − rec_{k−1})·pre_k.

/// Number of thresholds.
pub const N_THRESHOLDS: usize = 100;

/// Threshold i (decreasing): 1 − i/100.
pub fn threshold(i: usize) -> f32 {
    1.0 - i as f32 / N_THRESHOLDS as f32
}

/// Label values above this are positives (ref §7.1).
pub const POSITIVE_LABEL: f32 = 0.01;

/// Threshold-wise counts of one time step.
#[derive(Clone, Debug, PartialEq)]
pub struct PrCounts {
    /// True positives at each threshold (decreasing thresholds).
    pub tp: Vec<u64>,
    /// False positives at each threshold.
    pub fp: Vec<u64>,
    /// Positives in the labels.
    pub positives: u64,
    /// Σ (p − [label > 0.01])².
    pub sq_err: f64,
    /// Pixels seen.
    pub pixels: u64,
}

impl Default for PrCounts {
    fn default() -> Self {
        Self { tp: vec![0; N_THRESHOLDS], fp: vec![0; N_THRESHOLDS], positives: 0, sq_err: 0.0, pixels: 0 }
    }
}

/// The first threshold index i with p > threshold(i), or N_THRESHOLDS when none.
fn first_positive(p: f32) -> usize {
    if p.is_nan() {
        return N_THRESHOLDS;
    }
    let mut i = ((1.0 - p) * N_THRESHOLDS as f32).floor().clamp(0.0, N_THRESHOLDS as f32) as usize;
    while i > 0 && p > threshold(i - 1) {
        i -= 1;
    }
    while i < N_THRESHOLDS && p <= threshold(i) {
        i += 1;
    }
    i
}

impl PrCounts {
    /// Adds predictions `probs` against labels `labels` (same length).
    pub fn add(&mut self, probs: &[f32], labels: &[f32]) {
        let mut pos_hist = [0u64; N_THRESHOLDS + 1];
        let mut neg_hist = [0u64; N_THRESHOLDS + 1];
        for (&p, &l) in probs.iter().zip(labels) {
            let positive = l > POSITIVE_LABEL;
            let i = first_positive(p);
            if positive {
                pos_hist[i] += 1;
                self.positives += 1;
            } else {
                neg_hist[i] += 1;
            }
            let e = f64::from(p) - f64::from(u8::from(positive));
            self.sq_err += e * e;
            self.pixels += 1;
        }
        let (mut tp, mut fp) = (0, 0);
        for i in 0..N_THRESHOLDS {
            tp += pos_hist[i];
            fp += neg_hist[i];
            self.tp[i] += tp;
            self.fp[i] += fp;
        }
    }

    /// Merges another step's counts.
    pub fn merge(&mut self, o: &PrCounts) {
        for i in 0..N_THRESHOLDS {
            self.tp[i] += o.tp[i];
            self.fp[i] += o.fp[i];
        }
        self.positives += o.positives;
        self.sq_err += o.sq_err;
        self.pixels += o.pixels;
    }

    /// (threshold, precision, recall) for each threshold, decreasing thresholds; precision is 1
    /// where nothing is predicted positive.
    pub fn curve(&self) -> Vec<(f32, f64, f64)> {
        (0..N_THRESHOLDS)
            .map(|i| {
                let (tp, fp) = (self.tp[i] as f64, self.fp[i] as f64);
                let p = if tp + fp > 0.0 { tp / (tp + fp) } else { 1.0 };
                let r = if self.positives > 0 { tp / self.positives as f64 } else { 0.0 };
                (threshold(i), p, r)
            })
            .collect()
    }

    /// Standard AP; NaN without positives.
    pub fn ap(&self) -> f64 {
        if self.positives == 0 {
            return f64::NAN;
        }
        let mut last_r = 0.0;
        let mut ap = 0.0;
        for (_, p, r) in self.curve() {
            ap += (r - last_r) * p;
            last_r = r;
        }
        ap
    }

    /// The original code's AP (see the module doc); NaN without positives.
    pub fn ap_original(&self) -> f64 {
        if self.positives == 0 {
            return f64::NAN;
        }
        let fns = |i: usize| (self.positives - self.tp[i]) as f64;
        // increasing thresholds: index N−1 … 0
        let mut pre: Vec<f64> =
            (0..N_THRESHOLDS).rev().map(|i| self.tp[i] as f64 / (fns(i) + self.tp[i] as f64 + 1e-6)).collect();
        let mut rec: Vec<f64> = (0..N_THRESHOLDS)
            .rev()
            .map(|i| self.tp[i] as f64 / (self.fp[i] as f64 + self.tp[i] as f64 + 1e-6))
            .collect();
        for r in rec.iter_mut().skip(N_THRESHOLDS - 10) {
            if *r < 0.01 {
                *r = 1.0;
            }
        }
        pre.insert(0, 1.0);
        rec.insert(0, 0.0);
        (1..pre.len()).map(|k| (rec[k] - rec[k - 1]) * pre[k]).sum()
    }

    /// Mean squared error against the binary labels.
    pub fn mse(&self) -> f64 {
        if self.pixels == 0 { f64::NAN } else { self.sq_err / self.pixels as f64 }
    }
}

/// scikit-learn's `average_precision_score` on raw scores: Σ_n (R_n − R_{n−1})·P_n over the
/// distinct scores in decreasing order (a score threshold includes all its ties). NaN without
/// positives.
pub fn average_precision_exact(scores: &[f32], positive: &[bool]) -> f64 {
    let total = positive.iter().filter(|&&p| p).count();
    if total == 0 {
        return f64::NAN;
    }
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
    let (mut tp, mut fp, mut last_r, mut ap) = (0usize, 0usize, 0.0, 0.0);
    let mut k = 0;
    while k < order.len() {
        let s = scores[order[k]];
        while k < order.len() && scores[order[k]] == s {
            if positive[order[k]] {
                tp += 1;
            } else {
                fp += 1;
            }
            k += 1;
        }
        let r = tp as f64 / total as f64;
        ap += (r - last_r) * tp as f64 / (tp + fp) as f64;
        last_r = r;
    }
    ap
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_positive_matches_definition() {
        for k in 0..=2000 {
            let p = k as f32 / 2000.0;
            let want = (0..N_THRESHOLDS).find(|&i| p > threshold(i)).unwrap_or(N_THRESHOLDS);
            assert_eq!(first_positive(p), want, "p = {p}");
        }
    }
}
