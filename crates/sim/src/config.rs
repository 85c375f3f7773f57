//! Configuration of the simulator. `Default` is the reference (Gazebo T-RO setup, Flow2
//! scenario); each field gives its unit, default and source ("ref" = the reference
//! implementation notes, `network-annotation-sim.md` §9).

use crate::flow::FlowConfig;
use serde::{Deserialize, Serialize};

/// The crowd: densities, Flow-Follower forces, other behaviours.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrowdConfig {
    /// Actors per m² of room area (count = floor(density·area)). Default 0.14 (Flow2,
    /// ref §9.1.4; Flow1 0.08, Flow3 0.20).
    pub density_per_m2: f64,
    /// Half-width of the uniform jitter added to the density per room, /m². Default 0.001 (ref §9.1.4).
    pub density_jitter_per_m2: f64,
    /// Actor mass, kg. Default 0.2 (ref §9.1.3).
    pub mass_kg: f64,
    /// Maximum of each force term, N. Default 10 (ref §9.1.3).
    pub max_force_n: f64,
    /// Flow force = gain·max_force·(−∇V), ∇V per metre. Default 0.2 (ref §9.1.2.2, where the
    /// per-cell gradient is divided by the resolution).
    pub flow_force_gain: f64,
    /// Mean of the per-actor maximum speed, m/s. Default 0.9 (ref §9.1.3).
    pub max_speed_mean_mps: f64,
    /// Standard deviation of the per-actor maximum speed, m/s. Default 0.2 (ref §9.1.3).
    pub max_speed_std_mps: f64,
    /// Clamp of the drawn maximum speed `[min, max]`, m/s. Default `[0.4, 1.5]` (ours: a
    /// normal draw can be negative or a run).
    pub max_speed_clamp_mps: [f64; 2],
    /// A goal is reached when V < this, m. Default 1.0 (ref §9.1.2.1).
    pub goal_reached_m: f64,
    /// Other actors are considered within this distance, m. Default 3.0 (ref `actor_margin`).
    pub actor_margin_m: f64,
    /// Radial actor repulsion = gain·max_force·exp(−((d−offset)/(margin/4))²). Default 0.4 (ref §9.1.2.3).
    pub actor_repulsion_gain: f64,
    /// Offset of the radial repulsion peak, m. Default 0.5 (ref §9.1.2.3).
    pub actor_repulsion_offset_m: f64,
    /// Tangential passing term = gain·|flow force|·exp(−a²)·exp(−b²). Default 0.5 (ref §9.1.2.3).
    pub passing_gain: f64,
    /// The robot is avoided within this distance, m. Default 2.0 (ref `robot_margin`).
    pub robot_margin_m: f64,
    /// Robot repulsion = gain·max_force·exp(−(d/(margin/2))²). Default 0.3 (ref §9.1.2.4).
    pub robot_repulsion_gain: f64,
    /// Subtracted from the actor–robot distance, m. Default 0.2 (ref §9.1.2.4).
    pub robot_distance_offset_m: f64,
    /// Slow down near the robot: speed × clamp(0.4 + d/margin, 0.5, 1). Default true (ref `robot_slow_flow`).
    pub robot_slow_flow: bool,
    /// Distance kept between an actor's centre and obstacle footprints, m. Default 0.25 (ref `obstacle_margin`).
    pub obstacle_margin_m: f64,
    /// Heading smoothing factor per step. Default 0.1 (ref §9.1.2).
    pub yaw_smoothing: f64,
    /// Below this speed an actor is a `StillPerson`, m/s. Default 0.05 (ours: the
    /// reference's 1e-4 only catches exact stops; 5 cm/s moves 5 mm per lidar frame,
    /// under the 8 mm range noise).
    pub still_speed_mps: f64,
    /// Body height range `[min, max]` (uniform), m. Default `[1.6, 1.9]`.
    pub height_range_m: [f64; 2],
    /// Distance walked per gait cycle (two steps), m. Default 1.4 (typical adult stride).
    pub stride_m: f64,
    /// Fraction of actors that stand still now and then. Default 0 (the Flow scenarios
    /// have none).
    pub fraction_standers: f64,
    /// Fraction of Bouncers (ICRA 2022 datasets). Default 0.
    pub fraction_bouncers: f64,
    /// Fraction of Wanderers (ICRA 2022 datasets). Default 0.
    pub fraction_wanderers: f64,
    /// Standing duration range, s. Default `[5, 20]`.
    pub stand_duration_s: [f64; 2],
    /// Walking duration range between stops of a stander, s. Default `[10, 40]`.
    pub walk_duration_s: [f64; 2],
    /// Wanderer heading random walk, rad/√s. Default 0.6.
    pub wander_turn_std_rad: f64,
    /// Minimum distance between spawned actors, m. Default 0.6.
    pub spawn_separation_m: f64,
    /// Minimum distance of spawned actors from the robot start, m. Default 1.5.
    pub spawn_robot_clearance_m: f64,
    /// Use rayon for the crowd step from this many actors on (results do not depend on
    /// it). Default 256.
    pub parallel_min_actors: usize,
}

impl Default for CrowdConfig {
    fn default() -> Self {
        CrowdConfig {
            density_per_m2: 0.14,
            density_jitter_per_m2: 0.001,
            mass_kg: 0.2,
            max_force_n: 10.0,
            flow_force_gain: 0.2,
            max_speed_mean_mps: 0.9,
            max_speed_std_mps: 0.2,
            max_speed_clamp_mps: [0.4, 1.5],
            goal_reached_m: 1.0,
            actor_margin_m: 3.0,
            actor_repulsion_gain: 0.4,
            actor_repulsion_offset_m: 0.5,
            passing_gain: 0.5,
            robot_margin_m: 2.0,
            robot_repulsion_gain: 0.3,
            robot_distance_offset_m: 0.2,
            robot_slow_flow: true,
            obstacle_margin_m: 0.25,
            yaw_smoothing: 0.1,
            still_speed_mps: 0.05,
            height_range_m: [1.6, 1.9],
            stride_m: 1.4,
            fraction_standers: 0.0,
            fraction_bouncers: 0.0,
            fraction_wanderers: 0.0,
            stand_duration_s: [5.0, 20.0],
            walk_duration_s: [10.0, 40.0],
            wander_turn_std_rad: 0.6,
            spawn_separation_m: 0.6,
            spawn_robot_clearance_m: 1.5,
            parallel_min_actors: 256,
        }
    }
}

impl CrowdConfig {
    /// Flow1: 0.08 actors/m².
    pub fn flow1() -> Self {
        CrowdConfig { density_per_m2: 0.08, ..Default::default() }
    }
    /// Flow2 (the T-RO navigation experiments): 0.14 actors/m².
    pub fn flow2() -> Self {
        CrowdConfig::default()
    }
    /// Flow3: 0.20 actors/m².
    pub fn flow3() -> Self {
        CrowdConfig { density_per_m2: 0.20, ..Default::default() }
    }
}

/// The Jackal-like differential-drive base.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Footprint radius, m. Default 0.35 (TEB footprint, ref §9.3).
    pub radius_m: f64,
    /// Maximum forward speed, m/s. Default 1.1 (TEB `max_vel_x`, ref §9.3).
    pub max_forward_mps: f64,
    /// Maximum backward speed, m/s. Default 0.5 (TEB `max_vel_x_backwards`).
    pub max_backward_mps: f64,
    /// Maximum yaw rate, rad/s. Default 0.7.
    pub max_yaw_rate_radps: f64,
    /// Linear acceleration limit, m/s². Default 0.9.
    pub max_accel_mps2: f64,
    /// Angular acceleration limit, rad/s². Default 0.8.
    pub max_yaw_accel_radps2: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            radius_m: 0.35,
            max_forward_mps: 1.1,
            max_backward_mps: 0.5,
            max_yaw_rate_radps: 0.7,
            max_accel_mps2: 0.9,
            max_yaw_accel_radps2: 0.8,
        }
    }
}

/// Wheel odometry errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryConfig {
    /// Relative standard deviation of the measured speed, per step. Default 0.01 (1 %).
    pub speed_noise_frac: f64,
    /// Relative standard deviation of the measured yaw rate, per step. Default 0.02.
    pub yaw_rate_noise_frac: f64,
    /// Constant yaw-rate bias while moving, rad/s. Default 0.002 (≈ 0.11°/s).
    pub yaw_rate_bias_radps: f64,
    /// Relative scale error of the wheel radius (speed × (1 + scale)). Default 0.
    pub speed_scale_error: f64,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        OdometryConfig {
            speed_noise_frac: 0.01,
            yaw_rate_noise_frac: 0.02,
            yaw_rate_bias_radps: 0.002,
            speed_scale_error: 0.0,
        }
    }
}

impl OdometryConfig {
    /// Perfect odometry.
    pub fn exact() -> Self {
        OdometryConfig {
            speed_noise_frac: 0.0,
            yaw_rate_noise_frac: 0.0,
            yaw_rate_bias_radps: 0.0,
            speed_scale_error: 0.0,
        }
    }
}

/// The scripted tour controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TourConfig {
    /// Cruise speed, m/s. Default 0.8.
    pub cruise_mps: f64,
    /// Pure-pursuit look-ahead distance, m. Default 0.8.
    pub lookahead_m: f64,
    /// A waypoint is reached within this distance, m. Default 0.3.
    pub waypoint_tolerance_m: f64,
    /// Stop when an actor is within this distance ahead (from the robot's edge), m. Default 0.8.
    pub stop_distance_m: f64,
    /// Half-width of the stop corridor beyond the robot radius, m. Default 0.3.
    pub stop_corridor_m: f64,
    /// Extra clearance over the robot radius in the planning costmap, m. Default 0.1.
    pub plan_clearance_m: f64,
    /// Planning grid cell size, m. Default 0.1.
    pub plan_resolution_m: f64,
    /// Yaw-rate gain on the heading error, 1/s. Default 1.5.
    pub heading_gain: f64,
}

impl Default for TourConfig {
    fn default() -> Self {
        TourConfig {
            cruise_mps: 0.8,
            lookahead_m: 0.8,
            waypoint_tolerance_m: 0.3,
            stop_distance_m: 0.8,
            stop_corridor_m: 0.3,
            plan_clearance_m: 0.1,
            plan_resolution_m: 0.1,
            heading_gain: 1.5,
        }
    }
}

/// Everything of a simulation run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Update rate, Hz. Default 60 (ref `update_freq`).
    pub rate_hz: f64,
    /// Costmap and flow fields.
    pub flow: FlowConfig,
    /// Crowd.
    pub crowd: CrowdConfig,
    /// Robot base.
    pub robot: RobotConfig,
    /// Odometry errors.
    pub odometry: OdometryConfig,
    /// Tour controller.
    pub tour: TourConfig,
    /// Drive the world's tour when no velocity command is given. Default true.
    pub drive_tour: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig::paper()
    }
}

impl SimConfig {
    /// The reference setup (60 Hz, Flow2, Jackal, default odometry, tour on).
    pub fn paper() -> Self {
        SimConfig {
            rate_hz: 60.0,
            flow: FlowConfig::default(),
            crowd: CrowdConfig::default(),
            robot: RobotConfig::default(),
            odometry: OdometryConfig::default(),
            tour: TourConfig::default(),
            drive_tour: true,
        }
    }
}
