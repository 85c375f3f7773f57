//! Localization throughput and accuracy of PointMap on a recorded session and a prior map, with
//! every variant run in the same process on the same in-memory frames (no I/O timed), on one
//! rayon thread unless said otherwise, and each variant's speed printed as a ratio to the
//! Table I baseline (`paper`: averaging over the last 5 steps, exact k-d tree fallback).
//!
//! ```text
//! foresee sim record --world atrium --kind mapping --duration 60 --out /tmp/b --name map
//! foresee sim record --world atrium --duration 60 --out /tmp/b --name loc --seed 2
//! foresee slam /tmp/b map --mode map --out /tmp/b/m
//! cargo run --release -p foresee --example loc_bench -- /tmp/b loc /tmp/b/m/map_update_0001.ply [frames]
//! ```
#![allow(clippy::unwrap_used, clippy::expect_used)]

use foresee_core::{Iso3, PointCloud, Stamp, Trajectory};
use foresee_slam::{Map, NnIndexKind, PointMap, PointMapConfig, StageTimings, eval};
use nalgebra::{Translation3, UnitQuaternion};
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::time::Instant;

struct Inputs {
    frames: Vec<(PointCloud, Stamp)>,
    odom: Option<Trajectory>,
    truth: Trajectory,
    base_from_sensor: Iso3,
    map_cloud: PointCloud,
}

fn load(root: &Path, session: &str, map: &Path, max: usize) -> Inputs {
    let ds = foresee_io::store::Dataset::open(root).unwrap();
    let s = ds.session(session).unwrap();
    let mut entries = s.frames().unwrap();
    entries.truncate(max);
    let first = entries[0].stamp;
    let mut reader = foresee_io::ply::PlyReader::new();
    let frames = entries.iter().map(|e| (reader.read_cloud(&e.path).unwrap(), e.stamp)).collect();
    let mount = foresee_annotate::inputs::lidar_mount_height(&s)
        .unwrap()
        .unwrap_or(foresee_annotate::inputs::DEFAULT_MOUNT_HEIGHT_M);
    let read = |p: PathBuf| p.exists().then(|| foresee_io::poses::read_poses(&p, Some(first)).unwrap());
    Inputs {
        frames,
        odom: read(s.loc_pose_path()),
        truth: read(s.gt_pose_path()).expect("the session needs gt_pose.ply"),
        base_from_sensor: Iso3::from_parts(Translation3::new(0.0, 0.0, mount), UnitQuaternion::identity()),
        map_cloud: foresee_io::ply::read_cloud(map).unwrap(),
    }
}

struct Outcome {
    fps: f64,
    st: StageTimings,
    ate_cm: f64,
    ate_deg: f64,
    iterations: f64,
}

fn run(inp: &Inputs, cfg: &PointMapConfig, secondary: bool, threads: usize) -> Outcome {
    let mut map_cfg = cfg.map.clone();
    if map_cfg.nn_index == NnIndexKind::VoxelGrid {
        map_cfg.nn_index = NnIndexKind::GridKdTree; // as `foresee slam` does for prior maps
    }
    let map = Map::from_cloud(&inp.map_cloud, &map_cfg);
    let first = inp.frames[0].1;
    let init = inp.truth.at(first).unwrap() * inp.base_from_sensor;
    let to_sensor = |p: Iso3| p * inp.base_from_sensor;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut pm = PointMap::new_localization(cfg.clone(), map, init, secondary).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let (mut st, mut iters) = (StageTimings::default(), 0usize);
        let (mut stamps, mut poses) = (Vec::new(), Vec::new());
        let sensor_from_base = inp.base_from_sensor.inverse();
        let t = Instant::now();
        for (cloud, stamp) in &inp.frames {
            let odom = inp.odom.as_ref().and_then(|o| o.at(*stamp)).map(to_sensor);
            let r = pm.localize(cloud, *stamp, odom, &mut rng).unwrap();
            st.accumulate(&r.timings);
            iters += r.icp.iterations;
            stamps.push(*stamp);
            poses.push(r.world_from_sensor * sensor_from_base);
        }
        let secs = t.elapsed().as_secs_f64();
        let traj = Trajectory::new(stamps, poses).unwrap();
        let ate = eval::ate(&eval::associate(&traj, &inp.truth));
        let n = inp.frames.len() as f64;
        Outcome {
            fps: n / secs,
            st,
            ate_cm: ate.rmse_m * 100.0,
            ate_deg: ate.rot_rmse_deg,
            iterations: iters as f64 / n,
        }
    })
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 4 {
        eprintln!("usage: loc_bench <root> <session> <map.ply> [frames]");
        std::process::exit(2);
    }
    let max = a.get(4).map_or(300, |s| s.parse().unwrap());
    let inp = load(&PathBuf::from(&a[1]), &a[2], &PathBuf::from(&a[3]), max);
    let pts: usize = inp.frames.iter().map(|f| f.0.len()).sum();
    println!(
        "{} frames, {:.0} points a frame; map {} points",
        inp.frames.len(),
        pts as f64 / inp.frames.len() as f64,
        inp.map_cloud.len()
    );
    let mut exact_local = PointMapConfig::localize();
    exact_local.map.nn_index = NnIndexKind::GridKdTree;
    let variants: Vec<(&str, PointMapConfig, bool, usize)> = vec![
        ("paper (avg 5 steps, exact NN), map out", PointMapConfig::paper(), true, 1),
        ("localize, exact NN, map out", exact_local, true, 1),
        ("localize preset, map out", PointMapConfig::localize(), true, 1),
        ("localize preset, --no-map", PointMapConfig::localize(), false, 1),
        ("localize preset, --no-map, 2 threads", PointMapConfig::localize(), false, 2),
    ];
    let mut base_fps = None;
    println!(
        "{:<40} {:>8} {:>6} | {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} | {:>6} {:>6} {:>5}",
        "variant", "frames/s", "ratio", "setup", "subs", "normal", "weight", "ICP", "map", "ATE cm", "deg", "iters"
    );
    for (name, cfg, secondary, threads) in variants {
        let o = run(&inp, &cfg, secondary, threads);
        let base = *base_fps.get_or_insert(o.fps);
        let n = inp.frames.len() as f64;
        let ms = |s: f64| s / n * 1e3;
        println!(
            "{name:<40} {:>8.1} {:>6.2} | {:>6.2} {:>6.2} {:>6.2} {:>6.2} {:>6.2} {:>6.2} | {:>6.3} {:>6.3} {:>5.1}",
            o.fps,
            o.fps / base,
            ms(o.st.setup_s),
            ms(o.st.subsample_s),
            ms(o.st.normals_s),
            ms(o.st.weights_s),
            ms(o.st.icp_s),
            ms(o.st.map_update_s),
            o.ate_cm,
            o.ate_deg,
            o.iterations
        );
    }
    println!("(stage columns: ms per frame; ratio: frames/s over the first row's, same run)");
}
