//! `foresee demo`: the whole pipeline on the built-in Atrium, from nothing. Every stage
//! is skipped when its output exists, so a second run resumes where the first stopped.
//!
//! The stages: recording the mapping, refinement and crowd sessions, the dataset table,
//! the pictures, the PointMap map of the mapping session (SLAM with loop closure) and a
//! crowd session localized on it, the annotation map and the automatic labels of the crowd
//! sessions (with their quality against the truth), training the `cpu` network on all crowd
//! sessions but the last, its SOGM evaluation on the last against Static, LinSOGM and
//! GtSOGM, and a small navigation comparison (NoPreds, DeepSOGM, GtSOGM; skipped with
//! `--quick`).
//!
//! Each stage writes its results in a folder of the output (`dataset/`, `pictures/`,
//! `slam/`, `annotation/`, `train/`, `sogm/`, `nav/`) as Markdown tables,
//! JSON and pictures, and the demo ends by building the report from them
//! (`report/index.html`, `report/report.md`: see [`crate::report`]).

use crate::progress;
use anyhow::{Context, Result, bail};
use clap::Args;
use foresee_io::Dataset;
use foresee_io::stats::{SessionStats, dataset_stats};
use foresee_record::render::{RenderOptions, SessionView};
use foresee_record::{PlannedSession, SessionKind};
use foresee_sim::builtin_world;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder (the dataset root and the report).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Smaller numbers (a few minutes on 2 cores; used by the CI smoke test).
    #[arg(long)]
    pub quick: bool,
    /// The network of the DeepSOGM navigation stage, a training folder (default: the shipped
    /// `models/cpu` of the repository in the full demo, evaluated beside the demo's own).
    #[arg(long, conflicts_with = "train_own")]
    pub weights: Option<PathBuf>,
    /// Navigate with the network the demo trains instead of the shipped one.
    #[arg(long)]
    pub train_own: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// The shipped network: `models/cpu` under the working directory, else in the repository the
/// binary was built from.
pub(crate) fn shipped_weights() -> Option<PathBuf> {
    let here = PathBuf::from("models").join("cpu");
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/cpu");
    [here, built].into_iter().find(|p| p.join(format!("{}.bpk", foresee_net::train::files::MODEL)).exists())
}

struct Plan {
    mapping_s: f64,
    refine: Vec<(u64, f64)>,
    crowds: Vec<(u64, f64)>,
    /// Training: epochs, steps per epoch, level-0 points per batch.
    train: (usize, usize, usize),
    /// SOGM evaluation: every n-th usable frame of the validation session.
    eval_every: usize,
    /// PointRay on one frame out of this many when building the map and annotating.
    ray_every: usize,
}

impl Plan {
    fn new(quick: bool) -> Plan {
        if quick {
            Plan {
                mapping_s: 20.0,
                refine: vec![(101, 10.0)],
                crowds: vec![(201, 10.0), (202, 10.0)],
                train: (1, 2, 20_000),
                eval_every: 20,
                ray_every: 1,
            }
        } else {
            Plan {
                mapping_s: 120.0,
                refine: vec![(101, 60.0), (102, 60.0)],
                crowds: vec![(201, 100.0), (202, 100.0), (203, 100.0), (204, 100.0)],
                train: DEMO_TRAIN,
                eval_every: 20,
                // every other frame: at 10 Hz consecutive frames see nearly the same space,
                // and PointRay is most of the annotation time (`foresee annotate`: every frame)
                ray_every: 2,
            }
        }
    }
}

/// The full demo's training: epochs, steps per epoch, level-0 points per batch (one frame a
/// batch, see [`train_stage`]). The network starts to find people after about 200 steps
/// (validation AP Total goes from under 0.2 % to 4–6 %, above the Static baseline), which 140
/// two-frame steps did not reach; 300 one-frame steps take about 5 min on 2 cores (400 steps
/// gave hardly more, 7.0 against 6.6 % on the validation frames, for 1.5 min more).
const DEMO_TRAIN: (usize, usize, usize) = (6, 50, 20_000);

fn slam_args(
    root: &std::path::Path,
    session: &str,
    map: Option<PathBuf>,
    out: PathBuf,
    quiet: bool,
) -> super::slam::SlamArgs {
    use clap::Parser;
    #[derive(Debug, clap::Parser)]
    struct Wrap {
        #[command(flatten)]
        args: super::slam::SlamArgs,
    }
    let mut argv: Vec<String> = vec!["slam".into(), root.display().to_string(), session.into()];
    argv.extend(["--out".into(), out.display().to_string()]);
    if let Some(m) = map {
        argv.extend(["--map".into(), m.display().to_string()]);
    }
    if quiet {
        argv.push("--quiet".into());
    }
    Wrap::parse_from(argv).args
}

fn nav_comparison(dir: &Path, checkpoint: Option<&Path>, quiet: bool) -> Result<()> {
    use foresee_nav::experiment::{ExperimentConfig, render_stored_trace, run_experiment_with, trace_path};
    let names: &[&str] = if checkpoint.is_some() { &["NoPreds", "DeepSOGM", "GtSOGM"] } else { &["NoPreds", "GtSOGM"] };
    let methods = names.iter().map(|m| m.parse()).collect::<Result<Vec<_>, _>>();
    let factory = checkpoint.map(|c| crate::deep::factory(c, 2, None)).transpose()?;
    let cfg = ExperimentConfig {
        methods: methods.map_err(anyhow::Error::msg)?,
        runs: 2,
        record_traces: true,
        predictor_id: factory.as_ref().map(|f| f.id.clone()),
        ..ExperimentConfig::default()
    };
    let bar = progress::bar(quiet, (cfg.runs * cfg.methods.len()) as u64, "  navigation runs", "runs");
    let results = run_experiment_with(&cfg, Some(dir), factory.as_ref().map(|f| f.factory.as_ref()), &|p| {
        bar.set_position(p.done as u64)
    })?;
    bar.finish_and_clear();
    let md = foresee_nav::report::markdown_table(&results);
    foresee_io::atomic::write_bytes_atomic(&dir.join("summary.md"), md.as_bytes())?;
    foresee_io::atomic::write_bytes_atomic(
        &dir.join("results.json"),
        foresee_nav::report::results_json(&results)?.as_bytes(),
    )?;
    foresee_io::atomic::write_bytes_atomic(&dir.join("runs.csv"), foresee_nav::report::runs_csv(&results).as_bytes())?;
    foresee_nav::plot::write_box_plots(&results, dir)?;
    let mut captions = serde_json::Map::new();
    captions.insert(
        "comp.png".into(),
        "Safety and efficiency per method (paper Fig. 10): T_f, collision and reach rates over the runs.".into(),
    );
    captions.insert("comp_add.png".into(), "Additional metrics per method (paper Fig. 11).".into());
    // a replay of run 0 of the last method (GtSOGM), when its trace was recorded
    if let Some(&method) = cfg.methods.last() {
        let gif = dir.join(format!("replay_{method}_run000.gif"));
        if !gif.exists() && trace_path(dir, method, 0).exists() {
            render_stored_trace(dir, method, 0, &gif, &foresee_nav::ReplayOptions::default())?;
        }
        if gif.exists() {
            captions.insert(
                gif.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                format!("Replay of run 0 with {method}: the robot, its plan and the people (5× real time).").into(),
            );
        }
    }
    write_json(&dir.join("captions.json"), &serde_json::Value::Object(captions))?;
    print!("{md}");
    Ok(())
}

pub(super) fn write_json(path: &Path, v: &serde_json::Value) -> Result<()> {
    foresee_io::atomic::write_bytes_atomic(path, serde_json::to_string_pretty(v)?.as_bytes())?;
    Ok(())
}

fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |p| format!("{p:.1} %"))
}

/// The dataset table as Markdown (paper Tables II–III columns), with a total row.
fn dataset_markdown(stats: &[SessionStats], total: &SessionStats) -> String {
    use foresee_io::stats::{LabelSource, Split};
    let mut md = String::from(
        "| Session | Date | Split | Duration | Nf | Mpts | DynF | DynP | Labels |\n|---|---|---|---:|---:|---:|---:|---:|---|\n",
    );
    for (i, s) in stats.iter().chain(std::iter::once(total)).enumerate() {
        let split = match s.split {
            Some(Split::Train) => "train",
            Some(Split::Val) => "val",
            None => "-",
        };
        let labels = match s.labels {
            LabelSource::Annotated => "annotated",
            LabelSource::GroundTruth => "ground truth",
            LabelSource::None => "-",
        };
        let d = s.duration_s.max(0.0).round() as u64;
        let name = if i == stats.len() { format!("**{}**", s.session) } else { s.session.clone() };
        md += &format!(
            "| {name} | {} | {split} | {}:{:02}:{:02} | {} | {:.2} | {} | {} | {labels} |\n",
            s.date.as_deref().unwrap_or("-"),
            d / 3600,
            (d / 60) % 60,
            d % 60,
            s.frames,
            s.points as f64 / 1e6,
            pct(s.dyn_frames_pct()),
            pct(s.dyn_points_pct()),
        );
    }
    md
}

/// Trajectory errors of a SLAM / localization output against the session's true poses.
fn slam_summary(dataset: &Dataset, session: &str, what: &str, out: &Path) -> Result<serde_json::Value> {
    use foresee_slam::eval;
    let s = dataset.session(session)?;
    let first = s.frames()?.first().map(|f| f.stamp);
    let traj_ply = out.join("traj_slam.ply");
    let est = foresee_io::poses::read_poses(&traj_ply, first)?;
    let map_ply = out.join("map_update_0001.ply");
    let map_points = foresee_io::ply::read_header(&map_ply).ok().and_then(|h| h.element("vertex").map(|e| e.count));
    let mut v = serde_json::json!({
        "stage": what, "session": session, "poses": est.len(), "map_points": map_points,
        "trajectory": traj_ply, "map": map_ply,
    });
    if s.gt_pose_path().exists() {
        let gt = foresee_io::poses::read_poses(&s.gt_pose_path(), first)?;
        let pairs = eval::associate(&est, &gt);
        let (a, b) = (eval::ate(&pairs), eval::ate_aligned(&pairs));
        v["ate_rmse_m"] = a.rmse_m.into();
        v["ate_rot_rmse_deg"] = a.rot_rmse_deg.into();
        v["ate_aligned_rmse_m"] = b.rmse_m.into();
        v["ate_aligned_rot_rmse_deg"] = b.rot_rmse_deg.into();
        v["ate_max_m"] = a.max_m.into();
    }
    Ok(v)
}

fn slam_markdown(rows: &[serde_json::Value]) -> String {
    let mut md = String::from(
        "| Stage | Session | Poses | Map points | ATE (cm) | ATE rot (°) | ATE aligned (cm) | ATE max (cm) |\n|---|---|---:|---:|---:|---:|---:|---:|\n",
    );
    let num = |v: &serde_json::Value, k: &str, scale: f64, d: usize| {
        v.get(k).and_then(serde_json::Value::as_f64).map_or_else(|| "-".into(), |x| format!("{:.d$}", x * scale))
    };
    for r in rows {
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r["stage"].as_str().unwrap_or("-"),
            r["session"].as_str().unwrap_or("-"),
            r["poses"],
            r.get("map_points").filter(|m| !m.is_null()).map_or_else(|| "-".into(), ToString::to_string),
            num(r, "ate_rmse_m", 100.0, 2),
            num(r, "ate_rot_rmse_deg", 1.0, 3),
            num(r, "ate_aligned_rmse_m", 100.0, 2),
            num(r, "ate_max_m", 100.0, 2),
        );
    }
    md
}

/// A top view of the map's points, labelled ground (grey) / permanent (blue) by the map's
/// `classif` field, or by height (z < 0.15 m: ground) when it has none, with trajectories.
fn draw_map(map_ply: &Path, trajectories: &[(PathBuf, foresee_viz::Rgb)], out: &Path) -> Result<bool> {
    use foresee_core::Label;
    use foresee_viz::{Canvas, Rgb, View, color::label_color};
    let cloud = foresee_io::ply::read_cloud(map_ply)?;
    let n = cloud.x.len();
    if n == 0 {
        return Ok(false);
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for i in 0..n {
        let (x, y) = (f64::from(cloud.x[i]), f64::from(cloud.y[i]));
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let mut c = Canvas::new(View::fit(x0, x1, y0, y1, 1.0, 900), Rgb::WHITE);
    let label = |i: usize| -> Label {
        match &cloud.label {
            Some(l) => l[i],
            None if cloud.z[i] < 0.15 => Label::Ground,
            None => Label::Permanent,
        }
    };
    // ground first, then everything standing on it
    for pass in [true, false] {
        for i in 0..n {
            let l = label(i);
            if (l == Label::Ground) == pass {
                // a lighter grey than label_color's for the floor, so that the walls stand out
                let color = if l == Label::Ground { Rgb([205, 205, 205]) } else { label_color(l as u8) };
                c.point(f64::from(cloud.x[i]), f64::from(cloud.y[i]), 1, color);
            }
        }
    }
    for (path, color) in trajectories {
        if let Ok(t) = foresee_io::poses::read_poses(path, None) {
            let p: Vec<(f64, f64)> = t.poses().iter().map(|p| (p.translation.x, p.translation.y)).collect();
            for w in p.windows(2) {
                c.line(w[0], w[1], 2.0, *color);
            }
        }
    }
    foresee_viz::save_png(out, &c)?;
    Ok(true)
}

/// The map built for annotation (a folder of `slam_offline/` beside the SLAM map of stage 4).
const ANNOTATION_MAP: &str = "annotation_map";

/// How [`annotation_stage`] runs: PointRay on one frame out of `ray_every` (map build and
/// sessions), and the map built from `mapping_poses` (an earlier SLAM trajectory of the mapping
/// session) instead of a second SLAM run when given.
pub(super) struct AnnotationPlan {
    pub ray_every: usize,
    pub mapping_poses: Option<PathBuf>,
}

/// Map build (mapping + refinement sessions), annotation of the crowd sessions and the
/// evaluation of the labels against the simulator's truth, as `dir/summary.{md,json}`.
pub(super) fn annotation_stage(
    dataset: &Dataset,
    mapping: &str,
    dir: &Path,
    crowds: &[String],
    plan: &AnnotationPlan,
    quiet: bool,
) -> Result<()> {
    use foresee_annotate::{
        AnnotateConfig, AnnotateOptions, LoadedMap, MapBuildConfig, MapBuildOptions, SessionOutcome, annotate_sessions,
        build_map, evaluate_session,
    };
    let refine: Vec<String> = dataset.sessions()?.into_iter().filter(|s| s != mapping && !crowds.contains(s)).collect();
    let opts = MapBuildOptions {
        mapping: mapping.to_string(),
        refine,
        map_name: Some(ANNOTATION_MAP.into()),
        use_gt_poses: false,
        poses: plan.mapping_poses.clone().filter(|p| p.exists()),
        force: false,
        seed: 0,
    };
    let bars = super::annotate::Bars::new(quiet);
    let map_cfg = MapBuildConfig { ray_every_frames: plan.ray_every, ..MapBuildConfig::default() };
    let built = build_map(dataset, &map_cfg, &opts, &|e| bars.event(e));
    bars.clear();
    let built = built.context("map build")?;
    if built.skipped {
        // a skipped build does not count the stored map's points
        println!("  map '{}' exists, skipped: {}", built.map, built.path.display());
    } else {
        println!("  map '{}': {} ground + {} permanent points", built.map, built.ground_points, built.permanent_points);
    }
    let top = dir.join("map_labels.png");
    if !top.exists() && draw_map(&built.path, &[], &top)? {
        write_json(
            &dir.join("captions.json"),
            &serde_json::json!({ "map_labels.png": "The annotation map: ground (grey) and permanent (blue) points \
                after PointRay removed the dynamic points of the mapping session and the movable ones seen \
                moved in the refinement sessions." }),
        )?;
    }
    let cfg = AnnotateConfig { ray_every_frames: plan.ray_every, ..AnnotateConfig::default() };
    let map = LoadedMap::load(dataset, Some(ANNOTATION_MAP), &cfg)?;
    let t0 = Instant::now();
    let reports =
        annotate_sessions(dataset, crowds, &map, &cfg, &AnnotateOptions { force: false, seed: 0 }, &|e| bars.event(e));
    bars.clear();
    let mut md = String::from(
        "Labels of every raw lidar point against the simulator's truth (IoU / precision / recall). \
         Goals: dynamic IoU ≥ 0.80, ground ≥ 0.97, permanent ≥ 0.95, movable ≥ 0.70, uncertain ≤ 10 %.\n\n\
         | Session | Frames | Ground | Permanent | Movable | Dynamic | Uncertain | SOGM cover |\n\
         |---|---:|---|---|---|---|---:|---:|\n",
    );
    let f = |v: Option<f64>| v.map_or_else(|| "-".into(), |x| format!("{x:.3}"));
    let mut rows = Vec::new();
    for r in &reports {
        if let SessionOutcome::Failed(why) = &r.outcome {
            bail!("annotation of {} failed: {why}", r.session);
        }
        let ev = evaluate_session(dataset, &r.session)?;
        let cls = ev.confusion.classes();
        let cover = ev.sogm.as_ref().and_then(foresee_annotate::eval::SogmMetrics::coverage);
        md += &format!(
            "| {} | {} | {} |\n",
            r.session,
            r.frames,
            cls.iter()
                .map(|m| format!("{} / {} / {}", f(m.iou), f(m.precision), f(m.recall)))
                .chain([format!("{:.1} %", 100.0 * ev.confusion.uncertain_fraction()), f(cover)])
                .collect::<Vec<_>>()
                .join(" | ")
        );
        rows.push(serde_json::json!({
            "session": r.session, "frames": r.frames, "stage_s": r.stage_s,
            "classes": cls, "uncertain_fraction": ev.confusion.uncertain_fraction(), "sogm_coverage": cover,
        }));
    }
    print!("{md}");
    println!("  annotated {} sessions in {:.0} s", reports.len(), t0.elapsed().as_secs_f64());
    foresee_io::atomic::write_bytes_atomic(&dir.join("summary.md"), md.as_bytes())?;
    write_json(&dir.join("summary.json"), &serde_json::Value::Array(rows))?;
    Ok(())
}

/// Trains the `cpu` network on the annotated crowd sessions but the last, validated on the
/// last (resumes a partial run; skipped when finished). Returns the training folder.
fn train_stage(root: &Path, crowds: &[String], dir: &Path, plan: &Plan, quiet: bool) -> Result<PathBuf> {
    use foresee_net::train_config::TrainConfig;
    let (Some(val), Some(_)) = (crowds.last(), crowds.first()) else { bail!("no crowd session to train on") };
    let train: Vec<String> = crowds[..crowds.len() - 1].to_vec();
    let (epochs, steps, points) = plan.train;
    let cfg = TrainConfig {
        epochs,
        steps_per_epoch: steps,
        batch_points: points,
        // one frame a step: twice the updates of two-frame batches in the same time
        max_batch_frames: 1,
        checkpoint_every: 1,
        val_frames: 8,
        ..TrainConfig::default()
    };
    let data = TrainData { roots: vec![root.to_path_buf()], sessions: train, val: vec![val.clone()] };
    train_run(&cfg, data, dir, "training (cpu preset)", quiet, None)?;
    Ok(dir.to_path_buf())
}

/// What one training reads: the dataset roots, its training sessions in them, and the
/// validation sessions.
#[derive(Clone, Debug)]
pub(super) struct TrainData {
    pub roots: Vec<PathBuf>,
    pub sessions: Vec<String>,
    pub val: Vec<String>,
}

/// Trains `cfg` on `data` into `dir`, with a progress bar (in `multi` when given): resumes a
/// partial run, skips a finished one (its `train_state.json` at `cfg.epochs`).
pub(super) fn train_run(
    cfg: &foresee_net::train_config::TrainConfig,
    data: TrainData,
    dir: &Path,
    label: &str,
    quiet: bool,
    multi: Option<&indicatif::MultiProgress>,
) -> Result<()> {
    use foresee_net::train::{TrainEvent, TrainOptions, TrainOutcome, files};
    use foresee_net::train_config::TrainState;
    let (epochs, steps) = (cfg.epochs, cfg.steps_per_epoch);
    let state_path = dir.join(files::STATE);
    let state: Option<TrainState> =
        std::fs::read_to_string(&state_path).ok().and_then(|t| serde_json::from_str(&t).ok());
    if state.as_ref().is_some_and(|s| s.epoch >= epochs) {
        println!("  {} exists ({} epochs), skipped", dir.display(), epochs);
        return Ok(());
    }
    let stop = std::sync::atomic::AtomicBool::new(false);
    let opts = TrainOptions {
        roots: data.roots,
        val_sessions: data.val,
        sessions: data.sessions,
        out: dir.to_path_buf(),
        resume: state.is_some(),
        force: false,
        stop: &stop,
        device: foresee_net::ComputeDevice::Cpu,
        engine: None,
    };
    let bar = progress::bar_in(multi, quiet, (epochs * steps) as u64, &format!("  {label}"), "steps");
    let t0 = Instant::now();
    let outcome = foresee_net::train::train(cfg, &opts, &mut |e| match e {
        TrainEvent::Ready { start_step, .. } => bar.set_position(start_step),
        TrainEvent::Step(r) => {
            bar.set_message(format!("  {label}: loss {:.4}", r.loss));
            bar.inc(1);
        }
        TrainEvent::Validation(v) => progress::note(
            &bar,
            quiet,
            format!("  {label}, epoch {}: validation AP Total {:.2} %", v.epoch, 100.0 * v.ap_total),
        ),
        TrainEvent::Checkpoint(_) => {}
    });
    bar.finish_and_clear();
    if outcome? != TrainOutcome::Finished {
        bail!("training stopped early");
    }
    println!("  trained {epochs} × {steps} steps in {:.0} s → {}", t0.elapsed().as_secs_f64(), dir.display());
    Ok(())
}

/// The SOGM evaluation of the trained network against the baselines on the validation
/// session, a prediction GIF in the paper's style, and the training curves, in `dir`.
/// Which network a [`sogm_stage`] evaluates: the demo's own (file stem `summary`, shown
/// first) or the shipped one (`shipped`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Evaluated {
    Own,
    Shipped,
}

impl Evaluated {
    fn stem(self) -> &'static str {
        match self {
            Evaluated::Own => "summary",
            Evaluated::Shipped => "shipped",
        }
    }

    fn who(self) -> &'static str {
        match self {
            Evaluated::Own => "the network the demo trained",
            Evaluated::Shipped => "the shipped network (`models/cpu`, trained on 19 sessions)",
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn sogm_stage(
    dataset: &Dataset,
    val: &str,
    checkpoint: &Path,
    dir: &Path,
    which: Evaluated,
    plan: &Plan,
    quiet: bool,
) -> Result<()> {
    use foresee_net::data::SessionData;
    use foresee_net::eval::{eval_frames, evaluate};
    use foresee_net::predict::{PredictOptions, data_config_of, predict_session};
    let stem = which.stem();
    let summary = dir.join(format!("{stem}.md"));
    let gif =
        dir.join(if which == Evaluated::Own { "prediction.gif".into() } else { format!("prediction_{stem}.gif") });
    let model = super::net::load_model(checkpoint, None)?;
    let data = data_config_of(checkpoint)?;
    // The outputs record the weights they come from: a retrained network redoes them.
    let stamp_path =
        dir.join(if which == Evaluated::Own { "checkpoint_digest.txt".into() } else { format!("{stem}_digest.txt") });
    let digest = crate::deep::weights_digest(checkpoint)?;
    if std::fs::read_to_string(&stamp_path).ok().as_deref() != Some(digest.as_str()) {
        for stale in [&summary, &gif] {
            if stale.exists() {
                println!("  {} comes from other weights than {}: redone", stale.display(), checkpoint.display());
                std::fs::remove_file(stale)?;
            }
        }
    }
    if !summary.exists() {
        let sd = SessionData::open(dataset, val)?;
        sd.require_annotations()?;
        let sessions = vec![sd];
        let frames = eval_frames(&sessions, &data, &model.config, plan.eval_every, 0);
        let bar = progress::bar(quiet, frames.len() as u64, "  SOGM evaluation", "frames");
        let report = evaluate(Some(&model), &sessions, &frames, &data, &model.config, &mut || bar.inc(1))?;
        bar.finish_and_clear();
        let md = format!(
            "Average precision (%) of the dynamic channel on the held-out session {val} ({} frames): {} \
             (SOGM-net), the t = 0 occupancy held constant (Static), the people's current velocities extrapolated \
             (LinSOGM, people seen now) and their true future (GtSOGM, people seen then: the ceiling). \
             \"orig.\" is the original code's AP (precision and recall swapped), to compare with the paper's numbers.\n\n{}",
            report.frames,
            which.who(),
            report.markdown()
        );
        let json = if which == Evaluated::Own { "sogm_eval.json".into() } else { format!("{stem}_eval.json") };
        write_json(&dir.join(json), &serde_json::to_value(&report)?)?;
        foresee_io::atomic::write_bytes_atomic(&summary, md.as_bytes())?;
    }
    print!("{}", std::fs::read_to_string(&summary).unwrap_or_default());
    if !gif.exists() {
        let sd = SessionData::open(dataset, val)?;
        let tmp = dir.join("predict");
        let span = if plan.eval_every >= 20 { [1.0, 2.0] } else { [30.0, 36.0] };
        let opts =
            PredictOptions { frame: None, span_s: Some(span), out: tmp.clone(), px_per_cell: 4, gif_delay_cs: 10 };
        let bar = progress::bar(quiet, 0, "  predicting", "frames");
        let s = predict_session(&model, &sd, &data, &opts, &mut |d, t| {
            bar.set_length(t as u64);
            bar.set_position(d as u64);
        })?;
        bar.finish_and_clear();
        if let Some(g) = s.gif {
            std::fs::rename(&g, &gif)?;
        }
        std::fs::remove_dir_all(&tmp)?;
    }
    foresee_io::atomic::write_bytes_atomic(&stamp_path, digest.as_bytes())?;
    let curves = checkpoint.join(foresee_net::train::files::CURVES);
    let curves_name =
        if which == Evaluated::Own { "training_curves.png".into() } else { format!("training_curves_{stem}.png") };
    if curves.exists() {
        std::fs::copy(&curves, dir.join(&curves_name))?;
    }
    let captions_path = dir.join("captions.json");
    let mut captions: serde_json::Map<String, serde_json::Value> =
        std::fs::read_to_string(&captions_path).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default();
    let gif_name = gif.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    captions.insert(
        gif_name,
        format!(
            "Predicted SOGMs of {} on {val} in the paper's style: the dynamic channel of every future step, red \
             (now) to yellow (4 s), over the lidar points; the label's dynamic cells in green.",
            which.who()
        )
        .into(),
    );
    captions.insert(
        curves_name,
        format!("Training curves of {}: losses per step (log scale) and validation AP per epoch.", which.who()).into(),
    );
    write_json(&captions_path, &serde_json::Value::Object(captions))?;
    Ok(())
}

/// Prints each stage's header and, when the next begins, the wall time of the one before.
#[derive(Default)]
struct StageTimer {
    current: Option<(usize, Instant)>,
    /// (stage number, wall seconds) of the stages done.
    done: Vec<(usize, f64)>,
}

impl StageTimer {
    fn stage(&mut self, k: usize, title: &str) {
        self.finish();
        println!("[{k}/8] {title}");
        self.current = Some((k, Instant::now()));
    }

    fn finish(&mut self) {
        if let Some((k, t0)) = self.current.take() {
            let s = t0.elapsed().as_secs_f64();
            println!("  stage {k} took {s:.0} s");
            self.done.push((k, s));
        }
    }
}

/// Runs the demo.
pub fn run(a: DemoArgs) -> Result<()> {
    let start = Instant::now();
    let mut timer = StageTimer::default();
    let plan = Plan::new(a.quick);
    let root = a.out.join("data");
    // a run that finds data of an earlier one skips stages: its wall time is not the demo's
    let resumed = root.exists();
    let _lock = super::lock_writer(&a.out)?;
    let dataset = Dataset::create(&root)?;
    let world = builtin_world("atrium")?;
    let planned = |kind, seed, duration_s| PlannedSession { kind, seed, duration_s };
    let mut sessions = vec![planned(SessionKind::Mapping, 1, plan.mapping_s)];
    sessions.extend(plan.refine.iter().map(|&(s, d)| planned(SessionKind::Refinement, s, d)));
    sessions.extend(plan.crowds.iter().map(|&(s, d)| planned(SessionKind::Crowd, s, d)));

    println!("foresee demo → {}", a.out.display());
    timer.stage(1, &format!("recording {} sessions in the Atrium (mapping, refinement, crowds)", sessions.len()));
    let recorded = super::record_sessions(&dataset, "atrium", &world, &sessions, &|_| {}, "", a.quiet)?;
    let crowd_names: Vec<String> =
        sessions.iter().zip(recorded).filter(|(p, _)| p.kind == SessionKind::Crowd).map(|(_, s)| s.session).collect();

    timer.stage(2, "dataset table (paper Tables II–III columns)");
    let stats = dataset_stats(&dataset)?;
    let total = SessionStats::total(&stats);
    let table = super::dataset::format_table(&stats, &total);
    print!("{table}");
    let dataset_dir = a.out.join("dataset");
    foresee_io::atomic::write_bytes_atomic(&dataset_dir.join("dataset.txt"), table.as_bytes())?;
    // the text table also next to the report, where earlier versions of the demo wrote it
    foresee_io::atomic::write_bytes_atomic(&a.out.join("report").join("dataset.txt"), table.as_bytes())?;
    foresee_io::atomic::write_bytes_atomic(&dataset_dir.join("table.md"), dataset_markdown(&stats, &total).as_bytes())?;
    write_json(&dataset_dir.join("stats.json"), &serde_json::json!({ "sessions": stats, "total": total }))?;

    timer.stage(3, "pictures");
    let pictures = a.out.join("pictures");
    if let Some(name) = crowd_names.first() {
        let session = dataset.session(name)?;
        let view = SessionView::load(&session, RenderOptions::default())?;
        let mut reader = foresee_io::ply::PlyReader::new();
        let png = pictures.join(format!("{name}_top.png"));
        if !png.exists() {
            let idx = view.frames().len() / 2;
            foresee_viz::save_png(&png, &view.draw(idx, &mut reader)?)?;
        }
        let gif = pictures.join(format!("{name}_top.gif"));
        if !gif.exists() {
            let idx = view.span(0.0, 5.0, 2)?;
            let bar = progress::bar(a.quiet, idx.len() as u64, "  drawing", "frames");
            let mut frames = Vec::with_capacity(idx.len());
            for i in idx {
                frames.push(view.draw(i, &mut reader)?);
                bar.inc(1);
            }
            bar.finish_and_clear();
            foresee_viz::save_gif(&gif, &frames, 20)?;
        }
        println!("  {}\n  {}", png.display(), gif.display());
        let captions = serde_json::json!({
            format!("{name}_top.png"): format!("Crowd session {name}, middle frame: walls (blue), furniture, \
                people with their tracks, the robot and its lidar points coloured by true label."),
            format!("{name}_top.gif"): format!("Crowd session {name}, the first 5 s (5 frames/s)."),
        });
        write_json(&pictures.join("captions.json"), &captions)?;
    }

    timer.stage(4, "PointMap: SLAM with loop closure on the mapping session, then localization of a crowd session");
    let mapping = dataset.sessions()?.into_iter().next().unwrap_or_default();
    let map_dir = dataset.map_dir(&mapping);
    let map_ply = map_dir.join("map_update_0001.ply");
    if !map_ply.exists() {
        super::slam::slam(slam_args(&root, &mapping, None, map_dir.clone(), a.quiet))?;
    } else {
        println!("  {} exists, skipped", map_ply.display());
    }
    let slam_dir = a.out.join("slam");
    let mut rows = vec![slam_summary(&dataset, &mapping, "SLAM (mapping session)", &map_dir)?];
    let mut trajectories = vec![(map_dir.join("traj_slam.ply"), foresee_viz::Rgb::GREEN)];
    if let Some(name) = crowd_names.first() {
        // beside the demo's other outputs: `annotate` replaces the dataset's annotation folder
        let loc_dir = a.out.join("slam").join(format!("localization_{name}"));
        if !loc_dir.join("traj_localize.ply").exists() && !loc_dir.join("traj_slam.ply").exists() {
            super::slam::slam(slam_args(&root, name, Some(map_ply.clone()), loc_dir.clone(), a.quiet))?;
        } else {
            println!("  localization of {name} exists, skipped");
        }
        if loc_dir.join("traj_slam.ply").exists() {
            rows.push(slam_summary(&dataset, name, "Localization (crowd session)", &loc_dir)?);
            trajectories.push((loc_dir.join("traj_slam.ply"), foresee_viz::Rgb::PERSON));
        }
    }
    write_json(&slam_dir.join("summary.json"), &serde_json::Value::Array(rows.clone()))?;
    foresee_io::atomic::write_bytes_atomic(&slam_dir.join("summary.md"), slam_markdown(&rows).as_bytes())?;
    let top = slam_dir.join("map_top.png");
    if !top.exists() && draw_map(&map_ply, &trajectories, &top)? {
        println!("  {}", top.display());
    }
    write_json(
        &slam_dir.join("captions.json"),
        &serde_json::json!({ "map_top.png": "Top view of the PointMap map of the mapping session: points labelled \
            ground (grey) and permanent (blue; by the map's classif field, else by height), the mapping \
            trajectory (green) and the localized crowd session (red)." }),
    )?;
    timer.stage(5, "automatic annotation: the map of ground + permanent points, then labels for the crowd sessions");
    let annotation = AnnotationPlan { ray_every: plan.ray_every, mapping_poses: Some(map_dir.join("traj_slam.ply")) };
    annotation_stage(&dataset, &mapping, &a.out.join("annotation"), &crowd_names, &annotation, a.quiet)?;
    timer.stage(6, "training the network (cpu preset) on the annotated crowd sessions");
    let checkpoint = train_stage(&root, &crowd_names, &a.out.join("train"), &plan, a.quiet)?;
    timer.stage(7, "SOGM evaluation on the held-out crowd session, against the baselines");
    let val = crowd_names.last().cloned().unwrap_or_default();
    let sogm_dir = a.out.join("sogm");
    sogm_stage(&dataset, &val, &checkpoint, &sogm_dir, Evaluated::Own, &plan, a.quiet)?;
    // the network of the navigation stage: the shipped one unless told otherwise (the quick
    // demo has no navigation stage: it evaluates a shipped network only when given one)
    let found = if a.quick { None } else { shipped_weights() };
    let shipped = if a.train_own { None } else { a.weights.clone().or(found) };
    if let Some(w) = &shipped {
        println!("  and {} ({}):", Evaluated::Shipped.who(), w.display());
        sogm_stage(&dataset, &val, w, &sogm_dir, Evaluated::Shipped, &plan, a.quiet)?;
    } else if !a.train_own && !a.quick {
        println!("  no shipped network found (models/cpu): navigating with the demo's own");
    }
    timer.stage(8, "navigation comparison in the Atrium (NoPreds, DeepSOGM, GtSOGM)");
    if a.quick {
        println!("  skipped with --quick (run `foresee nav experiment` or the demo without --quick)");
    } else {
        let nav_net = shipped.unwrap_or(checkpoint);
        println!("  DeepSOGM with {}", nav_net.display());
        nav_comparison(&a.out.join("nav"), Some(&nav_net), a.quiet)?;
    }
    timer.finish();
    let wall_s = start.elapsed().as_secs_f64();
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    write_json(
        &a.out.join("run.json"),
        &serde_json::json!({
            "mode": if a.quick { "quick" } else { "full" },
            "wall_s": wall_s,
            "resumed": resumed,
            "cores": cores,
            "stages_s": timer.done.iter().map(|(k, s)| serde_json::json!({ "stage": k, "wall_s": s })).collect::<Vec<_>>(),
        }),
    )?;
    println!("demo finished in {wall_s:.0} s; outputs in {}", a.out.display());
    let report = crate::report::write_report(&a.out)?;
    println!("report: {}", report.html.display());
    Ok(())
}
