//! `foresee net info`, `foresee train`, `foresee predict`, `foresee eval sogm`: the SOGM network.

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use std::path::PathBuf;

/// Inspect the network.
#[derive(Debug, Subcommand)]
pub enum NetCommand {
    /// Print the layer table and the trainable parameter count of a preset.
    Info(InfoArgs),
}

/// Arguments of `net info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Preset: paper, cpu, tiny.
    #[arg(long, default_value = "cpu")]
    pub preset: String,
}

/// Arguments of `train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Dataset root(s).
    pub roots: Vec<PathBuf>,
}

/// Arguments of `predict`.
#[derive(Debug, Args)]
pub struct PredictArgs {
    /// Dataset root.
    pub root: PathBuf,
}

/// Evaluate predictions.
#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// Average precision of predicted SOGMs on held-out sessions, with baselines.
    Sogm(EvalSogmArgs),
}

/// Arguments of `eval sogm`.
#[derive(Debug, Args)]
pub struct EvalSogmArgs {
    /// Dataset root.
    pub root: PathBuf,
}

/// Runs a net command.
pub fn net(_c: NetCommand) -> Result<()> {
    bail!("foresee net: not built yet")
}

/// Runs `train`.
pub fn train(_a: TrainArgs) -> Result<()> {
    bail!("foresee train: not built yet")
}

/// Runs `predict`.
pub fn predict(_a: PredictArgs) -> Result<()> {
    bail!("foresee predict: not built yet")
}

/// Runs an eval command.
pub fn eval(_c: EvalCommand) -> Result<()> {
    bail!("foresee eval: not built yet")
}
