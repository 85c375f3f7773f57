//! Bilinear sampling of the risk map and its gradient; peak extraction.
#![allow(clippy::unwrap_used)]

use foresee_core::Stamp;
use foresee_risk::{PeakConfig, RiskMap, TimeLookup, risk_peaks};

fn ramp_map() -> RiskMap {
    // Layer l, cell (r, c): value = 0.01 * (l + 1) * (c + 2r) / 10, bounded by 1.
    let (h, w, layers) = (10, 12, 5);
    let mut data = vec![0.0f32; layers * h * w];
    for l in 0..layers {
        for r in 0..h {
            for c in 0..w {
                data[(l * h + r) * w + c] = 0.01 * (l as f32 + 1.0) * (c as f32 + 2.0 * r as f32) / 3.0;
            }
        }
    }
    RiskMap { stamp: Stamp(0), h, w, cell_m: 0.5, origin_xy: [1.0, -2.0], dt_s: 0.1, dyn_t0_s: 0.1, data }
}

#[test]
fn bilinear_hits_cell_values_at_centres_and_linear_gradient() {
    let map = ramp_map();
    let [x, y] = map.cell_center(3, 4);
    let s = map.sample_static(x, y);
    assert!((s.value - f64::from(map.layer(0)[3 * 12 + 4])).abs() < 1e-6);
    // Value is linear in c and r: gradient = slope / cell.
    let s = map.sample_static(x + 0.13, y + 0.21);
    let (gx, gy) = (0.01 / 3.0 / 0.5, 0.02 / 3.0 / 0.5);
    assert!((s.grad_xy[0] - gx).abs() < 1e-6 && (s.grad_xy[1] - gy).abs() < 1e-6, "{:?}", s.grad_xy);
}

#[test]
fn gradient_matches_finite_differences() {
    let mut map = ramp_map();
    for (i, v) in map.data.iter_mut().enumerate() {
        *v = ((i * 7919) % 101) as f32 / 100.0;
    }
    let h = 1e-6;
    for &(x, y) in &[(2.1, -0.7), (3.33, 0.4), (5.9, 1.6)] {
        let s = map.sample_dynamic(x, y, 0.23, TimeLookup::Interpolate);
        let fx = (map.sample_dynamic(x + h, y, 0.23, TimeLookup::Interpolate).value
            - map.sample_dynamic(x - h, y, 0.23, TimeLookup::Interpolate).value)
            / (2.0 * h);
        let fy = (map.sample_dynamic(x, y + h, 0.23, TimeLookup::Interpolate).value
            - map.sample_dynamic(x, y - h, 0.23, TimeLookup::Interpolate).value)
            / (2.0 * h);
        assert!((s.grad_xy[0] - fx).abs() < 1e-4 && (s.grad_xy[1] - fy).abs() < 1e-4);
    }
}

#[test]
fn time_interpolation_and_horizon() {
    let map = ramp_map();
    let [x, y] = map.cell_center(2, 2);
    let at = |t| map.sample_dynamic(x, y, t, TimeLookup::Interpolate).value;
    let layer = |k: usize| f64::from(map.layer(1 + k)[2 * 12 + 2]);
    assert!((at(0.1) - layer(0)).abs() < 1e-6);
    assert!((at(0.25) - 0.5 * (layer(1) + layer(2))).abs() < 1e-6);
    assert!((at(0.0) - layer(0)).abs() < 1e-6, "before the first layer: first layer");
    assert_eq!(at(0.6), 0.0, "past the horizon: no dynamic risk");
}

#[test]
fn original_lookup_has_the_off_by_one_layer() {
    let map = ramp_map();
    let [x, y] = map.cell_center(2, 2);
    let layer = |k: usize| f64::from(map.layer(1 + k)[2 * 12 + 2]);
    // t = 0.2 s → round(2) = storage layer 2 = SOGM layer 2 = prediction for 0.3 s.
    let v = map.sample_dynamic(x, y, 0.2, TimeLookup::OriginalNearest).value;
    assert!((v - layer(2)).abs() < 1e-6);
    assert_eq!(map.sample_dynamic(x, y, 0.05, TimeLookup::OriginalNearest).value, 0.0);
}

#[test]
fn outside_is_zero() {
    let map = ramp_map();
    assert_eq!(map.sample_static(-10.0, 0.0).value, 0.0);
    assert_eq!(map.sample_static(f64::NAN, 0.0).value, 0.0);
}

#[test]
fn peaks_at_blob_centres() {
    let (h, w) = (20, 20);
    let mut data = vec![0.0f32; 3 * h * w];
    for (pr, pc) in [(5usize, 5usize), (14, 12)] {
        for r in 0..h {
            for c in 0..w {
                let d2 = (r as f32 - pr as f32).powi(2) + (c as f32 - pc as f32).powi(2);
                let v = (1.0 - d2.sqrt() / 4.0).max(0.0);
                let i = (2 * h + r) * w + c;
                data[i] = data[i].max(v);
            }
        }
    }
    let map = RiskMap { stamp: Stamp(0), h, w, cell_m: 0.1, origin_xy: [0.0, 0.0], dt_s: 0.1, dyn_t0_s: 0.1, data };
    let peaks = risk_peaks(&map, &PeakConfig { time_s: 0.2, ..PeakConfig::default() });
    assert_eq!(peaks.len(), 2, "{peaks:?}");
    assert!((peaks[0][0] - 0.55).abs() < 1e-9 && (peaks[0][1] - 0.55).abs() < 1e-9);
    assert!((peaks[1][0] - 1.25).abs() < 1e-9 && (peaks[1][1] - 1.45).abs() < 1e-9);
}
