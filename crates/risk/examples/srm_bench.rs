//! SRM conversion time: the fast implementation against the direct dense convolution
//! (`foresee_risk::naive`), same input, same process. 40 × 95 × 95 SOGM, 12 cm cells.
//!
//! `cargo run --release -p foresee-risk --example srm_bench`
#![allow(clippy::unwrap_used)]

use std::time::Instant;

use foresee_core::Stamp;
use foresee_risk::naive::compute_srm_naive;
use foresee_risk::{SrmComputer, SrmConfig};
use foresee_sogm::{Sogm, SogmClass, SogmGeometry};

/// An indoor-like SOGM: a corridor's walls, a few chairs, and five walking people whose
/// predicted occupancy spreads and fades with time (as network predictions do).
fn scene() -> Sogm {
    let (t_steps, n) = (40, 95);
    let mut sogm = Sogm::zeros(Stamp(0), &SogmGeometry { cells: n, cell_m: 0.12, t_steps, dt_s: 0.1 }, [-5.7, -5.7]);
    for t in 0..t_steps {
        for i in 0..n {
            for wall in [10, 84] {
                let k = sogm.index(t, SogmClass::Permanent, wall, i);
                sogm.data[k] = 0.95;
            }
        }
        for (r, c) in [(30, 30), (60, 70), (20, 75)] {
            blob(&mut sogm, t, SogmClass::Movable, (r as f64, c as f64), 2.0, 0.8);
        }
        let time = (t + 1) as f64 * 0.1;
        let people = [((20.0, 10.0), (0.0, 1.2)), ((50.0, 80.0), (0.0, -1.0)), ((70.0, 40.0), (0.8, 0.6))];
        let more = [((40.0, 50.0), (-0.9, 0.0)), ((60.0, 15.0), (0.3, 1.0))];
        for ((r, c), (vr, vc)) in people.into_iter().chain(more) {
            let pos = (r + vr * time / 0.12, c + vc * time / 0.12);
            let radius = 2.5 + 4.0 * time;
            blob(&mut sogm, t, SogmClass::Dynamic, pos, radius, 0.9 / (1.0 + time));
        }
    }
    sogm
}

fn blob(sogm: &mut Sogm, t: usize, class: SogmClass, (r0, c0): (f64, f64), radius: f64, peak: f64) {
    for r in 0..sogm.h {
        for c in 0..sogm.w {
            let d = ((r as f64 - r0).powi(2) + (c as f64 - c0).powi(2)).sqrt();
            let v = (peak * (1.0 - d / radius)).max(0.0) as f32;
            let k = sogm.index(t, class, r, c);
            sogm.data[k] = sogm.data[k].max(v);
        }
    }
}

fn main() {
    let sogm = scene();
    let risky: usize =
        (0..sogm.t_steps).map(|t| sogm.layer(t, SogmClass::Dynamic).iter().filter(|&&p| p > 0.4).count()).sum();
    println!("SOGM 40x95x95, {risky} dynamic cells above tau_risk (of {})", 40 * 95 * 95);
    for (name, cfg) in [("paper", SrmConfig::paper()), ("original", SrmConfig::original())] {
        let mut computer = SrmComputer::new(cfg.clone()).unwrap();
        let _ = computer.compute(&sogm).unwrap();
        let fast: Vec<f64> = (0..50)
            .map(|_| {
                let t0 = Instant::now();
                std::hint::black_box(computer.compute(&sogm).unwrap());
                t0.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        let t0 = Instant::now();
        let naive = compute_srm_naive(&sogm, &cfg);
        let naive_ms = t0.elapsed().as_secs_f64() * 1e3;
        let fast_map = computer.compute(&sogm).unwrap();
        let max_err = fast_map.data.iter().zip(&naive.data).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        let fast_ms = foresee_core::bench::median(&fast);
        println!(
            "{name:>8}: fast {fast_ms:7.2} ms (median of 50) | direct convolution {naive_ms:8.1} ms | speed-up x{:.0} | max |diff| {max_err:.1e}",
            naive_ms / fast_ms
        );
    }
}
