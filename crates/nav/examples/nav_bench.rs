//! One closed-loop run per method, with per-stage wall times.
//!
//! `cargo run --release -p foresee-nav --example nav_bench -- [world] [seed] [methods] [density] [threads]`
//! e.g. `… -- atrium 1 NoPreds,IgnoreDyn,LinSOGM,GtSOGM 0.14 1`. Defaults: atrium, 1, those
//! four methods, 0.14 (Flow2), 1 thread (the budget of the 2-hour experiment is per core).

use foresee_nav::{Method, NavConfig, run_one};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let world_name = arg(0, "atrium");
    let seed: u64 = arg(1, "1").parse()?;
    let methods: Vec<Method> =
        arg(2, "NoPreds,IgnoreDyn,LinSOGM,GtSOGM").split(',').map(str::parse).collect::<Result<_, _>>()?;
    let density: f64 = arg(3, "0.14").parse()?;
    let threads: usize = arg(4, "1").parse()?;
    rayon::ThreadPoolBuilder::new().num_threads(threads).build_global()?;
    let world = foresee_sim::builtin_world(&world_name)?;
    let mut nav = NavConfig::default();
    nav.sim.crowd.density_per_m2 = density;
    println!("world {world_name}, seed {seed}, density {density}/m², {threads} thread(s)");
    println!(
        "{:<10} {:>6} {:>7} {:>6} {:>6} {:>7} | {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} | {:>8}",
        "method",
        "goal",
        "T_f s",
        "%C",
        "%R",
        "AAS",
        "lidar",
        "observe",
        "predict",
        "srm",
        "planner",
        "sim",
        "total",
        "ms/cycle"
    );
    for m in methods {
        let clock = Instant::now();
        let (out, _) = run_one(&world, &nav, m, seed, None, false)?;
        let wall = clock.elapsed().as_secs_f64();
        let t = out.timings;
        println!(
            "{:<10} {:>6} {:>7.1} {:>6.2} {:>6.2} {:>7.3} | {:>7.1} {:>7.1} {:>7.1} {:>7.1} {:>7.1} {:>7.1} {:>7.1} | {:>8.1}",
            m.to_string(),
            out.metrics.reached_goal,
            out.metrics.time_to_finish_s,
            out.metrics.collision_pct,
            out.metrics.risk_pct,
            out.metrics.aas_mps,
            t.lidar_s,
            t.observe_s,
            t.prediction_s,
            t.srm_s,
            t.planner_s,
            t.sim_s,
            wall,
            1e3 * wall / out.cycles.max(1) as f64,
        );
        println!(
            "           cycles {}, planner failures {}, waiting {}, contacts {}, replans {}, min actor distance {:.2} m",
            out.cycles,
            out.planner_failures,
            out.waiting_cycles,
            out.contacts,
            out.replans,
            out.metrics.min_actor_distance_m
        );
    }
    Ok(())
}
