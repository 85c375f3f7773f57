//! Shared helpers of the planner tests.
#![allow(dead_code)]

use foresee_core::Stamp;
use foresee_plan::{LocalPlanner, PlanInput, PlanOutput, PlannerConfig, Pose2, VelocityCommand};
use foresee_risk::RiskMap;

/// A 95 × 95 risk map (12 cm cells, 40 dynamic layers at 0.1 s) around x ∈ [-2, 9.4],
/// y ∈ [-5.7, 5.7], with static risk `s(x, y)` and dynamic risk `d(x, y, t)`.
pub fn risk_map(s: impl Fn(f64, f64) -> f64, d: impl Fn(f64, f64, f64) -> f64) -> RiskMap {
    let (n, layers) = (95, 40);
    let mut map = RiskMap {
        stamp: Stamp(0),
        h: n,
        w: n,
        cell_m: 0.12,
        origin_xy: [-2.0, -5.7],
        dt_s: 0.1,
        dyn_t0_s: 0.1,
        data: vec![0.0; (1 + layers) * n * n],
    };
    for r in 0..n {
        for c in 0..n {
            let [x, y] = map.cell_center(r, c);
            map.data[r * n + c] = s(x, y).clamp(0.0, 1.0) as f32;
            for k in 0..layers {
                let t = map.dynamic_time_s(k);
                map.data[((1 + k) * n + r) * n + c] = d(x, y, t).clamp(0.0, 1.0) as f32;
            }
        }
    }
    map
}

/// A cone of risk 1 at its centre, 0 beyond `radius`.
pub fn cone(x: f64, y: f64, cx: f64, cy: f64, radius: f64) -> f64 {
    (1.0 - (x - cx).hypot(y - cy) / radius).max(0.0)
}

/// A straight global path from (0, 0) to (x_end, 0) with 0.1 m spacing.
pub fn straight_path(x_end: f64) -> Vec<[f64; 2]> {
    (0..=(x_end * 10.0) as usize).map(|i| [i as f64 * 0.1, 0.0]).collect()
}

/// Closed loop: plans every `period` s, applies the command as a unicycle, returns the
/// robot poses, times and outputs. Time in the risk map's frame (stamp 0).
pub fn closed_loop(
    planner: &mut LocalPlanner,
    path: &[[f64; 2]],
    risk: Option<&RiskMap>,
    cycles: usize,
) -> Vec<(f64, Pose2, PlanOutput)> {
    let period = planner.config().cycle.control_period_s;
    let mut robot = Pose2::new(0.0, 0.0, 0.0);
    let mut vel = VelocityCommand::STOP;
    let mut out = Vec::new();
    for k in 0..cycles {
        let t = k as f64 * period;
        let input = PlanInput {
            now: Stamp::from_secs_f64(t),
            robot,
            velocity: vel,
            global_path: path,
            risk,
            obstacles: &[],
            costmap: None,
        };
        let plan = planner.plan(&input).unwrap();
        vel = plan.command;
        robot.x += vel.v_mps * robot.theta.cos() * period;
        robot.y += vel.v_mps * robot.theta.sin() * period;
        robot.theta = foresee_plan::normalize_angle(robot.theta + vel.omega_radps * period);
        out.push((t, robot, plan));
    }
    out
}

/// A planner whose risk maps never go stale in the closed-loop tests.
pub fn planner(mut cfg: PlannerConfig) -> LocalPlanner {
    cfg.cycle.max_prediction_age_s = 100.0;
    LocalPlanner::new(cfg).unwrap()
}
