//! TEB parameters. `Default` is the DeepSOGM configuration of the original
//! (`Crystal_Ball_Nav/.../teb_params_sogm.yaml`, reference slam-ray-teb.md §4.3–4.4)
//! except for two weights tuned in closed loop (forward drive 35 instead of 2, time
//! optimality 1.5 instead of 0.8: see the fields); [`TebConfig::no_preds`] is the NoPreds
//! baseline (`teb_params_normal.yaml`).

use serde::{Deserialize, Serialize};

use foresee_risk::TimeLookup;

/// Which linear solver the Levenberg–Marquardt steps use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LinearSolver {
    /// Banded Cholesky exploiting the block-tridiagonal structure of the band (O(n·b²)).
    #[default]
    Banded,
    /// Dense Cholesky (nalgebra), the baseline.
    Dense,
}

/// Parameters of the band and its optimisation. Velocities in m/s and rad/s,
/// accelerations in m/s² and rad/s², times in seconds, distances in metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TebConfig {
    /// Reference time interval between poses, s. Default 0.3 (sogm yaml `dt_ref`).
    pub dt_ref_s: f64,
    /// Resize hysteresis, s. Default 0.09 (sogm yaml `dt_hysteresis`).
    pub dt_hysteresis_s: f64,
    /// Minimal number of poses. Default 5 (sogm yaml `min_samples`).
    pub min_samples: usize,
    /// Maximal number of poses. Default 100 (upstream 500; the 3.5 m horizon needs ~15).
    pub max_samples: usize,
    /// Forward speed limit, m/s. Default 1.1 (sogm yaml `max_vel_x`).
    pub max_vel_x: f64,
    /// Backward speed limit, m/s. Default 0.5 (`max_vel_x_backwards`).
    pub max_vel_x_backwards: f64,
    /// Yaw rate limit, rad/s. Default 0.7 (`max_vel_theta`).
    pub max_vel_theta: f64,
    /// Linear acceleration limit, m/s². Default 0.9 (`acc_lim_x`).
    pub acc_lim_x: f64,
    /// Angular acceleration limit, rad/s². Default 0.8 (`acc_lim_theta`).
    pub acc_lim_theta: f64,
    /// Robot radius (circular footprint), m. Default 0.35 (sogm yaml footprint).
    pub robot_radius_m: f64,
    /// Margin ε of the penalties. Default 0.01 (`penalty_epsilon`).
    pub penalty_epsilon: f64,
    /// Minimal obstacle distance (from the footprint), m. Default 0.1 (`min_obstacle_dist`).
    pub min_obstacle_dist_m: f64,
    /// Obstacle inflation distance, m. Default 0.6 (`inflation_dist`).
    pub inflation_dist_m: f64,
    /// Obstacles farther than this from a pose get no edge, m. Default 1.5.
    pub obstacle_cutoff_m: f64,
    /// Closest obstacles per pose that get an edge. Default 3.
    pub obstacles_per_pose: usize,
    /// Weight of the velocity limit. Default 2 (`weight_max_vel_x`).
    pub weight_max_vel_x: f64,
    /// Weight of the yaw-rate limit. Default 1 (`weight_max_vel_theta`).
    pub weight_max_vel_theta: f64,
    /// Weight of the acceleration limit. Default 1 (`weight_acc_lim_x`).
    pub weight_acc_lim_x: f64,
    /// Weight of the angular acceleration limit. Default 1 (`weight_acc_lim_theta`).
    pub weight_acc_lim_theta: f64,
    /// Weight of the non-holonomic constraint. Default 1000 (`weight_kinematics_nh`).
    pub weight_kinematics_nh: f64,
    /// Weight of the forward-drive preference (χ² = w · (backward displacement per
    /// segment)²). Default 35. The sogm yaml's `weight_kinematics_forward_drive` is 2, with
    /// which backing up 0.15 m costs 0.05, less than one pose in faint risk: the robot
    /// reversed 18–36 % of the time and backed out of every turn towards a goal behind it
    /// (the original ran TEB's car-like edges, `min_turning_radius` 0.4, which have no
    /// forward-drive term). Backing up stays possible when a person comes at the robot.
    pub weight_kinematics_forward_drive: f64,
    /// Weight of time optimality. Default 1.5. The sogm yaml's `weight_optimaltime` is 0.8:
    /// with auto-resized intervals of 0.3 s a second of waiting then costs 0.24, less than
    /// one pose at risk 0.2 (χ² = 2·1.4³·r² = 0.22), and as poses past the 4 s horizon see
    /// no dynamic risk, the band kept postponing every crossing: the robot waited for the
    /// crowd to clear (T_f 2.3 × IgnoreDyn's in the Atrium).
    pub weight_optimaltime: f64,
    /// Weight of the shortest path. Default 0.4 (`weight_shortest_path`).
    pub weight_shortest_path: f64,
    /// Weight of the via points. Default 1 (`weight_viapoint`).
    pub weight_viapoint: f64,
    /// Weight of the minimal obstacle distance. Default 0 (sogm yaml; NoPreds: 50).
    pub weight_obstacle: f64,
    /// Weight of the obstacle inflation. Default 0 (sogm yaml; NoPreds: 0.2).
    pub weight_inflation: f64,
    /// w_s of the static risk edge (error `w_s·risk`, information `static_information·w_s`).
    /// Default 0.7 (CBN `teb_params_sogm.yaml` `weight_static_costmap`).
    pub weight_static_risk: f64,
    /// w_d of the dynamic risk edge. Default 1.4 (CBN `weight_predicted_costmap`).
    pub weight_dynamic_risk: f64,
    /// Information factor of the static risk edge. Default 4 (`AddEdgesPredictedCostmap3D`).
    pub static_information: f64,
    /// Information factor of the dynamic risk edge. Default 2 (`AddEdgesPredictedCostmap3D`).
    pub dynamic_information: f64,
    /// First pose index with risk edges. Default 2 (the original loop starts at 2).
    pub risk_first_pose: usize,
    /// How pose times map onto SRM layers. Default `interpolate` (the original:
    /// `original_nearest`, nearest layer with a one-layer offset).
    pub risk_time_lookup: TimeLookup,
    /// Poses timed past the last SRM layer see the last layer's dynamic risk (`true`) or
    /// none (`false`, paper §V-A: "if a pose time is too far in the future, it ignores the
    /// dynamic risk"). Default false.
    pub hold_last_risk_layer: bool,
    /// Outer iterations (resize + rebuild). Default 4 (`no_outer_iterations`).
    pub outer_iterations: usize,
    /// LM iterations per outer iteration. Default 5 (`no_inner_iterations`).
    pub inner_iterations: usize,
    /// Linear solver. Default `banded`.
    pub linear_solver: LinearSolver,
}

impl Default for TebConfig {
    fn default() -> Self {
        TebConfig {
            dt_ref_s: 0.3,
            dt_hysteresis_s: 0.09,
            min_samples: 5,
            max_samples: 100,
            max_vel_x: 1.1,
            max_vel_x_backwards: 0.5,
            max_vel_theta: 0.7,
            acc_lim_x: 0.9,
            acc_lim_theta: 0.8,
            robot_radius_m: 0.35,
            penalty_epsilon: 0.01,
            min_obstacle_dist_m: 0.1,
            inflation_dist_m: 0.6,
            obstacle_cutoff_m: 1.5,
            obstacles_per_pose: 3,
            weight_max_vel_x: 2.0,
            weight_max_vel_theta: 1.0,
            weight_acc_lim_x: 1.0,
            weight_acc_lim_theta: 1.0,
            weight_kinematics_nh: 1000.0,
            weight_kinematics_forward_drive: 35.0,
            weight_optimaltime: 1.5,
            weight_shortest_path: 0.4,
            weight_viapoint: 1.0,
            weight_obstacle: 0.0,
            weight_inflation: 0.0,
            weight_static_risk: 0.7,
            weight_dynamic_risk: 1.4,
            static_information: 4.0,
            dynamic_information: 2.0,
            risk_first_pose: 2,
            risk_time_lookup: TimeLookup::Interpolate,
            hold_last_risk_layer: false,
            outer_iterations: 4,
            inner_iterations: 5,
            linear_solver: LinearSolver::Banded,
        }
    }
}

impl TebConfig {
    /// The NoPreds baseline: point obstacles from the lidar frame with the regular TEB
    /// obstacle weights (50 / 0.2, `teb_params_normal.yaml`), no risk terms. The minimal
    /// obstacle distance is 0.2 m from the footprint (0.55 m from the robot's centre): the
    /// normal yaml's value is not in the reference, the sogm yaml has 0.1 and upstream TEB
    /// 0.5. With 0.5, every lidar point of a person within 1.05 m of the robot's centre
    /// pushed the band at weight 50, which in a Flow2 crowd is most of the time.
    pub fn no_preds() -> Self {
        TebConfig {
            weight_obstacle: 50.0,
            weight_inflation: 0.2,
            min_obstacle_dist_m: 0.2,
            weight_static_risk: 0.0,
            weight_dynamic_risk: 0.0,
            ..Self::default()
        }
    }

    /// Checks ranges (positive limits and intervals, non-negative weights).
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("dt_ref_s", self.dt_ref_s),
            ("max_vel_x", self.max_vel_x),
            ("max_vel_x_backwards", self.max_vel_x_backwards),
            ("max_vel_theta", self.max_vel_theta),
            ("acc_lim_x", self.acc_lim_x),
            ("acc_lim_theta", self.acc_lim_theta),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} = {v} must be finite and > 0"));
            }
        }
        let non_negative = [
            ("dt_hysteresis_s", self.dt_hysteresis_s),
            ("robot_radius_m", self.robot_radius_m),
            ("penalty_epsilon", self.penalty_epsilon),
            ("weight_obstacle", self.weight_obstacle),
            ("weight_inflation", self.weight_inflation),
            ("weight_static_risk", self.weight_static_risk),
            ("weight_dynamic_risk", self.weight_dynamic_risk),
            ("weight_viapoint", self.weight_viapoint),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name} = {v} must be finite and >= 0"));
            }
        }
        if self.min_samples < 3 || self.max_samples < self.min_samples {
            return Err(format!(
                "samples: need 3 <= min_samples ({}) <= max_samples ({})",
                self.min_samples, self.max_samples
            ));
        }
        Ok(())
    }
}
