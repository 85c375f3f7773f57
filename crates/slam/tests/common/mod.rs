//! Shared helpers for the integration tests: synthetic scans of `Scene::indoor`.
#![allow(dead_code, clippy::unwrap_used)]

use foresee_core::{Iso3, PointCloud, Stamp, Trajectory};
use foresee_slam::synthetic::{Lidar, Scene};
use nalgebra::Vector3;
use rand::SeedableRng;

pub type Rng = rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> Rng {
    Rng::seed_from_u64(seed)
}

pub fn pose(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Iso3 {
    Iso3::from_parts(
        nalgebra::Translation3::new(x, y, z),
        nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

/// A scan from a sensor that does not move during the revolution.
pub fn static_scan(lidar: &Lidar, world_from_sensor: Iso3, seed: u64) -> PointCloud {
    lidar.scan(&Scene::indoor(), 0.0, move |_| world_from_sensor, &mut rng(seed))
}

/// Frames of a moving sensor: frame k starts at `k·period`; returns (cloud, stamp) and the
/// ground-truth trajectory sampled every millisecond.
pub fn sequence(
    lidar: &Lidar,
    traj: impl Fn(f64) -> Iso3,
    frames: usize,
    seed: u64,
) -> (Vec<(PointCloud, Stamp)>, Trajectory) {
    let scene = Scene::indoor();
    let mut r = rng(seed);
    let out = (0..frames)
        .map(|k| {
            let t0 = k as f64 * lidar.period_s;
            (lidar.scan(&scene, t0, &traj, &mut r), Stamp::from_secs_f64(t0))
        })
        .collect();
    let end = frames as f64 * lidar.period_s + 0.2;
    let n = (end * 1000.0) as usize;
    let stamps = (0..n).map(|i| Stamp::from_secs_f64(i as f64 * 1e-3)).collect();
    let poses = (0..n).map(|i| traj(i as f64 * 1e-3)).collect();
    (out, Trajectory::new(stamps, poses).unwrap())
}

/// Translation and rotation error between two poses.
pub fn err(a: &Iso3, b: &Iso3) -> (f64, f64) {
    ((a.translation.vector - b.translation.vector).norm(), a.rotation.angle_to(&b.rotation))
}

pub fn yaw_pose(x: f64, y: f64, yaw: f64) -> Iso3 {
    Iso3::new(Vector3::new(x, y, 0.7), Vector3::new(0.0, 0.0, yaw))
}
