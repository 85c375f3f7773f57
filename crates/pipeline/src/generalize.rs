//! `foresee experiment generalize`: the whole pipeline on generated buildings it was never
//! developed in. For each world (a floor plan of `foresee_sim::generate_floor`, kinds
//! `offices`, `l` and `t` in turn): record a mapping session, two refinement sessions with the
//! furniture moved and a crowd session; PointMap SLAM of the mapping session and localization
//! of the crowd session on its map (ATE against the truth); the annotation map and the labels
//! of the crowd session (per-class IoU against the truth); and a short closed-loop comparison
//! of NoPreds, LinSOGM and GtSOGM in the world, on a tour of its lobby and corridors. One table per world, a table of all worlds, the
//! spread over them, and the worlds that miss a goal with the reason.
//!
//! The table's worlds are seeds `seed .. seed + worlds`; keep other seeds for development
//! (the documented table uses seed 100, development used 900 and up). Every world's folder
//! holds its dataset, outputs and `world.json`; a finished world is skipped, so the experiment
//! resumes.

use std::path::{Path, PathBuf};

use foresee_io::Dataset;
use foresee_record::{PlannedSession, RecordOptions, SessionKind};
use foresee_sim::FloorKind;
use serde::{Deserialize, Serialize};

use crate::error::{Result, Within};
use crate::observe::{Observer, Task};
use crate::slam_run::{SlamRun, run_slam};
use crate::stages::{AnnotationPlan, annotation_stage, record_sessions, write_json, write_text};

/// The annotation goals: IoU of dynamic, ground, permanent and movable points, and the
/// largest uncertain share.
pub const GOALS: Goals = Goals { dynamic: 0.80, ground: 0.97, permanent: 0.95, movable: 0.70, uncertain: 0.10 };
/// Localization ATE above which a world fails, m.
pub const ATE_GOAL_M: f64 = 0.10;

/// Thresholds a world's annotation must meet.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Goals {
    /// Dynamic IoU, at least.
    pub dynamic: f64,
    /// Ground IoU, at least.
    pub ground: f64,
    /// Permanent IoU, at least.
    pub permanent: f64,
    /// Movable IoU, at least.
    pub movable: f64,
    /// Uncertain share, at most.
    pub uncertain: f64,
}

/// What the experiment is asked to do.
#[derive(Clone, Debug)]
pub struct GeneralizeOptions {
    /// Output folder: one folder per world, the tables.
    pub out: PathBuf,
    /// Number of worlds.
    pub worlds: usize,
    /// Seed of the first world (world k has seed `seed + k`).
    pub seed: u64,
    /// Short sessions and one navigation run per method (minutes; a smoke test).
    pub quick: bool,
    /// Navigation runs per method (default 2; quick 1).
    pub runs: Option<usize>,
    /// Crowd density of the crowd session and the navigation runs, people per m².
    pub density_per_m2: f64,
    /// Record every session with a real lidar's imperfections
    /// ([`foresee_lidar::Imperfections::realistic`]); the navigation runs keep the clean sensor.
    pub imperfect: bool,
}

impl Default for GeneralizeOptions {
    fn default() -> Self {
        GeneralizeOptions {
            out: PathBuf::from("out/generalize"),
            worlds: 10,
            seed: 100,
            quick: false,
            runs: None,
            density_per_m2: 0.10,
            imperfect: false,
        }
    }
}

/// One navigation method's numbers in a world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NavRow {
    /// Method name.
    pub method: String,
    /// Runs.
    pub runs: usize,
    /// Runs that reached the final goal.
    pub reached: usize,
    /// Mean time to finish, s.
    pub t_f_s: f64,
    /// Mean collision ratio, %.
    pub collision_pct: f64,
    /// Mean risk ratio, %.
    pub risk_pct: f64,
}

/// One world's results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorldRow {
    /// The world spec (`random:l:101`).
    pub spec: String,
    /// Its kind.
    pub kind: String,
    /// Rooms (closed zones) of the plan.
    pub rooms: usize,
    /// ATE of the mapping session's SLAM, m.
    pub slam_ate_m: Option<f64>,
    /// ATE of the crowd session's localization on that map, m.
    pub loc_ate_m: Option<f64>,
    /// IoU of ground, permanent, movable, dynamic on the crowd session.
    pub iou: [Option<f64>; 4],
    /// Movable IoU without the truth points that were never absent from the map's sessions
    /// (what the pipeline can know; the movable goal's measure when known).
    #[serde(default)]
    pub movable_knowable: Option<f64>,
    /// Share of the movable truth points that were never absent.
    #[serde(default)]
    pub never_absent_share: Option<f64>,
    /// Share of the crowd session's points labelled uncertain.
    pub uncertain: f64,
    /// NoPreds, LinSOGM, GtSOGM.
    pub nav: Vec<NavRow>,
    /// The goals this world misses, with the measured value.
    pub failures: Vec<String>,
}

/// The experiment's tables.
#[derive(Clone, Debug)]
pub struct GeneralizeReport {
    /// Every world's row, in seed order.
    pub worlds: Vec<WorldRow>,
    /// The Markdown of all tables.
    pub markdown: String,
    /// Where it was written.
    pub path: PathBuf,
}

/// The sessions of one world: (kind, seed, duration s). The refinement sessions drive the
/// mapping session's tour for as long: a floor of rooms and corridors is not swept in 45 s as
/// the Atrium is, and a table absent only where no refinement session looked cannot be found
/// to be movable (measured: in `random:l:101`, 45-s sessions covered 28–32 m of the mapping
/// session's 76 m).
fn plan(quick: bool, seed: u64) -> Vec<PlannedSession> {
    let (m, r, c) = if quick { (30.0, 30.0, 12.0) } else { (120.0, 120.0, 45.0) };
    let s = seed * 10;
    vec![
        PlannedSession { kind: SessionKind::Mapping, seed: s + 1, duration_s: m },
        PlannedSession { kind: SessionKind::Refinement, seed: s + 2, duration_s: r },
        PlannedSession { kind: SessionKind::Refinement, seed: s + 3, duration_s: r },
        PlannedSession { kind: SessionKind::Crowd, seed: s + 4, duration_s: c },
    ]
}

/// The kind of world `k` of the table: offices, L and T in turn.
fn kind_of(k: usize) -> FloorKind {
    [FloorKind::Offices, FloorKind::L, FloorKind::T][k % 3]
}

/// The goals `row` misses.
fn failures(row: &WorldRow) -> Vec<String> {
    let mut out = Vec::new();
    let names = ["ground", "permanent", "movable", "dynamic"];
    let mins = [GOALS.ground, GOALS.permanent, GOALS.movable, GOALS.dynamic];
    // movable is judged on what the pipeline can know, when the map's sessions say it
    let mut iou = row.iou;
    if row.movable_knowable.is_some() {
        iou[2] = row.movable_knowable;
    }
    let names = names.map(|n| if n == "movable" && row.movable_knowable.is_some() { "knowable movable" } else { n });
    for ((name, min), iou) in names.iter().zip(mins).zip(iou) {
        match iou {
            Some(v) if v < min => out.push(format!("{name} IoU {v:.3} < {min:.2}")),
            // no truth point of the class in view: nothing to measure, nothing missed
            _ => {}
        }
    }
    if row.uncertain > GOALS.uncertain {
        out.push(format!("uncertain {:.1} % > {:.0} %", 100.0 * row.uncertain, 100.0 * GOALS.uncertain));
    }
    match row.loc_ate_m {
        Some(a) if a > ATE_GOAL_M => {
            out.push(format!("localization ATE {:.1} cm > {:.0} cm", a * 100.0, ATE_GOAL_M * 100.0))
        }
        None => out.push("no localization ATE".into()),
        _ => {}
    }
    out
}

/// Runs the experiment.
pub fn run_generalize(a: &GeneralizeOptions, obs: &dyn Observer) -> Result<GeneralizeReport> {
    let _lock = foresee_io::lock::WriterLock::acquire(&a.out, &foresee_io::lock::this_command())?;
    if a.worlds == 0 {
        crate::refuse!("--worlds must be at least 1");
    }
    let runs = a.runs.unwrap_or(if a.quick { 1 } else { 2 }).max(1);
    obs.line(&format!(
        "foresee experiment generalize → {}: {} worlds from seed {}, {runs} navigation runs per method",
        a.out.display(),
        a.worlds,
        a.seed
    ));
    let mut rows = Vec::new();
    for k in 0..a.worlds {
        let seed = a.seed + k as u64;
        let kind = kind_of(k);
        let spec = format!("random:{}:{seed}", kind.name());
        obs.line(&format!("[{}/{}] {spec}", k + 1, a.worlds));
        let dir = a.out.join(format!("world_{}_{seed}", kind.name()));
        let done = dir.join("world.json");
        let stored: Option<WorldRow> = std::fs::read_to_string(&done).ok().and_then(|t| serde_json::from_str(&t).ok());
        if let Some(mut r) = stored {
            obs.line("  done before, skipped");
            // the goals as they are now, on the stored measurements
            r.failures = failures(&r);
            rows.push(r);
            continue;
        }
        // a world where a stage fails is a result too: its row names the failure
        let row = run_world(&spec, &dir, a, runs, obs).unwrap_or_else(|e| {
            let why = error_chain(&e);
            obs.warn(&format!("{spec}: {why}"));
            WorldRow {
                spec: spec.clone(),
                kind: kind.name().to_string(),
                rooms: 0,
                slam_ate_m: None,
                loc_ate_m: None,
                iou: [None; 4],
                movable_knowable: None,
                never_absent_share: None,
                uncertain: 0.0,
                nav: Vec::new(),
                failures: vec![format!("the pipeline failed: {why}")],
            }
        });
        // a failed world is tried again by the next run
        if !row.failures.iter().any(|f| f.starts_with("the pipeline failed")) {
            write_json(&done, &serde_json::to_value(&row)?)?;
        }
        rows.push(row);
    }
    let markdown = markdown(&rows, a, runs);
    let path = a.out.join("table.md");
    write_text(&path, &markdown)?;
    write_json(&a.out.join("table.json"), &serde_json::to_value(&rows)?)?;
    Ok(GeneralizeReport { worlds: rows, markdown, path })
}

/// `e` and its causes, `: `-separated.
fn error_chain(e: &crate::PipelineError) -> String {
    let mut parts = vec![e.to_string()];
    let mut source = std::error::Error::source(e);
    while let Some(c) = source {
        parts.push(c.to_string());
        source = c.source();
    }
    parts.join(": ")
}

/// The whole pipeline in one world.
fn run_world(spec: &str, dir: &Path, a: &GeneralizeOptions, runs: usize, obs: &dyn Observer) -> Result<WorldRow> {
    let (name, world) = foresee_sim::world::generated_world(spec)
        .ok_or_else(|| crate::PipelineError::refused(format!("'{spec}' is not a generated world")))??;
    let root = dir.join("data");
    let dataset = Dataset::create(&root)?;
    let sessions = plan(a.quick, world_seed(spec));
    let density = a.density_per_m2;
    let imperfect = a.imperfect;
    let adjust = |o: &mut RecordOptions| {
        if o.kind == SessionKind::Crowd {
            o.density_per_m2 = Some(density);
        }
        if imperfect {
            o.lidar.imperfections = foresee_lidar::Imperfections::realistic();
        }
    };
    let recorded = record_sessions(&dataset, &name, &world, &sessions, &adjust, "", obs)?;
    let names: Vec<String> = recorded.iter().map(|r| r.session.clone()).collect();
    let (mapping, crowd) = (names[0].clone(), names[3].clone());
    // PointMap: SLAM of the mapping session, localization of the crowd session on its map
    let map_dir = dataset.map_dir(&mapping);
    let slam = SlamRun { out: Some(map_dir.clone()), ..SlamRun::new(&root, &mapping) };
    let slam = run_slam(&slam, obs).within("SLAM of the mapping session")?;
    obs.line(&format!("  {}", slam.summary_line()));
    let map = slam.outputs.2.clone().ok_or_else(|| crate::PipelineError::refused("SLAM wrote no map"))?;
    let loc = SlamRun { map: Some(map), out: Some(dir.join("localization")), ..SlamRun::new(&root, &crowd) };
    let loc = run_slam(&loc, obs).within("localization of the crowd session")?;
    obs.line(&format!("  {}", loc.summary_line()));
    // the annotation map and the crowd session's labels
    let plan = AnnotationPlan { ray_every: 1, mapping_poses: Some(map_dir.join("traj_slam.ply")) };
    let ann = annotation_stage(&dataset, &mapping, &dir.join("annotation"), std::slice::from_ref(&crowd), &plan, obs)?;
    let ann = ann.into_iter().next().ok_or_else(|| crate::PipelineError::refused("no annotated session"))?;
    // a short closed-loop comparison in the world
    let nav = navigate(&name, &world, &dir.join("nav"), runs, density, obs)?;
    let mut row = WorldRow {
        spec: spec.to_string(),
        kind: spec.split(':').nth(1).unwrap_or("").to_string(),
        rooms: world.rooms.iter().filter(|r| r.name.starts_with("room")).count(),
        slam_ate_m: slam.metrics.as_ref().map(|m| m.0.rmse_m),
        loc_ate_m: loc.metrics.as_ref().map(|m| m.0.rmse_m),
        iou: [0, 1, 2, 3].map(|i| ann.classes.get(i).and_then(|c| c.iou)),
        movable_knowable: ann.movable_knowable.as_ref().and_then(|c| c.iou),
        never_absent_share: ann
            .classes
            .get(2)
            .filter(|c| c.truth_points > 0 && ann.movable_knowable.is_some())
            .map(|c| ann.never_absent_movable as f64 / c.truth_points as f64),
        uncertain: ann.uncertain_fraction,
        nav,
        failures: Vec::new(),
    };
    row.failures = failures(&row);
    Ok(row)
}

/// The seed at the end of a spec.
fn world_seed(spec: &str) -> u64 {
    spec.rsplit(':').next().and_then(|s| s.parse().ok()).unwrap_or(0)
}

/// NoPreds, LinSOGM and GtSOGM in `world`, `runs` runs each, on a tour of its open space
/// (the lobby and the corridor ends, not the rooms: a 1.5 m doorway and a desk leave the
/// planner too little room, see the results page).
fn navigate(
    name: &str,
    world: &foresee_sim::World,
    dir: &Path,
    runs: usize,
    density: f64,
    obs: &dyn Observer,
) -> Result<Vec<NavRow>> {
    use foresee_nav::experiment::{ExperimentConfig, run_experiment_with};
    let methods: Vec<foresee_nav::Method> = ["NoPreds", "LinSOGM", "GtSOGM"]
        .iter()
        .map(|m| m.parse().map_err(crate::PipelineError::Refused))
        .collect::<Result<_>>()?;
    let mut open = world.clone();
    let mut tour: Vec<[f64; 2]> =
        world.goals.iter().filter(|g| !g.name.starts_with("room")).map(|g| g.position).collect();
    tour.push(world.robot.position);
    open.tour.waypoints = tour;
    let cfg = ExperimentConfig {
        world: name.to_string(),
        world_toml: Some(open.to_toml()),
        methods,
        runs,
        density_per_m2: density,
        ..ExperimentConfig::default()
    };
    let total = (runs * cfg.methods.len()) as u64;
    let task = std::sync::Mutex::new(Task::new(obs, "  navigation runs", total, "runs"));
    let results = run_experiment_with(&cfg, Some(dir), None, &|p| {
        if let Ok(mut t) = task.lock() {
            t.set(p.done as u64, total);
        }
    })?;
    drop(task);
    let md = foresee_nav::report::markdown_table(&results);
    write_text(&dir.join("summary.md"), &md)?;
    Ok(results
        .summaries
        .iter()
        .map(|s| NavRow {
            method: s.method.to_string(),
            runs: s.runs,
            reached: s.reached,
            t_f_s: s.stats[0].mean,
            collision_pct: s.stats[1].mean,
            risk_pct: s.stats[2].mean,
        })
        .collect())
}

fn f3(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.3}"))
}

fn cm(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{:.1}", 100.0 * x))
}

/// Mean, sample standard deviation, min and max of the values present.
fn spread(values: impl Iterator<Item = Option<f64>>) -> Option<(f64, f64, f64, f64)> {
    let v: Vec<f64> = values.flatten().collect();
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
    Some((
        mean,
        sd,
        v.iter().copied().fold(f64::INFINITY, f64::min),
        v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    ))
}

/// The tables: every world, the spread over worlds, the failing worlds, then one section per world.
fn markdown(rows: &[WorldRow], a: &GeneralizeOptions, runs: usize) -> String {
    let mut md = format!(
        "Generated worlds {}..{} (seed {}; kinds offices, L, T in turn), crowd {:.2} /m², {} navigation run(s) \
         per method. IoU of the crowd session's automatic labels against the truth; ATE of PointMap (SLAM of the \
         mapping session, localization of the crowd session on its map). Goals: ground ≥ {:.2}, permanent ≥ \
         {:.2}, movable ≥ {:.2}, dynamic ≥ {:.2}, uncertain ≤ {:.0} %, localization ATE ≤ {:.0} cm. Movable \
         (knowable): the movable IoU without the truth points that stood on a table or chair of every mapping \
         and refinement session (never absent, so permanent by the method's definition), with their share \
         of the movable truth; the movable goal is judged on it.\n\n\
         | World | Rooms | SLAM ATE (cm) | Loc. ATE (cm) | Ground | Permanent | Movable | Movable (knowable) | \
         Dynamic | Uncertain | NoPreds %C / %R / T_f | LinSOGM %C / %R / T_f | GtSOGM %C / %R / T_f | Goals |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---|---|\n",
        a.seed,
        a.seed + a.worlds as u64 - 1,
        a.seed,
        a.density_per_m2,
        runs,
        GOALS.ground,
        GOALS.permanent,
        GOALS.movable,
        GOALS.dynamic,
        100.0 * GOALS.uncertain,
        100.0 * ATE_GOAL_M
    );
    let nav_cell = |r: &WorldRow, m: &str| {
        r.nav.iter().find(|n| n.method == m).map_or_else(
            || "-".into(),
            |n| format!("{:.1} / {:.1} / {:.0} ({}/{})", n.collision_pct, n.risk_pct, n.t_f_s, n.reached, n.runs),
        )
    };
    for r in rows {
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1} % | {} | {} | {} | {} |\n",
            r.spec,
            r.rooms,
            cm(r.slam_ate_m),
            cm(r.loc_ate_m),
            f3(r.iou[0]),
            f3(r.iou[1]),
            f3(r.iou[2]),
            match (r.movable_knowable, r.never_absent_share) {
                (Some(v), Some(share)) => format!("{v:.3} ({:.0} % never absent)", 100.0 * share),
                (v, _) => f3(v),
            },
            f3(r.iou[3]),
            100.0 * r.uncertain,
            nav_cell(r, "NoPreds"),
            nav_cell(r, "LinSOGM"),
            nav_cell(r, "GtSOGM"),
            if r.failures.is_empty() { "all met".into() } else { format!("{} missed", r.failures.len()) },
        );
    }
    md +=
        "\nSpread over the worlds (mean ± sample standard deviation [min, max]):\n\n| Quantity | Value |\n|---|---|\n";
    let mut line = |name: &str, s: Option<(f64, f64, f64, f64)>, scale: f64, d: usize| {
        let v = s.map_or_else(
            || "-".into(),
            |(m, sd, lo, hi)| {
                format!("{:.d$} ± {:.d$} [{:.d$}, {:.d$}]", m * scale, sd * scale, lo * scale, hi * scale)
            },
        );
        md += &format!("| {name} | {v} |\n");
    };
    line("SLAM ATE (cm)", spread(rows.iter().map(|r| r.slam_ate_m)), 100.0, 1);
    line("Localization ATE (cm)", spread(rows.iter().map(|r| r.loc_ate_m)), 100.0, 1);
    for (i, c) in ["Ground", "Permanent", "Movable", "Dynamic"].iter().enumerate() {
        line(&format!("{c} IoU"), spread(rows.iter().map(|r| r.iou[i])), 1.0, 3);
        if i == 2 {
            line("Movable IoU (knowable)", spread(rows.iter().map(|r| r.movable_knowable)), 1.0, 3);
        }
    }
    line("Uncertain (%)", spread(rows.iter().map(|r| Some(r.uncertain))), 100.0, 1);
    for m in ["NoPreds", "LinSOGM", "GtSOGM"] {
        let get = |f: fn(&NavRow) -> f64| spread(rows.iter().map(|r| r.nav.iter().find(|n| n.method == m).map(f)));
        line(&format!("{m} %C"), get(|n| n.collision_pct), 1.0, 1);
        line(&format!("{m} %R"), get(|n| n.risk_pct), 1.0, 1);
        line(&format!("{m} T_f (s)"), get(|n| n.t_f_s), 1.0, 0);
    }
    let failing: Vec<&WorldRow> = rows.iter().filter(|r| !r.failures.is_empty()).collect();
    md += &format!(
        "\n{} of {} worlds meet every annotation and localization goal measured in them.\n",
        rows.len() - failing.len(),
        rows.len()
    );
    if !failing.is_empty() {
        md += "\nWorlds that miss a goal:\n\n";
        for r in failing {
            md += &format!("- {}: {}\n", r.spec, r.failures.join("; "));
        }
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(iou: [Option<f64>; 4], uncertain: f64, loc: Option<f64>) -> WorldRow {
        WorldRow {
            spec: "random:l:1".into(),
            kind: "l".into(),
            rooms: 4,
            slam_ate_m: Some(0.02),
            loc_ate_m: loc,
            iou,
            movable_knowable: None,
            never_absent_share: None,
            uncertain,
            nav: vec![NavRow {
                method: "GtSOGM".into(),
                runs: 2,
                reached: 2,
                t_f_s: 100.0,
                collision_pct: 0.5,
                risk_pct: 10.0,
            }],
            failures: Vec::new(),
        }
    }

    #[test]
    fn failures_name_each_missed_goal_with_its_value() {
        let ok = row([Some(0.99), Some(0.97), Some(0.8), Some(0.9)], 0.02, Some(0.03));
        assert!(failures(&ok).is_empty(), "{:?}", failures(&ok));
        let bad = row([Some(0.99), Some(0.97), Some(0.36), None], 0.12, Some(0.25));
        let f = failures(&bad);
        assert_eq!(f.len(), 3, "no dynamic truth point is not a miss: {f:?}");
        assert!(f[0].contains("movable IoU 0.360 < 0.70"), "{f:?}");
        assert!(f[1].contains("uncertain 12.0 % > 10 %"), "{f:?}");
        assert!(f[2].contains("localization ATE 25.0 cm > 10 cm"), "{f:?}");
    }

    #[test]
    fn the_movable_goal_is_judged_on_what_the_pipeline_can_know() {
        let mut r = row([Some(0.99), Some(0.97), Some(0.10), Some(0.9)], 0.02, Some(0.03));
        r.movable_knowable = Some(0.85);
        r.never_absent_share = Some(0.6);
        assert!(failures(&r).is_empty(), "{:?}", failures(&r));
        r.movable_knowable = Some(0.5);
        assert_eq!(failures(&r), ["knowable movable IoU 0.500 < 0.70"]);
        r.failures = failures(&r);
        let md = markdown(&[r], &GeneralizeOptions { worlds: 1, seed: 1, ..GeneralizeOptions::default() }, 2);
        assert!(md.contains("| 0.100 | 0.500 (60 % never absent) | 0.900 |"), "{md}");
        assert!(md.contains("| Movable IoU (knowable) | 0.500 ± 0.000 [0.500, 0.500] |"), "{md}");
    }

    #[test]
    fn the_table_has_a_row_per_world_the_spread_and_the_failing_worlds() {
        let mut a = row([Some(0.99), Some(0.97), Some(0.8), Some(0.9)], 0.02, Some(0.03));
        let mut b = row([Some(0.97), Some(0.95), Some(0.4), Some(0.8)], 0.04, Some(0.05));
        b.spec = "random:t:2".into();
        a.failures = failures(&a);
        b.failures = failures(&b);
        let opts = GeneralizeOptions { worlds: 2, seed: 1, ..GeneralizeOptions::default() };
        let md = markdown(&[a, b], &opts, 2);
        assert!(
            md.contains("| random:l:1 | 4 | 2.0 | 3.0 | 0.990 | 0.970 | 0.800 | - | 0.900 | 2.0 % | - | - |"),
            "{md}"
        );
        assert!(md.contains("0.5 / 10.0 / 100 (2/2) | all met |"), "{md}");
        assert!(md.contains("| Movable IoU | 0.600 ± 0.283 [0.400, 0.800] |"), "{md}");
        assert!(md.contains("1 of 2 worlds meet every"), "{md}");
        assert!(md.contains("- random:t:2: movable IoU 0.400 < 0.70"), "{md}");
    }

    #[test]
    fn worlds_cycle_through_the_plan_kinds_and_sessions_have_their_own_seeds() {
        assert_eq!([0, 1, 2, 3].map(kind_of), [FloorKind::Offices, FloorKind::L, FloorKind::T, FloorKind::Offices]);
        let p = plan(false, 7);
        assert_eq!(p.len(), 4);
        assert_eq!(p.iter().map(|s| s.seed).collect::<Vec<_>>(), [71, 72, 73, 74]);
        assert_eq!(world_seed("random:l:123"), 123);
    }
}
