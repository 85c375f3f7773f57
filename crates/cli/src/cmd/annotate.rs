//! `foresee map build` and `foresee annotate`: the self-supervised labelling pipeline.

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use std::path::PathBuf;

/// Build the map of a building from its mapping and refinement sessions.
#[derive(Debug, Subcommand)]
pub enum MapCommand {
    /// PointMap SLAM with loop closure on the mapping session, PointRay cleaning, refinement
    /// sessions, ground extraction: writes `slam_offline/<map>/map_update_XXXX.ply`.
    Build(MapBuildArgs),
}

/// Arguments of `map build`.
#[derive(Debug, Args)]
pub struct MapBuildArgs {
    /// Dataset root.
    pub root: PathBuf,
}

/// Arguments of `annotate`.
#[derive(Debug, Args)]
pub struct AnnotateArgs {
    /// Dataset root.
    pub root: PathBuf,
}

/// Runs a map command.
pub fn map(_c: MapCommand) -> Result<()> {
    bail!("foresee map build: not built yet")
}

/// Runs `annotate`.
pub fn annotate(_a: AnnotateArgs) -> Result<()> {
    bail!("foresee annotate: not built yet")
}
