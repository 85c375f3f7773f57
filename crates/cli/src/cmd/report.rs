//! `foresee report DIR`: rebuilds the demo's report ([`foresee_pipeline::report`]).

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The demo folder (the `--out` of `foresee demo`).
    pub dir: PathBuf,
}

/// Runs `foresee report DIR`.
pub fn run(a: ReportArgs) -> Result<()> {
    let p = foresee_pipeline::report::report(&a.dir)?;
    println!(
        "report: {} sections with results, {} not run\n  {}\n  {}",
        p.sections_run,
        p.sections_missing,
        p.markdown.display(),
        p.html.display()
    );
    Ok(())
}
