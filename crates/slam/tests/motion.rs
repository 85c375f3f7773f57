//! Motion-distortion correction inside ICP (paper eq. 1) on distorted synthetic scans.
#![allow(clippy::unwrap_used)]

mod common;
use common::*;
use foresee_core::Iso3;
use foresee_slam::synthetic::Lidar;
use foresee_slam::{Map, PointMap, PointMapConfig, Preprocessor};

/// A map from static scans at known poses (exact geometry).
fn prior_map(cfg: &PointMapConfig, lidar: &Lidar) -> Map {
    let mut map = Map::new(&cfg.map);
    let mut pre = Preprocessor::default();
    for (k, w) in
        [yaw_pose(-7.5, -5.5, 0.0), yaw_pose(-3.5, -5.5, 0.2), yaw_pose(0.5, -5.5, -0.3), yaw_pose(4.5, -5.5, 0.5)]
            .iter()
            .enumerate()
    {
        let prep = pre.prepare(&static_scan(lidar, *w, k as u64), k, &cfg.preprocess, &mut rng(k as u64)).unwrap();
        let pts: Vec<[f32; 3]> = prep
            .points
            .iter()
            .map(|p| {
                let q = w * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                [q.x as f32, q.y as f32, q.z as f32]
            })
            .collect();
        let nrm: Vec<[f32; 3]> = prep
            .normals
            .iter()
            .map(|n| {
                let m = w.rotation * nalgebra::Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64);
                [m.x as f32, m.y as f32, m.z as f32]
            })
            .collect();
        map.update(&pts, &nrm, &prep.scores, -1);
    }
    map
}

/// Fast motion along the bottom corridor: 1.5 m/s forward, turning at 0.8 rad/s.
fn motion(t: f64) -> Iso3 {
    let yaw = 0.8 * t;
    let (x, y) = if yaw.abs() < 1e-9 { (1.5 * t, 0.0) } else { (1.5 / 0.8 * yaw.sin(), 1.5 / 0.8 * (1.0 - yaw.cos())) };
    yaw_pose(-7.0 + x, -5.8 + y, yaw)
}

fn run(deskew: bool) -> (f64, f64) {
    run_with(deskew, false)
}

/// `strip_time`: the frames lose their `time` field (an arbitrary PLY).
fn run_with(deskew: bool, strip_time: bool) -> (f64, f64) {
    let lidar = Lidar::hdl32(1024);
    let mut cfg = PointMapConfig::default();
    cfg.icp.motion_distortion = deskew;
    let map = prior_map(&cfg, &lidar);
    let (mut frames, truth) = sequence(&lidar, motion, 12, 11);
    if strip_time {
        frames.iter_mut().for_each(|(c, _)| c.time_s = None);
    }
    // initial pose: the pose at the end of the first frame (H1)
    let mut pm = PointMap::new_localization(cfg, map, motion(0.1 * 1023.0 / 1024.0), false).unwrap();
    let mut r = rng(5);
    let (mut worst_t, mut worst_r) = (0.0f64, 0.0f64);
    for (k, (cloud, stamp)) in frames.iter().enumerate() {
        let res = pm.localize(cloud, *stamp, None, &mut r).unwrap();
        assert!(!res.flags.icp_failed, "frame {k}: {:?}", res.icp.status);
        assert_eq!(res.flags.no_per_point_time, strip_time, "frame {k}");
        assert!(foresee_core::pose::pose_is_finite(&res.world_from_sensor));
        if k >= 3 {
            let gt = truth.at(*stamp).unwrap();
            let (dt, dr) = err(&res.world_from_sensor, &gt);
            worst_t = worst_t.max(dt);
            worst_r = worst_r.max(dr);
        }
    }
    (worst_t, worst_r)
}

#[test]
fn deskew_inside_icp_recovers_fast_motion() {
    let (dt, dr) = run(true);
    let (dt_rigid, dr_rigid) = run(false);
    println!(
        "worst error with de-skew: {:.2} mm {:.3} deg; rigid: {:.2} mm {:.3} deg",
        dt * 1e3,
        dr.to_degrees(),
        dt_rigid * 1e3,
        dr_rigid.to_degrees()
    );
    assert!(dt < 0.01, "translation error {dt}");
    assert!(dr < 0.2f64.to_radians(), "rotation error {dr}");
    assert!(dt < 0.5 * dt_rigid, "de-skew must beat rigid ICP clearly");
}

#[test]
fn frames_without_time_are_flagged_and_registered_rigidly() {
    // no `time` field: no de-skew (flagged), as accurate as rigid ICP, never a NaN
    let (dt, dr) = run_with(true, true);
    let (dt_rigid, dr_rigid) = run(false);
    let (dt_deskew, _) = run(true);
    assert!(dt < 1.5 * dt_rigid + 0.005 && dr < 1.5 * dr_rigid + 0.001, "{dt} {dt_rigid} {dr} {dr_rigid}");
    assert!(dt > 2.0 * dt_deskew, "without time the motion distortion stays: {dt} vs {dt_deskew}");
}
