//! One planning cycle (5 homotopy classes, risk map with crossing people) on one core:
//! median and 99th percentile, banded LM solve against the dense LM baseline, same run.
//!
//! `cargo run --release -p foresee-plan --example teb_bench`
#![allow(clippy::unwrap_used)]

use std::time::Instant;

use foresee_core::Stamp;
use foresee_plan::{LinearSolver, LocalPlanner, PlanInput, PlannerConfig, Pose2, VelocityCommand};
use foresee_risk::RiskMap;

/// 95 × 95 × (1 + 40) risk map: a static blob and four people crossing the corridor.
fn scene() -> RiskMap {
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
    let cone = |x: f64, y: f64, cx: f64, cy: f64, r: f64| (1.0 - (x - cx).hypot(y - cy) / r).max(0.0);
    let people = [(1.2, -1.5, 0.0, 0.7), (2.2, 1.5, 0.0, -0.6), (3.0, -2.0, 0.1, 0.9), (0.8, 2.0, 0.2, -0.8)];
    for r in 0..n {
        for c in 0..n {
            let [x, y] = map.cell_center(r, c);
            map.data[r * n + c] = cone(x, y, 2.5, 0.9, 0.9) as f32;
            for k in 0..layers {
                let t = map.dynamic_time_s(k);
                let v = people
                    .iter()
                    .map(|&(px, py, vx, vy)| cone(x, y, px + vx * t, py + vy * t, 1.2))
                    .fold(0.0, f64::max);
                map.data[((1 + k) * n + r) * n + c] = v as f32;
            }
        }
    }
    map
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Times `cycles` cycles, the robot driving along the path with the commands.
fn run(solver: LinearSolver, map: &RiskMap, path: &[[f64; 2]], cycles: usize) -> (Vec<f64>, usize) {
    let mut cfg = PlannerConfig::default();
    cfg.teb.linear_solver = solver;
    cfg.cycle.max_prediction_age_s = 100.0;
    let mut planner = LocalPlanner::new(cfg).unwrap();
    let (mut robot, mut vel) = (Pose2::default(), VelocityCommand::STOP);
    let (mut times, mut classes) = (Vec::new(), 0);
    for k in 0..cycles {
        let now = Stamp::from_secs_f64((k % 10) as f64 * 0.1);
        let input =
            PlanInput { now, robot, velocity: vel, global_path: path, risk: Some(map), obstacles: &[], costmap: None };
        let t0 = Instant::now();
        let out = planner.plan(&input).unwrap();
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        classes = classes.max(out.candidates.len());
        vel = out.command;
        if k % 10 == 9 {
            // Restart the scene: the risk map is re-stamped every second.
            robot = Pose2::default();
            planner.reset();
        } else {
            robot.x += vel.v_mps * robot.theta.cos() * 0.1;
            robot.y += vel.v_mps * robot.theta.sin() * 0.1;
            robot.theta += vel.omega_radps * 0.1;
        }
    }
    times.sort_by(f64::total_cmp);
    (times, classes)
}

fn main() {
    // One core: the candidates are optimised in parallel only when threads are available.
    rayon::ThreadPoolBuilder::new().num_threads(1).build_global().unwrap();
    let map = scene();
    let path: Vec<[f64; 2]> = (0..=80).map(|i| [i as f64 * 0.1, 0.0]).collect();
    let _ = run(LinearSolver::Banded, &map, &path, 20);
    let (banded, classes) = run(LinearSolver::Banded, &map, &path, 300);
    let (dense, _) = run(LinearSolver::Dense, &map, &path, 300);
    let (mb, pb) = (percentile(&banded, 0.5), percentile(&banded, 0.99));
    let (md, pd) = (percentile(&dense, 0.5), percentile(&dense, 0.99));
    println!("planning cycle, 1 thread, up to {classes} homotopy classes, 300 cycles");
    println!("  banded LM: median {mb:6.2} ms  p99 {pb:6.2} ms");
    println!("  dense  LM: median {md:6.2} ms  p99 {pd:6.2} ms");
    println!("  dense / banded: median x{:.2}, p99 x{:.2}", md / mb, pd / pb);
}
