//! Crowd step cost per simulated second and real-time factor of crowd + robot, with the
//! O(n²) neighbour search as the in-run baseline.
//!
//! `cargo run --release -p foresee-sim --example crowd_bench [world] [seconds]`

use foresee_sim::crowd::{Crowd, NeighbourSearch};
use foresee_sim::{CrowdConfig, SimConfig, Simulation, builtin_world};
use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use std::time::Instant;

fn crowd_seconds(world: &Arc<foresee_sim::WorldInstance>, search: NeighbourSearch, sim_s: f64) -> (f64, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut crowd = Crowd::spawn(world.clone(), CrowdConfig::flow2(), Some(world.robot_start), &mut rng);
    crowd.set_neighbour_search(search);
    let steps = (sim_s * 60.0) as usize;
    let t = Instant::now();
    for _ in 0..steps {
        crowd.step(1.0 / 60.0, Some((world.robot_start, Vector2::zeros())), &mut rng);
    }
    (t.elapsed().as_secs_f64(), crowd.len())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("atrium", String::as_str);
    let sim_s: f64 = args.get(2).map_or(Ok(60.0), |s| s.parse())?;
    let world = builtin_world(name)?;
    let instance = Arc::new(world.instantiate(1)?);
    let (grid_s, n) = crowd_seconds(&instance, NeighbourSearch::Grid, sim_s);
    let (brute_s, _) = crowd_seconds(&instance, NeighbourSearch::BruteForce, sim_s);
    println!("world {name}, {n} actors, {sim_s} s simulated at 60 Hz");
    println!(
        "crowd step, spatial hash : {:8.3} ms per simulated s ({:.2} % of real time)",
        grid_s / sim_s * 1e3,
        grid_s / sim_s * 100.0
    );
    println!(
        "crowd step, brute force  : {:8.3} ms per simulated s ({:.2} % of real time)",
        brute_s / sim_s * 1e3,
        brute_s / sim_s * 100.0
    );
    println!("brute force / hash       : {:8.2}x", brute_s / grid_s);
    let mut sim = Simulation::from_instance(instance, SimConfig::paper(), 1)?;
    let t = Instant::now();
    sim.run_until(sim_s);
    let wall = t.elapsed().as_secs_f64();
    println!(
        "crowd + robot + tour     : {:8.3} ms per simulated s, real-time factor {:.0}x",
        wall / sim_s * 1e3,
        sim_s / wall
    );
    Ok(())
}
