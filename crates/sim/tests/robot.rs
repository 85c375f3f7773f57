//! Robot kinematics, arc integration, collisions and odometry drift.
#![allow(clippy::unwrap_used)]

mod common;

use foresee_sim::robot::{DiffDrive, Odometry, Pose2};
use foresee_sim::{OdometryConfig, RobotConfig, World};
use nalgebra::Point2;
use std::f64::consts::PI;

fn empty() -> foresee_sim::WorldInstance {
    World::from_toml(&common::empty_room("[]"), "empty").unwrap().instantiate(0).unwrap()
}

#[test]
fn speed_and_acceleration_limits_hold() {
    let w = empty();
    let cfg = RobotConfig::default();
    let mut r = DiffDrive::new(cfg, Pose2 { position: Point2::new(10.0, 10.0), yaw_rad: 0.0 });
    let dt = 1.0 / 60.0;
    let (mut v0, mut w0) = (0.0, 0.0);
    for k in 0..600 {
        let cmd = if k < 300 { (5.0, 3.0) } else { (-5.0, -3.0) };
        r.set_command(cmd.0, cmd.1);
        assert!(r.step(dt, &w.obstacles, w.bounds_min, w.bounds_max).is_none());
        let s = *r.state();
        assert!(s.v_mps <= 1.1 + 1e-12 && s.v_mps >= -0.5 - 1e-12);
        assert!(s.w_radps.abs() <= 0.7 + 1e-12);
        assert!((s.v_mps - v0).abs() <= 0.9 * dt + 1e-12);
        assert!((s.w_radps - w0).abs() <= 0.8 * dt + 1e-12);
        (v0, w0) = (s.v_mps, s.w_radps);
    }
    assert!((v0 + 0.5).abs() < 1e-9 && (w0 + 0.7).abs() < 1e-9);
}

#[test]
fn arc_integration_is_exact_on_a_circle() {
    let (v, w) = (1.0, 0.5);
    let radius = v / w;
    let mut p = Pose2 { position: Point2::new(0.0, -radius), yaw_rad: 0.0 };
    let steps = (2.0 * PI / w * 60.0).round() as usize;
    let dt = 2.0 * PI / w / steps as f64;
    for k in 0..steps {
        p = p.integrate_arc(v, w, dt);
        let r = p.position.coords.norm();
        assert!((r - radius).abs() < 1e-9, "step {k}: r = {r}");
    }
    assert!(p.position.x.abs() < 1e-9 && (p.position.y + radius).abs() < 1e-9);
    assert!(p.yaw_rad.abs() < 1e-9);
}

#[test]
fn collision_stops_the_robot() {
    let w = empty();
    let mut r = DiffDrive::new(RobotConfig::default(), Pose2 { position: Point2::new(18.0, 10.0), yaw_rad: 0.0 });
    r.set_command(1.0, 0.0);
    let mut contact = None;
    for _ in 0..600 {
        if let Some(c) = r.step(1.0 / 60.0, &w.obstacles, w.bounds_min, w.bounds_max) {
            contact = Some(c);
            break;
        }
    }
    let c = contact.unwrap();
    assert_eq!(w.obstacles.items()[c.obstacle].name, "e");
    assert_eq!(r.state().v_mps, 0.0);
    assert!(w.distance_to_obstacles(r.state().pose.position) >= 0.35);
}

fn drive(cfg: OdometryConfig) -> (Pose2, Pose2) {
    let mut truth = Pose2 { position: Point2::new(0.0, 0.0), yaw_rad: 0.3 };
    let mut odo = Odometry::seeded(cfg, truth, 42);
    let dt = 1.0 / 60.0;
    for k in 0..6000 {
        let (v, w) = (0.8, if (k / 600) % 2 == 0 { 0.3 } else { -0.2 });
        truth = truth.integrate_arc(v, w, dt);
        odo.update(v, w, dt);
    }
    (truth, odo.pose())
}

#[test]
fn odometry_drifts_a_bounded_amount() {
    let (truth, est) = drive(OdometryConfig::default());
    let err = (truth.position - est.position).norm();
    // 80 m driven: 1 % speed noise averages out, the 0.002 rad/s bias turns 0.2 rad in 100 s.
    assert!(err > 0.05 && err < 8.0, "position drift {err} m");
    let yaw_err = foresee_sim::geom2::wrap_angle(truth.yaw_rad - est.yaw_rad).abs();
    assert!(yaw_err > 0.05 && yaw_err < 0.5, "yaw drift {yaw_err}");
    let (truth, est) = drive(OdometryConfig::exact());
    assert_eq!(truth, est);
}
