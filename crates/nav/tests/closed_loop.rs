//! Short closed-loop runs in a small world: the goal is reached, the delay is visible,
//! experiments are deterministic for any thread count and resumable.
#![allow(clippy::unwrap_used)]

mod common;

use foresee_nav::experiment::ExperimentConfig;
use foresee_nav::{Method, ReplayOptions, render_trace_gif, run_experiment, run_one};
use std::sync::atomic::{AtomicUsize, Ordering};

#[test]
fn lin_sogm_run_reaches_its_goal() {
    let world = common::small_world("[[10.5, 4.0]]");
    let nav = common::sparse_config();
    let (out, instance) = run_one(&world, &nav, "LinSOGM".parse().unwrap(), 3, None, true).unwrap();
    assert!(out.metrics.reached_goal, "{out:?}");
    // 9 m at up to 1.1 m/s, around a few actors.
    assert!(out.metrics.time_to_finish_s < 25.0, "T_f {}", out.metrics.time_to_finish_s);
    assert_eq!(out.contacts, 0);
    let trace = out.trace.as_ref().unwrap();
    // Every SRM the planner used was made from data 0.25 s old.
    let delays: Vec<f64> = trace.frames.iter().filter_map(|f| f.risk_stamp_s.map(|s| f.t_s - s)).collect();
    assert!(delays.len() + 3 >= trace.frames.len());
    assert!(delays.iter().all(|d| (d - 0.25).abs() < 1e-6), "{delays:?}");
    let dir = tempfile::tempdir().unwrap();
    let gif = dir.path().join("run.gif");
    render_trace_gif(trace, &instance, &gif, &ReplayOptions { stride: 20, max_px: 200, ..Default::default() }).unwrap();
    assert!(std::fs::read(&gif).unwrap().starts_with(b"GIF89a"));
}

/// NoPreds (plain TEB on the lidar frame's points) in a crowd of about ten people, there
/// and back across the room: it finishes in time without reversing much.
#[test]
fn no_preds_run_in_a_small_crowd_reaches_its_goal() {
    let world = common::small_world("[[10.5, 4.0], [1.5, 4.0]]");
    let mut nav = common::sparse_config();
    nav.sim.crowd.density_per_m2 = 0.1;
    for seed in [1, 2] {
        let (out, _) = run_one(&world, &nav, "NoPreds".parse().unwrap(), seed, None, false).unwrap();
        let m = &out.metrics;
        assert!(m.reached_goal, "seed {seed}: {out:?}");
        // 18 m at up to 1.1 m/s (16 s) plus two U-turns, among ten people in 96 m²:
        // 50–52 s (the timeout is 60 s).
        assert!(m.time_to_finish_s < 57.0, "seed {seed}: T_f {}", m.time_to_finish_s);
        assert!(m.backwards_pct < 10.0, "seed {seed}: %B {}", m.backwards_pct);
        assert!(m.collision_pct < 3.0, "seed {seed}: %C {}", m.collision_pct);
    }
}

#[test]
fn experiment_is_deterministic_and_resumable() {
    let cfg = |threads| ExperimentConfig {
        world: "small".into(),
        world_toml: Some(common::small_world_toml("[[7.5, 3.0]]")),
        methods: vec![Method::plain(foresee_nav::Source::NoPreds)],
        runs: 2,
        density_per_m2: 0.035,
        seed0: 11,
        threads,
        record_traces: true,
        ..ExperimentConfig::default()
    };
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let one = run_experiment(&cfg(1), Some(a.path()), &|_| {}).unwrap();
    let two = run_experiment(&cfg(2), Some(b.path()), &|_| {}).unwrap();
    assert_eq!(one.runs.len(), 2);
    for (x, y) in one.runs.iter().zip(&two.runs) {
        assert!(x.same_result(y), "{x:?}\n{y:?}");
        assert!(x.metrics.reached_goal, "{x:?}");
    }
    // A second call on the same directory loads every run and returns the same results.
    let loaded = AtomicUsize::new(0);
    let again = run_experiment(&cfg(1), Some(a.path()), &|p| {
        if p.loaded {
            loaded.fetch_add(1, Ordering::Relaxed);
        }
    })
    .unwrap();
    assert_eq!(loaded.load(Ordering::Relaxed), 2);
    assert_eq!(again.runs, one.runs);
    assert_eq!(foresee_nav::experiment::load_results(a.path()).unwrap().runs, one.runs);
    // Reports and plots.
    let md = foresee_nav::report::markdown_table(&one);
    assert!(md.contains("| NoPreds | 2 | 2 |"), "{md}");
    assert_eq!(foresee_nav::report::runs_csv(&one).lines().count(), 3);
    let pngs = foresee_nav::plot::write_box_plots(&one, a.path()).unwrap();
    assert!(pngs.iter().all(|p| p.exists()));
    let gif = a.path().join("replay.gif");
    let opts = ReplayOptions { stride: 10, max_px: 160, ..Default::default() };
    foresee_nav::experiment::render_stored_trace(a.path(), one.runs[1].method, 1, &gif, &opts).unwrap();
    assert!(gif.exists());
}
