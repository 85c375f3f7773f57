//! The planner never returns a NaN or an out-of-limit command, whatever the risk map.
#![allow(clippy::unwrap_used)]

mod common;

use common::straight_path;
use foresee_core::Stamp;
use foresee_plan::{LocalPlanner, PlanInput, PlannerConfig, Pose2, TebConfig, VelocityCommand};
use foresee_risk::RiskMap;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_map(rng: &mut ChaCha8Rng) -> RiskMap {
    let (n, layers) = (40, 12);
    let style: u32 = rng.random_range(0..3);
    let data = (0..(1 + layers) * n * n)
        .map(|_| match style {
            0 => rng.random::<f32>(),
            1 => {
                if rng.random::<f32>() < 0.05 {
                    1.0
                } else {
                    0.0
                }
            }
            _ => rng.random::<f32>().powi(8),
        })
        .collect();
    RiskMap { stamp: Stamp(0), h: n, w: n, cell_m: 0.12, origin_xy: [-1.5, -2.4], dt_s: 0.1, dyn_t0_s: 0.1, data }
}

#[test]
fn fuzzed_risk_maps_give_finite_commands_within_limits() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let c = TebConfig::default();
    for case in 0..40 {
        let map = random_map(&mut rng);
        let mut planner = LocalPlanner::new(PlannerConfig::default()).unwrap();
        let path = straight_path(rng.random_range(0.5..6.0));
        let robot = Pose2::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2), rng.random_range(-3.0..3.0));
        let velocity = VelocityCommand { v_mps: rng.random_range(-0.6..1.3), omega_radps: rng.random_range(-1.0..1.0) };
        for cycle in 0..3 {
            let input = PlanInput {
                now: Stamp::from_secs_f64(0.1 * cycle as f64),
                robot,
                velocity,
                global_path: &path,
                risk: Some(&map),
                obstacles: &[],
                costmap: None,
            };
            let out = planner.plan(&input).unwrap();
            let cmd = out.command;
            assert!(cmd.v_mps.is_finite() && cmd.omega_radps.is_finite(), "case {case}: {cmd:?}");
            assert!(cmd.v_mps <= c.max_vel_x && cmd.v_mps >= -c.max_vel_x_backwards, "case {case}: {cmd:?}");
            assert!(cmd.omega_radps.abs() <= c.max_vel_theta, "case {case}: {cmd:?}");
            assert!(out.cost.is_finite());
            assert!(out.trajectory.iter().all(|p| p.pose.is_finite() && p.t_s.is_finite()));
        }
    }
}

#[test]
fn results_are_deterministic_across_thread_counts() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let map = random_map(&mut rng);
    let path = straight_path(4.0);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut planner = LocalPlanner::new(PlannerConfig::default()).unwrap();
            let input = PlanInput {
                now: Stamp(0),
                robot: Pose2::default(),
                velocity: VelocityCommand::STOP,
                global_path: &path,
                risk: Some(&map),
                obstacles: &[],
                costmap: None,
            };
            planner.plan(&input).unwrap()
        })
    };
    assert_eq!(run(1), run(2));
}
