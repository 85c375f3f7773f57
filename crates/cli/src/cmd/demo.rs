//! `foresee demo`: the whole pipeline on the built-in Atrium, from nothing
//! ([`foresee_pipeline::demo`]). Every stage is skipped when its output exists, so a second
//! run resumes where the first stopped.

use anyhow::Result;
use clap::Args;
use foresee_pipeline::demo::{DemoOptions, run_demo};
use std::path::PathBuf;

/// Arguments of `demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder (the dataset root and the report).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Smaller numbers (a few minutes on 2 cores; used by the CI smoke test).
    #[arg(long)]
    pub quick: bool,
    /// The network of the DeepSOGM navigation stage, a training folder (default: the shipped
    /// `models/cpu` of the repository in the full demo, evaluated beside the demo's own).
    #[arg(long, conflicts_with = "train_own")]
    pub weights: Option<PathBuf>,
    /// Navigate with the network the demo trains instead of the shipped one.
    #[arg(long)]
    pub train_own: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs the demo.
pub fn run(a: DemoArgs) -> Result<()> {
    let opts = DemoOptions { out: a.out, quick: a.quick, weights: a.weights, train_own: a.train_own };
    let report = run_demo(&opts, &crate::progress::Bars::new(a.quiet))?;
    println!("report: {}", report.html.display());
    Ok(())
}
