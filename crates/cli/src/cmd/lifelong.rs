//! `foresee experiment lifelong`: the paper's lifelong-learning study (Table IV) in our
//! simulator. The `cpu` network is trained, with the same budget and seed each time, on
//! growing sets of annotated sessions of one world (A1, A12, A123, A1234: the Atrium), then
//! with a second world added (A+H: the Hall), then with a third source mixed in at 20, 50 and
//! 80 % of the sampled frames (S: the Atrium with a denser, faster crowd, playing the role of
//! the paper's simulated data). Each network is evaluated on the held-out session of each
//! world; the table has the layout of the paper's Table IV.
//!
//! Every source is a dataset root of its own under `--out` (recorded, mapped and annotated
//! like the demo's data), every row a training folder under `runs/`; finished parts are
//! skipped, so the experiment resumes after an interruption.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use foresee_pipeline::lifelong::{LifelongOptions, Recipe, run_lifelong};

/// `experiment` subcommands.
#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// Lifelong learning (paper Table IV): more and more diverse data → better predictions.
    Lifelong(LifelongArgs),
    /// The whole pipeline on generated buildings (offices, L and T plans): ATE, label IoU and
    /// a navigation comparison per world, their spread, and the worlds that miss a goal.
    Generalize(GeneralizeArgs),
}

/// Arguments of `experiment lifelong`.
#[derive(Debug, Args)]
pub struct LifelongArgs {
    /// Output folder: one dataset root per source, one training folder per row, the table.
    #[arg(long, default_value = "out/lifelong")]
    pub out: PathBuf,
    /// Tiny sessions and a few training steps (minutes; for a smoke test, not for results).
    #[arg(long)]
    pub quick: bool,
    /// Training epochs of every row (default 12; --quick 1).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Steps per epoch (default 50; --quick 2).
    #[arg(long)]
    pub steps_per_epoch: Option<usize>,
    /// Evaluate every n-th usable frame of the validation sessions (default 10; --quick 20).
    #[arg(long)]
    pub eval_every: Option<usize>,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Print the table as JSON on stdout (the Markdown table is written either way).
    #[arg(long)]
    pub json: bool,
    /// Only these rows, comma-separated (e.g. `A1,A1234,A+H`; `A+H+S20` for a mixed row;
    /// case and spaces ignored). Only the sources they need are prepared. Default: all.
    #[arg(long, value_delimiter = ',')]
    pub rows: Vec<String>,
    /// Start every row that has no training of its own in this budget from its folder of a
    /// shorter budget `EPOCHSxSTEPS` with the same steps per epoch (e.g. `25x150`), and train
    /// it on. The learning rate falls per epoch, so this gives the longer budget's network.
    #[arg(long, value_name = "EPOCHSxSTEPS")]
    pub continue_from: Option<String>,
    /// Train this many rows at the same time. Each row's network is the same as when trained
    /// alone; on 2 cores two side by side gave 1.6–2.0× the throughput of one (more memory).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=16))]
    pub jobs: u64,
    /// Train on only the first N usable frames of each training session (N / 10 seconds of
    /// it): the data-limited regime, where a small training set is seen many times within the
    /// budget. Its rows and tables are kept apart (`runs/EPOCHSxSTEPS_fN`, `table_…_fN`).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub session_frames: Option<u64>,
    /// Training seed S: the sampler's, the augmentation's and the loss's seed S, the network's
    /// initialisation seed 41 + S. The default, 1, is every earlier row; another seed trains
    /// the same rows again, for their spread, into folders of its own (`…_sS`). Several
    /// seeds, comma-separated (`1,2,3`), train every row once per seed, one seed after the
    /// other, and add a table of each cell's mean ± standard deviation over the seeds
    /// (`table_…_seeds1-2-3`).
    #[arg(
        long,
        value_name = "S[,S…]",
        value_delimiter = ',',
        default_value = "1",
        value_parser = clap::value_parser!(u64).range(1..=1_000_000)
    )]
    pub seed: Vec<u64>,
    /// Training recipe: `reference` (the paper's SGD schedule; every earlier row) or `steady`
    /// (the same, plus a linear learning-rate warm-up over the first 300 steps and, as the
    /// model, the moving average of the weights with decay 0.995). Rows of `steady` are kept
    /// apart (`runs/…_steady…`, `table_…_steady…`).
    #[arg(long, value_enum, default_value_t = RecipeArg::Reference)]
    pub recipe: RecipeArg,
}

/// Arguments of `experiment generalize`.
#[derive(Debug, Args)]
pub struct GeneralizeArgs {
    /// Output folder: one folder per world, the tables.
    #[arg(long, default_value = "out/generalize")]
    pub out: PathBuf,
    /// Number of worlds (seeds SEED, SEED + 1, …).
    #[arg(long, default_value_t = 10, value_parser = super::at_least_one::<usize>)]
    pub worlds: usize,
    /// Seed of the first world. The documented table uses 100; keep other seeds (900 and up)
    /// for development.
    #[arg(long, default_value_t = 100)]
    pub seed: u64,
    /// Short sessions and one navigation run per method (a smoke test, not results).
    #[arg(long)]
    pub quick: bool,
    /// Navigation runs per method (default 2; --quick 1).
    #[arg(long, value_parser = super::at_least_one::<usize>)]
    pub runs: Option<usize>,
    /// Crowd density of the crowd session and the navigation runs, people per m².
    #[arg(long, default_value_t = 0.10, value_parser = super::crowd_density)]
    pub density: f64,
    /// Record the sessions with a real lidar's imperfections (range noise growing with range,
    /// dropouts, beam divergence, mixed pixels, intensity noise); default output
    /// out/generalize-imperfect.
    #[arg(long)]
    pub imperfect: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// The training recipe (`--recipe`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RecipeArg {
    /// The reference optimiser and schedule.
    Reference,
    /// Warm-up and the weights' moving average.
    Steady,
}

/// Runs the experiment.
pub fn run(c: ExperimentCommand) -> Result<()> {
    let a = match c {
        ExperimentCommand::Lifelong(a) => a,
        ExperimentCommand::Generalize(g) => return generalize(g),
    };
    let opts = LifelongOptions {
        out: a.out,
        quick: a.quick,
        epochs: a.epochs,
        steps_per_epoch: a.steps_per_epoch,
        eval_every: a.eval_every,
        rows: a.rows,
        continue_from: a.continue_from,
        jobs: usize::try_from(a.jobs).unwrap_or(1),
        session_frames: a.session_frames,
        seeds: a.seed,
        recipe: match a.recipe {
            RecipeArg::Reference => Recipe::Reference,
            RecipeArg::Steady => Recipe::Steady,
        },
    };
    let table = run_lifelong(&opts, &crate::progress::Bars::new(a.quiet))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&table.json)?);
    } else {
        print!("{}", table.markdown);
    }
    println!("table: {}", table.path.display());
    Ok(())
}

/// Runs `experiment generalize`.
fn generalize(g: GeneralizeArgs) -> Result<()> {
    use foresee_pipeline::generalize::{GeneralizeOptions, run_generalize};
    let out = if g.imperfect && g.out == std::path::Path::new("out/generalize") {
        PathBuf::from("out/generalize-imperfect")
    } else {
        g.out
    };
    let opts = GeneralizeOptions {
        out,
        worlds: g.worlds,
        seed: g.seed,
        quick: g.quick,
        runs: g.runs,
        density_per_m2: g.density,
        imperfect: g.imperfect,
    };
    let report = run_generalize(&opts, &crate::progress::Bars::new(g.quiet))?;
    print!("{}", report.markdown);
    println!("table: {}", report.path.display());
    Ok(())
}
