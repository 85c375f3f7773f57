//! `foresee net bench` ([`foresee_pipeline::net_bench`]).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use foresee_pipeline::net_bench::{NetBench, net_bench};

/// Arguments of `net bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Preset: paper, cpu, tiny.
    #[arg(long, default_value = "cpu")]
    pub preset: String,
    /// Dataset root with a recorded session (default: a synthetic scene of 3 × 50k points).
    #[arg(long)]
    pub root: Option<PathBuf>,
    /// Session (default: the first).
    #[arg(long)]
    pub session: Option<String>,
    /// Timed repetitions (median reported).
    #[arg(long, default_value_t = 5)]
    pub reps: usize,
    /// Also time training steps (forward + backward + SGD) on one frame.
    #[arg(long)]
    pub train: bool,
    /// Also print where the online latency goes, stage by stage (medians).
    #[arg(long)]
    pub profile: bool,
}

/// Runs the benchmark.
pub fn run(a: BenchArgs) -> Result<()> {
    let r = net_bench(&NetBench {
        preset: a.preset,
        root: a.root,
        session: a.session,
        reps: a.reps,
        train: a.train,
        profile: a.profile,
    })?;
    println!(
        "preset {}: {} raw points in 3 frames → {} points at {} m; online latency (median of {}): {:.1} ms \
         with the host engine (crop + subsample {:.1} ms; pyramid + network + sigmoid {:.1} ms), {:.1} ms with burn's \
         forward (×{:.2}); {} rayon threads",
        r.preset,
        r.raw_points,
        r.points,
        r.subsampling_m,
        r.reps,
        r.host_ms,
        r.preprocess_ms,
        r.host_ms - r.preprocess_ms,
        r.burn_ms,
        r.burn_ms / r.host_ms,
        r.threads
    );
    for (engine, stages) in &r.profiles {
        println!("where {engine} spends its time (median ms of {} runs, {} points):", r.reps, r.points);
        for (name, ms) in stages {
            println!("  {name:<28} {ms:8.1}");
        }
    }
    if let Some(s) = r.train_step_s {
        println!(
            "preset {}: training step on one {}-point frame (pyramid + fwd + bwd + SGD): {s:.2} s (median)",
            r.preset, r.points
        );
    }
    Ok(())
}
