//! `foresee map build` and `foresee annotate`: the self-supervised labelling pipeline
//! (`foresee-annotate`; paper §III-B, §III-C, §IV-A).

use crate::progress;
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use foresee_annotate::eval::{Confusion, SogmMetrics};
use foresee_annotate::mapping::build_sessions;
use foresee_annotate::{
    AnnotateConfig, AnnotateOptions, EvalReport, LoadedMap, MapBuildConfig, MapBuildOptions, SessionOutcome,
    SessionReport, annotate_sessions, build_map, evaluate_session_with,
};
use foresee_io::Dataset;
use foresee_pipeline::stages::{annotate_progress, movable_presence};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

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
    /// The mapping session (no or few people).
    #[arg(long)]
    pub mapping: String,
    /// Refinement sessions (furniture moved), comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub refine: Vec<String>,
    /// Map name (folder under slam_offline/; default: the mapping session's name).
    #[arg(long)]
    pub map_name: Option<String>,
    /// Build from the mapping session's gt_pose.ply instead of SLAM (debugging).
    #[arg(long)]
    pub use_gt_poses: bool,
    /// Build from this base_link trajectory of the mapping session (a pose PLY, e.g. the
    /// `traj_slam.ply` of an earlier `foresee slam`) instead of running SLAM again.
    #[arg(long, conflicts_with = "use_gt_poses")]
    pub poses: Option<std::path::PathBuf>,
    /// Rebuild even when the map exists.
    #[arg(long)]
    pub force: bool,
    /// A TOML file with `MapBuildConfig` fields (see `foresee-annotate` docs), over the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Ray-trace one frame out of N (default from the config: 1).
    #[arg(long)]
    pub ray_every: Option<usize>,
    #[command(flatten)]
    pub run: super::RunFlags,
}

/// Arguments of `annotate`.
#[derive(Debug, Args)]
pub struct AnnotateArgs {
    /// Dataset root.
    pub root: PathBuf,
    /// Sessions, comma-separated (default: every session but those the map was built from).
    #[arg(long, value_delimiter = ',')]
    pub sessions: Vec<String>,
    /// Map name under slam_offline/ (default: the only map).
    #[arg(long)]
    pub map: Option<String>,
    /// Measure the labels and SOGM points against the simulator's ground truth.
    #[arg(long)]
    pub eval: bool,
    /// Redo finished sessions.
    #[arg(long)]
    pub force: bool,
    /// A TOML file with `AnnotateConfig` fields, over the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The paper's parameters where foresee's differ (the permanent closing of r = 0.9 m, no
    /// foot rule in the back-projection).
    #[arg(long, conflicts_with = "config")]
    pub paper: bool,
    #[command(flatten)]
    pub run: super::RunFlags,
}

/// Runs a map command.
pub fn map(c: MapCommand) -> Result<()> {
    let MapCommand::Build(a) = c;
    let dataset = Dataset::open(&a.root)?;
    let _lock = super::lock_writer(&a.root)?;
    let mut cfg = match &a.config {
        Some(p) => foresee_io::config::load_toml::<MapBuildConfig>(p)?,
        None => MapBuildConfig::default(),
    };
    if let Some(k) = a.ray_every {
        cfg.ray_every_frames = k;
    }
    let opts = MapBuildOptions {
        mapping: a.mapping.clone(),
        refine: a.refine.iter().filter(|s| !s.is_empty()).cloned().collect(),
        map_name: a.map_name.clone(),
        use_gt_poses: a.use_gt_poses,
        poses: a.poses.clone(),
        force: a.force,
        seed: a.run.seed,
    };
    let bars = progress::Bars::new(a.run.hide_bars());
    let t0 = Instant::now();
    let r = build_map(&dataset, &cfg, &opts, &|e| annotate_progress(&bars, e));
    let r = r.context("map build")?;
    if a.run.json {
        let mut v = serde_json::to_value(&r)?;
        v["wall_s"] = json!(t0.elapsed().as_secs_f64());
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else if r.skipped {
        println!("map '{}' exists ({}); skipped (--force to rebuild)", r.map, r.path.display());
    } else {
        let stages: Vec<String> = r.stage_s.iter().map(|(n, s)| format!("{n} {s:.1} s")).collect();
        println!(
            "map '{}': {} SLAM points, {} removed as dynamic, {} as movable; {} ground + {} permanent → {} ({})",
            r.map,
            r.slam_points,
            r.removed_dynamic,
            r.removed_movable,
            r.ground_points,
            r.permanent_points,
            r.path.display(),
            stages.join(", ")
        );
    }
    Ok(())
}

/// Runs `annotate`.
pub fn annotate(a: AnnotateArgs) -> Result<()> {
    let dataset = Dataset::open(&a.root)?;
    let _lock = super::lock_writer(&a.root)?;
    let cfg = match &a.config {
        Some(p) => foresee_io::config::load_toml::<AnnotateConfig>(p)?,
        None if a.paper => AnnotateConfig::paper(),
        None => AnnotateConfig::default(),
    };
    cfg.validate()?;
    if a.map.is_none() && foresee_annotate::pipeline::available_maps(&dataset)?.is_empty() {
        let root = a.root.display();
        bail!(
            "no map found under {}: annotate aligns each session on a map, so build one first with \
             `foresee map build {root} --mapping <session>` from a session without people (`foresee sim record \
             --kind mapping` records one)",
            dataset.root().join("slam_offline").join("").display()
        );
    }
    let map = LoadedMap::load(&dataset, a.map.as_deref(), &cfg)?;
    let used = build_sessions(&dataset, &map.name)?;
    let sessions: Vec<String> = if a.sessions.is_empty() {
        dataset.sessions()?.into_iter().filter(|s| !used.contains(s)).collect()
    } else {
        a.sessions.iter().filter(|s| !s.is_empty()).cloned().collect()
    };
    if sessions.is_empty() {
        bail!("no session to annotate in {} (the map's own sessions are left out; give --sessions)", a.root.display());
    }
    let opts = AnnotateOptions { force: a.force, seed: a.run.seed };
    let bars = progress::Bars::new(a.run.hide_bars());
    let t0 = Instant::now();
    let reports = annotate_sessions(&dataset, &sessions, &map, &cfg, &opts, &|e| annotate_progress(&bars, e));
    let wall_s = t0.elapsed().as_secs_f64();
    // what the pipeline can know: the map's sessions say where furniture never moved
    let presence = if a.eval { movable_presence(&dataset, &used)? } else { None };
    let never_absent = |p: [f64; 3]| presence.as_ref().is_some_and(|m| m.in_every_world(p));
    let test: Option<foresee_annotate::NeverAbsent<'_>> = presence.as_ref().map(|_| &never_absent as _);
    let evals: Vec<(String, Result<EvalReport, String>)> = if a.eval {
        reports
            .iter()
            .filter(|r| !matches!(r.outcome, SessionOutcome::Failed(_)))
            .map(|r| (r.session.clone(), evaluate_session_with(&dataset, &r.session, test).map_err(|e| e.to_string())))
            .collect()
    } else {
        Vec::new()
    };
    let failed = reports.iter().filter(|r| matches!(r.outcome, SessionOutcome::Failed(_))).count();
    if a.run.json {
        let ev: Vec<_> = evals
            .iter()
            .map(|(s, e)| match e {
                Ok(r) => {
                    let mut v = eval_json(s, &r.confusion, r.sogm.as_ref());
                    if presence.is_some() {
                        v["movable_knowable"] = json!(r.knowable.class(foresee_core::Label::Movable));
                        v["never_absent_movable"] = json!(r.never_absent_movable);
                    }
                    v
                }
                Err(why) => json!({"session": s, "error": why}),
            })
            .collect();
        let (conf, sogm) = overall(&evals);
        let v = json!({
            "map": map.name,
            "map_path": map.path,
            "wall_s": wall_s,
            "sessions": reports,
            "eval": if a.eval { json!({"sessions": ev, "overall": eval_json("overall", &conf, sogm.as_ref())}) } else { json!(null) },
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_summary(&map, &reports, wall_s);
        if a.eval {
            print_eval(&evals, presence.is_some());
        }
    }
    if failed > 0 {
        // each cause on stderr too (stdout may be a JSON pipe or scrolled away)
        for r in &reports {
            if let SessionOutcome::Failed(why) = &r.outcome {
                eprintln!("session {} failed: {why}", r.session);
            }
        }
        bail!("{failed} of {} sessions failed", reports.len());
    }
    if let Some((s, Err(why))) = evals.iter().find(|(_, e)| e.is_err()) {
        bail!("evaluation of {s} failed: {why}");
    }
    Ok(())
}

fn overall(evals: &[(String, Result<EvalReport, String>)]) -> (Confusion, Option<SogmMetrics>) {
    let mut conf = Confusion::default();
    let mut sogm: Option<SogmMetrics> = None;
    for r in evals.iter().filter_map(|(_, e)| e.as_ref().ok()) {
        conf.merge(&r.confusion);
        if let Some(s) = &r.sogm {
            sogm.get_or_insert_default().merge(s);
        }
    }
    (conf, sogm)
}

fn eval_json(session: &str, c: &Confusion, s: Option<&SogmMetrics>) -> serde_json::Value {
    json!({
        "session": session,
        "points": c.total(),
        "uncertain_fraction": c.uncertain_fraction(),
        "classes": c.classes(),
        "confusion_truth_by_predicted": c.counts,
        "sogm": s.map(|s| json!({
            "frames": s.frames,
            "moving_positions": s.moving_positions,
            "observed_positions": s.observed_positions,
            "covered_positions": s.covered_positions,
            "coverage": s.coverage(),
            "false_dynamic_area_m2_per_frame": s.false_area_per_frame_m2(),
        })),
    })
}

fn print_summary(map: &LoadedMap, reports: &[SessionReport], wall_s: f64) {
    println!("map '{}' ({} points, {})", map.name, map.points.len(), map.path.display());
    println!(
        "{:<22} {:<9} {:>6} {:>5} {:>8} {:>7} {:>6} {:>6} {:>6} {:>6} {:>6} {:>7} {:>7} {:>7} {:>7}",
        "session",
        "status",
        "frames",
        "fit",
        "new pts",
        "ray",
        "gnd%",
        "perm%",
        "mov%",
        "dyn%",
        "unc%",
        "align s",
        "buf s",
        "ray s",
        "proj s"
    );
    for r in reports {
        let status = match &r.outcome {
            SessionOutcome::Annotated => "done",
            SessionOutcome::Skipped => "skipped",
            SessionOutcome::Failed(_) => "FAILED",
        };
        if let SessionOutcome::Failed(why) = &r.outcome {
            println!("{:<22} {status:<9} {why}", r.session);
            continue;
        }
        let tot = r.label_points.iter().sum::<u64>().max(1) as f64;
        let pct = |k: usize| 100.0 * r.label_points[k] as f64 / tot;
        let s = &r.stage_s;
        println!(
            "{:<22} {status:<9} {:>6} {:>5.2} {:>8} {:>7} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>7.1} {:>7.1} {:>7.1} {:>7.1}",
            r.session,
            r.frames,
            r.fitness,
            r.new_points,
            r.ray_points,
            pct(1),
            pct(2),
            pct(3),
            pct(4),
            pct(0),
            s.align_s,
            s.buffer_s,
            s.ray_s,
            s.backproject_s + s.write_s
        );
    }
    println!("wall {wall_s:.1} s");
}

fn print_eval(evals: &[(String, Result<EvalReport, String>)], knowable: bool) {
    let f = |v: Option<f64>| v.map_or("   -  ".to_string(), |x| format!("{x:>6.3}"));
    println!("\nevaluation against the simulator's ground truth (IoU / precision / recall over labelled points)");
    println!(
        "{:<22} {:^22} {:^22} {:^22} {:^22} {:>6} {:>7} {:>9}",
        "session", "ground", "permanent", "movable", "dynamic", "unc%", "cover", "false m²"
    );
    let row = |name: &str, c: &Confusion, s: Option<&SogmMetrics>| {
        let cls: Vec<String> =
            c.classes().iter().map(|m| format!("{} {} {}", f(m.iou), f(m.precision), f(m.recall))).collect();
        println!(
            "{:<22} {} {} {} {} {:>6.1} {:>7} {:>9}",
            name,
            cls[0],
            cls[1],
            cls[2],
            cls[3],
            100.0 * c.uncertain_fraction(),
            s.and_then(SogmMetrics::coverage).map_or("-".into(), |v| format!("{v:.3}")),
            s.map_or("-".into(), |s| format!("{:.3}", s.false_area_per_frame_m2()))
        );
    };
    for (name, e) in evals {
        match e {
            Ok(r) => row(name, &r.confusion, r.sogm.as_ref()),
            Err(why) => println!("{name:<22} evaluation failed: {why}"),
        }
    }
    let (conf, sogm) = overall(evals);
    row("overall", &conf, sogm.as_ref());
    if knowable {
        println!(
            "\nmovable, without the truth points that stood on furniture of every session of the map \
             (never absent: permanent by the method's definition)"
        );
        for (name, r) in evals.iter().filter_map(|(n, e)| e.as_ref().ok().map(|r| (n, r))) {
            let m = r.knowable.class(foresee_core::Label::Movable);
            let truth = r.confusion.class(foresee_core::Label::Movable).truth_points;
            println!(
                "{:<22} {} {} {}   {} of {} movable truth points never absent",
                name,
                f(m.iou),
                f(m.precision),
                f(m.recall),
                r.never_absent_movable,
                truth
            );
        }
    }
    println!(
        "goals: dynamic IoU ≥ 0.80, ground ≥ 0.97, permanent ≥ 0.95, movable ≥ 0.70, uncertain ≤ 10 %; \
         cover = observed moving people with a dynamic SOGM point within 0.3 m; false m² = dynamic SOGM area > 0.5 m from any moving person, per frame"
    );
}
