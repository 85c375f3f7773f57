//! A fixed workload for instruction counting: `frames` scans of the bench atrium (see
//! `lidar_bench`) with one caster on the calling thread, e.g.
//! `valgrind --tool=callgrind target/release/examples/lidar_profile 5 bvh`.
//!
//! Casters: `bvh` (the default; the column-wise static caster where it applies) and
//! `bvh3d` (the 3D BVH traversal for every ray).

use foresee_core::PointCloud;
use foresee_lidar::synthetic::{Atrium, atrium_statics};
use foresee_lidar::{Bvh, FrameRequest, LidarConfig, RayByRay, RayCaster, ScanScratch, noise_key, scan_frame};

fn run<C: RayCaster + Sync>(caster: &C, frames: u64) -> u64 {
    let config = LidarConfig::default();
    let scene = Atrium::new(70, 1.0, 7);
    let mut out = PointCloud::default();
    let mut scratch = ScanScratch::default();
    let mut returns = 0;
    for f in 0..frames {
        let request = FrameRequest { start_s: f as f64 * config.period_s(), noise_key: noise_key(1, f) };
        match scan_frame(&config, caster, &scene, request, &mut out, &mut scratch) {
            Ok(stats) => returns += stats.returns,
            Err(e) => {
                eprintln!("scan failed: {e}");
                std::process::exit(1);
            }
        }
    }
    returns
}

fn main() {
    let frames: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(5);
    let which = std::env::args().nth(2).unwrap_or_else(|| "bvh".to_string());
    let bvh = Bvh::new(atrium_statics(40, 7));
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
        Ok(pool) => pool,
        Err(e) => {
            eprintln!("thread pool: {e}");
            std::process::exit(1);
        }
    };
    let returns = match which.as_str() {
        "bvh" => pool.install(|| run(&bvh, frames)),
        "bvh3d" => pool.install(|| run(&RayByRay(&bvh), frames)),
        other => {
            eprintln!("unknown caster {other} (bvh, bvh3d)");
            std::process::exit(2);
        }
    };
    println!("{frames} frames with {which}: {returns} returns");
}
