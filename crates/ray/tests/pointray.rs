//! PointRay end to end on synthetic scans.
#![allow(clippy::unwrap_used)]

mod support;

use foresee_core::PointCloud;
use foresee_ray::{MapSearch, Occupancy, PointRay, PointRayConfig, RayError, RingModel};
use support::scene::{Cuboid, Lidar, MovingBoxScene, pose_xy_yaw, sensor_pose};

fn run(scene: &MovingBoxScene, config: PointRayConfig, frames: usize) -> Occupancy {
    let mut ray = PointRay::new(config, &scene.map_pts, &scene.map_nrm, 0.03).unwrap();
    let mut occ = ray.new_occupancy();
    for k in 0..frames {
        let (frame, t0) = scene.frame(k);
        let poses = move |t: f32| sensor_pose(t0 + f64::from(t));
        ray.update(&mut occ, &frame, &poses).unwrap();
    }
    occ
}

fn fraction(idx: &[usize], pred: impl Fn(usize) -> bool) -> f64 {
    idx.iter().filter(|&&i| pred(i)).count() as f64 / idx.len() as f64
}

fn check_wall_and_box(scene: &MovingBoxScene, occ: &Occupancy, label: &str) {
    let n_min = 10;
    let wall_seen: Vec<usize> = scene.wall_front.iter().copied().filter(|&i| occ.seen[i] >= n_min).collect();
    let box_seen: Vec<usize> = scene.old_box.iter().copied().filter(|&i| occ.seen[i] >= n_min).collect();
    let wall_high = fraction(&wall_seen, |i| occ.probability(i, n_min) > 0.6);
    let box_low = fraction(&box_seen, |i| occ.probability(i, n_min) < 0.3);
    let wall_cov = wall_seen.len() as f64 / scene.wall_front.len() as f64;
    let box_cov = box_seen.len() as f64 / scene.old_box.len() as f64;
    eprintln!("{label}: wall seen {wall_cov:.3} high {wall_high:.3}; old box seen {box_cov:.3} low {box_low:.3}");
    assert!(wall_cov > 0.3, "{label}: wall coverage {wall_cov}");
    assert!(wall_high > 0.95, "{label}: wall permanent fraction {wall_high}");
    assert!(box_cov > 0.6, "{label}: old box coverage {box_cov}");
    assert!(box_low > 0.95, "{label}: old box free fraction {box_low}");
}

#[test]
fn wall_behind_passing_box_stays_and_old_box_positions_become_free() {
    let scene = MovingBoxScene::new(Lidar::vlp16(720));
    let occ = run(&scene, PointRayConfig::paper(), 20);
    check_wall_and_box(&scene, &occ, "paper");
    let occ = run(&scene, PointRayConfig::crystal_ball_nav(), 20);
    check_wall_and_box(&scene, &occ, "cbn");
}

#[test]
fn one_slice_and_frames_without_times_work() {
    let scene = MovingBoxScene::new(Lidar::vlp16(720));
    let occ = run(&scene, PointRayConfig { n_slices: 1, ..PointRayConfig::paper() }, 20);
    check_wall_and_box(&scene, &occ, "one slice");
    // Without per-point times (a static sensor, so no motion distortion): one pose per frame,
    // slices by azimuth.
    let still = |_t: f64| pose_xy_yaw(0.0, 0.0, 0.7, 0.0);
    let mut ray = PointRay::new(PointRayConfig::paper(), &scene.map_pts, &scene.map_nrm, 0.03).unwrap();
    let mut occ = ray.new_occupancy();
    for k in 0..20 {
        let (mut frame, _) = scene.frame_with(k, &still);
        frame.time_s = None;
        ray.update(&mut occ, &frame, &|_| still(0.0)).unwrap();
    }
    check_wall_and_box(&scene, &occ, "no times");
}

#[test]
fn tiles_give_the_same_counts_as_exhaustive_projection() {
    let scene = MovingBoxScene::new(Lidar::vlp16(720));
    for base in [PointRayConfig::paper(), PointRayConfig::crystal_ball_nav()] {
        let tiles = run(&scene, PointRayConfig { search: MapSearch::Tiles, ..base.clone() }, 4);
        let brute = run(&scene, PointRayConfig { search: MapSearch::Exhaustive, ..base }, 4);
        assert_eq!(tiles, brute);
        assert!(tiles.seen.iter().zip(&tiles.occupied).any(|(n, o)| n > o), "some free observations");
    }
}

#[test]
fn counts_do_not_depend_on_thread_count() {
    let scene = MovingBoxScene::new(Lidar::vlp16(720));
    let with = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run(&scene, PointRayConfig::paper(), 5))
    };
    assert_eq!(with(1), with(2));
    assert_eq!(with(1), with(3));
}

/// A flat wall at x = 5 seen from (0, 0, 0), rings every 2° with one at 0°, map points on the
/// horizontal ray at azimuth 0: hand-made cases for the hit rule, cond_A and cond_B.
#[test]
fn hand_made_conditions() {
    let elevations_deg: Vec<f64> = (0..11).map(|k| -10.0 + 2.0 * k as f64).collect();
    let lidar = Lidar::with_rings(&elevations_deg, 1440);
    let wall = Cuboid::fixed([5.0, -20.0, -20.0], [5.2, 20.0, 20.0]);
    let pose = |_t: f64| pose_xy_yaw(0.0, 0.0, 0.0, 0.0);
    let frame = lidar.scan(&[wall], 0.0, &pose);
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let cases: Vec<([f32; 3], [f32; 3])> = vec![
        ([5.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),  // 0: on the wall: hit
        ([3.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),  // 1: facing the ray, well in front: free
        ([4.8, 0.0, 0.0], [-1.0, 0.0, 0.0]),  // 2: 20 cm in front: free (paper), inside the CBN margin
        ([3.0, 0.0, 0.0], [0.0, 1.0, 0.0]),   // 3: vertical surface at grazing incidence: never free
        ([3.0, 0.0, 0.0], [0.0, 0.0, 1.0]),   // 4: horizontal surface at grazing incidence: free
        ([3.0, 0.0, 0.0], [0.0, 0.917, 0.4]), // 5: |n_z| = 0.4: not free (paper, cos π/3 = 0.5), free (CBN, cos 5π/12 = 0.26)
        ([3.0, 0.0, 0.0], [-s, s, 0.0]),      // 6: vertical, incidence 45° < 75°: free
        ([0.03, 0.0, 0.0], [-1.0, 0.0, 0.0]), // 7: closer than 2·dl: never free
        ([6.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),  // 8: behind the wall: not free
    ];
    let pts: Vec<[f32; 3]> = cases.iter().map(|c| c.0).collect();
    let nrm: Vec<[f32; 3]> = cases.iter().map(|c| c.1).collect();
    let run = |config: PointRayConfig| {
        let mut ray = PointRay::new(config, &pts, &nrm, 0.03).unwrap();
        let mut occ = ray.new_occupancy();
        ray.update(&mut occ, &frame, &|_| pose(0.0)).unwrap();
        occ
    };
    let paper = run(PointRayConfig::paper());
    assert_eq!(paper.occupied, vec![1, 0, 0, 0, 0, 0, 0, 0, 0]);
    assert_eq!(paper.seen, vec![1, 1, 1, 0, 1, 0, 1, 0, 0]);
    let cbn = run(PointRayConfig::crystal_ball_nav());
    assert_eq!(cbn.occupied, vec![1, 0, 0, 0, 0, 0, 0, 0, 0]);
    assert_eq!(cbn.seen, vec![1, 1, 0, 0, 1, 1, 1, 0, 0]);
    // Given rings equal derived rings.
    let derived = RingModel::from_frame(&frame, 0.002, 0.33f32.to_radians()).unwrap();
    assert_eq!(derived.len(), 11);
    let given = RingModel::new(
        &elevations_deg.iter().map(|e| (*e as f32).to_radians()).collect::<Vec<_>>(),
        0.33f32.to_radians(),
    )
    .unwrap();
    let mut ray = PointRay::new(PointRayConfig::paper(), &pts, &nrm, 0.03).unwrap().with_rings(given);
    let mut occ = ray.new_occupancy();
    ray.update(&mut occ, &frame, &|_| pose(0.0)).unwrap();
    assert_eq!(occ, paper);
}

#[test]
fn bad_input_is_reported() {
    let pts = vec![[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0]];
    let nrm = vec![[0.0f32, 0.0, 1.0]; 2];
    let cfg = PointRayConfig::paper;
    assert_eq!(PointRay::new(cfg(), &[], &[], 0.03).unwrap_err(), RayError::EmptyMap);
    assert!(matches!(PointRay::new(cfg(), &pts, &nrm[..1], 0.03), Err(RayError::Length { what: "map_normals", .. })));
    let bad = vec![[0.0f32, f32::NAN, 0.0], [1.0, 0.0, 0.0]];
    assert!(matches!(PointRay::new(cfg(), &bad, &nrm, 0.03), Err(RayError::NonFiniteMap { what: "point", index: 0 })));
    assert!(PointRay::new(cfg(), &pts, &nrm, 0.0).unwrap_err().to_string().contains("voxel_dl"));
    let e = PointRay::new(PointRayConfig { tile_voxels: 0, ..cfg() }, &pts, &nrm, 0.03).unwrap_err();
    assert!(e.to_string().contains("tile_voxels"));
    let mut ray = PointRay::new(cfg(), &pts, &nrm, 0.03).unwrap();
    let frame = PointCloud::from_points(&[nalgebra::Point3::new(2.0, 0.0, 0.1), nalgebra::Point3::new(2.0, 1.0, -0.1)]);
    let id = |_t: f32| pose_xy_yaw(0.0, 0.0, 0.0, 0.0);
    let mut short = Occupancy::new(1);
    assert!(matches!(ray.update(&mut short, &frame, &id), Err(RayError::Length { what: "occupancy", .. })));
    let mut occ = ray.new_occupancy();
    let mut nan_frame = frame.clone();
    nan_frame.z[1] = f32::INFINITY;
    assert!(matches!(ray.update(&mut occ, &nan_frame, &id), Err(RayError::NonFiniteFrame { index: 1, .. })));
    let mut bad_time = frame.clone();
    bad_time.time_s = Some(vec![0.0]);
    assert!(matches!(ray.update(&mut occ, &bad_time, &id), Err(RayError::FrameField { field: "time", .. })));
    let nan_pose = |_t: f32| {
        let mut p = pose_xy_yaw(0.0, 0.0, 0.0, 0.0);
        p.translation.x = f64::NAN;
        p
    };
    assert!(matches!(ray.update(&mut occ, &frame, &nan_pose), Err(RayError::NonFinitePose { .. })));
    assert!(ray.update(&mut occ, &frame, &id).is_ok());
    assert!(ray.update(&mut occ, &PointCloud::default(), &id).is_ok());
}
