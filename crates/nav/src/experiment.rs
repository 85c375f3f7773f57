//! The paper's simulation protocol (§VI, reference §9.3): every method on the same seeds
//! (furniture and Flow-Follower crowd drawn per seed), runs in parallel, resumable.
//!
//! Run `i` uses seed `seed0 + i` for the furniture (`World::instantiate`), the crowd, the
//! odometry and the lidar noise. LinSOGM and GtSOGM runs replay the crowd recorded for
//! that seed ([`CrowdRecord`]); the others simulate it live. Each finished run is one
//! small JSON file `runs/<method>/run_<i>.json` written atomically, with a fingerprint of
//! everything that defines it; a later call with the same directory loads matching files
//! instead of running again. Results do not depend on the thread count.

use crate::closed_loop::{CrowdSource, RunOutcome, RunSetup, StageTimings, run_navigation, standard_predictor};
use crate::config::{Method, NavConfig};
use crate::crowd_record::CrowdRecord;
use crate::error::NavError;
use crate::global::GlobalPlanner;
use crate::metrics::NavMetrics;
use crate::observe::GroundTruthLocalization;
use crate::predict::PredictionSource;
use crate::replay::RunTrace;
use foresee_sim::{World, WorldInstance, builtin_world};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// An experiment: methods × runs in one world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExperimentConfig {
    /// Built-in world name (`atrium`, `hall`), or the label of `world_toml`. Default `atrium`.
    pub world: String,
    /// A world description (TOML text, `worlds/README.md`) used instead of the built-in one.
    pub world_toml: Option<String>,
    /// Methods. Default the paper's five (Figs. 10–11).
    pub methods: Vec<Method>,
    /// Runs per method. Default 20 (paper §VI-B).
    pub runs: usize,
    /// Crowd density, actors per m². Default 0.14 (Flow2, reference §9.3).
    pub density_per_m2: f64,
    /// Seed of run 0; run i uses `seed0 + i`. Default 1.
    pub seed0: u64,
    /// The closed loop's parameters.
    pub nav: NavConfig,
    /// Worker threads (0: rayon's default). Results do not depend on it. Default 0.
    pub threads: usize,
    /// Store a trace per run (`traces/<method>/run_<i>.json`) for replay GIFs. Default false.
    pub record_traces: bool,
    /// What defines the DeepSOGM predictor (e.g. the checkpoint's digest and the prediction
    /// rate): part of the fingerprint of DeepSOGM runs, so that runs of another network are
    /// not reused. Default none.
    pub predictor_id: Option<String>,
    /// What defines the calibration of `DeepSOGM_cal` (the digest of `calibration.json`):
    /// part of the fingerprint of its runs only. Default none.
    pub calibration_id: Option<String>,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        ExperimentConfig {
            world: "atrium".into(),
            world_toml: None,
            methods: Method::paper_comparison(),
            runs: 20,
            density_per_m2: 0.14,
            seed0: 1,
            nav: NavConfig::default(),
            threads: 0,
            record_traces: false,
            predictor_id: None,
            calibration_id: None,
        }
    }
}

impl ExperimentConfig {
    /// The world description.
    pub fn load_world(&self) -> Result<World, NavError> {
        Ok(match &self.world_toml {
            Some(text) => World::from_toml(text, &self.world)?,
            None => builtin_world(&self.world)?,
        })
    }

    /// The closed-loop parameters with this experiment's density.
    pub fn resolved_nav(&self) -> NavConfig {
        let mut nav = self.nav.clone();
        nav.sim.crowd.density_per_m2 = self.density_per_m2;
        if self.density_per_m2 == 0.0 {
            nav.sim.crowd.density_jitter_per_m2 = 0.0;
        }
        nav
    }
}

/// One finished run, as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    /// Method.
    pub method: Method,
    /// Run index.
    pub run: usize,
    /// Seed.
    pub seed: u64,
    /// Fingerprint of what defines the run (config, world, method, seed).
    pub fingerprint: String,
    /// Metrics.
    pub metrics: NavMetrics,
    /// Simulated time at the end, s.
    pub sim_time_s: f64,
    /// Timeout, s.
    pub timeout_s: f64,
    /// Control cycles.
    pub cycles: u64,
    /// Cycles with a planner failure.
    pub planner_failures: u64,
    /// Cycles waiting for the first released SOGM.
    pub waiting_cycles: u64,
    /// Robot–obstacle contacts (simulator steps refused).
    pub contacts: u64,
    /// Global re-plans.
    pub replans: u64,
    /// Wall time per stage (not deterministic).
    pub timings: StageTimings,
}

impl RunRecord {
    /// Equal apart from the wall times.
    pub fn same_result(&self, other: &RunRecord) -> bool {
        RunRecord { timings: StageTimings::default(), ..self.clone() }
            == RunRecord { timings: StageTimings::default(), ..other.clone() }
    }
}

/// What the caller hears after each run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Runs finished (or loaded) so far.
    pub done: usize,
    /// Runs in the experiment.
    pub total: usize,
    /// The run just finished.
    pub method: Method,
    /// Its index.
    pub run: usize,
    /// True when it was loaded from the directory.
    pub loaded: bool,
}

/// What a DeepSOGM factory gets to build a run's predictor.
#[derive(Debug, Clone, Copy)]
pub struct RunContext<'a> {
    /// The method (DeepSOGM or an ablation of it).
    pub method: Method,
    /// Run seed.
    pub seed: u64,
    /// World instance.
    pub world: &'a WorldInstance,
    /// Parameters.
    pub config: &'a NavConfig,
}

/// Builds DeepSOGM predictors (the network plugs in here).
pub type SourceFactory = dyn Fn(&RunContext<'_>) -> Result<Box<dyn PredictionSource>, NavError> + Sync;

/// All runs of an experiment and their summaries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentResults {
    /// The configuration.
    pub config: ExperimentConfig,
    /// Every run, ordered by method (config order) then run index.
    pub runs: Vec<RunRecord>,
    /// Per-method summaries, in config order.
    pub summaries: Vec<crate::report::MethodSummary>,
}

/// FNV-1a, 64 bits, of `bytes` (run fingerprints; also the DeepSOGM checkpoint digest).
pub fn fnv64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// FNV-1a, 64 bits, as 16 hex digits.
fn fnv_hex(text: &str) -> String {
    format!("{:016x}", fnv64(text.as_bytes()))
}

fn fingerprint(cfg: &ExperimentConfig, nav: &NavConfig, method: Method, seed: u64) -> String {
    let mut key = serde_json::json!({
        "world": cfg.world, "world_toml": cfg.world_toml, "nav": nav, "method": method, "seed": seed,
        "version": env!("CARGO_PKG_VERSION"),
    });
    if method.source == crate::config::Source::DeepSogm {
        key["predictor"] = serde_json::json!(cfg.predictor_id);
    }
    if method.ablation == crate::config::Ablation::Calibrated {
        key["calibration"] = serde_json::json!(cfg.calibration_id);
    }
    fnv_hex(&key.to_string())
}

/// Path of a run's JSON file in `dir`.
pub fn run_path(dir: &Path, method: Method, run: usize) -> PathBuf {
    dir.join("runs").join(method.to_string()).join(format!("run_{run:03}.json"))
}

/// Path of a run's trace in `dir`.
pub fn trace_path(dir: &Path, method: Method, run: usize) -> PathBuf {
    dir.join("traces").join(method.to_string()).join(format!("run_{run:03}.json"))
}

fn json_err(path: &Path, e: impl std::fmt::Display) -> NavError {
    NavError::Json { path: path.to_path_buf(), reason: e.to_string() }
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<String, NavError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| json_err(path, e))?;
    foresee_io::atomic::write_bytes_atomic(path, text.as_bytes())
        .map_err(|cause| NavError::Io { path: path.to_path_buf(), cause })?;
    Ok(text)
}

fn load_run(path: &Path, fingerprint: &str) -> Option<RunRecord> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str::<RunRecord>(&text).ok().filter(|r| r.fingerprint == fingerprint)
}

/// Prepares and runs one (method, seed): instance, crowd record (replay methods),
/// predictor. The building block of [`run_experiment`], also for single runs.
pub fn run_one(
    world: &World,
    nav: &NavConfig,
    method: Method,
    seed: u64,
    deep: Option<&SourceFactory>,
    record_trace: bool,
) -> Result<(RunOutcome, Arc<WorldInstance>), NavError> {
    let instance = Arc::new(world.instantiate_with(seed, &nav.sim.flow)?);
    let crowd = if method.source.replays_actors() {
        let global = GlobalPlanner::new(&instance, nav)?;
        let start = [instance.robot_start.x, instance.robot_start.y];
        let goals: Vec<[f64; 2]> = instance.tour.iter().map(|p| [p.x, p.y]).collect();
        let tour_m = global.tour_length(start, &goals)?;
        let timeout_s = (nav.timeout_factor * tour_m / nav.planner.teb.max_vel_x).max(nav.timeout_min_s);
        let horizon_s = nav.prediction.geometry.t_steps as f64 * nav.prediction.geometry.dt_s;
        let steps = (nav.control_period_s * nav.sim.rate_hz).round().max(1.0) as usize;
        let record = CrowdRecord::simulate(instance.clone(), nav.sim, seed, timeout_s + horizon_s + 1.0, steps)?;
        CrowdSource::Replay(Arc::new(record))
    } else {
        CrowdSource::Live
    };
    let record = match &crowd {
        CrowdSource::Replay(r) => Some(r.clone()),
        CrowdSource::Live => None,
    };
    let mut predictor = match (method.source, deep) {
        (crate::config::Source::DeepSogm, Some(factory)) => {
            factory(&RunContext { method, seed, world: &instance, config: nav })?
        }
        _ => standard_predictor(method, &instance, nav, record)?,
    };
    let setup = RunSetup { world: instance.clone(), seed, method, config: nav.clone(), crowd, record_trace };
    let outcome = run_navigation(&setup, predictor.as_mut(), &mut GroundTruthLocalization)?;
    Ok((outcome, instance))
}

/// Runs (or loads from `dir`) every run of `cfg`, calling `progress` after each.
pub fn run_experiment(
    cfg: &ExperimentConfig,
    dir: Option<&Path>,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<ExperimentResults, NavError> {
    run_experiment_with(cfg, dir, None, progress)
}

/// [`run_experiment`] with a DeepSOGM predictor factory.
pub fn run_experiment_with(
    cfg: &ExperimentConfig,
    dir: Option<&Path>,
    deep: Option<&SourceFactory>,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<ExperimentResults, NavError> {
    if cfg.runs == 0 || cfg.methods.is_empty() {
        return Err(NavError::Config { field: "runs", reason: "need at least one run and one method".into() });
    }
    if deep.is_none()
        && let Some(m) = cfg.methods.iter().find(|m| m.source == crate::config::Source::DeepSogm)
    {
        return Err(NavError::MissingPredictor { method: m.to_string() });
    }
    let world = cfg.load_world()?;
    let nav = cfg.resolved_nav();
    if let Some(d) = dir {
        write_json(&d.join("experiment.json"), cfg)?;
    }
    // seed-major, taken in order from one queue: an interrupted experiment has about as many
    // runs of every method (the results do not depend on the order)
    let jobs: Vec<(Method, usize)> = (0..cfg.runs).flat_map(|i| cfg.methods.iter().map(move |&m| (m, i))).collect();
    let total = jobs.len();
    let done = AtomicUsize::new(0);
    let job = |&(method, run): &(Method, usize)| -> Result<RunRecord, NavError> {
        let seed = cfg.seed0 + run as u64;
        let fp = fingerprint(cfg, &nav, method, seed);
        let path = dir.map(|d| run_path(d, method, run));
        if let Some(rec) = path.as_deref().and_then(|p| load_run(p, &fp)) {
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            progress(Progress { done: n, total, method, run, loaded: true });
            return Ok(rec);
        }
        let (out, _) = run_one(&world, &nav, method, seed, deep, cfg.record_traces)?;
        let rec = RunRecord {
            method,
            run,
            seed,
            fingerprint: fp,
            metrics: out.metrics,
            sim_time_s: out.sim_time_s,
            timeout_s: out.timeout_s,
            cycles: out.cycles,
            planner_failures: out.planner_failures,
            waiting_cycles: out.waiting_cycles,
            contacts: out.contacts,
            replans: out.replans,
            timings: out.timings,
        };
        // Round-trip through JSON so that fresh and loaded results are bit-identical.
        let text = serde_json::to_string(&rec).map_err(|e| json_err(Path::new("run"), e))?;
        let rec: RunRecord = serde_json::from_str(&text).map_err(|e| json_err(Path::new("run"), e))?;
        if let (Some(d), Some(p)) = (dir, path.as_deref()) {
            if let Some(trace) = out.trace.as_ref() {
                write_json::<RunTrace>(&trace_path(d, method, run), trace)?;
            }
            write_json(p, &rec)?;
        }
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        progress(Progress { done: n, total, method, run, loaded: false });
        Ok(rec)
    };
    // Workers pull jobs in order from a shared counter (runs differ a lot in length) and keep
    // their results; after the first failure no new job starts.
    let next = AtomicUsize::new(0);
    let work = || -> Vec<(usize, Result<RunRecord, NavError>)> {
        use rayon::prelude::*;
        let workers = rayon::current_num_threads().min(jobs.len()).max(1);
        (0..workers)
            .into_par_iter()
            .flat_map_iter(|_| {
                let mut done = Vec::new();
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(j) = jobs.get(k) else { break };
                    let r = job(j);
                    let failed = r.is_err();
                    done.push((k, r));
                    if failed {
                        next.store(jobs.len(), Ordering::Relaxed);
                    }
                }
                done
            })
            .collect()
    };
    let mut finished = if cfg.threads > 0 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.threads)
            .build()
            .map_err(|e| NavError::Config { field: "threads", reason: e.to_string() })?;
        pool.install(work)
    } else {
        work()
    };
    finished.sort_by_key(|(k, _)| *k);
    // jobs start in order, so every job before the first failure has finished: the first error
    // in job order is the one reported
    let mut runs = Vec::with_capacity(jobs.len());
    for (_, r) in finished {
        runs.push(r?);
    }
    if runs.len() < jobs.len() {
        return Err(NavError::Config { field: "runs", reason: "a run did not finish (an earlier run failed)".into() });
    }
    // method-major, as in the tables
    let order = |r: &RunRecord| (cfg.methods.iter().position(|&m| m == r.method).unwrap_or(usize::MAX), r.run);
    runs.sort_by_key(order);
    let summaries = crate::report::summarize(&cfg.methods, &runs);
    Ok(ExperimentResults { config: cfg.clone(), runs, summaries })
}

/// Loads the results stored in `dir` by an earlier [`run_experiment`] (finished runs only).
pub fn load_results(dir: &Path) -> Result<ExperimentResults, NavError> {
    let path = dir.join("experiment.json");
    let text = std::fs::read_to_string(&path).map_err(|cause| NavError::Io { path: path.clone(), cause })?;
    let cfg: ExperimentConfig = serde_json::from_str(&text).map_err(|e| json_err(&path, e))?;
    let nav = cfg.resolved_nav();
    let mut runs = Vec::new();
    for &m in &cfg.methods {
        for i in 0..cfg.runs {
            let fp = fingerprint(&cfg, &nav, m, cfg.seed0 + i as u64);
            if let Some(r) = load_run(&run_path(dir, m, i), &fp) {
                runs.push(r);
            }
        }
    }
    let summaries = crate::report::summarize(&cfg.methods, &runs);
    Ok(ExperimentResults { config: cfg, runs, summaries })
}

/// Renders the stored trace of (`method`, `run`) in `dir` as a GIF at `out` (the world
/// instance is re-created from `experiment.json` and the run's seed).
pub fn render_stored_trace(
    dir: &Path,
    method: Method,
    run: usize,
    out: &Path,
    opts: &crate::replay::ReplayOptions,
) -> Result<(), NavError> {
    let path = dir.join("experiment.json");
    let text = std::fs::read_to_string(&path).map_err(|cause| NavError::Io { path: path.clone(), cause })?;
    let cfg: ExperimentConfig = serde_json::from_str(&text).map_err(|e| json_err(&path, e))?;
    let trace = load_stored_trace(dir, method, run)?;
    let world = cfg.load_world()?.instantiate_with(trace.seed, &cfg.resolved_nav().sim.flow)?;
    crate::replay::render_trace_gif(&trace, &world, out, opts)
}

/// The stored trace of run `run` of `method` in the experiment folder `dir`.
pub fn load_stored_trace(dir: &Path, method: Method, run: usize) -> Result<RunTrace, NavError> {
    let tpath = trace_path(dir, method, run);
    let text = std::fs::read_to_string(&tpath).map_err(|cause| NavError::Io { path: tpath.clone(), cause })?;
    serde_json::from_str(&text).map_err(|e| json_err(&tpath, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The network's id is part of every DeepSOGM run's fingerprint; the calibration's only of
    /// `DeepSOGM_cal`'s, so a new calibration re-runs nothing else.
    #[test]
    fn fingerprints_depend_on_what_defines_the_run() {
        let cfg = ExperimentConfig { predictor_id: Some("net-a".into()), ..ExperimentConfig::default() };
        let nav = cfg.resolved_nav();
        let fp = |cfg: &ExperimentConfig, m: &str| fingerprint(cfg, &nav, m.parse().unwrap(), 1);
        let recal = ExperimentConfig { calibration_id: Some("cal-b".into()), ..cfg.clone() };
        let renet = ExperimentConfig { predictor_id: Some("net-b".into()), ..cfg.clone() };
        for m in ["NoPreds", "GtSOGM", "DeepSOGM"] {
            assert_eq!(fp(&cfg, m), fp(&recal, m), "{m}");
        }
        assert_ne!(fp(&cfg, "DeepSOGM_cal"), fp(&recal, "DeepSOGM_cal"));
        assert_ne!(fp(&cfg, "DeepSOGM"), fp(&renet, "DeepSOGM"));
        assert_ne!(fp(&cfg, "DeepSOGM_cal"), fp(&renet, "DeepSOGM_cal"));
        assert_eq!(fp(&cfg, "GtSOGM"), fp(&renet, "GtSOGM"));
        assert_ne!(fp(&cfg, "DeepSOGM"), fp(&cfg, "DeepSOGM_cal"));
        assert_ne!(fingerprint(&cfg, &nav, "NoPreds".parse().unwrap(), 2), fp(&cfg, "NoPreds"));
    }
}
