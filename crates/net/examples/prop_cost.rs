//! Where the `cpu` preset's training step goes: forward+backward of variants of it on the
//! same synthetic frame, in one process.
//!
//! `cargo run --release -p foresee-net --example prop_cost`

use burn::prelude::*;
use foresee_net::synthetic::Scene;
use foresee_net::{InputPyramid, NetConfig};

fn time(reps: usize, f: impl FnMut()) -> f64 {
    foresee_core::bench::median_ms(reps, f)
}

fn run(label: &str, config: &NetConfig, batch: usize) {
    let clouds: Vec<_> = (0..batch).map(|b| Scene::random(b as u64, 7.0).cloud(150_000, b as u64, config)).collect();
    let Ok(pyr) = InputPyramid::build(&clouds, config) else { return };
    let Ok(model) = config.init(&Device::flex().autodiff()) else { return };
    let fb = time(3, || {
        if let Ok(o) = model.forward(&pyr) {
            let loss = o.sogm_future.sum() + o.sogm_init.sum() + o.logits_3d.sum();
            let _ = loss.backward();
        }
    });
    let valid = config.init(&Device::flex()).map(|m| m.valid());
    let fw = valid.map_or(0.0, |m| {
        time(3, || {
            let _ = m.forward(&pyr).map(|o| o.sogm_future.sum().into_scalar::<f32>());
        })
    });
    println!("{label:<40} B={batch} N0={:>6} | forward {fw:7.1} ms | fwd+bwd {fb:7.1} ms", pyr.num_points());
}

fn main() {
    let cpu = NetConfig::cpu();
    run("cpu", &cpu, 1);
    let mut c = cpu.clone();
    c.propagation.steps = 1;
    run("cpu, 1 propagation step", &c, 1);
    let mut c = cpu.clone();
    c.unet.channels = vec![16, 32, 64];
    run("cpu, 2D width 16", &c, 1);
    let mut c = cpu.clone();
    c.unet.channels = vec![16, 32, 64];
    c.propagation.steps = 1;
    run("cpu, 2D width 16, 1 step", &c, 1);
    run("cpu", &cpu, 2);
}
