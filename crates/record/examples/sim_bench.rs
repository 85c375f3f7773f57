//! The whole simulator loop on one core: crowd at 60 Hz + lidar at 10 Hz + recording to
//! disk, in the Atrium with Flow2 density (~70 people). Prints the real-time factor and
//! its split, and the lidar's rays per second against the brute-force caster measured in
//! the same run on the same scene.
//!
//! `cargo run --release -p foresee-record --example sim_bench [seconds] [threads]`
#![allow(clippy::unwrap_used)]

use foresee_io::Dataset;
use foresee_lidar::{BruteForce, Bvh, FrameRequest, LidarConfig, ScanScratch, scan_frame};
use foresee_record::scene::{HistoryScene, Snapshot};
use foresee_record::{RecordOptions, SessionKind, record_session};
use foresee_sim::{SimConfig, Simulation, builtin_world};
use std::sync::Arc;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(30.0);
    let threads: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let ds = Dataset::create(dir.path()).unwrap();
    let world = builtin_world("atrium").unwrap();
    let mut opts = RecordOptions::new("atrium", world.clone(), SessionKind::Crowd, 7, seconds);
    opts.warmup_s = 0.0;
    let start = Instant::now();
    let s = pool.install(|| record_session(&ds, &opts, &mut |_, _| {}).unwrap());
    let wall = start.elapsed().as_secs_f64();
    let sim_s = s.frames as f64 * opts.lidar.period_s();
    println!(
        "simulator loop, {threads} thread(s): {} s of Atrium with {} people, {} frames, {:.1} M points",
        sim_s,
        s.actors,
        s.frames,
        s.points as f64 / 1e6
    );
    println!("  wall {:.2} s → real-time factor {:.1}×", wall, sim_s / wall);
    println!(
        "  split: crowd+robot {:.2} s ({:.0} %), lidar {:.2} s ({:.0} %), writing {:.2} s ({:.0} %), other {:.2} s",
        s.sim_wall_s,
        100.0 * s.sim_wall_s / wall,
        s.scan_wall_s,
        100.0 * s.scan_wall_s / wall,
        s.write_wall_s,
        100.0 * s.write_wall_s / wall,
        wall - s.sim_wall_s - s.scan_wall_s - s.write_wall_s
    );
    let rays = s.frames as f64 * opts.lidar.columns as f64 * opts.lidar.beams() as f64;
    println!("  lidar: {:.2} M rays/s (BVH, in the loop)", rays / s.scan_wall_s / 1e6);

    // Same scene, brute force vs BVH, a few frames.
    let instance = Arc::new(world.instantiate(7).unwrap());
    let mut sim = Simulation::from_instance(instance.clone(), SimConfig::paper(), 7).unwrap();
    let mut snaps = vec![];
    for _ in 0..7 {
        snaps.push(Snapshot {
            t_s: sim.time_s(),
            world_from_base: sim.world_from_base(),
            actors: sim.actor_states().to_vec(),
        });
        sim.step();
    }
    let lidar = LidarConfig::default();
    let scene = HistoryScene { snapshots: &snaps, base_from_sensor: lidar.base_from_sensor() };
    let bvh = Bvh::new(instance.solids.clone());
    let brute = BruteForce::new(instance.solids.clone());
    let mut cloud = foresee_core::PointCloud::default();
    let mut scratch = ScanScratch::default();
    let time = |f: &mut dyn FnMut()| {
        let t = Instant::now();
        f();
        t.elapsed().as_secs_f64()
    };
    let n = 3;
    let t_bvh = pool.install(|| {
        time(&mut || {
            for k in 0..n {
                scan_frame(&lidar, &bvh, &scene, FrameRequest { start_s: 0.0, noise_key: k }, &mut cloud, &mut scratch)
                    .unwrap();
            }
        })
    });
    let t_brute = pool.install(|| {
        time(&mut || {
            for k in 0..n {
                scan_frame(
                    &lidar,
                    &brute,
                    &scene,
                    FrameRequest { start_s: 0.0, noise_key: k },
                    &mut cloud,
                    &mut scratch,
                )
                .unwrap();
            }
        })
    });
    let rays = n as f64 * lidar.columns as f64 * lidar.beams() as f64;
    println!(
        "  lidar on {} static solids + {} people: BVH {:.2} M rays/s, brute force {:.2} M rays/s → BVH {:.1}× faster",
        instance.solids.len(),
        s.actors,
        rays / t_bvh / 1e6,
        rays / t_brute / 1e6,
        t_brute / t_bvh
    );
}
