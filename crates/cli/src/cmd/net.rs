//! `foresee net info|bench|ideal-labels`, `foresee train`, `foresee predict`, `foresee eval
//! sogm`: the SOGM network.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use burn::module::Module;
use burn::prelude::Device;
use clap::{Args, Subcommand};
use foresee_io::Dataset;
use foresee_net::data::{DataConfig, SessionData};
use foresee_net::evaluation::Calibration;
use foresee_net::evaluation::{eval_frames, evaluate};
use foresee_net::inference::{PredictOptions, data_config_of, predict_session};
use foresee_net::read_meta;
use foresee_net::training::TrainConfig;
use foresee_net::training::{TrainEvent, TrainOptions, TrainOutcome, files};
use foresee_net::{NetConfig, SogmNet, load_checkpoint};

mod bench;

/// Inspect the network.
#[derive(Debug, Subcommand)]
pub enum NetCommand {
    /// Print the layer table and the trainable parameter count of a preset.
    Info(InfoArgs),
    /// Measure the online latency (three aligned frames → SOGM, pre-processing included) and
    /// the training step time of a preset.
    Bench(bench::BenchArgs),
    /// Write ideal annotations (labels, SOGM points, trajectory) of simulated sessions from the
    /// simulator's ground truth, in the annotation pipeline's layout.
    IdealLabels(IdealArgs),
}

/// Arguments of `net info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Preset: paper, cpu, tiny.
    #[arg(long, default_value = "cpu")]
    pub preset: String,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `net ideal-labels`.
#[derive(Debug, Args)]
pub struct IdealArgs {
    /// Dataset root.
    pub root: PathBuf,
    /// Sessions (default: all).
    #[arg(long, value_delimiter = ',')]
    pub sessions: Vec<String>,
}

/// Arguments of `train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Dataset root(s).
    #[arg(required = true)]
    pub roots: Vec<PathBuf>,
    /// Share of each root in the sampled frames, comma separated (default: equal).
    #[arg(long, value_delimiter = ',')]
    pub shares: Vec<f64>,
    /// Network preset: paper, cpu, tiny (default cpu; a --config file may override the rest).
    #[arg(long)]
    pub preset: Option<String>,
    /// A TOML training config (partial: see `--print-config` for every field).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder: checkpoints, resolved config, logs, curves.
    #[arg(long)]
    pub out: PathBuf,
    /// Epochs (overrides the config; with --resume, may extend the run).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Steps per epoch (overrides the config).
    #[arg(long)]
    pub steps_per_epoch: Option<usize>,
    /// Point budget per batch (overrides the config).
    #[arg(long)]
    pub batch_points: Option<usize>,
    /// Seed (overrides the config).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Continue the run in --out exactly (weights, optimiser, epoch, sampler).
    #[arg(long)]
    pub resume: bool,
    /// Start afresh over a checkpoint already in --out (without, a checkpoint there is
    /// refused: continue it with --resume).
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Start from the weights of this training folder (e.g. `models/cpu`): fine-tuning on
    /// your own sessions, or a longer training in a new folder with a new schedule. The
    /// optimiser and the schedule start afresh; the network config must match.
    #[arg(long, conflicts_with = "resume", value_name = "DIR")]
    pub init: Option<std::path::PathBuf>,
    /// Sessions held out for validation, comma separated.
    #[arg(long, value_delimiter = ',')]
    pub val_sessions: Vec<String>,
    /// Training sessions, comma separated (default: every annotated session of each root but
    /// the validation ones).
    #[arg(long, value_delimiter = ',')]
    pub sessions: Vec<String>,
    /// Print the resolved config and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Where to train: `cpu` (burn's flex backend) or `cuda`/`cuda:N` (a build with
    /// `--features foresee-net/cuda`; the `paper` preset is meant for a GPU).
    #[arg(long, default_value = "cpu")]
    pub device: foresee_net::ComputeDevice,
    /// How steps compute their gradients: `host` (hand-written kernels on the CPU's cores, the
    /// default on the CPU) or `burn` (burn's autodiff: the reference, and the engine on a GPU).
    #[arg(long)]
    pub engine: Option<foresee_net::training::Engine>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Arguments of `predict`.
#[derive(Debug, Args)]
pub struct PredictArgs {
    /// Dataset root.
    pub root: PathBuf,
    /// Session.
    pub session: String,
    /// Training output folder holding `model.bpk`/`model.json`.
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Expected preset (refuses a checkpoint of another one).
    #[arg(long)]
    pub preset: Option<String>,
    /// Only this frame stamp (e.g. 1735694401.200000).
    #[arg(long)]
    pub frame: Option<String>,
    /// Only frames from this time, seconds after the session's first frame.
    #[arg(long, conflicts_with = "frame")]
    pub from: Option<f64>,
    /// Only frames up to this time, seconds after the session's first frame.
    #[arg(long, conflicts_with = "frame")]
    pub to: Option<f64>,
    /// Output folder (default: <root>/predictions/<session>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Pixels per grid cell in the pictures.
    #[arg(long, default_value_t = 4, value_parser = super::at_least_one::<u32>)]
    pub px_per_cell: u32,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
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
    /// Training output folder (without: baselines only, on the cpu preset's grid).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Expected preset (refuses a checkpoint of another one; sets the grid without checkpoint).
    #[arg(long)]
    pub preset: Option<String>,
    /// Sessions, comma separated (default: every annotated session).
    #[arg(long, value_delimiter = ',')]
    pub sessions: Vec<String>,
    /// Evaluate every N-th usable frame.
    #[arg(long, default_value_t = 10, value_parser = super::at_least_one::<usize>)]
    pub every: usize,
    /// At most this many frames (0 = all).
    #[arg(long, default_value_t = 0)]
    pub max_frames: usize,
    /// Print JSON (summary and per-step curves).
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Also write `<checkpoint>/calibration.json`: for each future step, the threshold of
    /// highest F_β (F1 by default) of the network's dynamic channel on these frames, which the `DeepSOGM_cal`
    /// navigation method maps onto the SRM's risk threshold (not in the paper; see
    /// `foresee_net::calibrate`). Use validation sessions, not the ones you report on.
    #[arg(long)]
    pub calibrate: bool,
    /// The SRM risk threshold the calibration maps each step's threshold onto.
    #[arg(long, default_value_t = 0.4)]
    pub calibrate_target: f32,
    /// β of the F_β score the thresholds maximise: 1 is F1, below 1 favours precision
    /// (fewer false alarms), above 1 recall.
    #[arg(long, default_value_t = 1.0)]
    pub calibrate_beta: f64,
    /// Steps whose best F_β is below this are not used by `DeepSOGM_cal` (their dynamic risk
    /// is dropped).
    #[arg(long, default_value_t = 0.0)]
    pub calibrate_min_score: f64,
    /// Where to write the calibration (default `<checkpoint>/calibration.json`).
    #[arg(long)]
    pub calibration_out: Option<PathBuf>,
}

/// Runs a net command.
pub fn net(c: NetCommand) -> Result<()> {
    match c {
        NetCommand::Info(a) => {
            let t = foresee_net::info(&a.preset)?;
            if a.json {
                let rows: Vec<_> = t
                    .rows
                    .iter()
                    .map(|r| serde_json::json!({"name": r.name, "output": r.output, "params": r.params}))
                    .collect();
                let groups: serde_json::Map<_, _> =
                    t.groups.iter().map(|(g, n)| (g.clone(), serde_json::json!(n))).collect();
                let out = serde_json::json!({"preset": t.preset, "total": t.total, "groups": groups, "rows": rows});
                println!("{}", serde_json::to_string_pretty(&out)?);
            } else {
                print!("{t}");
            }
            Ok(())
        }
        NetCommand::Bench(a) => bench::run(a),
        NetCommand::IdealLabels(a) => {
            let ds = Dataset::open(&a.root)?;
            let names = if a.sessions.is_empty() { ds.sessions()? } else { a.sessions };
            for s in names {
                let n = foresee_net::data::ideal::write_ideal_annotations(&ds, &s)?;
                println!("{s}: {n} frames annotated from the simulator's ground truth");
            }
            Ok(())
        }
    }
}

fn resolve_config(a: &TrainArgs) -> Result<TrainConfig> {
    let stored = a.out.join(files::CONFIG);
    let mut cfg = if let Some(path) = &a.config {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let has_net = text.parse::<toml::Table>().map(|t| t.contains_key("net")).unwrap_or(false);
        if has_net && a.preset.is_some() {
            bail!("{} has a [net] section and --preset was given: choose one", path.display());
        }
        let mut c = TrainConfig::from_toml(&text, path)?;
        if !has_net {
            c.net = NetConfig::preset(a.preset.as_deref().unwrap_or("cpu"))?;
        }
        c
    } else if a.resume && a.preset.is_none() && stored.exists() {
        let text = std::fs::read_to_string(&stored)?;
        TrainConfig::from_toml(&text, &stored)?
    } else {
        TrainConfig { net: NetConfig::preset(a.preset.as_deref().unwrap_or("cpu"))?, ..TrainConfig::default() }
    };
    if a.resume && a.config.is_none() && stored.exists() {
        // keep the stored run's options, but the network the user named (a mismatch is refused
        // when the checkpoint is loaded)
        let text = std::fs::read_to_string(&stored)?;
        let old = TrainConfig::from_toml(&text, &stored)?;
        cfg = TrainConfig { net: cfg.net, ..old };
    }
    if !a.shares.is_empty() {
        cfg.sampler.shares = a.shares.clone();
    }
    if let Some(e) = a.epochs {
        cfg.epochs = e;
    }
    if let Some(s) = a.steps_per_epoch {
        cfg.steps_per_epoch = s;
    }
    if let Some(b) = a.batch_points {
        cfg.batch_points = b;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    cfg.validate()?;
    Ok(cfg)
}

/// Runs `train`.
pub fn train(a: TrainArgs) -> Result<()> {
    let cfg = resolve_config(&a)?;
    if a.print_config {
        print!("{}", cfg.to_toml());
        if cfg.sampler.session_frames.is_none() {
            // an unset option is left out of the TOML: name it, so that every field is listed
            println!("# [sampler] session_frames = N: draw only the first N usable frames of each training session");
        }
        if cfg.optim.ema_decay.is_none() {
            println!("# [optim] ema_decay = D: validate and save the moving average of the weights (0 < D < 1)");
        }
        return Ok(());
    }
    if a.resume && !a.out.join(files::STATE).exists() {
        bail!("--resume: no checkpoint in {} (no {})", a.out.display(), files::STATE);
    }
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    // A second Ctrl-C while saving falls through to the default: the handler only sets the flag.
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    let total = (cfg.epochs * cfg.steps_per_epoch) as u64;
    let bar = crate::progress::bar(a.quiet, total, "train", "steps");
    let opts = TrainOptions {
        roots: a.roots.clone(),
        val_sessions: a.val_sessions.clone(),
        sessions: a.sessions.clone(),
        out: a.out.clone(),
        resume: a.resume,
        force: a.force,
        init: a.init.clone(),
        stop: &stop,
        device: a.device,
        engine: a.engine,
    };
    if let Some(dir) = &a.init {
        crate::progress::note(&bar, a.quiet, format!("starting from the weights of {}", dir.display()));
    }
    let mut frames_done = 0usize;
    let started = std::time::Instant::now();
    let outcome = foresee_net::training::train(&cfg, &opts, &mut |e| match e {
        TrainEvent::Ready { roots, val_frames, start_step } => {
            for (r, n, d) in roots {
                crate::progress::note(&bar, a.quiet, format!("{}: {n} usable frames, {d} dynamic", r.display()));
            }
            crate::progress::note(
                &bar,
                a.quiet,
                format!("{val_frames} validation frames; starting at step {start_step}"),
            );
            bar.set_position(start_step);
        }
        TrainEvent::Step(r) => {
            frames_done += r.frames;
            let fps = frames_done as f64 / started.elapsed().as_secs_f64().max(1e-9);
            bar.set_message(format!("train e{} loss {:.4} (prop {:.4}) {fps:.2} frames/s", r.epoch, r.loss, r.prop));
            bar.inc(1);
        }
        TrainEvent::Validation(v) => crate::progress::note(
            &bar,
            a.quiet,
            format!(
                "epoch {}: validation AP Total {:.2} % (original code's AP {:.2} %), AP 1/2/3 s {:.2}/{:.2}/{:.2} %, \
             recall at p > 0.4: 1 s {:.2}, 2 s {:.2}",
                v.epoch,
                100.0 * v.ap_total,
                100.0 * v.ap_total_original,
                100.0 * v.ap_at[0],
                100.0 * v.ap_at[1],
                100.0 * v.ap_at[2],
                v.recall_p04[0],
                v.recall_p04[1],
            ),
        ),
        TrainEvent::Checkpoint(p) => {
            crate::progress::note(&bar, a.quiet, format!("checkpoint saved in {}", p.display()))
        }
    });
    bar.finish_and_clear();
    match outcome? {
        TrainOutcome::Finished => println!("training finished: {} epochs, outputs in {}", cfg.epochs, a.out.display()),
        TrainOutcome::Interrupted(s) => {
            println!("interrupted after step {s}: checkpoint saved in {} (continue with --resume)", a.out.display())
        }
    }
    Ok(())
}

/// Loads the model of a training folder, optionally checking the preset.
pub fn load_model(dir: &Path, preset: Option<&str>) -> Result<SogmNet> {
    let stem = dir.join(files::MODEL);
    let meta = read_meta(&stem).with_context(|| format!("no checkpoint in {}", dir.display()))?;
    let config = match preset {
        Some(p) => NetConfig::preset(p)?,
        None => meta.config,
    };
    let model = config.init(&Device::flex())?;
    Ok(load_checkpoint(model, &stem)?.valid())
}

/// Runs `predict`.
pub fn predict(a: PredictArgs) -> Result<()> {
    super::check_span(a.from, a.to)?;
    let model = load_model(&a.checkpoint, a.preset.as_deref())?;
    let data = data_config_of(&a.checkpoint)?;
    let ds = Dataset::open(&a.root)?;
    let sd = SessionData::open(&ds, &a.session)?;
    let frame =
        a.frame.as_deref().map(str::parse).transpose().map_err(|e: foresee_core::StampError| anyhow::anyhow!(e))?;
    let out = a.out.clone().unwrap_or_else(|| a.root.join("predictions").join(&a.session));
    let span_s = match (a.from, a.to) {
        (None, None) => None,
        (f, t) => Some([f.unwrap_or(0.0), t.unwrap_or(f64::INFINITY)]),
    };
    let opts = PredictOptions { frame, span_s, out: out.clone(), px_per_cell: a.px_per_cell, gif_delay_cs: 10 };
    let bar = crate::progress::bar(a.quiet, 0, "predict", "frames");
    let s = predict_session(&model, &sd, &data, &opts, &mut |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    println!(
        "{} frames predicted ({} with label contours) into {}{}",
        s.frames,
        s.with_labels,
        out.display(),
        s.gif.map(|g| format!("; animation {}", g.display())).unwrap_or_default()
    );
    Ok(())
}

/// Runs an eval command.
pub fn eval(c: EvalCommand) -> Result<()> {
    let EvalCommand::Sogm(a) = c;
    let (model, data, net) = match &a.checkpoint {
        Some(dir) => {
            let m = load_model(dir, a.preset.as_deref())?;
            let net = m.config.clone();
            (Some(m), data_config_of(dir)?, net)
        }
        None => (None, DataConfig::default(), NetConfig::preset(a.preset.as_deref().unwrap_or("cpu"))?),
    };
    if a.calibrate && a.checkpoint.is_none() {
        bail!("--calibrate needs --checkpoint: it calibrates the network's dynamic channel");
    }
    let ds = Dataset::open(&a.root)?;
    let names = if a.sessions.is_empty() {
        let annotated = foresee_net::data::annotated_sessions(&ds, &ds.sessions()?)?;
        if annotated.is_empty() {
            bail!("no annotated session in {} (run `foresee annotate` first)", a.root.display());
        }
        annotated
    } else {
        a.sessions.clone()
    };
    let mut sessions = Vec::new();
    for n in &names {
        let sd = SessionData::open(&ds, n)?;
        sd.require_annotations()?;
        sessions.push(sd);
    }
    let frames = eval_frames(&sessions, &data, &net, a.every, a.max_frames);
    if frames.is_empty() {
        bail!(
            "no frame of {} has {} earlier frames and {:.1} s of following frames for its label",
            names.join(", "),
            data.merged_frames - 1,
            DataConfig::horizon_s(&net)
        );
    }
    let bar = crate::progress::bar(a.quiet || a.json, frames.len() as u64, "eval", "frames");
    let report = evaluate(model.as_ref(), &sessions, &frames, &data, &net, &mut || bar.inc(1))?;
    bar.finish_and_clear();
    let calibration = match (&a.checkpoint, a.calibrate) {
        (Some(dir), true) => {
            let net_scores = report.methods.iter().find(|m| m.name == "SOGM-net").context("no network scores")?;
            let c = Calibration::from_scores(
                &report.times_s,
                net_scores,
                a.calibrate_target,
                a.calibrate_beta,
                report.frames,
                names.clone(),
            )?
            .with_min_score(a.calibrate_min_score)?;
            let path = a.calibration_out.clone().unwrap_or_else(|| dir.join(foresee_net::evaluation::CALIBRATION_FILE));
            c.save(&path)?;
            Some((c, path))
        }
        _ => None,
    };
    if a.json {
        let summary: Vec<_> = report
            .methods
            .iter()
            .map(|m| serde_json::json!({"name": m.name, "standard": report.summary(m, false), "original": report.summary(m, true)}))
            .collect();
        let mut out = serde_json::json!({"summary": summary, "report": report});
        if let Some((c, path)) = &calibration {
            out["calibration"] = serde_json::json!({"path": path, "calibration": c});
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        print!("{}", report.table());
        if let Some((c, path)) = &calibration {
            println!(
                "\nPer-step thresholds of the dynamic channel (highest F{}), written to {}:\n",
                c.beta,
                path.display()
            );
            print!("{}", c.markdown());
        }
    }
    Ok(())
}
