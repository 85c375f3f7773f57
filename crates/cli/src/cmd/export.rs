//! `foresee export ply` ([`foresee_pipeline::export_ply`]) and `foresee export mcap`
//! ([`super::export_mcap`]).

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use foresee_pipeline::export_ply::{PlyExport, export_ply};

/// `export` subcommands.
#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// A session as one coloured PLY point cloud (labels, trajectory, optional SOGM).
    Ply(PlyArgs),
    /// A session as one MCAP file for Foxglove and Rerun (labelled points, poses, people,
    /// the network's SOGM), with time scrubbing.
    Mcap(super::export_mcap::McapArgs),
}

/// Arguments of `export ply`.
#[derive(Debug, Args)]
pub struct PlyArgs {
    /// Dataset root.
    pub root: PathBuf,
    /// Session name.
    pub session: String,
    /// Output file (default ROOT/export/SESSION.ply).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Export every n-th frame's points.
    #[arg(long, default_value_t = 10, value_parser = super::at_least_one::<usize>)]
    pub every: usize,
    /// Start of the span, s from the first frame (default: the first frame).
    #[arg(long)]
    pub from: Option<f64>,
    /// End of the span, s from the first frame (default: the last frame).
    #[arg(long)]
    pub to: Option<f64>,
    /// A trained network: adds its SOGM at the last exported frame as space-time points.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Dynamic probability from which a SOGM cell is drawn.
    #[arg(long, default_value_t = 0.3)]
    pub sogm_threshold: f32,
    /// Height of the SOGM points per second of future, m.
    #[arg(long, default_value_t = 0.5)]
    pub sogm_z_per_s: f64,
}

/// Runs an `export` subcommand.
pub fn run(c: ExportCommand) -> Result<()> {
    let a = match c {
        ExportCommand::Ply(a) => a,
        ExportCommand::Mcap(a) => return super::export_mcap::run(a),
    };
    let e = export_ply(&PlyExport {
        root: a.root,
        session: a.session,
        out: a.out,
        every: a.every,
        from: a.from,
        to: a.to,
        checkpoint: a.checkpoint,
        sogm_threshold: a.sogm_threshold,
        sogm_z_per_s: a.sogm_z_per_s,
    })?;
    println!(
        "{}: {} points of {} frames ({}), trajectory of {} poses{}",
        e.out.display(),
        e.points,
        e.frames,
        if e.labelled { "coloured by label" } else { "coloured by height" },
        e.poses,
        e.sogm_cells.map_or(String::new(), |n| format!(", {n} SOGM cells"))
    );
    Ok(())
}
