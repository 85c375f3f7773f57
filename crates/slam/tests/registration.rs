//! Registration of synthetic scans with a known transform.
#![allow(clippy::unwrap_used)]

mod common;
use common::*;
use foresee_slam::synthetic::Lidar;
use foresee_slam::{IcpStatus, PointMapConfig, register_clouds};

#[test]
fn two_static_scans_register_below_one_millimetre() {
    let lidar = Lidar::hdl32(1024);
    let world_from_a = yaw_pose(-6.0, -4.5, 0.3);
    let world_from_b = pose(-5.4, -4.8, 0.72, 0.01, -0.015, 0.38);
    let a = static_scan(&lidar, world_from_a, 1);
    let b = static_scan(&lidar, world_from_b, 2);
    let truth = world_from_a.inverse() * world_from_b;
    // start 10 cm / 3° away from the truth
    let initial = truth * pose(0.07, -0.05, 0.03, 0.01, -0.01, 0.05);
    let cfg = PointMapConfig::default();
    let res = register_clouds(&cfg, &a, &b, initial, &mut rng(7)).unwrap();
    assert_eq!(res.status, IcpStatus::Converged, "{res:?}");
    let (dt, dr) = err(&res.world_from_end, &truth);
    println!(
        "registration error: {:.3} mm, {:.4} deg, {} it, rms {:.2} mm",
        dt * 1e3,
        dr.to_degrees(),
        res.iterations,
        res.rms_pt2pl_m * 1e3
    );
    assert!(dt < 1e-3, "translation error {dt}");
    assert!(dr < 1e-3, "rotation error {dr}");
}

#[test]
fn registration_is_deterministic_for_a_seed() {
    let lidar = Lidar::uniform(16, -15.0, 15.0, 512);
    let a = static_scan(&lidar, yaw_pose(6.0, -4.5, 0.0), 1);
    let b = static_scan(&lidar, yaw_pose(6.3, -4.4, 0.05), 2);
    let cfg = PointMapConfig::default();
    let r1 = register_clouds(&cfg, &a, &b, nalgebra::Isometry3::identity(), &mut rng(3)).unwrap();
    let r2 = register_clouds(&cfg, &a, &b, nalgebra::Isometry3::identity(), &mut rng(3)).unwrap();
    assert_eq!(r1, r2);
}
