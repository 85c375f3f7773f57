//! The fast SRM against the literal sums of eqs. 3–7 on small random grids.
#![allow(clippy::unwrap_used)]

use foresee_core::Stamp;
use foresee_risk::naive::compute_srm_naive;
use foresee_risk::{SrmConfig, TimePadding, compute_srm};
use foresee_sogm::{Sogm, SogmClass, SogmError, SogmGeometry};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A SOGM with a few random blobs per class plus uniform noise (values in [0, 1]).
fn random_sogm(seed: u64, t_steps: usize, h: usize, w: usize) -> Sogm {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sogm =
        Sogm::zeros_rect(Stamp(0), &SogmGeometry { cells: w, cell_m: 0.12, t_steps, dt_s: 0.1 }, [h, w], [-1.0, 2.0]);
    for v in &mut sogm.data {
        // Mostly empty, some mid values around the thresholds, a few certain cells.
        let u: f32 = rng.random();
        *v = if u < 0.8 {
            0.0
        } else if u < 0.93 {
            rng.random_range(0.1..0.5)
        } else {
            rng.random_range(0.5..1.0)
        };
    }
    sogm
}

fn assert_close(fast: &[f32], naive: &[f32], what: &str) {
    assert_eq!(fast.len(), naive.len());
    let mut worst = 0.0f32;
    for (i, (a, b)) in fast.iter().zip(naive).enumerate() {
        let err = (a - b).abs();
        assert!(err <= 2e-4 * (1.0 + b.abs()), "{what}: index {i}: fast {a} vs naive {b}");
        worst = worst.max(err);
    }
    assert!(fast.iter().any(|&v| v > 0.05), "{what}: test data produced an empty map");
    assert!(worst.is_finite());
}

fn check(cfg: &SrmConfig, what: &str) {
    for seed in 0..3 {
        let sogm = random_sogm(seed, 7, 19, 23);
        let fast = compute_srm(&sogm, cfg).unwrap();
        let naive = compute_srm_naive(&sogm, cfg);
        assert_eq!(fast.dynamic_layers(), 7);
        assert_close(&fast.data, &naive.data, &format!("{what} seed {seed}"));
    }
}

#[test]
fn paper_matches_direct_sums() {
    check(&SrmConfig::paper(), "paper");
}

#[test]
fn paper_p1_ablation_matches_direct_sums() {
    check(&SrmConfig { power: 1.0, ..SrmConfig::paper() }, "p=1");
}

#[test]
fn no_time_diffusion_ablation_matches_direct_sums() {
    check(&SrmConfig { time_diffusion: false, ..SrmConfig::paper() }, "no time diffusion");
}

#[test]
fn replicate_padding_matches_direct_sums() {
    check(&SrmConfig { time_padding: TimePadding::Replicate, ..SrmConfig::paper() }, "replicate");
}

#[test]
fn original_variant_matches_direct_sums() {
    check(&SrmConfig::original(), "original");
}

#[test]
fn isolated_static_cell_gives_linear_decrease() {
    // One risky cell: R1 = δ, R2 = 1 at the cell, R4 = C^p, SRM = C = 1 - d·dl/d0 (eq. 7's
    // "linearly decreasing diffusion").
    let mut sogm = Sogm::zeros(Stamp(0), &SogmGeometry { cells: 31, cell_m: 0.1, t_steps: 2, dt_s: 0.1 }, [0.0, 0.0]);
    let i = sogm.index(0, SogmClass::Permanent, 15, 15);
    sogm.data[i] = 0.9;
    let cfg = SrmConfig::paper();
    let map = compute_srm(&sogm, &cfg).unwrap();
    for (r, c) in [(15, 15), (15, 18), (19, 12), (15, 25), (10, 20)] {
        let d = (((r as f64 - 15.0).powi(2) + (c as f64 - 15.0).powi(2)).sqrt()) * 0.1;
        let expected = (1.0 - d / cfg.static_range_m).max(0.0);
        let got = f64::from(map.static_layer()[r * 31 + c]);
        assert!((got - expected).abs() < 1e-4, "cell ({r},{c}): {got} vs {expected}");
    }
}

#[test]
fn normalisation_evens_out_large_and_small_areas() {
    // A 1-cell and a 5x5 risky area both peak near 1 after eq. 6 (without it the big one
    // would be far above).
    let mut sogm = Sogm::zeros(Stamp(0), &SogmGeometry { cells: 60, cell_m: 0.12, t_steps: 1, dt_s: 0.1 }, [0.0, 0.0]);
    let small = sogm.index(0, SogmClass::Dynamic, 15, 15);
    sogm.data[small] = 1.0;
    for r in 40..45 {
        for c in 40..45 {
            let i = sogm.index(0, SogmClass::Dynamic, r, c);
            sogm.data[i] = 1.0;
        }
    }
    let map = compute_srm(&sogm, &SrmConfig::paper()).unwrap();
    let layer = map.layer(1);
    let (a, b) = (layer[15 * 60 + 15], layer[42 * 60 + 42]);
    assert!((a - 1.0).abs() < 1e-4, "small area peak {a}");
    assert!((0.8..=1.0).contains(&b), "large area peak {b}");
}

#[test]
fn invalid_inputs_are_typed_errors() {
    let mut sogm = Sogm::zeros(Stamp(0), &SogmGeometry { cells: 5, cell_m: 0.12, t_steps: 2, dt_s: 0.1 }, [0.0, 0.0]);
    sogm.data[7] = f32::NAN;
    assert!(matches!(
        compute_srm(&sogm, &SrmConfig::default()),
        Err(foresee_risk::RiskError::Sogm(SogmError::NonFinite { .. }))
    ));
    sogm.data.pop();
    assert!(matches!(
        compute_srm(&sogm, &SrmConfig::default()),
        Err(foresee_risk::RiskError::Sogm(SogmError::DataSize { .. }))
    ));
    let bad = SrmConfig { power: 0.0, ..SrmConfig::default() };
    assert!(matches!(foresee_risk::SrmComputer::new(bad), Err(foresee_risk::RiskError::Config { .. })));
}

#[test]
fn config_rejects_unknown_fields_and_round_trips() {
    let cfg = SrmConfig::original();
    let text = serde_json::to_string(&cfg).unwrap();
    let back: SrmConfig = serde_json::from_str(&text).unwrap();
    assert_eq!(back, cfg);
    assert!(serde_json::from_str::<SrmConfig>(r#"{"powr": 2.0}"#).is_err());
    let partial: SrmConfig = serde_json::from_str(r#"{"power": 1.0}"#).unwrap();
    assert_eq!(partial.power, 1.0);
    assert_eq!(partial.static_range_m, 0.9);
}
