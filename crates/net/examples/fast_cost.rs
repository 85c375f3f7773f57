//! Where the host inference engine's time goes: `FastNet` stage times on a synthetic frame of
//! the `cpu` preset (the same frame as `prop_cost`), against burn's forward in the same run.
//!
//! `cargo run --release -p foresee-net --example fast_cost [-- REPS]`

use burn::prelude::*;
use foresee_net::inference::FastNet;
use foresee_net::synthetic::Scene;
use foresee_net::{InputPyramid, NetConfig};

fn main() {
    let reps: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    let config = NetConfig::cpu();
    let cloud = Scene::random(0, 7.0).cloud(60_000, 0, &config);
    let pyr = InputPyramid::build(std::slice::from_ref(&cloud), &config).expect("pyramid");
    let model = config.init(&Device::flex()).expect("model").valid();
    let fast = FastNet::new(&model);
    let mut rows: Vec<(&'static str, Vec<f64>)> = Vec::new();
    for rep in 0..=reps {
        let (_, stages) = fast.predict_profiled(&pyr).expect("predict");
        if rep == 0 {
            rows = stages.iter().map(|(n, _)| (*n, Vec::new())).collect();
        } else {
            for (row, (_, ms)) in rows.iter_mut().zip(stages) {
                row.1.push(ms);
            }
        }
    }
    println!(
        "host engine, {} points, {} rayon threads (median ms of {reps}):",
        pyr.num_points(),
        rayon::current_num_threads()
    );
    for (name, v) in rows {
        println!("  {name:<14} {:8.2}", foresee_core::bench::median(&v));
    }
}
