//! `foresee sim …`: record and look at simulated sessions.

use crate::progress;
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use foresee_io::Dataset;
use foresee_record::render::{RenderOptions, SessionView};
use foresee_record::{RecordOptions, SessionKind, record_session};
use foresee_sim::{World, builtin_world};
use std::path::PathBuf;

/// Record and look at simulated sessions.
#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// Drive the robot through a simulated building among people and record a session in
    /// the UTIn3D layout, with ground truth (per-point categories, true poses, actors).
    Record(RecordArgs),
    /// Draw a session from above (walls, furniture, people and their tracks, robot, lidar
    /// points) to PNG, or to an animated GIF over a time span.
    Render(RenderArgs),
}

/// What the session is for.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum KindArg {
    /// No people: for building the map.
    Mapping,
    /// Few people, furniture drawn anew: for refining the map.
    Refine,
    /// A crowd at --density.
    Crowd,
}

/// Arguments of `sim record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Built-in world (`atrium`, `hall`), a generated plan (`random:<seed>`, or
    /// `random:<kind>:<seed>` with kind `hall`, `offices`, `l` or `t`), or a world TOML file.
    #[arg(long, default_value = "atrium")]
    pub world: String,
    /// Seed of the crowd, odometry and lidar noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seed of the furniture draw (default: the seed).
    #[arg(long)]
    pub furniture_seed: Option<u64>,
    /// Duration of the recording, s.
    #[arg(long, default_value_t = 180.0, allow_negative_numbers = true)]
    pub duration: f64,
    /// People per m² (Flow1/2/3 = 0.08/0.14/0.20; default by kind: 0, 0.02, 0.14).
    #[arg(long, allow_negative_numbers = true)]
    pub density: Option<f64>,
    /// Session kind.
    #[arg(long, value_enum, default_value = "crowd")]
    pub kind: KindArg,
    /// Session name (default: a date derived from the seed, `YYYY-MM-DD_HH-MM-SS`).
    #[arg(long)]
    pub name: Option<String>,
    /// Lidar preset: sim32 (the paper's simulator), hdl32e, vlp32c (default: the
    /// configuration's `[lidar]` section, sim32 unless overridden).
    #[arg(long)]
    pub lidar: Option<String>,
    /// A real lidar's imperfections on top of the preset: range noise growing with range,
    /// dropouts (more at grazing incidence), beam divergence, mixed pixels at edges,
    /// intensity noise (`[lidar.imperfections]` of a --config sets them one by one).
    #[arg(long)]
    pub imperfect: bool,
    /// A TOML configuration overriding the defaults (sections `[sim]`, `[lidar]`; see
    /// `foresee config show`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Dataset root to write into (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Arguments of `sim render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Dataset root.
    pub root: PathBuf,
    /// Session name.
    pub session: String,
    /// Time of the picture, s from the first frame (PNG).
    #[arg(long, default_value_t = 0.0)]
    pub at: f64,
    /// Write an animated GIF from --at to --until instead of one PNG.
    #[arg(long)]
    pub until: Option<f64>,
    /// GIF frame step, lidar frames (1 = every frame).
    #[arg(long, default_value_t = 2, value_parser = super::at_least_one::<usize>)]
    pub every: usize,
    /// Longer side of the picture, pixels.
    #[arg(long, default_value_t = 800, value_parser = super::at_least_one::<u32>)]
    pub size: u32,
    /// Output file (default: <root>/renders/<session>_<t>.png or .gif).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs a sim command.
pub fn run(cmd: SimCommand) -> Result<()> {
    match cmd {
        SimCommand::Record(a) => record(a),
        SimCommand::Render(a) => render(a),
    }
}

/// A built-in world by name, or a world file.
pub fn load_world(spec: &str) -> Result<(String, World)> {
    if foresee_sim::world::BUILTIN_WORLDS.contains(&spec) {
        return Ok((spec.to_string(), builtin_world(spec)?));
    }
    if let Some(generated) = foresee_sim::world::generated_world(spec) {
        return Ok(generated?);
    }
    let path = PathBuf::from(spec);
    if !path.exists() {
        bail!("no built-in world '{spec}' (known: {}) and no such file", foresee_sim::world::BUILTIN_WORLDS.join(", "));
    }
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let name = path.file_stem().map_or_else(|| spec.to_string(), |s| s.to_string_lossy().into_owned());
    Ok((name, World::from_toml(&text, &path.display().to_string())?))
}

fn lidar_preset(name: &str) -> Result<foresee_lidar::LidarConfig> {
    Ok(match name {
        "sim32" => foresee_lidar::LidarConfig::sim32(),
        "hdl32e" => foresee_lidar::LidarConfig::hdl32e(),
        "vlp32c" => foresee_lidar::LidarConfig::vlp32c(),
        _ => bail!("unknown lidar preset '{name}' (known: sim32, hdl32e, vlp32c)"),
    })
}

fn record(a: RecordArgs) -> Result<()> {
    let (world_name, world) = load_world(&a.world)?;
    let kind = match a.kind {
        KindArg::Mapping => SessionKind::Mapping,
        KindArg::Refine => SessionKind::Refinement,
        KindArg::Crowd => SessionKind::Crowd,
    };
    let config = crate::config::Config::resolve(a.config.as_deref())?;
    let mut opts = RecordOptions::new(&world_name, world, kind, a.seed, a.duration);
    opts.furniture_seed = a.furniture_seed.unwrap_or(a.seed);
    opts.density_per_m2 = a.density;
    opts.name = a.name;
    opts.sim = config.sim;
    opts.lidar = match &a.lidar {
        Some(name) => lidar_preset(name)?,
        None => config.lidar,
    };
    if a.imperfect {
        opts.lidar.imperfections = foresee_lidar::Imperfections::realistic();
    }
    match opts.validate() {
        Err(e @ foresee_record::RecordError::TooLong { .. }) => bail!("--duration: {e}"),
        r => r?,
    }
    let new_root = super::NewFolder::note(&a.out);
    let _lock = super::lock_writer(&a.out)?;
    let dataset = Dataset::create(&a.out)?;
    let bar = progress::bar(a.quiet || a.json, 0, &format!("recording {}", opts.session_name()), "frames");
    let start = std::time::Instant::now();
    let summary = record_session(&dataset, &opts, &mut |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    new_root.keep();
    let wall = start.elapsed().as_secs_f64();
    if a.json {
        let mut v = serde_json::to_value(&summary)?;
        v["wall_s"] = serde_json::json!(wall);
        v["real_time_factor"] = serde_json::json!(summary.frames as f64 * opts.lidar.period_s() / wall.max(1e-9));
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else if summary.recorded {
        let sim_s = summary.frames as f64 * opts.lidar.period_s();
        println!(
            "recorded {} in {}: {} frames, {:.2} M points, {} people, {:.1}× real time",
            summary.session,
            a.out.display(),
            summary.frames,
            summary.points as f64 / 1e6,
            summary.actors,
            sim_s / wall.max(1e-9)
        );
    } else {
        println!("{} already recorded in {} ({} frames); skipped", summary.session, a.out.display(), summary.frames);
    }
    Ok(())
}

fn render(a: RenderArgs) -> Result<()> {
    let dataset = Dataset::open(&a.root)?;
    let session = dataset.session(&a.session)?;
    let view = SessionView::load(&session, RenderOptions { max_px: a.size, ..RenderOptions::default() })?;
    let mut reader = foresee_io::ply::PlyReader::new();
    let default_out = |ext: &str| a.root.join("renders").join(format!("{}_{:.1}s.{ext}", a.session, a.at));
    match a.until {
        None => {
            let idx = view.span(a.at, a.at + 0.0999, 1)?[0];
            let canvas = view.draw(idx, &mut reader)?;
            let out = a.out.unwrap_or_else(|| default_out("png"));
            foresee_viz::save_png(&out, &canvas)?;
            println!("{}", out.display());
        }
        Some(until) => {
            let idx = view.span(a.at, until, a.every)?;
            let bar = progress::bar(a.quiet, idx.len() as u64, "drawing", "frames");
            let mut frames = Vec::with_capacity(idx.len());
            for i in idx {
                frames.push(view.draw(i, &mut reader)?);
                bar.inc(1);
            }
            bar.finish_and_clear();
            let out = a.out.unwrap_or_else(|| default_out("gif"));
            let delay_cs = (10 * a.every.max(1)).min(u16::MAX as usize) as u16;
            foresee_viz::save_gif(&out, &frames, delay_cs)?;
            println!("{}", out.display());
        }
    }
    Ok(())
}
