//! Metrics on hand-made trajectories with known answers.
#![allow(clippy::unwrap_used)]

use foresee_nav::metrics::{EncounterConfig, NavSample, NavThresholds, encounter_metrics, nearest_distance};
use foresee_nav::navigation_metrics;

fn line(speed: f64, heading: f64, n: usize, d: impl Fn(usize) -> f64) -> Vec<NavSample> {
    (0..n)
        .map(|i| NavSample {
            t_s: i as f64 * 0.1,
            xy: [speed * i as f64 * 0.1, 0.0],
            yaw_rad: heading,
            nearest_actor_m: d(i),
        })
        .collect()
}

#[test]
fn forward_and_backward_speeds() {
    let th = NavThresholds::default();
    let fwd = navigation_metrics(&line(0.5, 0.0, 101, |_| 5.0), Some(10.0), &th);
    assert!(fwd.reached_goal && (fwd.time_to_finish_s - 10.0).abs() < 1e-12);
    assert!((fwd.aas_mps - 0.5).abs() < 1e-9 && (fwd.als_mps - 0.5).abs() < 1e-9);
    assert_eq!((fwd.stopped_pct, fwd.backwards_pct, fwd.collision_pct, fwd.risk_pct), (0.0, 0.0, 0.0, 0.0));
    // Moving along −x while facing +x: reversing at 0.3 m/s.
    let back = navigation_metrics(&line(-0.3, 0.0, 11, |_| 5.0), None, &th);
    assert!(!back.reached_goal && (back.time_to_finish_s - 1.0).abs() < 1e-12);
    assert!((back.aas_mps - 0.3).abs() < 1e-9 && (back.als_mps + 0.3).abs() < 1e-9);
    assert!((back.backwards_pct - 100.0).abs() < 1e-9);
    // Facing +y while moving along +x: absolute speed, no linear speed.
    let side = navigation_metrics(&line(0.5, std::f64::consts::FRAC_PI_2, 11, |_| 5.0), None, &th);
    assert!((side.aas_mps - 0.5).abs() < 1e-9 && side.als_mps.abs() < 1e-9);
}

#[test]
fn stopped_half_of_the_time() {
    // 10 intervals moving at 1 m/s, then 10 standing still.
    let mut s = line(1.0, 0.0, 11, |_| 5.0);
    for i in 1..=10 {
        s.push(NavSample { t_s: 1.0 + i as f64 * 0.1, xy: [1.0, 0.0], yaw_rad: 0.0, nearest_actor_m: 5.0 });
    }
    let m = navigation_metrics(&s, Some(2.0), &NavThresholds::default());
    assert!((m.stopped_pct - 50.0).abs() < 1e-9);
    assert!((m.aas_mps - 0.5).abs() < 1e-9);
}

#[test]
fn collision_and_risk_ratios_use_centre_distances() {
    let d = [0.3, 0.5, 0.9, 1.5];
    let m = navigation_metrics(&line(0.0, 0.0, 4, |i| d[i]), None, &NavThresholds::default());
    assert!((m.collision_pct - 25.0).abs() < 1e-9, "{}", m.collision_pct);
    // 0.4 ≤ d < 1.0 (the reference code's definition, disjoint from %C).
    assert!((m.risk_pct - 50.0).abs() < 1e-9, "{}", m.risk_pct);
    assert!((m.min_actor_distance_m - 0.3).abs() < 1e-12);
    assert!((m.stopped_pct - 100.0).abs() < 1e-9);
}

#[test]
fn encounters() {
    let d = [2.5, 2.0, 1.0, 0.5, 1.2, 2.0, 2.0, 1.4, 2.0];
    let e = encounter_metrics(&d, &EncounterConfig::default());
    assert_eq!(e.encounters, 2);
    assert!((e.mean_min_distance_m - 0.95).abs() < 1e-12);
    assert!((e.mean_duration_s - 0.2).abs() < 1e-12);
    assert_eq!(e.span_frames, 6);
    assert!((e.span_s - 0.6).abs() < 1e-12);
    assert!((e.low_risk_pct - 400.0 / 6.0).abs() < 1e-9);
    assert!((e.high_risk_pct - 100.0 / 6.0).abs() < 1e-9);
    let none = encounter_metrics(&[2.0, 3.0], &EncounterConfig::default());
    assert_eq!(none.encounters, 0);
    assert!(none.mean_min_distance_m.is_nan() && none.low_risk_pct == 0.0);
    // An encounter running to the end of the sequence counts.
    let open = encounter_metrics(&[2.0, 1.0, 0.2], &EncounterConfig::default());
    assert_eq!((open.encounters, open.span_frames), (1, 2));
    assert!((nearest_distance([0.0, 0.0], &[[3.0, 4.0], [1.0, 0.0]]) - 1.0).abs() < 1e-12);
    assert!(nearest_distance([0.0, 0.0], &[]).is_infinite());
}
