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

use std::path::{Path, PathBuf};

use foresee_io::Dataset;
use foresee_net::data::SessionData;
use foresee_net::evaluation::{SogmReport, eval_frames, evaluate};
use foresee_net::inference::data_config_of;
use foresee_net::training::TrainConfig;
use foresee_record::{PlannedSession, RecordOptions, SessionKind};
use foresee_sim::builtin_world;
use serde::{Deserialize, Serialize};

use crate::error::{Result, Within};
use crate::observe::{Observer, Task};
use crate::refuse;
use crate::stages::{AnnotationPlan, TrainData, annotation_stage, record_sessions, train_run, write_json, write_text};

/// How every row is trained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Recipe {
    /// The reference optimiser and schedule.
    #[default]
    Reference,
    /// Warm-up and the weights' moving average.
    Steady,
}

impl Recipe {
    /// Warm-up steps of `steady`.
    pub const WARMUP_STEPS: u64 = 300;
    /// Weight-average decay of `steady`.
    pub const EMA_DECAY: f64 = 0.995;

    /// Sets the recipe's optimiser options on `cfg`.
    fn apply(self, cfg: &mut TrainConfig) {
        if self == Recipe::Steady {
            cfg.optim.warmup_steps = Self::WARMUP_STEPS;
            cfg.optim.ema_decay = Some(Self::EMA_DECAY);
        }
    }

    /// The folder and table name part.
    fn suffix(self) -> &'static str {
        match self {
            Recipe::Reference => "",
            Recipe::Steady => "_steady",
        }
    }
}

/// What the table header says of the training data and recipe.
fn training_note(cfg: &TrainConfig) -> String {
    let mut note = match cfg.sampler.session_frames {
        Some(n) => format!(" (only the first {n} usable frames of each training session)"),
        None => String::new(),
    };
    if let Some(d) = cfg.optim.ema_decay {
        note += &format!(
            ", with a linear learning-rate warm-up over the first {} steps and the moving average of the \
             weights (decay {d}) as the network",
            cfg.optim.warmup_steps
        );
    }
    note
}

/// Parses a budget folder name `EPOCHSxSTEPS`.
fn parse_budget(s: &str) -> Option<(usize, usize)> {
    let (e, st) = s.split_once('x')?;
    Some((e.parse().ok()?, st.parse().ok()?))
}

/// Seeds the row folder `dir` from the same row of the budget folder `from` (a finished or
/// interrupted training, without its evaluation), unless `dir` already has a training.
/// Copied under a temporary name, then renamed, so a crash leaves no half row.
fn continue_row(from: &Path, dir: &Path, name: &str, obs: &dyn Observer) -> Result<()> {
    use foresee_net::training::files;
    if dir.join(files::STATE).exists() {
        return Ok(());
    }
    let Some(leaf) = dir.file_name() else { refuse!("bad row folder {}", dir.display()) };
    let src = from.join(leaf);
    if !src.join(files::STATE).exists() {
        obs.line(&format!("  {name}: not in {}, trained from the start", from.display()));
        return Ok(());
    }
    let tmp = dir.with_extension("partial");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp)?;
    }
    std::fs::create_dir_all(&tmp)?;
    for entry in std::fs::read_dir(&src)? {
        let entry = entry?;
        let file = entry.file_name();
        if entry.file_type()?.is_file() && file != "lifelong.json" {
            std::fs::copy(entry.path(), tmp.join(&file))?;
        }
    }
    if dir.exists() {
        std::fs::remove_dir_all(dir)?;
    }
    std::fs::rename(&tmp, dir)?;
    obs.line(&format!("  {name}: continues from {}", src.display()));
    Ok(())
}

/// One data source: a world, its crowd, and the sessions recorded in it.
struct Source {
    key: &'static str,
    label: &'static str,
    world: &'static str,
    seed: u64,
    density: f64,
    speed_factor: f64,
    mapping_s: f64,
    refine_s: Vec<f64>,
    crowd_s: Vec<f64>,
    /// Length of the held-out session, s (none: a training-only source).
    val_s: Option<f64>,
}

fn sources(quick: bool) -> Vec<Source> {
    let (m, r, c, v) = if quick { (20.0, 10.0, 10.0, 10.0) } else { (120.0, 60.0, 120.0, 60.0) };
    let atrium_crowds = if quick { 2 } else { 4 };
    vec![
        Source {
            key: "A",
            label: "Atrium",
            world: "atrium",
            seed: 300,
            density: 0.14,
            speed_factor: 1.0,
            mapping_s: m,
            refine_s: vec![r; if quick { 1 } else { 2 }],
            crowd_s: vec![c; atrium_crowds],
            val_s: Some(v),
        },
        Source {
            key: "H",
            label: "Hall",
            world: "hall",
            seed: 400,
            density: 0.14,
            speed_factor: 1.0,
            mapping_s: m,
            refine_s: vec![r],
            crowd_s: vec![c; 2],
            val_s: Some(v),
        },
        Source {
            key: "S",
            label: "Atrium, dense fast crowd (0.20 /m², speeds ×1.3)",
            world: "atrium",
            seed: 500,
            density: 0.20,
            speed_factor: 1.3,
            mapping_s: if quick { m } else { 90.0 },
            refine_s: vec![r],
            crowd_s: vec![c; 2],
            val_s: None,
        },
    ]
}

/// The annotated sessions of one source.
struct Prepared {
    root: PathBuf,
    train: Vec<String>,
    val: Option<String>,
}

/// Records, maps and annotates a source (each part skipped when it exists).
fn prepare(src: &Source, root: &Path, obs: &dyn Observer) -> Result<Prepared> {
    let dataset = Dataset::create(root)?;
    let world = builtin_world(src.world)?;
    let planned = |kind, seed, duration_s| PlannedSession { kind, seed, duration_s };
    let mut plan = vec![planned(SessionKind::Mapping, src.seed, src.mapping_s)];
    plan.extend(
        src.refine_s.iter().enumerate().map(|(i, &d)| planned(SessionKind::Refinement, src.seed + 1 + i as u64, d)),
    );
    plan.extend(src.crowd_s.iter().enumerate().map(|(i, &d)| planned(SessionKind::Crowd, src.seed + 10 + i as u64, d)));
    if let Some(v) = src.val_s {
        plan.push(planned(SessionKind::Crowd, src.seed + 30, v));
    }
    let adjust = |opts: &mut RecordOptions| {
        if opts.kind == SessionKind::Crowd {
            opts.density_per_m2 = Some(src.density);
            let c = &mut opts.sim.crowd;
            c.max_speed_mean_mps *= src.speed_factor;
            c.max_speed_clamp_mps[1] *= src.speed_factor;
        }
    };
    let recorded = record_sessions(&dataset, src.world, &world, &plan, &adjust, &format!("{} ", src.key), obs)?;
    let (mut mapping, mut crowds) = (String::new(), Vec::new());
    for (p, s) in plan.iter().zip(recorded) {
        match p.kind {
            SessionKind::Mapping => mapping = s.session,
            SessionKind::Crowd => crowds.push(s.session),
            SessionKind::Refinement => {}
        }
    }
    let plan = AnnotationPlan { ray_every: 1, mapping_poses: None };
    annotation_stage(&dataset, &mapping, &root.join("annotation"), &crowds, &plan, obs)?;
    let val = src.val_s.and_then(|_| crowds.pop());
    Ok(Prepared { root: root.to_path_buf(), train: crowds, val })
}

/// A row to train (or whose training to reuse) and evaluate: its place in the table, its
/// folder, its configuration and data.
struct Job<'a> {
    slot: usize,
    row: &'a Row,
    dir: PathBuf,
    cfg: TrainConfig,
    data: TrainData,
}

/// One row of the table: which sessions of which sources, and their shares.
#[derive(Clone, Debug, PartialEq)]
struct Row {
    name: String,
    /// Per source index: the number of its training sessions used (0: none).
    take: Vec<usize>,
    /// Shares of the used sources, in source order (empty: equal).
    shares: Vec<f64>,
}

/// A1, A12, …, A+H, then A+H with S mixed in at 20, 50 and 80 %.
fn rows(counts: &[usize]) -> Vec<Row> {
    let (a, h, s) = (counts[0], counts[1], counts[2]);
    let mut out: Vec<Row> = (1..=a)
        .map(|n| Row {
            name: format!("A{}", (1..=n).map(|i| i.to_string()).collect::<String>()),
            take: vec![n, 0, 0],
            shares: Vec::new(),
        })
        .collect();
    out.push(Row { name: "A+H".into(), take: vec![a, h, 0], shares: Vec::new() });
    for pct in [20u32, 50, 80] {
        let x = f64::from(pct) / 100.0;
        out.push(Row {
            name: format!("A+H+S {pct} %"),
            take: vec![a, h, s],
            shares: vec![(1.0 - x) / 2.0, (1.0 - x) / 2.0, x],
        });
    }
    out
}

/// The rows named in `wanted` (all when empty), in table order, each with its position in
/// the full table (which names its folder); an unknown name is an error that lists the valid
/// ones.
fn select_rows(all: Vec<Row>, wanted: &[String]) -> Result<Vec<(usize, Row)>> {
    let key = |n: &str| slug(n).to_ascii_lowercase();
    let keys: Vec<String> = all.iter().map(|r| key(&r.name)).collect();
    let mut keep = vec![wanted.is_empty(); all.len()];
    for w in wanted {
        match keys.iter().position(|k| *k == key(w)) {
            Some(i) => keep[i] = true,
            None => {
                let names: Vec<String> = all.iter().map(|r| r.name.replace(' ', "")).collect();
                refuse!("--rows: unknown row {w:?}; the rows are {}", names.join(", "));
            }
        }
    }
    Ok(all.into_iter().enumerate().zip(keep).filter_map(|(r, k)| k.then_some(r)).collect())
}

/// AP (%) of the network on one world's validation session.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct Scores {
    ap_1s: f64,
    ap_2s: f64,
    ap_3s: f64,
    total: f64,
}

/// A finished row.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct RowResult {
    name: String,
    sessions: usize,
    /// Per validation world (source label), the network's scores.
    worlds: Vec<(String, Scores)>,
    /// The same for the baselines of the first row (LinSOGM, GtSOGM), for reference.
    #[serde(default)]
    baselines: Vec<(String, Vec<(String, Scores)>)>,
    /// The `--eval-every` the scores were computed with (results written before it was stored
    /// were all made with the default, 10).
    #[serde(default = "default_eval_every")]
    eval_every: usize,
}

impl Scores {
    fn values(&self) -> [f64; 4] {
        [self.ap_1s, self.ap_2s, self.ap_3s, self.total]
    }

    fn from_values([ap_1s, ap_2s, ap_3s, total]: [f64; 4]) -> Self {
        Self { ap_1s, ap_2s, ap_3s, total }
    }
}

/// The seeds of `--seed`, each once (a repeated seed would train nothing new and count twice
/// in the spread).
fn unique_seeds(seeds: &[u64]) -> Result<Vec<u64>> {
    let mut out: Vec<u64> = Vec::with_capacity(seeds.len());
    for &s in seeds {
        if out.contains(&s) {
            refuse!("--seed: seed {s} is given twice");
        }
        out.push(s);
    }
    if out.is_empty() {
        refuse!("--seed: give at least one seed");
    }
    Ok(out)
}

/// Mean and sample standard deviation (n − 1; 0 for one value) of each score over a list.
fn mean_std(list: &[Scores]) -> ([f64; 4], [f64; 4]) {
    let n = list.len() as f64;
    let mut mean = [0.0; 4];
    for s in list {
        for (m, v) in mean.iter_mut().zip(s.values()) {
            *m += v / n;
        }
    }
    let mut std = [0.0; 4];
    if list.len() > 1 {
        for s in list {
            for ((d, m), v) in std.iter_mut().zip(mean).zip(s.values()) {
                *d += (v - m).powi(2) / (n - 1.0);
            }
        }
        std = std.map(f64::sqrt);
    }
    (mean, std)
}

/// The table over seeds: per row and world, each score's mean ± standard deviation over the
/// seeds that have it (Markdown), and the per-seed values with their mean and deviation
/// (JSON). Rows keep the order of the first seed's table.
fn spread_table(
    per_seed: &[(u64, Vec<RowResult>)],
    worlds: &[String],
    cfg: &TrainConfig,
) -> (String, serde_json::Value) {
    let seeds: Vec<String> = per_seed.iter().map(|(s, _)| s.to_string()).collect();
    let mut md = format!(
        "Lifelong learning (paper Table IV, in our simulator), the spread over training seeds: the `cpu` network \
         trained {} × {} steps on each set of sessions{}, once per seed ({}: sampler seed S, weight seed 41 + S), \
         AP (%) of the dynamic channel on the held-out session of each world, mean ± sample standard deviation \
         over the seeds. A = Atrium (Flow2), H = Hall (Flow2), S = Atrium with a denser, faster crowd mixed in at \
         the given share of the sampled frames.\n\n| Training data | Sessions | Seeds |",
        cfg.epochs,
        cfg.steps_per_epoch,
        training_note(cfg),
        seeds.join(", ")
    );
    for w in worlds {
        md += &format!(" {w} AP@1s | AP@2s | AP@3s | Total |");
    }
    md += "\n|---|---:|---:|";
    md += &"---:|".repeat(4 * worlds.len());
    md += "\n";
    let Some((_, first)) = per_seed.first() else { return (md, serde_json::json!({})) };
    let mut rows_json = Vec::new();
    for row in first {
        let mut cells = String::new();
        let mut worlds_json = serde_json::Map::new();
        let mut n_seeds = 0;
        for w in worlds {
            let found: Vec<(u64, Scores)> = per_seed
                .iter()
                .filter_map(|(seed, rs)| {
                    let r = rs.iter().find(|r| r.name == row.name)?;
                    Some((*seed, r.worlds.iter().find(|(n, _)| n == w)?.1))
                })
                .collect();
            n_seeds = n_seeds.max(found.len());
            if found.is_empty() {
                cells += " - | - | - | - |";
                continue;
            }
            let list: Vec<Scores> = found.iter().map(|(_, s)| *s).collect();
            let (mean, std) = mean_std(&list);
            for (m, d) in mean.iter().zip(std) {
                cells += &format!(" {m:.1} ± {d:.1} |");
            }
            let by_seed: serde_json::Map<String, serde_json::Value> =
                found.iter().map(|(seed, s)| (seed.to_string(), serde_json::json!(s))).collect();
            let (mean, std) = (Scores::from_values(mean), Scores::from_values(std));
            worlds_json.insert(w.clone(), serde_json::json!({ "mean": mean, "std": std, "by_seed": by_seed }));
        }
        md += &format!("| {} | {} | {} |{cells}\n", row.name, row.sessions, n_seeds);
        rows_json.push(serde_json::json!({ "name": row.name, "sessions": row.sessions, "worlds": worlds_json }));
    }
    // The baselines do not depend on the training: the first row's, as in every table.
    if let Some(r) = first.first() {
        for (name, list) in &r.baselines {
            md += &format!("| *{name}* | - | - |{}\n", score_cells(list, worlds));
        }
    }
    let mut json = budget_json(cfg);
    json["seeds"] = serde_json::json!(per_seed.iter().map(|(s, _)| *s).collect::<Vec<_>>());
    json["rows"] = serde_json::json!(rows_json);
    json["baselines"] = serde_json::json!(first.first().map(|r| &r.baselines));
    (md, json)
}

/// The training budget and recipe every table's JSON starts with.
fn budget_json(cfg: &TrainConfig) -> serde_json::Value {
    serde_json::json!({
        "epochs": cfg.epochs,
        "steps_per_epoch": cfg.steps_per_epoch,
        "session_frames": cfg.sampler.session_frames,
        "warmup_steps": cfg.optim.warmup_steps,
        "ema_decay": cfg.optim.ema_decay,
    })
}

/// The default `--eval-every` (outside `--quick`).
const DEFAULT_EVAL_EVERY: usize = 10;

fn default_eval_every() -> usize {
    DEFAULT_EVAL_EVERY
}

fn scores(report: &SogmReport, method: &str) -> Option<Scores> {
    let m = report.methods.iter().find(|m| m.name == method)?;
    let s = report.summary(m, false);
    Some(Scores { ap_1s: 100.0 * s.ap_1s, ap_2s: 100.0 * s.ap_2s, ap_3s: 100.0 * s.ap_3s, total: 100.0 * s.total })
}

/// The four table cells of each world (dashes where `list` lacks it).
fn score_cells(list: &[(String, Scores)], worlds: &[String]) -> String {
    worlds
        .iter()
        .map(|w| match list.iter().find(|(n, _)| n == w) {
            Some((_, s)) => format!(" {:.1} | {:.1} | {:.1} | {:.1} |", s.ap_1s, s.ap_2s, s.ap_3s, s.total),
            None => " - | - | - | - |".into(),
        })
        .collect()
}

fn markdown(results: &[RowResult], worlds: &[String], cfg: &TrainConfig) -> String {
    let mut md = format!(
        "Lifelong learning (paper Table IV, in our simulator): the `cpu` network trained {} × {} steps \
         (seed {}, the same for every row) on each set of sessions{}, AP (%) of the dynamic channel on the held-out session of each \
         world. A = Atrium (Flow2), H = Hall (Flow2), S = Atrium with a denser, faster crowd mixed in at the \
         given share of the sampled frames.\n\n| Training data | Sessions |",
        cfg.epochs,
        cfg.steps_per_epoch,
        cfg.seed,
        training_note(cfg)
    );
    for w in worlds {
        md += &format!(" {w} AP@1s | AP@2s | AP@3s | Total |");
    }
    md += "\n|---|---:|";
    md += &"---:|".repeat(4 * worlds.len());
    md += "\n";
    let cells = |list: &[(String, Scores)]| score_cells(list, worlds);
    for r in results {
        md += &format!("| {} | {} |{}\n", r.name, r.sessions, cells(&r.worlds));
    }
    if let Some(first) = results.first() {
        for (name, list) in &first.baselines {
            md += &format!("| *{name}* | - |{}\n", cells(list));
        }
    }
    md
}

/// What the study is asked to do (`foresee experiment lifelong`).
#[derive(Clone, Debug)]
pub struct LifelongOptions {
    /// Output folder: one dataset root per source, one training folder per row, the table.
    pub out: PathBuf,
    /// Tiny sessions and a few training steps (a smoke test, not results).
    pub quick: bool,
    /// Training epochs of every row (default 12; quick 1).
    pub epochs: Option<usize>,
    /// Steps per epoch (default 50; quick 2).
    pub steps_per_epoch: Option<usize>,
    /// Evaluate every n-th usable frame of the validation sessions (default 10; quick 20).
    pub eval_every: Option<usize>,
    /// Only these rows (case and spaces ignored); all when empty.
    pub rows: Vec<String>,
    /// Start every row without a training of its own from its folder of this shorter budget
    /// `EPOCHSxSTEPS` (same steps per epoch).
    pub continue_from: Option<String>,
    /// Rows trained at the same time.
    pub jobs: usize,
    /// Train on only the first N usable frames of each training session.
    pub session_frames: Option<u64>,
    /// Training seeds, one table each (and a table of the spread when several).
    pub seeds: Vec<u64>,
    /// The training recipe.
    pub recipe: Recipe,
}

impl Default for LifelongOptions {
    fn default() -> Self {
        LifelongOptions {
            out: PathBuf::from("out/lifelong"),
            quick: false,
            epochs: None,
            steps_per_epoch: None,
            eval_every: None,
            rows: Vec::new(),
            continue_from: None,
            jobs: 1,
            session_frames: None,
            seeds: vec![1],
            recipe: Recipe::Reference,
        }
    }
}

/// A table the study wrote: its Markdown, its JSON and the Markdown file.
#[derive(Clone, Debug)]
pub struct Table {
    /// The Markdown table.
    pub markdown: String,
    /// The same as JSON.
    pub json: serde_json::Value,
    /// Where the Markdown was written (the JSON beside it).
    pub path: PathBuf,
}

/// Runs the study; returns its last table (the spread over the seeds when there are several).
pub fn run_lifelong(a: &LifelongOptions, obs: &dyn Observer) -> Result<Table> {
    let _lock = foresee_io::lock::WriterLock::acquire(&a.out, &foresee_io::lock::this_command())?;
    let seeds = unique_seeds(&a.seeds)?;
    let quick = a.quick;
    let mut base = TrainConfig {
        epochs: a.epochs.unwrap_or(if quick { 1 } else { 12 }),
        steps_per_epoch: a.steps_per_epoch.unwrap_or(if quick { 2 } else { 50 }),
        batch_points: 20_000,
        max_batch_frames: 1,
        checkpoint_every: 2,
        val_frames: 4,
        ..TrainConfig::default()
    };
    base.sampler.session_frames = a.session_frames.map(|n| usize::try_from(n).unwrap_or(usize::MAX));
    a.recipe.apply(&mut base);
    // Rows trained on cut sessions, or with another recipe, have folders and tables of their own.
    let variant_suffix = a.session_frames.map(|n| format!("_f{n}")).unwrap_or_default() + a.recipe.suffix();
    let every = a.eval_every.unwrap_or(if quick { 20 } else { DEFAULT_EVAL_EVERY });
    let srcs = sources(quick);
    let counts: Vec<usize> = srcs.iter().map(|s| s.crowd_s.len()).collect();
    let table = select_rows(rows(&counts), &a.rows)?;
    if let Some(f) = &a.continue_from {
        let Some((e, st)) = parse_budget(f) else {
            refuse!("--continue-from {f:?}: expected EPOCHSxSTEPS, e.g. 25x150");
        };
        if st != base.steps_per_epoch || e > base.epochs {
            refuse!(
                "--continue-from {f}: needs the same steps per epoch ({}) and at most {} epochs",
                base.steps_per_epoch,
                base.epochs
            );
        }
    }
    // The sources the rows train on, and every world with a validation session already
    // under --out: the table has a column group for each world there is data for.
    let needed: Vec<bool> = srcs
        .iter()
        .enumerate()
        .map(|(k, s)| {
            table.iter().any(|(_, r)| r.take[k] > 0) || (s.val_s.is_some() && a.out.join(s.world_dir()).is_dir())
        })
        .collect();
    obs.line(&format!("foresee experiment lifelong → {}", a.out.display()));
    obs.line(&format!(
        "[1/3] data: {} sources (recorded, mapped and annotated; skipped when present)",
        needed.iter().filter(|&&n| n).count()
    ));
    let prepared: Vec<Option<Prepared>> = srcs
        .iter()
        .zip(&needed)
        .map(|(s, &n)| {
            if !n {
                return Ok(None);
            }
            obs.line(&format!("  {} = {}", s.key, s.label));
            prepare(s, &a.out.join(s.world_dir()), obs).map(Some)
        })
        .collect::<Result<_>>()?;
    let mut val: Vec<(String, SessionData)> = Vec::new();
    for (s, p) in srcs.iter().zip(&prepared) {
        if let Some((p, v)) = p.as_ref().and_then(|p| Some((p, p.val.as_ref()?))) {
            let sd = SessionData::open(&Dataset::open(&p.root)?, v)?;
            sd.require_annotations()?;
            val.push((s.label.to_string(), sd));
        }
    }
    let worlds: Vec<String> = val.iter().map(|(w, _)| w.clone()).collect();
    let setup = Setup { a, table: &table, prepared: &prepared, val: &val, worlds: &worlds, every };
    let mut per_seed: Vec<(u64, Vec<RowResult>)> = Vec::new();
    let mut last = None;
    for &seed in &seeds {
        let mut cfg = base.clone();
        cfg.seed = seed;
        cfg.net.seed = 41 + seed;
        // Rows trained with another seed than 1 have folders and tables of their own.
        let suffix = if seed == 1 { variant_suffix.clone() } else { format!("{variant_suffix}_s{seed}") };
        if seeds.len() > 1 {
            obs.line(&format!("seed {seed}"));
        }
        let results = train_and_score(&setup, &cfg, &suffix, obs)?;
        let budget = format!("{}x{}{suffix}", cfg.epochs, cfg.steps_per_epoch);
        obs.line("[3/3] table");
        let md = markdown(&results, &worlds, &cfg);
        let mut json = budget_json(&cfg);
        json["seed"] = serde_json::json!(cfg.seed);
        json["rows"] = serde_json::to_value(&results)?;
        // The latest table, and a copy named by its budget that later runs of other budgets keep.
        for name in ["table".to_string(), format!("table_{budget}")] {
            write_text(&a.out.join(format!("{name}.md")), &md)?;
            write_json(&a.out.join(format!("{name}.json")), &json)?;
        }
        if seeds.len() > 1 {
            obs.line(&format!("  seed {seed}: {}", a.out.join(format!("table_{budget}.md")).display()));
        }
        last = Some(Table { markdown: md, json, path: a.out.join("table.md") });
        per_seed.push((seed, results));
    }
    if seeds.len() > 1 {
        let list: Vec<String> = seeds.iter().map(u64::to_string).collect();
        let name = format!("table_{}x{}{variant_suffix}_seeds{}", base.epochs, base.steps_per_epoch, list.join("-"));
        let (md, json) = spread_table(&per_seed, &worlds, &base);
        let path = a.out.join(format!("{name}.md"));
        write_text(&path, &md)?;
        write_json(&a.out.join(format!("{name}.json")), &json)?;
        return Ok(Table { markdown: md, json, path });
    }
    last.ok_or_else(|| crate::PipelineError::refused("no seed to train"))
}

/// What every seed's rows share: the arguments, the rows, the data and the evaluation.
struct Setup<'a> {
    a: &'a LifelongOptions,
    table: &'a [(usize, Row)],
    prepared: &'a [Option<Prepared>],
    val: &'a [(String, SessionData)],
    worlds: &'a [String],
    every: usize,
}

/// Trains (or reuses) and evaluates the rows of one seed's configuration `cfg`, whose
/// folders are `runs/EPOCHSxSTEPS{suffix}`; returns the rows' results in table order.
fn train_and_score(s: &Setup<'_>, cfg: &TrainConfig, suffix: &str, obs: &dyn Observer) -> Result<Vec<RowResult>> {
    let Setup { a, table, prepared, val, worlds, every } = *s;
    let from = a.continue_from.as_ref().map(|f| a.out.join("runs").join(format!("{f}{suffix}")));
    // One folder per training budget: a row trained with another budget is not reused.
    let budget = format!("{}x{}{suffix}", cfg.epochs, cfg.steps_per_epoch);
    let runs = a.out.join("runs").join(&budget);
    let n_jobs = a.jobs.max(1);
    obs.line(&format!(
        "[2/3] training {} networks ({} × {} steps each{}{})",
        table.len(),
        cfg.epochs,
        cfg.steps_per_epoch,
        match cfg.sampler.session_frames {
            Some(n) => format!(", on the first {n} usable frames of each session"),
            None => String::new(),
        },
        if n_jobs > 1 { format!(", {n_jobs} at a time") } else { String::new() }
    ));
    // Rows with a result for this stride and every validation world are reused; the others
    // are trained (a finished training is skipped by train_run) and evaluated.
    let mut results: Vec<Option<RowResult>> = vec![None; table.len()];
    let mut jobs: Vec<Job<'_>> = Vec::new();
    for (slot, (index, row)) in table.iter().enumerate() {
        let dir = runs.join(format!("{index:02}_{}", slug(&row.name)));
        let done: Option<RowResult> =
            std::fs::read_to_string(dir.join("lifelong.json")).ok().and_then(|t| serde_json::from_str(&t).ok());
        if let Some(r) = done {
            let missing: Vec<&str> =
                worlds.iter().filter(|w| !r.worlds.iter().any(|(n, _)| n == *w)).map(String::as_str).collect();
            match (r.eval_every == every, missing.is_empty()) {
                (true, true) => {
                    obs.line(&format!("  {}: exists, skipped", row.name));
                    results[slot] = Some(r);
                    continue;
                }
                // the finished training is reused (train_run skips it); only the evaluation reruns
                (false, _) => {
                    obs.line(&format!("  {}: evaluated every {} frames before, re-evaluating", row.name, r.eval_every))
                }
                (true, false) => {
                    obs.line(&format!("  {}: not evaluated on {} before, re-evaluating", row.name, missing.join(", ")))
                }
            }
        }
        let mut data = TrainData { roots: Vec::new(), sessions: Vec::new(), val: Vec::new() };
        let mut shares = Vec::new();
        for (k, p) in prepared.iter().enumerate() {
            let Some(p) = p else { continue };
            let n = row.take[k].min(p.train.len());
            if n == 0 {
                continue;
            }
            data.roots.push(p.root.clone());
            data.val.extend(p.val.clone());
            data.sessions.extend(p.train[..n].iter().cloned());
            if !row.shares.is_empty() {
                shares.push(row.shares[k]);
            }
        }
        if data.roots.is_empty() {
            refuse!("row {}: no training session", row.name);
        }
        if let Some(from) = &from {
            continue_row(from, &dir, &row.name, obs)?;
        }
        let mut rcfg = cfg.clone();
        rcfg.sampler.shares = shares;
        jobs.push(Job { slot, row, dir, cfg: rcfg, data });
    }
    // Training, `--jobs` rows at a time (each deterministic: the same bytes as one by one).
    let next = std::sync::atomic::AtomicUsize::new(0);
    // One slot per job, filled by the worker that trained it; a slot left empty means its
    // worker panicked.
    let trained: Vec<Option<Result<()>>> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..n_jobs.min(jobs.len()).max(1))
            .map(|_| {
                scope.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(job) = jobs.get(i) else { break };
                        obs.line(&format!("  {} ({} sessions)", job.row.name, job.data.sessions.len()));
                        let label = format!("training {}", job.row.name);
                        out.push((i, train_run(&job.cfg, job.data.clone(), &job.dir, &label, obs)));
                    }
                    out
                })
            })
            .collect();
        let mut slots: Vec<Option<Result<()>>> = jobs.iter().map(|_| None).collect();
        for (i, r) in workers.into_iter().filter_map(|w| w.join().ok()).flatten() {
            slots[i] = Some(r);
        }
        slots
    });
    for (job, r) in jobs.iter().zip(trained) {
        match r {
            Some(Ok(())) => {}
            Some(Err(e)) => return Err(e).within_with(|| format!("row {}", job.row.name)),
            None => refuse!("row {}: its training thread panicked", job.row.name),
        }
    }
    for job in &jobs {
        let model = foresee_net::inference::load_trained(&job.dir)?;
        let data = data_config_of(&job.dir)?;
        let mut worlds_scores = Vec::new();
        let mut baselines: Vec<(String, Vec<(String, Scores)>)> =
            ["LinSOGM", "GtSOGM"].iter().map(|m| ((*m).to_string(), Vec::new())).collect();
        for (w, sd) in val {
            let list = std::slice::from_ref(sd);
            let frames = eval_frames(list, &data, &model.config, every, 0);
            let label = format!("  evaluating {} on {w}", job.row.name);
            let mut task = Task::new(obs, label, frames.len() as u64, "frames");
            let report = evaluate(Some(&model), list, &frames, &data, &model.config, &mut || task.inc())?;
            drop(task);
            if let Some(s) = scores(&report, "SOGM-net") {
                worlds_scores.push((w.clone(), s));
            }
            for (m, l) in &mut baselines {
                if let Some(s) = scores(&report, m) {
                    l.push((w.clone(), s));
                }
            }
        }
        let r = RowResult {
            name: job.row.name.clone(),
            sessions: job.data.sessions.len(),
            worlds: worlds_scores,
            baselines,
            eval_every: every,
        };
        write_json(&job.dir.join("lifelong.json"), &serde_json::to_value(&r)?)?;
        results[job.slot] = Some(r);
    }
    Ok(results.into_iter().flatten().collect())
}

impl Source {
    fn world_dir(&self) -> String {
        format!("data_{}", self.key)
    }
}

fn slug(name: &str) -> String {
    name.chars()
        .filter_map(|c| {
            if c.is_ascii_alphanumeric() {
                Some(c)
            } else if c == '+' {
                Some('p')
            } else {
                None
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_follow_table_iv() {
        let r = rows(&[4, 2, 2]);
        let names: Vec<&str> = r.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["A1", "A12", "A123", "A1234", "A+H", "A+H+S 20 %", "A+H+S 50 %", "A+H+S 80 %"]);
        assert_eq!(r[2].take, vec![3, 0, 0]);
        assert_eq!(r[4].take, vec![4, 2, 0]);
        assert!(r[4].shares.is_empty());
        for (row, x) in r[5..].iter().zip([0.2, 0.5, 0.8]) {
            assert!((row.shares[2] - x).abs() < 1e-12);
            assert!((row.shares.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
        let slugs: std::collections::HashSet<String> = r.iter().map(|r| slug(&r.name)).collect();
        assert_eq!(slugs.len(), r.len(), "row folders must differ");
    }

    #[test]
    fn rows_are_selected_by_name_in_table_order() {
        let all = rows(&[4, 2, 2]);
        let want: Vec<String> = ["a+h", "A1", "A+H+S 50%", "A+H+S80"].iter().map(|s| s.to_string()).collect();
        let sel = select_rows(all.clone(), &want).unwrap();
        let names: Vec<&str> = sel.iter().map(|(_, r)| r.name.as_str()).collect();
        assert_eq!(names, ["A1", "A+H", "A+H+S 50 %", "A+H+S 80 %"]);
        assert_eq!(sel.iter().map(|(i, _)| *i).collect::<Vec<_>>(), [0, 4, 6, 7]);
        assert_eq!(select_rows(all.clone(), &[]).unwrap(), all.iter().cloned().enumerate().collect::<Vec<_>>());
        let e = select_rows(all, &["A5".into()]).unwrap_err().to_string();
        assert!(e.contains("\"A5\"") && e.contains("A1234") && e.contains("A+H+S20%"), "{e}");
    }

    #[test]
    fn spread_is_the_mean_and_sample_deviation_over_seeds() {
        let sc = |v: [f64; 4]| Scores { ap_1s: v[0], ap_2s: v[1], ap_3s: v[2], total: v[3] };
        let (mean, std) = mean_std(&[sc([1.0, 2.0, 3.0, 4.0]), sc([3.0, 4.0, 5.0, 8.0])]);
        assert_eq!(mean, [2.0, 3.0, 4.0, 6.0]);
        let r2 = 2f64.sqrt();
        for (d, want) in std.iter().zip([r2, r2, r2, 2.0 * r2]) {
            assert!((d - want).abs() < 1e-12, "{std:?}");
        }
        assert_eq!(mean_std(&[sc([1.0, 2.0, 3.0, 4.0])]).1, [0.0; 4], "one seed: no spread");
        let row = |name: &str, s: Scores| RowResult {
            name: name.into(),
            sessions: 1,
            worlds: vec![("Atrium".into(), s)],
            baselines: vec![("LinSOGM".into(), vec![("Atrium".into(), sc([9.0; 4]))])],
            eval_every: 10,
        };
        let per_seed = vec![
            (1, vec![row("A1", sc([1.0, 2.0, 3.0, 4.0])), row("A12", sc([5.0; 4]))]),
            (2, vec![row("A1", sc([3.0, 4.0, 5.0, 8.0]))]),
        ];
        let worlds = ["Atrium".to_string(), "Hall".to_string()];
        let (md, json) = spread_table(&per_seed, &worlds, &TrainConfig::default());
        assert!(md.contains("| A1 | 1 | 2 | 2.0 ± 1.4 | 3.0 ± 1.4 | 4.0 ± 1.4 | 6.0 ± 2.8 | - | - | - | - |"), "{md}");
        assert!(md.contains("| A12 | 1 | 1 | 5.0 ± 0.0 |"), "a row of one seed only: {md}");
        assert!(md.contains("| *LinSOGM* | - | - | 9.0 | 9.0 | 9.0 | 9.0 | - | - | - | - |"), "{md}");
        assert_eq!(json["rows"][0]["worlds"]["Atrium"]["by_seed"]["2"]["total"], 8.0);
        assert_eq!(json["rows"][0]["worlds"]["Atrium"]["mean"]["ap_2s"], 3.0);
        assert_eq!(unique_seeds(&[3, 1, 2]).unwrap(), [3, 1, 2]);
        assert!(unique_seeds(&[1, 2, 1]).unwrap_err().to_string().contains("seed 1 is given twice"));
    }

    #[test]
    fn markdown_has_one_column_group_per_world() {
        let s = Scores { ap_1s: 10.0, ap_2s: 5.0, ap_3s: 2.5, total: 7.31 };
        let r = RowResult {
            name: "A1".into(),
            sessions: 1,
            worlds: vec![("Atrium".into(), s)],
            baselines: vec![("LinSOGM".into(), vec![("Hall".into(), s)])],
            eval_every: 10,
        };
        let md = markdown(&[r], &["Atrium".into(), "Hall".into()], &TrainConfig::default());
        assert!(md.contains("| A1 | 1 | 10.0 | 5.0 | 2.5 | 7.3 | - | - | - | - |"), "{md}");
        assert!(md.contains("| *LinSOGM* | - | - | - | - | - | 10.0 | 5.0 | 2.5 | 7.3 |"), "{md}");
    }
}
