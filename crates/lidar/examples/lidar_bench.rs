//! Lidar throughput on a synthetic atrium (25 × 20 m, walls and pillars, 40 tables with
//! 4 chairs each, 70 walking pedestrians, the sensor driving at 1 m/s):
//! `cargo run --release -p foresee-lidar --example lidar_bench [frames]`.
//!
//! Reports rays/s and frames/s of the BVH caster (column-wise 2.5D casting of the level
//! sensor's columns) on 1 thread and on all threads, of the same BVH traversed in 3D ray
//! by ray (`RayByRay`, the previous caster), and of the brute-force caster (fewer
//! frames), all in the same run, with the speed-up ratios.

use foresee_core::PointCloud;
use foresee_lidar::synthetic::{Atrium, atrium_statics};
use foresee_lidar::{
    BruteForce, Bvh, FrameRequest, LidarConfig, RayByRay, RayCaster, ScanScratch, noise_key, scan_frame,
};
use std::time::Instant;

/// Scans `frames` consecutive frames; returns (seconds, rays, returns).
fn run<C: RayCaster + Sync>(config: &LidarConfig, caster: &C, scene: &Atrium, frames: u64) -> (f64, u64, u64) {
    let mut out = PointCloud::default();
    let mut scratch = ScanScratch::default();
    let (mut rays, mut returns) = (0, 0);
    let start = Instant::now();
    for f in 0..frames {
        let request = FrameRequest { start_s: f as f64 * config.period_s(), noise_key: noise_key(1, f) };
        match scan_frame(config, caster, scene, request, &mut out, &mut scratch) {
            Ok(stats) => {
                rays += stats.rays;
                returns += stats.returns;
            }
            Err(e) => {
                eprintln!("scan failed: {e}");
                std::process::exit(1);
            }
        }
    }
    (start.elapsed().as_secs_f64(), rays, returns)
}

fn report(name: &str, (secs, rays, returns): (f64, u64, u64), frames: u64) -> f64 {
    let rate = rays as f64 / secs;
    println!(
        "{name:<28} {frames:>4} frames  {:>8.2} ms/frame  {:>7.1} frames/s  {:>6.2} M rays/s  ({:.1} % returns)",
        1e3 * secs / frames as f64,
        frames as f64 / secs,
        rate * 1e-6,
        100.0 * returns as f64 / rays as f64
    );
    rate
}

fn main() {
    let frames: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(50);
    let config = LidarConfig::default();
    let statics = atrium_statics(40, 7);
    let scene = Atrium::new(70, 1.0, 7);
    let t0 = Instant::now();
    let bvh = Bvh::new(statics.clone());
    println!(
        "scene: {} static solids (BVH {:?} binary/4-wide nodes, built in {:.2} ms), 70 pedestrians × {} solids",
        statics.len(),
        bvh.node_count(),
        1e3 * t0.elapsed().as_secs_f64(),
        foresee_lidar::BODY_SOLIDS
    );
    let brute = BruteForce::new(statics);
    let threads = rayon::current_num_threads();
    let single = match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
        Ok(pool) => pool,
        Err(e) => {
            eprintln!("thread pool: {e}");
            std::process::exit(1);
        }
    };
    run(&config, &bvh, &scene, 3); // warm-up
    let bvh1 = report("BVH, 1 thread", single.install(|| run(&config, &bvh, &scene, frames)), frames);
    let bvh3d =
        report("BVH 3D ray by ray, 1 thread", single.install(|| run(&config, &RayByRay(&bvh), &scene, frames)), frames);
    let name = format!("BVH, {threads} threads");
    let bvhn = report(&name, run(&config, &bvh, &scene, frames), frames);
    let brute_frames = (frames / 10).max(2);
    let brute1 =
        report("brute force, 1 thread", single.install(|| run(&config, &brute, &scene, brute_frames)), brute_frames);
    let same = single.install(|| run(&config, &bvh, &scene, brute_frames));
    let same = report("BVH, 1 thread, same frames", same, brute_frames);
    println!("speed-up column-wise / 3D BVH (1 thread): {:.2}×", bvh1 / bvh3d);
    println!("speed-up BVH / brute force (1 thread, same frames): {:.1}×", same / brute1);
    println!("speed-up {threads} threads / 1 thread (BVH): {:.2}×", bvhn / bvh1);
    println!("real-time factor of the lidar alone (1 thread, 10 Hz): {:.1}×", bvh1 / (32.0 * 1024.0 * 10.0));
}
