//! `foresee slam …` and `foresee register …`: PointMap on sessions and cloud pairs.

use anyhow::{Result, bail};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `slam`.
#[derive(Debug, Args)]
pub struct SlamArgs {
    /// Dataset root.
    pub root: PathBuf,
    /// Session name.
    pub session: String,
}

/// Arguments of `register`.
#[derive(Debug, Args)]
pub struct RegisterArgs {
    /// The cloud to move.
    pub source: PathBuf,
    /// The cloud to align it to.
    pub target: PathBuf,
}

/// Runs `slam`.
pub fn slam(_a: SlamArgs) -> Result<()> {
    bail!("foresee slam: not built yet")
}

/// Runs `register`.
pub fn register(_a: RegisterArgs) -> Result<()> {
    bail!("foresee register: not built yet")
}
