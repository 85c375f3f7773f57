//! TEB on analytic cases (paper Fig. 13 among them).
#![allow(clippy::unwrap_used)]

mod common;

use common::{closed_loop, cone, planner, risk_map, straight_path};
use foresee_core::Stamp;
use foresee_plan::teb::{Band, TebProblem, optimize_band};
use foresee_plan::{LinearSolver, PlanError, PlanInput, PlannerConfig, Pose2, TebConfig, VelocityCommand};

#[test]
fn straight_free_path_reaches_max_speed() {
    let mut p = planner(PlannerConfig::default());
    let path = straight_path(30.0);
    let run = closed_loop(&mut p, &path, None, 30);
    let v_end = run.last().unwrap().2.command.v_mps;
    assert!(v_end > 1.05 && v_end <= 1.1, "final speed {v_end}");
    // Accelerating at most acc_lim_x per control period.
    for w in run.windows(2) {
        let dv = w[1].2.command.v_mps - w[0].2.command.v_mps;
        assert!(dv <= 0.9 * 0.1 + 1e-9, "dv {dv}");
    }
    // Forward-difference Jacobians break the symmetry only slightly.
    assert!(run.iter().all(|r| r.1.y.abs() < 0.05), "lateral drift");
}

#[test]
fn static_risk_blob_on_the_path_is_avoided() {
    let map = risk_map(|x, y| cone(x, y, 2.0, 0.0, 1.0), |_, _, _| 0.0);
    let mut p = planner(PlannerConfig::default());
    let path = straight_path(6.0);
    let run = closed_loop(&mut p, &path, Some(&map), 40);
    let passing = run.iter().filter(|r| (r.1.x - 2.0).abs() < 0.3).map(|r| r.1.y.abs()).fold(0.0, f64::max);
    let min_dist = run.iter().map(|r| (r.1.x - 2.0).hypot(r.1.y)).fold(f64::INFINITY, f64::min);
    assert!(min_dist > 0.4, "closest approach to the blob centre {min_dist}, lateral {passing}");
}

/// Paper Fig. 13: a person crossing the path makes the robot pass behind them.
#[test]
fn moving_risk_blob_crossing_the_path_is_passed_behind() {
    // The blob moves along +y at 0.6 m/s and is on the path (x = 2) at t = 2 s.
    let blob = |t: f64| (2.0, -1.2 + 0.6 * t);
    let map = risk_map(|_, _| 0.0, |x, y, t| cone(x, y, blob(t).0, blob(t).1, 1.2));
    let cfg = PlannerConfig::default();
    let mut p = planner(cfg);
    let path = straight_path(8.0);
    let input = PlanInput {
        now: Stamp(0),
        robot: Pose2::new(0.0, 0.0, 0.0),
        velocity: VelocityCommand { v_mps: 1.0, omega_radps: 0.0 },
        global_path: &path,
        risk: Some(&map),
        obstacles: &[],
        costmap: None,
    };
    let mut plan = p.plan(&input).unwrap();
    for _ in 0..3 {
        plan = p.plan(&input).unwrap();
    }
    assert!(plan.candidates.len() >= 2, "homotopy candidates {:?}", plan.candidates);
    // Every pose, at its own time, is away from where the blob is at that time.
    let mut closest = f64::INFINITY;
    for tp in &plan.trajectory {
        let (bx, by) = blob(tp.t_s);
        closest = closest.min((tp.pose.x - bx).hypot(tp.pose.y - by));
    }
    // Where the band crosses x = 2, the blob has already passed (it is at larger y).
    let cross =
        plan.trajectory.iter().min_by(|a, b| (a.pose.x - 2.0).abs().total_cmp(&(b.pose.x - 2.0).abs())).unwrap();
    let (_, by) = blob(cross.t_s);
    assert!(closest > 0.6, "closest pose-to-blob distance {closest}");
    assert!(cross.pose.y < by, "band crosses x=2 at y={} while the blob is at y={by} (t={})", cross.pose.y, cross.t_s);
}

#[test]
fn band_velocities_respect_the_limits() {
    let map = risk_map(|x, y| cone(x, y, 2.0, 0.3, 1.0), |x, y, t| cone(x, y, 3.0, -1.0 + 0.3 * t, 1.0));
    let mut p = planner(PlannerConfig::default());
    let path = straight_path(6.0);
    let run = closed_loop(&mut p, &path, Some(&map), 20);
    let c = TebConfig::default();
    for (_, _, plan) in &run {
        let cmd = plan.command;
        assert!(cmd.v_mps <= c.max_vel_x && cmd.v_mps >= -c.max_vel_x_backwards);
        assert!(cmd.omega_radps.abs() <= c.max_vel_theta);
        for w in plan.trajectory.windows(2) {
            let dt = w[1].t_s - w[0].t_s;
            let v = w[0].pose.distance(&w[1].pose) / dt;
            let omega = foresee_plan::normalize_angle(w[1].pose.theta - w[0].pose.theta).abs() / dt;
            // TEB limits are soft penalties (weights 2 and 1, against time optimality 1.5):
            // allow an overshoot inside the band; the command itself is clamped exactly
            // (checked above).
            assert!(v <= c.max_vel_x * 1.2, "segment speed {v}");
            assert!(omega <= c.max_vel_theta * 1.3, "segment yaw rate {omega}");
        }
    }
}

#[test]
fn dense_and_banded_solvers_agree() {
    let map = risk_map(|x, y| cone(x, y, 1.5, 0.2, 0.8), |_, _, _| 0.0);
    let risk = foresee_plan::teb::RiskContext { map: &map, age_s: 0.0 };
    let path = straight_path(3.5);
    let mut results = Vec::new();
    for solver in [LinearSolver::Banded, LinearSolver::Dense] {
        let cfg = TebConfig { linear_solver: solver, ..TebConfig::default() };
        let problem = TebProblem {
            config: &cfg,
            start_velocity: VelocityCommand::STOP,
            via_points: &path[5..],
            obstacles: &[],
            risk: Some(risk),
        };
        let mut band = Band::from_polyline(Pose2::default(), &path[1..], &cfg);
        let cost = optimize_band(&mut band, &problem).unwrap();
        results.push((cost, band));
    }
    assert!((results[0].0 - results[1].0).abs() < 1e-6 * (1.0 + results[0].0));
    assert_eq!(results[0].1.len(), results[1].1.len());
    for (a, b) in results[0].1.poses.iter().zip(&results[1].1.poses) {
        assert!(a.distance(b) < 1e-5);
    }
}

#[test]
fn stale_predictions_stop_safely() {
    let map = risk_map(|_, _| 0.0, |_, _, _| 0.0);
    let mut p = foresee_plan::LocalPlanner::new(PlannerConfig::default()).unwrap();
    let path = straight_path(5.0);
    let input = PlanInput {
        now: Stamp::from_secs_f64(2.5),
        robot: Pose2::default(),
        velocity: VelocityCommand { v_mps: 1.0, omega_radps: 0.3 },
        global_path: &path,
        risk: Some(&map),
        obstacles: &[],
        costmap: None,
    };
    assert!(matches!(p.plan(&input), Err(PlanError::StalePredictions { .. })));
    let stop = p.safe_stop(input.velocity);
    assert!((stop.v_mps - 0.91).abs() < 1e-9 && (stop.omega_radps - 0.22).abs() < 1e-9, "{stop:?}");
    let empty = PlanInput { global_path: &[], ..input };
    assert!(matches!(p.plan(&empty), Err(PlanError::NoPath)));
}

#[test]
fn start_in_collision_is_reported() {
    let costmap = foresee_plan::Costmap::from_points(&[[0.1, 0.0]], 0.05, [-1.0, -1.0], [5.0, 1.0], 0.35).unwrap();
    let mut p = foresee_plan::LocalPlanner::new(PlannerConfig::default()).unwrap();
    let path = straight_path(5.0);
    let input = PlanInput {
        now: Stamp(0),
        robot: Pose2::default(),
        velocity: VelocityCommand::STOP,
        global_path: &path,
        risk: None,
        obstacles: &[],
        costmap: Some(&costmap),
    };
    assert!(matches!(p.plan(&input), Err(PlanError::StartInCollision { .. })));
}

#[test]
fn no_preds_baseline_avoids_point_obstacles() {
    let obstacles: Vec<[f64; 2]> = (0..10).map(|i| [2.0, -0.3 + 0.06 * i as f64]).collect();
    let mut p = planner(PlannerConfig { teb: TebConfig::no_preds(), ..PlannerConfig::default() });
    let path = straight_path(6.0);
    let mut robot = Pose2::default();
    let mut vel = VelocityCommand::STOP;
    let mut min_clear = f64::INFINITY;
    for k in 0..45 {
        let input = PlanInput {
            now: Stamp::from_secs_f64(k as f64 * 0.1),
            robot,
            velocity: vel,
            global_path: &path,
            risk: None,
            obstacles: &obstacles,
            costmap: None,
        };
        vel = p.plan(&input).unwrap().command;
        robot.x += vel.v_mps * robot.theta.cos() * 0.1;
        robot.y += vel.v_mps * robot.theta.sin() * 0.1;
        robot.theta += vel.omega_radps * 0.1;
        let clear = obstacles.iter().map(|o| (o[0] - robot.x).hypot(o[1] - robot.y)).fold(f64::INFINITY, f64::min);
        min_clear = min_clear.min(clear);
    }
    assert!(min_clear > 0.35, "robot came within {min_clear} m of an obstacle point");
}

/// A goal behind or beside the robot in free space: the robot turns towards it instead
/// of backing up (penalised by `weight_kinematics_forward_drive`); at most it creeps back a
/// little while turning on the spot. The yaml's weight 2 backed up at up to 0.5 m/s.
#[test]
fn free_space_goal_behind_or_beside_is_reached_without_reversing() {
    for teb in [TebConfig::default(), TebConfig::no_preds()] {
        for heading in [std::f64::consts::FRAC_PI_2, 2.0, std::f64::consts::PI] {
            let mut p = planner(PlannerConfig { teb: teb.clone(), ..PlannerConfig::default() });
            let path = straight_path(8.0);
            let mut robot = Pose2::new(0.0, 0.0, heading);
            let mut vel = VelocityCommand::STOP;
            let (mut slowest, mut backwards_m) = (f64::INFINITY, 0.0);
            for k in 0..80 {
                let input = PlanInput {
                    now: Stamp::from_secs_f64(k as f64 * 0.1),
                    robot,
                    velocity: vel,
                    global_path: &path,
                    risk: None,
                    obstacles: &[],
                    costmap: None,
                };
                vel = p.plan(&input).unwrap().command;
                slowest = slowest.min(vel.v_mps);
                backwards_m += (-vel.v_mps).max(0.0) * 0.1;
                robot.x += vel.v_mps * robot.theta.cos() * 0.1;
                robot.y += vel.v_mps * robot.theta.sin() * 0.1;
                robot.theta = foresee_plan::normalize_angle(robot.theta + vel.omega_radps * 0.1);
            }
            assert!(slowest > -0.2, "heading {heading}: reversed at {slowest} m/s");
            assert!(backwards_m < 0.25, "heading {heading}: {backwards_m} m backwards");
            assert!(robot.x > 2.5, "heading {heading}: only reached x = {}", robot.x);
        }
    }
}
