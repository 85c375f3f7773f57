//! PointRay throughput on a synthetic office floor (~2.8 M map points at 3 cm, VLP-32-like
//! frames of ~32 k points), with the brute-force baseline (every map point projected into every
//! slice, `MapSearch::Exhaustive`) timed in the same run.
//!
//! `cargo run --release -p foresee-ray --example pointray_bench [frames] [baseline_frames]`

#[path = "../tests/support/scene.rs"]
mod scene;

use foresee_ray::{MapSearch, PointRay, PointRayConfig};
use scene::{Cuboid, Lidar, pose_xy_yaw, sample_box, sample_floor};
use std::time::Instant;

/// Walls of a 30 × 20 m floor: outer walls, a corridor at y ∈ [9, 11] and rooms every 7.5 m,
/// with 1 m doors.
fn building() -> Vec<Cuboid> {
    let (t, h) = (0.15, 3.0);
    let wall_x = |x0: f64, x1: f64, y: f64| Cuboid::fixed([x0, y, 0.0], [x1, y + t, h]);
    let wall_y = |y0: f64, y1: f64, x: f64| Cuboid::fixed([x, y0, 0.0], [x + t, y1, h]);
    let mut w = vec![wall_x(0.0, 30.0, 0.0), wall_x(0.0, 30.0, 20.0), wall_y(0.0, 20.0, 0.0), wall_y(0.0, 20.0, 30.0)];
    for k in 0..4 {
        let x0 = 7.5 * k as f64;
        // Corridor walls with a door in each room.
        w.push(wall_x(x0, x0 + 3.0, 9.0));
        w.push(wall_x(x0 + 4.0, x0 + 7.5, 9.0));
        w.push(wall_x(x0, x0 + 4.5, 11.0));
        w.push(wall_x(x0 + 5.5, x0 + 7.5, 11.0));
        if k > 0 {
            w.push(wall_y(0.0, 9.0, x0));
            w.push(wall_y(11.0, 20.0, x0));
        }
    }
    w
}

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let frames = args.first().copied().unwrap_or(60);
    let baseline_frames = args.get(1).copied().unwrap_or(3).min(frames);
    let walls = building();
    let (mut pts, mut nrm) = (Vec::new(), Vec::new());
    let dl = 0.03;
    sample_floor([0.0, 30.15], [0.0, 20.15], 0.0, dl, &mut pts, &mut nrm);
    let ceiling = pts.len();
    sample_floor([0.0, 30.15], [0.0, 20.15], 3.0, dl, &mut pts, &mut nrm);
    nrm[ceiling..].iter_mut().for_each(|n| n[2] = -1.0);
    for w in &walls {
        sample_box(w, dl, true, &mut pts, &mut nrm);
    }
    let mut scene_boxes = walls.clone();
    scene_boxes.push(Cuboid::fixed([-1.0, -1.0, -0.2], [31.0, 21.0, 0.0]));
    scene_boxes.push(Cuboid::fixed([-1.0, -1.0, 3.0], [31.0, 21.0, 3.2]));
    // People walking along the corridor (not in the map).
    for k in 0..6 {
        let x = 3.0 + 4.5 * k as f64;
        let v = if k % 2 == 0 { 1.2 } else { -1.0 };
        scene_boxes.push(Cuboid { min: [x, 9.6, 0.0], max: [x + 0.5, 10.0, 1.75], velocity: [v, 0.0, 0.0] });
    }
    let lidar = Lidar::vlp32(1024);
    // The robot drives along the corridor at 1 m/s, 0.7 m high.
    let pose = |t: f64| pose_xy_yaw(2.0 + t, 10.0 + 0.3 * (0.5 * t).sin(), 0.7, 0.15 * (0.3 * t).sin());
    let t_gen = Instant::now();
    let scans: Vec<_> = (0..frames)
        .map(|k| {
            let t0 = k as f64 / lidar.rotation_hz;
            (lidar.scan(&scene_boxes, t0, &pose), t0)
        })
        .collect();
    let frame_points: usize = scans.iter().map(|(f, _)| f.len()).sum();
    println!(
        "scene: {} map points, {} frames of {:.0} points on average (generated in {:.1} s), {} rayon threads",
        pts.len(),
        frames,
        frame_points as f64 / frames as f64,
        t_gen.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    let run = |search: MapSearch, n: usize| {
        let t_build = Instant::now();
        let mut ray = PointRay::new(PointRayConfig { search, ..PointRayConfig::paper() }, &pts, &nrm, dl as f32)
            .expect("valid synthetic map");
        let build_s = t_build.elapsed().as_secs_f64();
        let mut occ = ray.new_occupancy();
        let (mut tested, mut points) = (0usize, 0usize);
        let t = Instant::now();
        for (frame, t0) in &scans[..n] {
            let t0 = *t0;
            let poses = move |t: f32| pose(t0 + f64::from(t));
            let stats = ray.update(&mut occ, frame, &poses).expect("valid synthetic frame");
            tested += stats.tested_map_points;
            points += stats.frame_points;
        }
        (build_s, t.elapsed().as_secs_f64(), tested / n.max(1), points, occ)
    };
    let (build_s, tiles_s, tiles_tested, points, occ_tiles) = run(MapSearch::Tiles, frames);
    println!(
        "tiles:      index {build_s:.2} s; {frames} frames in {tiles_s:.2} s = {:.1} frames/s, {:.2} M points/s, {} map points tested per frame",
        frames as f64 / tiles_s,
        points as f64 / tiles_s / 1e6,
        tiles_tested
    );
    let (_, brute_s, brute_tested, brute_points, occ_brute) = run(MapSearch::Exhaustive, baseline_frames);
    let (_, tiles_b_s, _, _, occ_tiles_b) = run(MapSearch::Tiles, baseline_frames);
    println!(
        "exhaustive: {baseline_frames} frames in {brute_s:.2} s = {:.2} frames/s, {:.3} M points/s, {} map points tested per frame",
        baseline_frames as f64 / brute_s,
        brute_points as f64 / brute_s / 1e6,
        brute_tested
    );
    println!(
        "speed-up tiles / exhaustive on the same {baseline_frames} frames: {:.1}x (identical counts: {})",
        brute_s / tiles_b_s,
        occ_brute == occ_tiles_b
    );
    let seen = occ_tiles.seen.iter().filter(|n| **n > 0).count();
    let free: usize = occ_tiles.seen.iter().zip(&occ_tiles.occupied).map(|(n, o)| (n - o) as usize).sum();
    println!("after {frames} frames: {seen} map points seen, {free} free observations");
}
