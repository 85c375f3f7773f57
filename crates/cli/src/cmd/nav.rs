//! `foresee nav …`: navigation experiments in the simulator and encounter metrics.

use crate::progress;
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use foresee_core::{Label, SimCategory};
use foresee_io::Dataset;
use foresee_nav::experiment::{ExperimentConfig, render_stored_trace};
use foresee_nav::{EncounterConfig, Method, ReplayOptions, encounter_distances, encounter_metrics, plot, report};
use std::path::PathBuf;

/// Navigation in the simulator.
#[derive(Debug, Subcommand)]
pub enum NavCommand {
    /// The paper's simulation protocol: the same tour across the space, random furniture and
    /// Flow-Follower crowds per run seed (the same seeds for every method). Writes a
    /// Markdown/CSV/JSON table and box plots (paper Figs. 10–12); resumable.
    Experiment(ExperimentArgs),
    /// Render a stored run (recorded with `experiment --traces`) as a top-view GIF.
    Replay(ReplayArgs),
    /// Real-robot style metrics of a session (paper Table V): low/high-risk ratios and
    /// encounters with the nearest dynamic point.
    Encounters(EncountersArgs),
}

/// Arguments of `nav experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// Built-in world (`atrium`, `hall`) or a world TOML file.
    #[arg(long, default_value = "atrium")]
    pub world: String,
    /// Methods, comma-separated: NoPreds, IgnoreDyn, LinSOGM, GtSOGM, DeepSOGM; add `_p1` or
    /// `_no_t` for the ablations (p = 1, no time diffusion), or `_hN` to keep only the first
    /// N/10 s of the dynamic prediction (a diagnostic: `GtSOGM_h10`); `DeepSOGM_cal` uses the
    /// network with per-step thresholds (`--calibration`; not in the paper).
    #[arg(long, default_value = "nopreds,ignoredyn,linsogm,gtsogm")]
    pub methods: String,
    /// Runs per method.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// People per m² (Flow1/2/3 = 0.08/0.14/0.20).
    #[arg(long, default_value_t = 0.14, value_parser = super::crowd_density)]
    pub density: f64,
    /// Seed of run 0 (run i uses seed0 + i).
    #[arg(long, default_value_t = 1)]
    pub seed0: u64,
    /// Output folder (finished runs in it are reused).
    #[arg(long, default_value = "out/nav")]
    pub out: PathBuf,
    /// Store a trace per run for `nav replay`.
    #[arg(long)]
    pub traces: bool,
    /// Worker threads (0: all cores). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Print the results as JSON.
    #[arg(long)]
    pub json: bool,
    /// Training folder of the network for DeepSOGM (`foresee train --out DIR`).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// The calibration of `DeepSOGM_cal` (default `<checkpoint>/calibration.json`, written by
    /// `foresee eval sogm --checkpoint DIR --calibrate`).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// DeepSOGM predicts every this many lidar frames (1: at 10 Hz; 2: at 5 Hz).
    #[arg(long, default_value_t = 2)]
    pub deep_every: usize,
    /// A TOML file with a partial closed-loop configuration (`NavConfig`: `[sim]`, `[planner]`,
    /// `[srm]`, …; missing fields keep their defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// SOGM → SRM conversion for every method: `paper` (eqs. 3–7) or `original` (the onboard
    /// code: soft hysteresis and a low-risk term that also reacts to probabilities below τ_risk).
    /// Overrides the `[srm]` of --config.
    #[arg(long, value_enum)]
    pub srm: Option<SrmVariant>,
}

/// The SOGM → SRM conversions `--srm` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SrmVariant {
    /// The paper's eqs. 3–7.
    Paper,
    /// The onboard code: soft hysteresis and a low-risk term.
    Original,
}

/// Arguments of `nav replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The experiment folder.
    pub dir: PathBuf,
    /// Method of the run.
    #[arg(long)]
    pub method: String,
    /// Run index.
    #[arg(long, default_value_t = 0)]
    pub run: usize,
    /// Output GIF (default `<dir>/replays/<method>_run_<i>.gif`, or `.mcap` with --mcap).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the run as MCAP instead (Foxglove, Rerun): /tf (the robot), /people,
    /// /plan/trajectory and /risk/dynamic over time.
    #[arg(long)]
    pub mcap: bool,
}

/// Arguments of `nav encounters`.
#[derive(Debug, Args)]
pub struct EncountersArgs {
    /// Dataset root.
    pub root: PathBuf,
    /// Session name.
    pub session: String,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs a nav command.
pub fn run(cmd: NavCommand) -> Result<()> {
    match cmd {
        NavCommand::Experiment(a) => experiment(a),
        NavCommand::Replay(a) => replay(a),
        NavCommand::Encounters(a) => encounters(a),
    }
}

fn parse_methods(s: &str) -> Result<Vec<Method>> {
    s.split(',').map(|m| m.trim().parse::<Method>().map_err(anyhow::Error::msg)).collect()
}

fn experiment(a: ExperimentArgs) -> Result<()> {
    let methods = parse_methods(&a.methods)?;
    let deep = methods.iter().any(|m| m.source == foresee_nav::Source::DeepSogm);
    let calibrated = methods.iter().any(|m| m.ablation == foresee_nav::config::Ablation::Calibrated);
    if a.calibration.is_some() && !calibrated {
        bail!("--calibration is used by DeepSOGM_cal only: add it to --methods");
    }
    let factory = match (&a.checkpoint, deep) {
        (Some(dir), true) => {
            let calibration = calibrated
                .then(|| a.calibration.clone().unwrap_or_else(|| dir.join(foresee_net::evaluation::CALIBRATION_FILE)));
            Some(foresee_pipeline::deep::factory(dir, a.deep_every, calibration.as_deref())?)
        }
        (None, true) => {
            bail!("DeepSOGM needs a trained network: add --checkpoint DIR (a `foresee train --out` folder)")
        }
        _ => None,
    };
    let (world, world_toml) = if foresee_sim::world::BUILTIN_WORLDS.contains(&a.world.as_str()) {
        (a.world.clone(), None)
    } else {
        let path = PathBuf::from(&a.world);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("--world '{}': neither a built-in world nor a readable file", a.world))?;
        let name = path.file_stem().map_or_else(|| a.world.clone(), |s| s.to_string_lossy().into_owned());
        (name, Some(text))
    };
    let mut nav = match &a.config {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            toml::from_str::<foresee_nav::NavConfig>(&text)
                .with_context(|| format!("{}: not a navigation config", path.display()))?
        }
        None => foresee_nav::NavConfig::default(),
    };
    match a.srm {
        None => {}
        Some(SrmVariant::Paper) => nav.srm = foresee_risk::SrmConfig::paper(),
        Some(SrmVariant::Original) => nav.srm = foresee_risk::SrmConfig::original(),
    }
    nav.srm.validate().context("the [srm] configuration")?;
    if let Some(f) = &factory {
        f.check(&nav.prediction.geometry)?;
    }
    let cfg = ExperimentConfig {
        world,
        nav,
        world_toml,
        methods,
        runs: a.runs,
        density_per_m2: a.density,
        seed0: a.seed0,
        threads: a.threads,
        record_traces: a.traces,
        predictor_id: factory.as_ref().map(|f| f.id.clone()),
        calibration_id: factory.as_ref().and_then(|f| f.calibration_id.clone()),
    };
    let total = (cfg.runs * cfg.methods.len()) as u64;
    let bar = progress::bar(a.quiet || a.json, total, "navigation runs", "runs");
    let start = std::time::Instant::now();
    let _lock = super::lock_writer(&a.out)?;
    let results = foresee_nav::experiment::run_experiment_with(
        &cfg,
        Some(&a.out),
        factory.as_ref().map(|f| f.factory.as_ref()),
        &|p| bar.set_position(p.done as u64),
    )?;
    bar.finish_and_clear();
    let mut md = report::markdown_table(&results);
    // the network's method against every other one, paired by seed
    if let Some(deep) = cfg.methods.iter().find(|m| m.source == foresee_nav::config::Source::DeepSogm) {
        md.push('\n');
        md.push_str(&report::paired_markdown(&results, *deep));
    }
    let write = |name: &str, text: &str| {
        foresee_io::atomic::write_bytes_atomic(&a.out.join(name), text.as_bytes())
            .with_context(|| format!("writing {}", a.out.join(name).display()))
    };
    write("summary.md", &md)?;
    write("runs.csv", &report::runs_csv(&results))?;
    write("summary.csv", &report::summary_csv(&results))?;
    let json = report::results_json(&results)?;
    write("results.json", &json)?;
    let plots = plot::write_box_plots(&results, &a.out)?;
    if a.json {
        println!("{json}");
    } else {
        println!("{md}");
        for p in plots {
            println!("{}", p.display());
        }
        println!("{} runs in {:.0} s → {}", results.runs.len(), start.elapsed().as_secs_f64(), a.out.display());
    }
    Ok(())
}

fn replay(a: ReplayArgs) -> Result<()> {
    let method: Method = a.method.parse().map_err(anyhow::Error::msg)?;
    let ext = if a.mcap { "mcap" } else { "gif" };
    let out = a.out.unwrap_or_else(|| a.dir.join("replays").join(format!("{method}_run_{:03}.{ext}", a.run)));
    if let Some(parent) = out.parent() {
        std::fs::create_dir_all(parent)?;
    }
    if a.mcap {
        let trace = foresee_nav::experiment::load_stored_trace(&a.dir, method, a.run)?;
        let frames = trace.frames.iter().map(|f| foresee_export::ReplayFrame {
            t_s: f.t_s,
            robot: f.robot.map(f64::from),
            people: &f.actors,
            trajectory: &f.trajectory,
            risk: f.risk.as_ref().map(|r| foresee_export::RiskGrid {
                origin_xy: r.origin_xy.map(f64::from),
                cell_m: f64::from(r.cell_m),
                cells: usize::from(r.n),
                data: &r.data,
            }),
        });
        let s = foresee_export::write_replay_mcap(frames, &out)?;
        println!("{} ({} cycles, {} bytes)", out.display(), s.frames, s.bytes);
    } else {
        render_stored_trace(&a.dir, method, a.run, &out, &ReplayOptions::default())?;
        println!("{}", out.display());
    }
    Ok(())
}

fn encounters(a: EncountersArgs) -> Result<()> {
    let dataset = Dataset::open(&a.root)?;
    let session = dataset.session(&a.session)?;
    let frames = session.frames()?;
    let Some(first) = frames.first() else { bail!("{}: no frames", session.frames_dir().display()) };
    let pose_file = if session.annotation_dir().join("correct_traj.ply").exists() {
        session.annotation_dir().join("correct_traj.ply")
    } else {
        session.loc_pose_path()
    };
    let traj = foresee_io::poses::read_poses(&pose_file, Some(first.stamp))?;
    let mount = foresee_annotate::inputs::lidar_mount_height(&session)?
        .unwrap_or(foresee_annotate::inputs::DEFAULT_MOUNT_HEIGHT_M);
    let mut reader = foresee_io::ply::PlyReader::new();
    let (mut robot, mut dynamic) = (Vec::new(), Vec::new());
    let mut source = "none";
    for f in &frames {
        let Some(world_from_base) = traj.at(f.stamp) else { continue };
        let cloud = reader.read_cloud(&f.path)?;
        let annotated = session.annotated_frame_path(f.stamp);
        let gt = session.gt_frame_path(f.stamp);
        let is_dynamic: Vec<bool> = if annotated.exists() {
            source = "annotated_frames";
            foresee_io::labels::read_labels(&mut reader, &annotated)?.iter().map(|&l| l == Label::Dynamic).collect()
        } else if gt.exists() {
            source = "ground truth";
            foresee_io::labels::read_categories(&mut reader, &gt)?
                .iter()
                .map(|&c| c == SimCategory::MovingPerson)
                .collect()
        } else {
            bail!("{}: no labels for frame {} (annotate the session first)", a.session, f.stamp);
        };
        if is_dynamic.len() != cloud.len() {
            bail!("{}: {} labels for {} points", f.path.display(), is_dynamic.len(), cloud.len());
        }
        let world_from_sensor = world_from_base * foresee_annotate::inputs::base_from_sensor(mount);
        let pts: Vec<[f64; 2]> = (0..cloud.len())
            .filter(|&i| is_dynamic[i])
            .map(|i| {
                let p =
                    world_from_sensor * nalgebra::Point3::new(cloud.x[i] as f64, cloud.y[i] as f64, cloud.z[i] as f64);
                [p.x, p.y]
            })
            .collect();
        robot.push([world_from_base.translation.x, world_from_base.translation.y]);
        dynamic.push(pts);
    }
    let m = encounter_metrics(&encounter_distances(&robot, &dynamic), &EncounterConfig::default());
    if a.json {
        let mut v = serde_json::to_value(m)?;
        v["labels"] = serde_json::json!(source);
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{}: {} frames (labels: {source}); low-risk (<1.5 m) {:.1} %, high-risk (<0.6 m) {:.1} %, finish {:.1} s, {} encounters, mean min distance {:.2} m",
            a.session, m.frames, m.low_risk_pct, m.high_risk_pct, m.span_s, m.encounters, m.mean_min_distance_m
        );
    }
    Ok(())
}
