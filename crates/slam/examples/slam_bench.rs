//! Localization throughput on a synthetic indoor sequence (32 beams × 1024 columns, 12 cm
//! subsampling, 600 samples), one rayon thread, with the per-stage split and baselines run in
//! the same process: voxel-grid vs kiddo k-d tree neighbour index, and brute-force NN.
//!
//! `cargo run --release -p foresee-slam --example slam_bench [frames]`
#![allow(clippy::unwrap_used)]

use foresee_core::{Iso3, Stamp};
use foresee_slam::synthetic::{Lidar, Scene, loop_trajectory};
use foresee_slam::{Map, NnIndexKind, PointMap, PointMapConfig, Preprocessor, StageTimings};
use rand::SeedableRng;
use std::time::Instant;

fn prior_map(cfg: &PointMapConfig, lidar: &Lidar, traj: &impl Fn(f64) -> Iso3, period: f64) -> Map {
    let mut map = Map::new(&cfg.map);
    let mut pre = Preprocessor::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for k in 0..40 {
        let w = traj(k as f64 * period / 40.0);
        let cloud = lidar.scan(&Scene::indoor(), 0.0, |_| w, &mut rng);
        let prep = pre.prepare(&cloud, k, &cfg.preprocess, &mut rng).unwrap();
        let (mut pts, mut nrm) = (Vec::new(), Vec::new());
        for (p, n) in prep.points.iter().zip(&prep.normals) {
            let q = w * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            let m = w.rotation * nalgebra::Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64);
            pts.push([q.x as f32, q.y as f32, q.z as f32]);
            nrm.push([m.x as f32, m.y as f32, m.z as f32]);
        }
        map.update(&pts, &nrm, &prep.scores, -1);
    }
    map
}

struct Run {
    fps: f64,
    stages: StageTimings,
    mean_err_mm: f64,
}

fn localize_all(
    cfg: &PointMapConfig,
    map: Map,
    frames: &[(foresee_core::PointCloud, Stamp)],
    truth: &[Iso3],
    init: Iso3,
) -> Run {
    let mut pm = PointMap::new_localization(cfg.clone(), map, init, false).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let mut st = StageTimings::default();
    let mut err = 0.0;
    let t = Instant::now();
    for (k, (cloud, stamp)) in frames.iter().enumerate() {
        let r = pm.localize(cloud, *stamp, None, &mut rng).unwrap();
        st.accumulate(&r.timings);
        err += (r.world_from_sensor.translation.vector - truth[k].translation.vector).norm();
    }
    let elapsed = t.elapsed().as_secs_f64();
    Run { fps: frames.len() as f64 / elapsed, stages: st, mean_err_mm: err / frames.len() as f64 * 1e3 }
}

fn main() {
    let n_frames: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(100);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    pool.install(|| {
        let lidar = Lidar::hdl32(1024);
        let (traj, period) = loop_trajectory(1.0);
        let cfg = PointMapConfig::default();
        let map = prior_map(&cfg, &lidar, &traj, period);
        let scene = Scene::indoor();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let frames: Vec<_> = (0..n_frames)
            .map(|k| {
                let t0 = k as f64 * 0.1;
                (lidar.scan(&scene, t0, &traj, &mut rng), Stamp::from_secs_f64(t0))
            })
            .collect();
        let truth: Vec<Iso3> = (0..n_frames).map(|k| traj(k as f64 * 0.1)).collect();
        let init = traj(0.1 * 1023.0 / 1024.0);
        println!("map: {} points (3 cm voxels); {} frames of {} points; 1 rayon thread", map.len(), n_frames, frames[0].0.len());

        let grid = localize_all(&cfg, map.with_index(NnIndexKind::VoxelGrid), &frames, &truth, init);
        let mut kd_cfg = cfg.clone();
        kd_cfg.map.nn_index = NnIndexKind::KdTree;
        let kd = localize_all(&kd_cfg, map.with_index(NnIndexKind::KdTree), &frames, &truth, init);
        for (name, r) in [("voxel-grid NN", &grid), ("kd-tree NN  ", &kd)] {
            let s = &r.stages;
            let per = |x: f64| x / n_frames as f64 * 1e3;
            println!(
                "{name}: {:6.1} frames/s | per frame ms: setup {:.2}, subsample {:.2}, normals {:.2}, weights {:.2}, ICP {:.2}, de-skew+map {:.2} | mean error {:.1} mm",
                r.fps,
                per(s.setup_s),
                per(s.subsample_s),
                per(s.normals_s),
                per(s.weights_s),
                per(s.icp_s),
                per(s.map_update_s),
                r.mean_err_mm
            );
        }
        println!("ratio voxel-grid / kd-tree localization throughput: {:.2}", grid.fps / kd.fps);

        // nearest-neighbour microbenchmark on the same map: queries near the surfaces
        let grid_map = map.with_index(NnIndexKind::VoxelGrid);
        let kd_map = map.with_index(NnIndexKind::KdTree);
        let queries: Vec<[f32; 3]> = map.points().iter().step_by(7).take(20_000).map(|p| [p[0] + 0.02, p[1] - 0.015, p[2] + 0.01]).collect();
        let time = |m: &Map, q: &[[f32; 3]], brute: bool| {
            let t = Instant::now();
            let mut acc = 0.0f32;
            for p in q {
                let r = if brute { m.nearest_brute_force(*p, 4.0) } else { m.nearest(*p, 4.0) };
                acc += r.map_or(0.0, |x| x.d2);
            }
            (t.elapsed().as_secs_f64() / q.len() as f64 * 1e9, acc)
        };
        let (g_ns, ga) = time(&grid_map, &queries, false);
        let (k_ns, ka) = time(&kd_map, &queries, false);
        let (b_ns, ba) = time(&grid_map, &queries[..200], true);
        let (g2, g2a) = time(&grid_map, &queries[..200], false);
        println!("NN check (sum of squared distances): grid {ga:.6} kd {ka:.6}; subset brute {ba:.6} grid {g2a:.6}");
        println!("NN query: voxel grid {g_ns:.0} ns, kd-tree {k_ns:.0} ns (ratio kd/grid {:.2}), brute force {b_ns:.0} ns (ratio brute/grid {:.0})", k_ns / g_ns, b_ns / g2);
    });
}
