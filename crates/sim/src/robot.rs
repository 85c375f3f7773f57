//! A Jackal-like differential-drive base: velocity commands limited by accelerations,
//! exact arc integration, collisions that stop it, and wheel odometry that drifts.

use crate::config::{OdometryConfig, RobotConfig};
use crate::geom2::wrap_angle;
use crate::obstacles::Obstacles;
use foresee_core::Iso3;
use nalgebra::{Point2, Translation3, UnitQuaternion, Vector2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// A planar pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    /// Position, m.
    pub position: Point2<f64>,
    /// Heading, rad in (−π, π].
    pub yaw_rad: f64,
}

impl Pose2 {
    /// As a 3D transform `world_from_base` (z = 0).
    pub fn to_iso3(&self) -> Iso3 {
        Iso3::from_parts(
            Translation3::new(self.position.x, self.position.y, 0.0),
            UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), self.yaw_rad),
        )
    }

    /// Moves along the arc of constant speed `v_mps` and yaw rate `w_radps` for `dt_s`
    /// (exact for constant inputs; a straight line when |ω·dt| < 1e-9).
    pub fn integrate_arc(&self, v_mps: f64, w_radps: f64, dt_s: f64) -> Pose2 {
        let (x, y, th) = (self.position.x, self.position.y, self.yaw_rad);
        let dth = w_radps * dt_s;
        let (nx, ny) = if dth.abs() < 1e-9 {
            // Second-order midpoint form: exact to O(dth²) where the arc formula loses digits.
            let mid = th + 0.5 * dth;
            (x + v_mps * dt_s * mid.cos(), y + v_mps * dt_s * mid.sin())
        } else {
            let r = v_mps / w_radps;
            (x + r * ((th + dth).sin() - th.sin()), y - r * ((th + dth).cos() - th.cos()))
        };
        Pose2 { position: Point2::new(nx, ny), yaw_rad: wrap_angle(th + dth) }
    }
}

/// The base's true state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// True pose in the world.
    pub pose: Pose2,
    /// Forward speed, m/s.
    pub v_mps: f64,
    /// Yaw rate, rad/s.
    pub w_radps: f64,
}

impl RobotState {
    /// World-frame velocity of the base, m/s.
    pub fn velocity(&self) -> Vector2<f64> {
        Vector2::new(self.pose.yaw_rad.cos(), self.pose.yaw_rad.sin()) * self.v_mps
    }
}

/// A contact: the step was refused because the footprint would overlap an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Index of the obstacle in `WorldInstance::obstacles`.
    pub obstacle: usize,
}

/// The differential-drive base.
#[derive(Debug, Clone)]
pub struct DiffDrive {
    cfg: RobotConfig,
    state: RobotState,
    command: (f64, f64),
}

/// `x` moved toward `target` by at most `max_step`.
fn approach(x: f64, target: f64, max_step: f64) -> f64 {
    x + (target - x).clamp(-max_step, max_step)
}

impl DiffDrive {
    /// A base at rest at `pose`.
    pub fn new(cfg: RobotConfig, pose: Pose2) -> DiffDrive {
        DiffDrive { cfg, state: RobotState { pose, v_mps: 0.0, w_radps: 0.0 }, command: (0.0, 0.0) }
    }

    /// Sets the velocity targets `(v m/s, ω rad/s)`; they are clamped to the limits.
    pub fn set_command(&mut self, v_mps: f64, w_radps: f64) {
        let v = if v_mps.is_finite() { v_mps } else { 0.0 };
        let w = if w_radps.is_finite() { w_radps } else { 0.0 };
        self.command = (
            v.clamp(-self.cfg.max_backward_mps, self.cfg.max_forward_mps),
            w.clamp(-self.cfg.max_yaw_rate_radps, self.cfg.max_yaw_rate_radps),
        );
    }

    /// The true state.
    pub fn state(&self) -> &RobotState {
        &self.state
    }

    /// The configuration.
    pub fn config(&self) -> &RobotConfig {
        &self.cfg
    }

    /// One step: speeds approach the command within the acceleration limits, then the
    /// pose follows the arc. If the footprint would overlap an obstacle (or leave
    /// `[lo, hi]`) the base stays, its speeds drop to zero and the contact is returned.
    pub fn step(&mut self, dt_s: f64, obstacles: &Obstacles, lo: Point2<f64>, hi: Point2<f64>) -> Option<Contact> {
        let v = approach(self.state.v_mps, self.command.0, self.cfg.max_accel_mps2 * dt_s);
        let w = approach(self.state.w_radps, self.command.1, self.cfg.max_yaw_accel_radps2 * dt_s);
        let next = self.state.pose.integrate_arc(v, w, dt_s);
        let p = next.position;
        let r = self.cfg.radius_m;
        let inside = p.x - r > lo.x && p.y - r > lo.y && p.x + r < hi.x && p.y + r < hi.y;
        match obstacles.nearest(p).filter(|n| n.distance_m < r) {
            None if inside => {
                self.state = RobotState { pose: next, v_mps: v, w_radps: w };
                None
            }
            hit => {
                self.state.v_mps = 0.0;
                self.state.w_radps = 0.0;
                Some(Contact { obstacle: hit.map_or(usize::MAX, |n| n.index) })
            }
        }
    }
}

/// Wheel odometry: integrates measured speeds, `v·(1+scale)·(1+σ_v·z)` and
/// `ω·(1+σ_ω·z) + bias` (bias only while moving), from the true start pose.
#[derive(Debug, Clone)]
pub struct Odometry {
    cfg: OdometryConfig,
    pose: Pose2,
    rng: ChaCha8Rng,
}

impl Odometry {
    /// Odometry starting at `start` with its own random stream.
    pub fn new(cfg: OdometryConfig, start: Pose2, rng: ChaCha8Rng) -> Odometry {
        Odometry { cfg, pose: start, rng }
    }

    /// Odometry seeded from an integer (stream 0).
    pub fn seeded(cfg: OdometryConfig, start: Pose2, seed: u64) -> Odometry {
        Odometry::new(cfg, start, ChaCha8Rng::seed_from_u64(seed))
    }

    /// The estimated pose.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Integrates one step of executed speeds; returns the measured `(v, ω)`.
    pub fn update(&mut self, v_mps: f64, w_radps: f64, dt_s: f64) -> (f64, f64) {
        let (zv, zw): (f64, f64) = (self.rng.sample(StandardNormal), self.rng.sample(StandardNormal));
        let moving = v_mps != 0.0 || w_radps != 0.0;
        let vm = v_mps * (1.0 + self.cfg.speed_scale_error) * (1.0 + self.cfg.speed_noise_frac * zv);
        let bias = if moving { self.cfg.yaw_rate_bias_radps } else { 0.0 };
        let wm = w_radps * (1.0 + self.cfg.yaw_rate_noise_frac * zw) + bias;
        self.pose = self.pose.integrate_arc(vm, wm, dt_s);
        (vm, wm)
    }
}
