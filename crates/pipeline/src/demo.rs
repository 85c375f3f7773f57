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

use crate::deep::{factory, weights_digest};
use crate::error::{PipelineError, Result};
use crate::observe::{Observer, Task};
use crate::pictures::draw_map;
use crate::refuse;
use crate::slam_run::{SlamRun, run_slam};
use crate::stages::{AnnotationPlan, TrainData, annotation_stage, record_sessions, train_run, write_bytes, write_json};
use foresee_io::Dataset;
use foresee_io::stats::{SessionStats, dataset_stats};
use foresee_record::render::{RenderOptions, SessionView};
use foresee_record::{PlannedSession, SessionKind};
use foresee_sim::builtin_world;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The shipped network: `models/cpu` under the working directory, else in the repository the
/// binary was built from.
pub fn shipped_weights() -> Option<PathBuf> {
    let here = PathBuf::from("models").join("cpu");
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/cpu");
    [here, built].into_iter().find(|p| p.join(format!("{}.bpk", foresee_net::training::files::MODEL)).exists())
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

fn nav_comparison(dir: &Path, checkpoint: Option<&Path>, obs: &dyn Observer) -> Result<()> {
    use foresee_nav::experiment::{ExperimentConfig, render_stored_trace, run_experiment_with, trace_path};
    let names: &[&str] = if checkpoint.is_some() { &["NoPreds", "DeepSOGM", "GtSOGM"] } else { &["NoPreds", "GtSOGM"] };
    let methods = names.iter().map(|m| m.parse()).collect::<Result<Vec<_>, _>>();
    let factory = checkpoint.map(|c| factory(c, 2, None)).transpose()?;
    let cfg = ExperimentConfig {
        methods: methods.map_err(PipelineError::Refused)?,
        runs: 2,
        record_traces: true,
        predictor_id: factory.as_ref().map(|f| f.id.clone()),
        ..ExperimentConfig::default()
    };
    let total = (cfg.runs * cfg.methods.len()) as u64;
    let task = std::sync::Mutex::new(Task::new(obs, "  navigation runs", total, "runs"));
    let results = run_experiment_with(&cfg, Some(dir), factory.as_ref().map(|f| f.factory.as_ref()), &|p| {
        if let Ok(mut t) = task.lock() {
            t.set(p.done as u64, total);
        }
    })?;
    drop(task);
    let md = foresee_nav::report::markdown_table(&results);
    write_bytes(&dir.join("summary.md"), md.as_bytes())?;
    write_bytes(&dir.join("results.json"), foresee_nav::report::results_json(&results)?.as_bytes())?;
    write_bytes(&dir.join("runs.csv"), foresee_nav::report::runs_csv(&results).as_bytes())?;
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
    obs.line(md.trim_end());
    Ok(())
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

/// Trains the `cpu` network on the annotated crowd sessions but the last, validated on the
/// last (resumes a partial run; skipped when finished). Returns the training folder.
fn train_stage(root: &Path, crowds: &[String], dir: &Path, plan: &Plan, obs: &dyn Observer) -> Result<PathBuf> {
    use foresee_net::training::TrainConfig;
    let (Some(val), Some(_)) = (crowds.last(), crowds.first()) else { refuse!("no crowd session to train on") };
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
    train_run(&cfg, data, dir, "training (cpu preset)", obs)?;
    Ok(dir.to_path_buf())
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
    obs: &dyn Observer,
) -> Result<()> {
    use foresee_net::data::SessionData;
    use foresee_net::evaluation::{eval_frames, evaluate};
    use foresee_net::inference::{PredictOptions, data_config_of, predict_session};
    let stem = which.stem();
    let summary = dir.join(format!("{stem}.md"));
    let gif =
        dir.join(if which == Evaluated::Own { "prediction.gif".into() } else { format!("prediction_{stem}.gif") });
    let model = foresee_net::inference::load_trained(checkpoint)?;
    let data = data_config_of(checkpoint)?;
    // The outputs record the weights they come from: a retrained network redoes them.
    let stamp_path =
        dir.join(if which == Evaluated::Own { "checkpoint_digest.txt".into() } else { format!("{stem}_digest.txt") });
    let digest = weights_digest(checkpoint)?;
    if std::fs::read_to_string(&stamp_path).ok().as_deref() != Some(digest.as_str()) {
        for stale in [&summary, &gif] {
            if stale.exists() {
                obs.line(&format!(
                    "  {} comes from other weights than {}: redone",
                    stale.display(),
                    checkpoint.display()
                ));
                std::fs::remove_file(stale)?;
            }
        }
    }
    if !summary.exists() {
        let sd = SessionData::open(dataset, val)?;
        sd.require_annotations()?;
        let sessions = vec![sd];
        let frames = eval_frames(&sessions, &data, &model.config, plan.eval_every, 0);
        let mut task = Task::new(obs, "  SOGM evaluation", frames.len() as u64, "frames");
        let report = evaluate(Some(&model), &sessions, &frames, &data, &model.config, &mut || task.inc())?;
        drop(task);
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
        write_bytes(&summary, md.as_bytes())?;
    }
    obs.line(std::fs::read_to_string(&summary).unwrap_or_default().trim_end());
    if !gif.exists() {
        let sd = SessionData::open(dataset, val)?;
        let tmp = dir.join("predict");
        let span = if plan.eval_every >= 20 { [1.0, 2.0] } else { [30.0, 36.0] };
        let opts =
            PredictOptions { frame: None, span_s: Some(span), out: tmp.clone(), px_per_cell: 4, gif_delay_cs: 10 };
        let mut task = Task::new(obs, "  predicting", 0, "frames");
        let s = predict_session(&model, &sd, &data, &opts, &mut |d, t| task.set(d as u64, t as u64))?;
        drop(task);
        if let Some(g) = s.gif {
            std::fs::rename(&g, &gif)?;
        }
        std::fs::remove_dir_all(&tmp)?;
    }
    write_bytes(&stamp_path, digest.as_bytes())?;
    let curves = checkpoint.join(foresee_net::training::files::CURVES);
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
struct StageTimer<'o> {
    obs: &'o dyn Observer,
    current: Option<(usize, Instant)>,
    /// (stage number, wall seconds) of the stages done.
    done: Vec<(usize, f64)>,
}

impl StageTimer<'_> {
    fn stage(&mut self, k: usize, title: &str) {
        self.finish();
        self.obs.line(&format!("[{k}/8] {title}"));
        self.current = Some((k, Instant::now()));
    }

    fn finish(&mut self) {
        if let Some((k, t0)) = self.current.take() {
            let s = t0.elapsed().as_secs_f64();
            self.obs.line(&format!("  stage {k} took {s:.0} s"));
            self.done.push((k, s));
        }
    }
}

/// What the demo is asked to do.
#[derive(Clone, Debug, Default)]
pub struct DemoOptions {
    /// Output folder (the dataset root and the report).
    pub out: PathBuf,
    /// Smaller numbers (a few minutes on 2 cores).
    pub quick: bool,
    /// The network of the DeepSOGM navigation stage, a training folder (default: the shipped
    /// `models/cpu` in the full demo, evaluated beside the demo's own).
    pub weights: Option<PathBuf>,
    /// Navigate with the network the demo trains instead of the shipped one.
    pub train_own: bool,
}

/// Runs the demo; returns the report it ends with.
pub fn run_demo(a: &DemoOptions, obs: &dyn Observer) -> Result<crate::report::ReportPaths> {
    if a.train_own && a.weights.is_some() {
        refuse!("the demo navigates with the weights given or with its own network, not both");
    }
    let start = Instant::now();
    let mut timer = StageTimer { obs, current: None, done: Vec::new() };
    let plan = Plan::new(a.quick);
    let root = a.out.join("data");
    // a run that finds data of an earlier one skips stages: its wall time is not the demo's
    let resumed = root.exists();
    let _lock = foresee_io::lock::WriterLock::acquire(&a.out, &foresee_io::lock::this_command())?;
    let dataset = Dataset::create(&root)?;
    let world = builtin_world("atrium")?;
    let planned = |kind, seed, duration_s| PlannedSession { kind, seed, duration_s };
    let mut sessions = vec![planned(SessionKind::Mapping, 1, plan.mapping_s)];
    sessions.extend(plan.refine.iter().map(|&(s, d)| planned(SessionKind::Refinement, s, d)));
    sessions.extend(plan.crowds.iter().map(|&(s, d)| planned(SessionKind::Crowd, s, d)));

    obs.line(&format!("foresee demo → {}", a.out.display()));
    timer.stage(1, &format!("recording {} sessions in the Atrium (mapping, refinement, crowds)", sessions.len()));
    let recorded = record_sessions(&dataset, "atrium", &world, &sessions, &|_| {}, "", obs)?;
    let crowd_names: Vec<String> =
        sessions.iter().zip(recorded).filter(|(p, _)| p.kind == SessionKind::Crowd).map(|(_, s)| s.session).collect();

    timer.stage(2, "dataset table (paper Tables II–III columns)");
    let stats = dataset_stats(&dataset)?;
    let total = SessionStats::total(&stats);
    let table = foresee_io::stats::text_table(&stats, &total);
    obs.line(table.trim_end());
    let dataset_dir = a.out.join("dataset");
    write_bytes(&dataset_dir.join("dataset.txt"), table.as_bytes())?;
    // the text table also next to the report, where earlier versions of the demo wrote it
    write_bytes(&a.out.join("report").join("dataset.txt"), table.as_bytes())?;
    write_bytes(&dataset_dir.join("table.md"), foresee_io::stats::markdown_table(&stats, &total).as_bytes())?;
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
            let mut task = Task::new(obs, "  drawing", idx.len() as u64, "frames");
            let mut frames = Vec::with_capacity(idx.len());
            for i in idx {
                frames.push(view.draw(i, &mut reader)?);
                task.inc();
            }
            drop(task);
            foresee_viz::save_gif(&gif, &frames, 20)?;
        }
        obs.line(&format!("  {}\n  {}", png.display(), gif.display()));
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
        slam_stage(&root, &mapping, None, &map_dir, obs)?;
    } else {
        obs.line(&format!("  {} exists, skipped", map_ply.display()));
    }
    let slam_dir = a.out.join("slam");
    let mut rows = vec![slam_summary(&dataset, &mapping, "SLAM (mapping session)", &map_dir)?];
    let mut trajectories = vec![(map_dir.join("traj_slam.ply"), foresee_viz::Rgb::GREEN)];
    if let Some(name) = crowd_names.first() {
        // beside the demo's other outputs: `annotate` replaces the dataset's annotation folder
        let loc_dir = a.out.join("slam").join(format!("localization_{name}"));
        if !loc_dir.join("traj_localize.ply").exists() && !loc_dir.join("traj_slam.ply").exists() {
            slam_stage(&root, name, Some(&map_ply), &loc_dir, obs)?;
        } else {
            obs.line(&format!("  localization of {name} exists, skipped"));
        }
        if loc_dir.join("traj_slam.ply").exists() {
            rows.push(slam_summary(&dataset, name, "Localization (crowd session)", &loc_dir)?);
            trajectories.push((loc_dir.join("traj_slam.ply"), foresee_viz::Rgb::PERSON));
        }
    }
    write_json(&slam_dir.join("summary.json"), &serde_json::Value::Array(rows.clone()))?;
    write_bytes(&slam_dir.join("summary.md"), slam_markdown(&rows).as_bytes())?;
    let top = slam_dir.join("map_top.png");
    if !top.exists() && draw_map(&map_ply, &trajectories, &top)? {
        obs.line(&format!("  {}", top.display()));
    }
    write_json(
        &slam_dir.join("captions.json"),
        &serde_json::json!({ "map_top.png": "Top view of the PointMap map of the mapping session: points labelled \
            ground (grey) and permanent (blue; by the map's classif field, else by height), the mapping \
            trajectory (green) and the localized crowd session (red)." }),
    )?;
    timer.stage(5, "automatic annotation: the map of ground + permanent points, then labels for the crowd sessions");
    let annotation = AnnotationPlan { ray_every: plan.ray_every, mapping_poses: Some(map_dir.join("traj_slam.ply")) };
    annotation_stage(&dataset, &mapping, &a.out.join("annotation"), &crowd_names, &annotation, obs)?;
    timer.stage(6, "training the network (cpu preset) on the annotated crowd sessions");
    let checkpoint = train_stage(&root, &crowd_names, &a.out.join("train"), &plan, obs)?;
    timer.stage(7, "SOGM evaluation on the held-out crowd session, against the baselines");
    let val = crowd_names.last().cloned().unwrap_or_default();
    let sogm_dir = a.out.join("sogm");
    sogm_stage(&dataset, &val, &checkpoint, &sogm_dir, Evaluated::Own, &plan, obs)?;
    // the network of the navigation stage: the shipped one unless told otherwise (the quick
    // demo has no navigation stage: it evaluates a shipped network only when given one)
    let found = if a.quick { None } else { shipped_weights() };
    let shipped = if a.train_own { None } else { a.weights.clone().or(found) };
    if let Some(w) = &shipped {
        obs.line(&format!("  and {} ({}):", Evaluated::Shipped.who(), w.display()));
        sogm_stage(&dataset, &val, w, &sogm_dir, Evaluated::Shipped, &plan, obs)?;
    } else if !a.train_own && !a.quick {
        obs.line("  no shipped network found (models/cpu): navigating with the demo's own");
    }
    timer.stage(8, "navigation comparison in the Atrium (NoPreds, DeepSOGM, GtSOGM)");
    if a.quick {
        obs.line("  skipped with --quick (run `foresee nav experiment` or the demo without --quick)");
    } else {
        let nav_net = shipped.unwrap_or(checkpoint);
        obs.line(&format!("  DeepSOGM with {}", nav_net.display()));
        nav_comparison(&a.out.join("nav"), Some(&nav_net), obs)?;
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
    obs.line(&format!("demo finished in {wall_s:.0} s; outputs in {}", a.out.display()));
    crate::report::write_report(&a.out)
}

/// PointMap on `session` into `out` (SLAM from an empty map, or localization on `map`), with
/// its flagged frames and summary as lines.
fn slam_stage(root: &Path, session: &str, map: Option<&Path>, out: &Path, obs: &dyn Observer) -> Result<()> {
    let run = SlamRun { map: map.map(Path::to_path_buf), out: Some(out.to_path_buf()), ..SlamRun::new(root, session) };
    let outcome = run_slam(&run, obs)?;
    for f in &outcome.flagged {
        obs.line(&format!("flagged {:.6}: {}", f.stamp.as_secs_f64(), f.reasons.join(", ")));
    }
    obs.line(&outcome.summary_line());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Recorder;

    #[test]
    fn the_quick_plan_is_a_smaller_full_plan() {
        let (q, f) = (Plan::new(true), Plan::new(false));
        assert!(q.mapping_s < f.mapping_s && q.crowds.len() < f.crowds.len() && q.refine.len() < f.refine.len());
        assert!(q.crowds.len() >= 2, "one crowd session to train on, one to validate");
        assert_eq!(f.train, DEMO_TRAIN);
        let seeds: Vec<u64> = f.refine.iter().chain(&f.crowds).map(|&(s, _)| s).collect();
        let mut unique = seeds.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(seeds.len(), unique.len(), "every session has its own seed");
    }

    #[test]
    fn stage_timer_announces_each_stage_and_times_the_one_before() {
        let obs = Recorder::default();
        let mut t = StageTimer { obs: &obs, current: None, done: Vec::new() };
        t.stage(1, "recording");
        t.stage(2, "dataset table");
        t.finish();
        let lines = obs.lines();
        assert_eq!(lines[0], "[1/8] recording");
        assert!(lines[1].starts_with("  stage 1 took "), "{lines:?}");
        assert_eq!(lines[2], "[2/8] dataset table");
        assert!(lines[3].starts_with("  stage 2 took "), "{lines:?}");
        assert_eq!(t.done.iter().map(|(k, _)| *k).collect::<Vec<_>>(), [1, 2]);
    }

    #[test]
    fn slam_rows_become_a_table_in_centimetres() {
        let rows = [serde_json::json!({
            "stage": "SLAM", "session": "s", "poses": 10, "map_points": 1234,
            "ate_rmse_m": 0.0123, "ate_rot_rmse_deg": 0.1, "ate_aligned_rmse_m": 0.01, "ate_max_m": 0.05,
        })];
        let md = slam_markdown(&rows);
        assert!(md.contains("| SLAM | s | 10 | 1234 | 1.23 | 0.100 | 1.00 | 5.00 |"), "{md}");
    }

    #[test]
    fn weights_and_own_network_together_are_refused() {
        let opts = DemoOptions { weights: Some("w".into()), train_own: true, ..DemoOptions::default() };
        let e = run_demo(&opts, &crate::Silent).unwrap_err();
        assert!(e.to_string().contains("not both"), "{e}");
    }
}
