//! The stages the demo and the lifelong study share: recording a plan of sessions, the
//! annotation (map build, labels, their quality), and a resumable training.

use std::path::{Path, PathBuf};
use std::time::Instant;

use foresee_io::Dataset;
use foresee_net::training::TrainConfig;
use foresee_record::{PlanEvent, PlannedSession, RecordOptions, RecordSummary};

use crate::error::{Result, Within};
use crate::observe::{Observer, Progress, Task};
use crate::refuse;

/// Writes `v` as pretty JSON, atomically.
pub fn write_json(path: &Path, v: &serde_json::Value) -> Result<()> {
    write_text(path, &serde_json::to_string_pretty(v)?)
}

/// Writes `text` atomically.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    write_bytes(path, text.as_bytes())
}

/// Records `plan` ([`foresee_record::record_plan`]) with a task per session and a line per
/// session (`prefix` before its name).
pub fn record_sessions(
    dataset: &Dataset,
    world_name: &str,
    world: &foresee_sim::World,
    plan: &[PlannedSession],
    adjust: &dyn Fn(&mut RecordOptions),
    prefix: &str,
    obs: &dyn Observer,
) -> Result<Vec<RecordSummary>> {
    let mut task: Option<Task<'_>> = None;
    let summaries = foresee_record::record_plan(dataset, world_name, world, plan, adjust, &mut |e| match e {
        PlanEvent::Start { name, session } => {
            task = Some(Task::new(obs, format!("  {prefix}{name} ({:?})", session.kind), 0, "frames"));
        }
        PlanEvent::Frames { done, total } => {
            if let Some(t) = &mut task {
                t.set(done as u64, total as u64);
            }
        }
        PlanEvent::Done { session, summary } => {
            task = None;
            let (name, kind) = (&summary.session, session.kind);
            if summary.recorded {
                obs.line(&format!(
                    "  {prefix}{name} {kind:?}: {} frames, {} people (recorded)",
                    summary.frames, summary.actors
                ));
            } else {
                // a skipped session's crowd size is not read back: say only what is known
                obs.line(&format!("  {prefix}{name} {kind:?}: {} frames (exists, skipped)", summary.frames));
            }
        }
    })?;
    Ok(summaries)
}

/// The map built for annotation (a folder of `slam_offline/` beside the SLAM map).
pub const ANNOTATION_MAP: &str = "annotation_map";

/// How [`annotation_stage`] runs: PointRay on one frame out of `ray_every` (map build and
/// sessions), and the map built from `mapping_poses` (an earlier SLAM trajectory of the mapping
/// session) instead of a second SLAM run when given.
#[derive(Clone, Debug)]
pub struct AnnotationPlan {
    /// PointRay on one frame out of this many.
    pub ray_every: usize,
    /// The mapping session's trajectory, if one was computed.
    pub mapping_poses: Option<PathBuf>,
}

/// The annotation's progress as tasks of `obs`: one per (session, stage).
pub fn annotate_progress(obs: &dyn Observer, e: foresee_annotate::ProgressEvent<'_>) {
    let key = format!("{} {}", e.session, e.stage.name());
    let unit = if e.stage == foresee_annotate::Stage::Buffer { "steps" } else { "frames" };
    let label = format!("{} {:<11}", e.session, e.stage.name());
    obs.progress(&key, Progress { label: &label, unit, done: e.done as u64, total: e.total as u64, message: None });
    if e.done >= e.total {
        obs.finish(&key);
    }
}

/// The quality of one annotated session against the simulator's truth.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AnnotationRow {
    /// The session.
    pub session: String,
    /// Its frames.
    pub frames: usize,
    /// Ground, permanent, movable and dynamic, in that order.
    pub classes: Vec<foresee_annotate::ClassMetrics>,
    /// Share of the points labelled uncertain.
    pub uncertain_fraction: f64,
    /// Share of the true future occupancy the SOGM points cover, when known.
    pub sogm_coverage: Option<f64>,
    /// Movable, without the truth points that were never absent from the map's sessions
    /// (what the pipeline can know); `None` when a map session has no `sim/world.json`.
    pub movable_knowable: Option<foresee_annotate::ClassMetrics>,
    /// The movable truth points left out of `movable_knowable`.
    pub never_absent_movable: u64,
}

/// Where the movable objects stood in every session `sessions` (a map's mapping and
/// refinement sessions), from their `sim/world.json`; `None` when one of them has none.
pub fn movable_presence(
    dataset: &Dataset,
    sessions: &[String],
) -> Result<Option<foresee_record::world_file::MovablePresence>> {
    let mut paths = Vec::with_capacity(sessions.len());
    for s in sessions {
        let p = dataset.session(s)?.sim_dir().join("world.json");
        if !p.exists() {
            return Ok(None);
        }
        paths.push(p);
    }
    if paths.is_empty() {
        return Ok(None);
    }
    let presence = foresee_record::world_file::MovablePresence::read(
        &paths,
        foresee_record::world_file::MovablePresence::TOLERANCE_M,
    )
    .map_err(|e| crate::PipelineError::refused(e.to_string()))?;
    Ok(Some(presence))
}

/// Map build (mapping + refinement sessions), annotation of the crowd sessions and the
/// evaluation of the labels against the simulator's truth, as `dir/summary.{md,json}`;
/// returns the evaluation of each crowd session.
pub fn annotation_stage(
    dataset: &Dataset,
    mapping: &str,
    dir: &Path,
    crowds: &[String],
    plan: &AnnotationPlan,
    obs: &dyn Observer,
) -> Result<Vec<AnnotationRow>> {
    use foresee_annotate::{
        AnnotateConfig, AnnotateOptions, LoadedMap, MapBuildConfig, MapBuildOptions, SessionOutcome, annotate_sessions,
        build_map, evaluate_session_with,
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
    let map_cfg = MapBuildConfig { ray_every_frames: plan.ray_every, ..MapBuildConfig::default() };
    let built = build_map(dataset, &map_cfg, &opts, &|e| annotate_progress(obs, e)).within("map build")?;
    if built.skipped {
        // a skipped build does not count the stored map's points
        obs.line(&format!("  map '{}' exists, skipped: {}", built.map, built.path.display()));
    } else {
        obs.line(&format!(
            "  map '{}': {} ground + {} permanent points",
            built.map, built.ground_points, built.permanent_points
        ));
    }
    let top = dir.join("map_labels.png");
    if !top.exists() && crate::pictures::draw_map(&built.path, &[], &top)? {
        write_json(
            &dir.join("captions.json"),
            &serde_json::json!({ "map_labels.png": "The annotation map: ground (grey) and permanent (blue) points \
                after PointRay removed the dynamic points of the mapping session and the movable ones seen \
                moved in the refinement sessions." }),
        )?;
    }
    let cfg = AnnotateConfig { ray_every_frames: plan.ray_every, ..AnnotateConfig::default() };
    let map = LoadedMap::load(dataset, Some(ANNOTATION_MAP), &cfg)?;
    let map_sessions: Vec<String> = std::iter::once(built.mapping.clone()).chain(built.refine.clone()).collect();
    let presence = movable_presence(dataset, &map_sessions)?;
    let never_absent = |p: [f64; 3]| presence.as_ref().is_some_and(|m| m.in_every_world(p));
    let t0 = Instant::now();
    let reports = annotate_sessions(dataset, crowds, &map, &cfg, &AnnotateOptions { force: false, seed: 0 }, &|e| {
        annotate_progress(obs, e)
    });
    let mut md = String::from(
        "Labels of every raw lidar point against the simulator's truth (IoU / precision / recall). \
         Goals: dynamic IoU ≥ 0.80, ground ≥ 0.97, permanent ≥ 0.95, movable ≥ 0.70, uncertain ≤ 10 %.\n\n\
         | Session | Frames | Ground | Permanent | Movable | Dynamic | Uncertain | SOGM cover |\n\
         |---|---:|---|---|---|---|---:|---:|\n",
    );
    let f = |v: Option<f64>| v.map_or_else(|| "-".into(), |x| format!("{x:.3}"));
    let (mut rows, mut out) = (Vec::new(), Vec::new());
    for r in &reports {
        if let SessionOutcome::Failed(why) = &r.outcome {
            refuse!("annotation of {} failed: {why}", r.session);
        }
        let test: Option<foresee_annotate::NeverAbsent<'_>> = presence.as_ref().map(|_| &never_absent as _);
        let ev = evaluate_session_with(dataset, &r.session, test)?;
        let cls = ev.confusion.classes();
        let movable_knowable = presence.as_ref().map(|_| ev.knowable.class(foresee_core::Label::Movable));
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
            "movable_knowable": movable_knowable, "never_absent_movable": ev.never_absent_movable,
        }));
        out.push(AnnotationRow {
            session: r.session.clone(),
            frames: r.frames,
            classes: cls,
            uncertain_fraction: ev.confusion.uncertain_fraction(),
            sogm_coverage: cover,
            movable_knowable,
            never_absent_movable: ev.never_absent_movable,
        });
    }
    obs.line(md.trim_end());
    obs.line(&format!("  annotated {} sessions in {:.0} s", reports.len(), t0.elapsed().as_secs_f64()));
    write_text(&dir.join("summary.md"), &md)?;
    write_json(&dir.join("summary.json"), &serde_json::Value::Array(rows))?;
    Ok(out)
}

/// What one training reads: the dataset roots, its training sessions in them, and the
/// validation sessions.
#[derive(Clone, Debug)]
pub struct TrainData {
    /// Dataset roots.
    pub roots: Vec<PathBuf>,
    /// Training sessions (in any of the roots).
    pub sessions: Vec<String>,
    /// Validation sessions.
    pub val: Vec<String>,
}

/// Trains `cfg` on `data` into `dir` as the task `label`: resumes a partial run, skips a
/// finished one (its `train_state.json` at `cfg.epochs`).
pub fn train_run(cfg: &TrainConfig, data: TrainData, dir: &Path, label: &str, obs: &dyn Observer) -> Result<()> {
    use foresee_net::training::TrainState;
    use foresee_net::training::{TrainEvent, TrainOptions, TrainOutcome, files};
    let (epochs, steps) = (cfg.epochs, cfg.steps_per_epoch);
    let state_path = dir.join(files::STATE);
    let state: Option<TrainState> =
        std::fs::read_to_string(&state_path).ok().and_then(|t| serde_json::from_str(&t).ok());
    if state.as_ref().is_some_and(|s| s.epoch >= epochs) {
        obs.line(&format!("  {} exists ({} epochs), skipped", dir.display(), epochs));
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
        init: None,
        stop: &stop,
        device: foresee_net::ComputeDevice::Cpu,
        engine: None,
    };
    let total = (epochs * steps) as u64;
    let mut task = Task::new(obs, format!("  {label}"), total, "steps");
    let t0 = Instant::now();
    let outcome = foresee_net::training::train(cfg, &opts, &mut |e| match e {
        TrainEvent::Ready { start_step, .. } => task.set(start_step, total),
        TrainEvent::Step(r) => {
            task.inc();
            task.message(&format!("  {label}: loss {:.4}", r.loss));
        }
        TrainEvent::Validation(v) => {
            obs.line(&format!("  {label}, epoch {}: validation AP Total {:.2} %", v.epoch, 100.0 * v.ap_total));
        }
        TrainEvent::Checkpoint(_) => {}
    });
    drop(task);
    if outcome? != TrainOutcome::Finished {
        refuse!("training stopped early");
    }
    obs.line(&format!("  trained {epochs} × {steps} steps in {:.0} s → {}", t0.elapsed().as_secs_f64(), dir.display()));
    Ok(())
}

/// Writes `bytes` atomically.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    foresee_io::atomic::write_bytes_atomic(path, bytes)?;
    Ok(())
}
