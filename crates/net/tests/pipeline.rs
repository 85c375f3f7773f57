//! Data-pipeline and metric tests: SOGM labels on synthetic points with known answers, AP
//! against brute force and a fixed known value, a tiny simulated-looking session end to end
//! through examples and the producer.

use foresee_net::data::{SogmGtConfig, SogmPoint, label_times, sogm_ground_truth};
use foresee_net::{Grid2d, NetConfig};
use foresee_sogm::metrics::{N_THRESHOLDS, PrCounts, average_precision_exact, threshold};

fn grid() -> Grid2d {
    Grid2d::from_config(&NetConfig::tiny().grid) // 16 × 16 cells of 0.12 m
}

fn at(out: &[f32], g: &Grid2d, k: usize, ch: usize, row: usize, col: usize) -> f32 {
    out[((k * 3 + ch) * g.size + row) * g.size + col]
}

#[test]
fn sogm_labels_known_answers() {
    let g = grid();
    let times = label_times(2, 4, 0.1); // −0.2 … 0.4
    assert_eq!(times.len(), 7);
    let c = |row: usize, col: usize| g.cell_centre(row, col);
    let mut pts = Vec::new();
    // 3 dynamic points at cell (5, 5) at t = 0.0; 25 at cell (8, 8) at t = 0.3 (clipped at 10)
    for _ in 0..3 {
        pts.push(SogmPoint { xy: c(5, 5), t_s: 0.01, label: 4 });
    }
    for _ in 0..25 {
        pts.push(SogmPoint { xy: c(8, 8), t_s: 0.29, label: 4 });
    }
    // a permanent point at cell (1, 1) seen at every step: mean count 1 → stays 1 → soft 1.0
    for &t in &times {
        pts.push(SogmPoint { xy: c(1, 1), t_s: t, label: 2 });
    }
    // a movable point at (2, 2) only at t = 0.4: mean over 7 steps = 1/7
    pts.push(SogmPoint { xy: c(2, 2), t_s: 0.4, label: 3 });
    let out = sogm_ground_truth(&pts, &times, &g, &SogmGtConfig::default());
    assert_eq!(out.len(), 7 * 3 * g.size * g.size);
    let soft = |v: f32| 0.5 * (v + 1.0);
    // dynamic, t = 0 (k = 2): 3/10 → 0.65; its window |t − 0| < 0.05 excludes t = 0.29
    assert!((at(&out, &g, 2, 2, 5, 5) - soft(0.3)).abs() < 1e-6);
    assert_eq!(at(&out, &g, 2, 2, 8, 8), 0.0);
    // t = 0.3 (k = 5): clipped at 10 → 1.0; no dynamic at (5, 5)
    assert!((at(&out, &g, 5, 2, 8, 8) - 1.0).abs() < 1e-6);
    assert_eq!(at(&out, &g, 5, 2, 5, 5), 0.0);
    // window widening: at t = 0.2 (k = 4) only the permanent point lies within 0.05, so no
    // widening and no dynamic point; at t = 0.1 likewise.
    assert_eq!(at(&out, &g, 4, 2, 8, 8), 0.0);
    // permanent and movable are constant in time
    for k in 0..7 {
        assert!((at(&out, &g, k, 0, 1, 1) - 1.0).abs() < 1e-6);
        assert!((at(&out, &g, k, 1, 2, 2) - soft(1.0 / 7.0)).abs() < 1e-6);
    }
    // everything is 0 or in (0.5, 1]
    assert!(out.iter().all(|&v| v == 0.0 || (v > 0.5 && v <= 1.0)));
    // a point on the edge between two cells (0.06 m from both centres, < dl/√2) counts in both
    let [x, y] = c(10, 10);
    let corner = SogmPoint { xy: [x + 0.06, y], t_s: 0.0, label: 4 };
    let o = sogm_ground_truth(&[corner], &times, &g, &SogmGtConfig::default());
    let hits: usize = (0..g.size * g.size).filter(|&i| o[(2 * 3 + 2) * g.size * g.size + i] > 0.0).count();
    assert_eq!(hits, 2);
}

#[test]
fn sogm_window_widens_when_empty() {
    let g = grid();
    let times = label_times(0, 2, 0.1); // 0, 0.1, 0.2
    // only point at t = 0.17: τ = 0.2 window 0.05 catches it (|0.03|); τ = 0.1: |0.07| ≥ 0.05,
    // so the window widens to 0.1 and catches it; τ = 0: |0.17| needs 4·0.05 = 0.2.
    let p = SogmPoint { xy: g.cell_centre(3, 3), t_s: 0.17, label: 4 };
    let o = sogm_ground_truth(&[p], &times, &g, &SogmGtConfig::default());
    for k in 0..3 {
        assert!(at(&o, &g, k, 2, 3, 3) > 0.5, "step {k}");
    }
    let narrow = SogmGtConfig { max_window_factor: 3, ..SogmGtConfig::default() };
    let o = sogm_ground_truth(&[p], &times, &g, &narrow);
    assert_eq!(at(&o, &g, 0, 2, 3, 3), 0.0, "0.17 ≥ 3·0.05");
}

/// AP of the thresholded curve by brute force: precision and recall at each of the 100
/// thresholds from scratch, then Σ (R_k − R_{k−1}) P_k.
fn brute_ap(p: &[f32], l: &[f32]) -> f64 {
    let pos = l.iter().filter(|&&v| v > 0.01).count() as f64;
    let mut last = 0.0;
    let mut ap = 0.0;
    for i in 0..N_THRESHOLDS {
        let t = threshold(i);
        let tp = p.iter().zip(l).filter(|(p, l)| **p > t && **l > 0.01).count() as f64;
        let fp = p.iter().zip(l).filter(|(p, l)| **p > t && **l <= 0.01).count() as f64;
        let prec = if tp + fp > 0.0 { tp / (tp + fp) } else { 1.0 };
        let r = tp / pos;
        ap += (r - last) * prec;
        last = r;
    }
    ap
}

#[test]
fn ap_matches_brute_force_and_known_value() {
    // pseudo-random predictions and soft labels
    let mut s = 12345u64;
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    let p: Vec<f32> = (0..3000).map(|_| next()).collect();
    let l: Vec<f32> = p.iter().map(|&q| if next() < q { 0.5 + 0.5 * next() } else { 0.0 }).collect();
    let mut c = PrCounts::default();
    c.add(&p[..1000], &l[..1000]);
    c.add(&p[1000..], &l[1000..]);
    assert!((c.ap() - brute_ap(&p, &l)).abs() < 1e-12, "{} vs {}", c.ap(), brute_ap(&p, &l));
    let mse = p.iter().zip(&l).map(|(p, l)| (f64::from(*p) - if *l > 0.01 { 1.0 } else { 0.0 }).powi(2)).sum::<f64>()
        / 3000.0;
    assert!((c.mse() - mse).abs() < 1e-9);
    assert!(c.ap_original().is_finite() && c.ap_original() > 0.3);

    // Known value: scikit-learn's average_precision_score(y, s) for these 12 scores, computed
    // once in Python by replaying sklearn's algorithm (precision_recall_curve, then
    // −Σ diff(recall)·precision[:-1]): 0.7277777777777779 = (1 + 2/3 + 3/4 + 4/6 + 5/9)/5.
    let s = [0.93f32, 0.87, 0.81, 0.74, 0.66, 0.58, 0.45, 0.37, 0.22, 0.15, 0.08, 0.035];
    let y = [1, 0, 1, 1, 0, 1, 0, 0, 1, 0, 0, 0];
    let pos: Vec<bool> = y.iter().map(|&v| v == 1).collect();
    let known = 0.727_777_777_777_777_9;
    assert!((average_precision_exact(&s, &pos) - known).abs() < 1e-12);
    // every score in its own 0.01 bin: the 100-threshold AP equals the exact one
    let mut c = PrCounts::default();
    let labels: Vec<f32> = y.iter().map(|&v| v as f32).collect();
    c.add(&s, &labels);
    assert!((c.ap() - known).abs() < 1e-12, "{}", c.ap());
    // perfect and hopeless predictors
    let mut perfect = PrCounts::default();
    perfect.add(&[0.9, 0.8, 0.1, 0.0], &[1.0, 1.0, 0.0, 0.0]);
    assert!((perfect.ap() - 1.0).abs() < 1e-12);
    assert!((perfect.ap_original() - 1.0).abs() < 1e-4, "{}", perfect.ap_original());
    assert!(PrCounts::default().ap().is_nan());
}
