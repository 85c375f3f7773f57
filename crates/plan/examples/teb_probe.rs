//! Probes of the local planner's behaviour in a few closed-loop scenes (prints the
//! commands and band sizes): goal behind the robot, a corridor of points, a person beside.
//!
//! `cargo run --release -p foresee-plan --example teb_probe`

use foresee_core::Stamp;
use foresee_plan::{
    LocalPlanner, PlanError, PlanInput, PlannerConfig, Pose2, TebConfig, VelocityCommand, normalize_angle,
};

fn run(
    name: &str,
    teb: TebConfig,
    start: Pose2,
    path: &[[f64; 2]],
    obstacles: &[[f64; 2]],
    cycles: usize,
) -> Result<(), PlanError> {
    let mut p = LocalPlanner::new(PlannerConfig { teb, ..PlannerConfig::default() })?;
    let mut robot = start;
    let mut vel = VelocityCommand::STOP;
    let (mut back, mut dist) = (0usize, 0.0);
    println!("== {name}");
    for k in 0..cycles {
        let input = PlanInput {
            now: Stamp::from_secs_f64(k as f64 * 0.1),
            robot,
            velocity: vel,
            global_path: path,
            risk: None,
            obstacles,
            costmap: None,
        };
        match p.plan(&input) {
            Ok(out) => {
                vel = out.command;
                if k % 5 == 0 {
                    println!(
                        "k {k:3} robot ({:5.2}, {:5.2}, {:5.2}) cmd ({:5.2}, {:5.2}) poses {} T {:.1}",
                        robot.x,
                        robot.y,
                        robot.theta,
                        vel.v_mps,
                        vel.omega_radps,
                        out.trajectory.len(),
                        out.trajectory.last().map_or(0.0, |t| t.t_s)
                    );
                }
            }
            Err(e) => {
                println!("k {k} error {e}");
                vel = VelocityCommand::STOP;
            }
        }
        if vel.v_mps < -0.1 {
            back += 1;
        }
        dist += vel.v_mps.abs() * 0.1;
        robot.x += vel.v_mps * robot.theta.cos() * 0.1;
        robot.y += vel.v_mps * robot.theta.sin() * 0.1;
        robot.theta = normalize_angle(robot.theta + vel.omega_radps * 0.1);
    }
    println!("backwards cycles {back}, distance {dist:.2}, end ({:.2}, {:.2})", robot.x, robot.y);
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let straight: Vec<[f64; 2]> = (0..=80).map(|i| [i as f64 * 0.1, 0.0]).collect();
    // Optional first argument: a forward-drive weight to use instead of the defaults'.
    let fwd: f64 = std::env::args().nth(1).map_or(Ok(-1.0), |s| s.parse())?;
    for (label, mut teb) in [("sogm", TebConfig::default()), ("nopreds", TebConfig::no_preds())] {
        if fwd >= 0.0 {
            teb.weight_kinematics_forward_drive = fwd;
        }
        run(
            &format!("{label}: goal behind"),
            teb.clone(),
            Pose2::new(0.0, 0.0, std::f64::consts::PI),
            &straight,
            &[],
            60,
        )?;
        run(&format!("{label}: goal at 90°"), teb.clone(), Pose2::new(0.0, 0.0, 1.57), &straight, &[], 60)?;
        let corridor: Vec<[f64; 2]> = (0..80).flat_map(|i| [[i as f64 * 0.1, 0.9], [i as f64 * 0.1, -0.9]]).collect();
        run(&format!("{label}: corridor 1.8 m"), teb.clone(), Pose2::default(), &straight, &corridor, 60)?;
        let person: Vec<[f64; 2]> = (0..8)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 8.0;
                [1.5 + 0.2 * a.cos(), 0.8 + 0.2 * a.sin()]
            })
            .collect();
        run(&format!("{label}: person beside the path"), teb.clone(), Pose2::default(), &straight, &person, 60)?;
        for (cx, cy) in [(0.9, 0.3), (0.7, -0.5), (1.2, 0.0)] {
            let near: Vec<[f64; 2]> = (0..8)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 8.0;
                    [cx + 0.2 * a.cos(), cy + 0.2 * a.sin()]
                })
                .collect();
            run(&format!("{label}: person at ({cx}, {cy})"), teb.clone(), Pose2::default(), &straight, &near, 40)?;
        }
    }
    Ok(())
}
