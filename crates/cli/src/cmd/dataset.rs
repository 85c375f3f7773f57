//! `foresee dataset …`: inspect a dataset root.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use foresee_io::Dataset;
use foresee_io::stats::{BadFile, FileCheck, SessionStats, check_files, dataset_stats, session_ply_files, text_table};
use std::path::PathBuf;

/// Inspect a dataset root in the UTIn3D layout.
#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Per-session table: date, train/val, duration, frames, millions of points, DynF, DynP
    /// (the columns of the paper's Tables II–III), with totals.
    Stats(StatsArgs),
    /// Parse every PLY file of every session fully (frames, poses, ground truth,
    /// annotations, SOGM points) and list each file that fails, with the reason.
    Check(CheckArgs),
    /// Export a session's trajectory (`loc_pose.ply`, or `gt_pose.ply` with `--gt`) in the
    /// TUM format (`stamp tx ty tz qx qy qz qw`) for standard trajectory tools (evo, …).
    Tum(TumArgs),
}

/// Arguments of `dataset tum`.
#[derive(Debug, Args)]
pub struct TumArgs {
    /// Dataset root.
    pub root: PathBuf,
    /// Session name.
    pub session: String,
    /// Export the simulator's true poses (`gt_pose.ply`) instead of `loc_pose.ply`.
    #[arg(long)]
    pub gt: bool,
    /// Output file (default: next to the pose file, `.tum.txt`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Arguments of `dataset check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Dataset root (the folder that contains `runs/`).
    pub root: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Arguments of `dataset stats`.
#[derive(Debug, Args)]
pub struct StatsArgs {
    /// Dataset root (the folder that contains `runs/`).
    pub root: PathBuf,
    /// Print JSON (sessions and total) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs a dataset command.
pub fn run(cmd: DatasetCommand) -> Result<()> {
    match cmd {
        DatasetCommand::Stats(args) => stats(args),
        DatasetCommand::Check(args) => check(args),
        DatasetCommand::Tum(args) => tum(args),
    }
}

/// Prints each bad file on stderr; the error to return when there is any.
fn report_bad(bad: &[BadFile], checked: usize, what: &str) -> Result<()> {
    for b in bad {
        eprintln!("bad file: {b}");
    }
    if bad.is_empty() { Ok(()) } else { bail!("{} of {checked} PLY files {what}", bad.len()) }
}

fn check(args: CheckArgs) -> Result<()> {
    let dataset = Dataset::open(&args.root)?;
    let files = session_ply_files(&dataset)?;
    let bar = crate::progress::bar(args.quiet, files.len() as u64, "checking", "files");
    let bad = check_files(&files, FileCheck::Full, &mut |done| bar.set_position(done as u64));
    bar.finish_and_clear();
    report_bad(&bad, files.len(), &format!("of {} do not parse", args.root.display()))?;
    println!("{}: {} PLY files of {} sessions parse", args.root.display(), files.len(), dataset.sessions()?.len());
    Ok(())
}

fn tum(args: TumArgs) -> Result<()> {
    let dataset = Dataset::open(&args.root)?;
    let session = dataset.session(&args.session)?;
    let src = if args.gt { session.gt_pose_path() } else { session.loc_pose_path() };
    let first = session.frames()?.first().map(|f| f.stamp);
    let traj = foresee_io::poses::read_poses(&src, first)?;
    let out = args.out.unwrap_or_else(|| src.with_extension("tum.txt"));
    foresee_io::tum::write_tum(&out, &traj)?;
    println!("{} poses → {}", traj.len(), out.display());
    Ok(())
}

fn stats(args: StatsArgs) -> Result<()> {
    let dataset = Dataset::open(&args.root)?;
    let files = session_ply_files(&dataset)?;
    let bad = check_files(&files, FileCheck::Size, &mut |_| {});
    report_bad(
        &bad,
        files.len(),
        &format!(
            "of {} are damaged (`foresee dataset check {}` parses every file)",
            args.root.display(),
            args.root.display()
        ),
    )?;
    let sessions = dataset_stats(&dataset).with_context(|| format!("reading {}", args.root.display()))?;
    let total = SessionStats::total(&sessions);
    if args.json {
        let out = serde_json::json!({ "root": args.root, "sessions": sessions, "total": total });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        print!("{}", text_table(&sessions, &total));
    }
    Ok(())
}
