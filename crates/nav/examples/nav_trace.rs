//! One run with a trace: prints the robot every few seconds and writes a replay GIF.
//!
//! `cargo run --release -p foresee-nav --example nav_trace -- [world] [seed] [method] [density] [out.gif] [step] [t_max] [nav.json]`
//!
//! `nav.json` (optional, `-` for none): a partial [`NavConfig`] in JSON.

use foresee_nav::{Method, NavConfig, ReplayOptions, render_trace_gif, run_one};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let world = foresee_sim::builtin_world(&arg(0, "atrium"))?;
    let seed: u64 = arg(1, "1").parse()?;
    let method: Method = arg(2, "LinSOGM").parse()?;
    let mut nav: NavConfig = match arg(7, "-").as_str() {
        "-" => NavConfig::default(),
        path => serde_json::from_str(&std::fs::read_to_string(path)?)?,
    };
    nav.sim.crowd.density_per_m2 = arg(3, "0.14").parse()?;
    let (out, instance) = run_one(&world, &nav, method, seed, None, true)?;
    println!(
        "reached {} T_f {:.1} s, failures {}",
        out.metrics.reached_goal, out.metrics.time_to_finish_s, out.planner_failures
    );
    if let Some(trace) = &out.trace {
        let step: usize = arg(5, "20").parse()?;
        let t_max: f64 = arg(6, "1e9").parse()?;
        for f in trace.frames.iter().step_by(step).filter(|f| f.t_s <= t_max) {
            let end = f.trajectory.last().copied().unwrap_or([f32::NAN; 2]);
            let near =
                f.actors.iter().map(|a| (a[0] - f.robot[0]).hypot(a[1] - f.robot[1])).fold(f32::INFINITY, f32::min);
            let nearest_traj = f
                .trajectory
                .iter()
                .take(4)
                .map(|p| (p[0] - f.robot[0]).hypot(p[1] - f.robot[1]))
                .fold(0.0f32, f32::max);
            let length: f32 = f.trajectory.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum();
            let straight = (end[0] - f.robot[0]).hypot(end[1] - f.robot[1]);
            println!(
                "t {:6.1} len {length:5.2} / {straight:5.2} leg {} first4 {nearest_traj:4.2} robot ({:6.2}, {:6.2}, {:5.2}) cmd ({:5.2}, {:5.2}) failed {} traj {} end ({:5.2}, {:5.2}) near {:4.2}",
                f.t_s,
                f.leg,
                f.robot[0],
                f.robot[1],
                f.robot[2],
                f.command[0],
                f.command[1],
                f.failed,
                f.trajectory.len(),
                end[0],
                end[1],
                near
            );
        }
        render_trace_gif(
            trace,
            &instance,
            std::path::Path::new(&arg(4, "/tmp/nav_trace.gif")),
            &ReplayOptions::default(),
        )?;
    }
    Ok(())
}
