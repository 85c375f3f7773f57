//! The training loop (ref §4): batches from the producer thread, the three losses, SGD with
//! the per-epoch schedule, validation AP every epoch, checkpoints (weights, optimiser state,
//! sampler state) every few epochs and on request, exact resumption, a CSV log and a picture
//! of the curves.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::average::WeightAverage;
use crate::batcher::{Batch, BatchLimits, Producer};
use crate::checkpoint::{load_checkpoint, save_checkpoint};
use crate::data::error::io_err;
use crate::data::{DataError, DataResult, RootIndex, SessionData};
use crate::eval::{eval_frames, evaluate};
use crate::loss::{SogmTargets, sogm_loss};
use crate::model::SogmNet;
use crate::sampler::Sampler;
use crate::train_config::{TrainConfig, TrainState};
use crate::train_log::{LogRow, TrainLog, ValRow};

/// Where the data is and what to do.
#[derive(Debug)]
pub struct TrainOptions<'a> {
    /// Training roots, in the order of `sampler.shares`.
    pub roots: Vec<PathBuf>,
    /// Sessions held out for validation (looked up in every root).
    pub val_sessions: Vec<String>,
    /// Training sessions (looked up in every root); empty: every annotated session of each
    /// root (sessions without annotations, such as mapping sessions, are left out).
    pub sessions: Vec<String>,
    /// Output folder: checkpoints, config, logs, curves.
    pub out: PathBuf,
    /// Continue the run saved in `out`.
    pub resume: bool,
    /// Without `resume`, start afresh over a checkpoint in `out` (without: refused).
    pub force: bool,
    /// Start a new run from the weights of this training folder (its `model.bpk`, checked
    /// against its digest and the config): fine-tuning, or a training that goes on in a new
    /// folder with a new schedule. The optimiser, the epoch and the sampler start afresh.
    /// Refused with `resume` (a resumed run has its own weights).
    pub init: Option<PathBuf>,
    /// Set (e.g. by a Ctrl-C handler) to save a checkpoint and stop after the current step.
    pub stop: &'a AtomicBool,
    /// Where the network trains (the CPU by default; a CUDA GPU with the `cuda` feature).
    pub device: crate::ComputeDevice,
    /// How steps compute their gradients (`None`: the host engine on the CPU, burn's on a
    /// GPU; see [`Engine::resolve`]).
    pub engine: Option<Engine>,
}

/// What the loop reports as it goes.
#[derive(Clone, Debug)]
pub enum TrainEvent {
    /// Data indexed: frames per root and how many are dynamic; the step to start from.
    Ready {
        /// `(root, usable frames, dynamic frames)`.
        roots: Vec<(PathBuf, usize, usize)>,
        /// Validation frames.
        val_frames: usize,
        /// First global step of this run.
        start_step: u64,
    },
    /// One optimiser step.
    Step(LogRow),
    /// End-of-epoch validation.
    Validation(ValRow),
    /// A checkpoint was written.
    Checkpoint(PathBuf),
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrainOutcome {
    /// All epochs done.
    Finished,
    /// Stopped on request after this many global steps (checkpoint saved).
    Interrupted(u64),
}

/// File names inside the output folder.
pub mod files {
    /// Model checkpoint stem (`model.bpk` + `model.json`): the network to use, the weight
    /// average when `optim.ema_decay` is set.
    pub const MODEL: &str = "model";
    /// With `optim.ema_decay`, the trained (not averaged) weights, for resumption.
    pub const TRAIN_MODEL: &str = "model_train";
    /// Optimiser state.
    pub const OPTIMIZER: &str = "optimizer.bpk";
    /// [`crate::train_config::TrainState`].
    pub const STATE: &str = "train_state.json";
    /// The resolved [`crate::train_config::TrainConfig`].
    pub const CONFIG: &str = "train_config.toml";
    /// Where the initial weights came from, when a run started from a checkpoint's.
    pub const INIT: &str = "init.json";
    /// Per-step log.
    pub const LOG: &str = "log.csv";
    /// Per-epoch validation log.
    pub const VAL_LOG: &str = "val.csv";
    /// Training curves.
    pub const CURVES: &str = "curves.png";
}

/// How a training step computes its gradients.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Engine {
    /// The host engine ([`crate::host`]): hand-written forward and backward passes on the
    /// CPU's cores, several times faster than burn's autodiff there. CPU only.
    #[default]
    Host,
    /// burn's autodiff on the training device (the reference; the only engine on a GPU).
    Burn,
}

impl Engine {
    /// The names on the command line.
    pub const NAMES: [&str; 2] = ["host", "burn"];

    /// The engine for `device` when none is named: the host engine on the CPU, burn's on a
    /// GPU; a named host engine on a GPU is refused.
    pub fn resolve(named: Option<Engine>, device: crate::ComputeDevice) -> Result<Engine, crate::NetError> {
        match (named, device) {
            (Some(Engine::Host), crate::ComputeDevice::Cuda(_)) => Err(crate::NetError::DeviceUnavailable {
                device: device.to_string(),
                reason: "the host engine trains on the CPU only; use `--engine burn` on a GPU".into(),
            }),
            (Some(e), _) => Ok(e),
            (None, crate::ComputeDevice::Cpu) => Ok(Engine::Host),
            (None, crate::ComputeDevice::Cuda(_)) => Ok(Engine::Burn),
        }
    }
}

impl std::fmt::Display for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Engine::Host => "host",
            Engine::Burn => "burn",
        })
    }
}

impl std::str::FromStr for Engine {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "host" => Ok(Engine::Host),
            "burn" => Ok(Engine::Burn),
            _ => Err(format!("unknown engine `{s}` (known: {})", Engine::NAMES.join(", "))),
        }
    }
}

/// One optimiser step of `model` on a batch with `engine`: the loss values and the updated
/// model. `grads_device` is the model's device without autodiff (where burn's optimiser takes
/// gradients). A non-finite total loss leaves the model as it was (the caller reports it).
#[allow(clippy::too_many_arguments)]
pub fn train_step(
    engine: Engine,
    model: SogmNet,
    optim: &mut burn::optim::ModuleOptimizer,
    input: &crate::host::StepInput<'_>,
    loss: &crate::loss::LossConfig,
    lr: f64,
    rng: &mut impl rand::Rng,
    grads_device: &Device,
) -> crate::Result<(SogmNet, crate::host::LossValues)> {
    let (values, grads) = match engine {
        Engine::Host => {
            let mut host = crate::host::HostNet::new(&model);
            let values = host.step(input, loss, rng)?;
            if !values.total.is_finite() {
                return Ok((model, values));
            }
            let grads = host.gradients(grads_device);
            return Ok((optim.step(lr, host.write(model, false), grads), values));
        }
        Engine::Burn => {
            let device = model.device();
            let b = input.pyramid.batch;
            let (g, steps) = (model.config.grid.size_cells, model.config.propagation.steps);
            let all = Tensor::<5>::from_data(TensorData::new(input.sogm.to_vec(), [b, input.times, 3, g, g]), &device);
            let targets = SogmTargets {
                labels_3d: input.labels_3d.to_vec(),
                now: all.clone().narrow(1, input.now, 1).reshape([b, 3, g, g]),
                future: all.narrow(1, input.now + 1, steps),
            };
            let output = model.forward(input.pyramid)?;
            let parts = sogm_loss(&output, &targets, loss, rng)?;
            let scalar = |t: &Tensor<1>| t.clone().into_scalar::<f32>();
            let values = crate::host::LossValues {
                total: scalar(&parts.total),
                ce_3d: scalar(&parts.ce_3d),
                init: scalar(&parts.init),
                prop: scalar(&parts.prop),
            };
            let grads = values.total.is_finite().then(|| GradientsParams::from_grads(parts.total.backward(), &model));
            (values, grads)
        }
    };
    match grads {
        Some(grads) => Ok((optim.step(lr, model, grads), values)),
        None => Ok((model, values)),
    }
}

/// SplitMix64 of `seed` and `k` (per-step loss RNG seed, parameter ids).
pub(crate) fn mix(seed: u64, k: u64) -> u64 {
    let mut z = seed.wrapping_add(k.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn index_roots(cfg: &TrainConfig, opts: &TrainOptions<'_>) -> DataResult<(Vec<RootIndex>, Vec<SessionData>)> {
    let mut roots = Vec::new();
    let mut val = Vec::new();
    for root in &opts.roots {
        let names = foresee_io::Dataset::open(root)?.sessions()?;
        let here: Vec<String> = opts.val_sessions.iter().filter(|v| names.contains(v)).cloned().collect();
        if !here.is_empty() {
            let r = RootIndex::build(root.clone(), &here, &[], &cfg.data, &cfg.net)?;
            val.extend(r.sessions);
        }
        let train: Vec<String> = if opts.sessions.is_empty() {
            let ds = foresee_io::Dataset::open(root)?;
            let annotated =
                crate::data::annotated_sessions(&ds, names.iter().filter(|n| !opts.val_sessions.contains(n)))?;
            if annotated.is_empty() {
                let validation =
                    crate::data::annotated_sessions(&ds, names.iter().filter(|n| opts.val_sessions.contains(n)))?;
                let reason = if validation.is_empty() {
                    "no annotated session (run `foresee annotate` first)".into()
                } else {
                    format!(
                        "every annotated session is a validation session ({}): leave at least one out of --val-sessions to train on",
                        validation.join(", ")
                    )
                };
                return Err(DataError::NoFrames { what: root.display().to_string(), reason });
            }
            annotated
        } else {
            opts.sessions.iter().filter(|n| names.contains(n)).cloned().collect()
        };
        if !train.is_empty() || opts.sessions.is_empty() {
            let mut r = RootIndex::build(root.clone(), &train, &opts.val_sessions, &cfg.data, &cfg.net)?;
            if let Some(n) = cfg.sampler.session_frames {
                r.keep_first_frames(n);
            }
            roots.push(r);
        }
    }
    for t in &opts.sessions {
        if !roots.iter().any(|r| r.sessions.iter().any(|s| s.name() == t)) {
            return Err(DataError::Option {
                field: "sessions",
                reason: format!("session `{t}` is in none of the roots"),
            });
        }
    }
    if roots.is_empty() {
        return Err(DataError::Option { field: "sessions", reason: "no training session".into() });
    }
    for v in &opts.val_sessions {
        if !val.iter().any(|s| s.name() == v) {
            return Err(DataError::Option {
                field: "val_sessions",
                reason: format!("session `{v}` is in none of the roots"),
            });
        }
    }
    Ok((roots, val))
}

/// Trains (or resumes) and reports through `on_event`.
pub fn train(
    cfg: &TrainConfig,
    opts: &TrainOptions<'_>,
    on_event: &mut dyn FnMut(TrainEvent),
) -> DataResult<TrainOutcome> {
    cfg.validate()?;
    // an unavailable device or engine is refused before anything is written
    let host = opts.device.burn()?;
    let engine = Engine::resolve(opts.engine, opts.device)?;
    let device = host.clone().autodiff();
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let mut model = cfg.net.init(&device)?;
    let mut optim = cfg.optim.init();
    let mut average = cfg.optim.ema_decay.map(|d| WeightAverage::new(d, &model));
    let mut saved = None;
    // one writer at a time on the output folder, for the whole run
    let _lock = foresee_io::lock::WriterLock::acquire(out, &foresee_io::lock::this_command())?;
    recover_checkpoint(out)?;
    if !opts.resume && !opts.force && out.join(files::STATE).exists() {
        return Err(DataError::BadFile {
            path: out.join(files::STATE),
            reason: "a checkpoint is already there: continue it with --resume, or start afresh over it with --force"
                .into(),
        });
    }
    if opts.resume && opts.init.is_some() {
        return Err(DataError::Option {
            field: "init",
            reason: "it starts a new run from other weights, and a resumed run has its own: choose one".into(),
        });
    }
    if opts.resume {
        // the state names the digests of the files it was saved with
        let path = out.join(files::STATE);
        let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
        let state: TrainState = serde_json::from_str(&text)
            .map_err(|e| DataError::BadFile { path: path.clone(), reason: e.to_string() })?;
        verify_checkpoint(out, &state)?;
        // the checkpoint first: a model of another preset is refused before any data is read
        if let Some(d) = cfg.optim.ema_decay {
            model = load_checkpoint(model, &out.join(files::TRAIN_MODEL))?;
            let averaged = load_checkpoint(cfg.net.init(&host)?, &out.join(files::MODEL))?;
            average = Some(WeightAverage::resume(d, averaged));
        } else {
            model = load_checkpoint(model, &out.join(files::MODEL))?;
        }
        let opath = out.join(files::OPTIMIZER);
        optim = optim.load(&opath).map_err(|e| DataError::BadFile { path: opath, reason: e.to_string() })?;
        saved = Some(state);
    } else if let Some(dir) = &opts.init {
        model = load_checkpoint(model, &dir.join(files::MODEL))?;
        average = cfg.optim.ema_decay.map(|d| WeightAverage::new(d, &model));
        write_init_record(out, dir)?;
    }
    let (roots, val_sessions) = index_roots(cfg, opts)?;
    let val = eval_frames(&val_sessions, &cfg.data, &cfg.net, 1, cfg.val_frames);
    let mut sampler = Sampler::for_roots(&cfg.sampler, &roots, cfg.seed)?;
    let mut state = TrainState {
        epoch: 0,
        step_in_epoch: 0,
        global_step: 0,
        sampler: sampler.state.clone(),
        files: Default::default(),
    };
    if let Some(s) = saved {
        sampler.restore(s.sampler.clone())?;
        state = s;
    }
    let cpath = out.join(files::CONFIG);
    foresee_io::atomic::write_bytes_atomic(&cpath, cfg.to_toml().as_bytes()).map_err(io_err(&cpath))?;
    let mut log = TrainLog::open(out, state.global_step, state.epoch, opts.resume)?;
    on_event(TrainEvent::Ready {
        roots: roots.iter().map(|r| (r.root.clone(), r.frames.len(), r.dynamic_count())).collect(),
        val_frames: val.len(),
        start_step: state.global_step,
    });
    let limits = BatchLimits { max_points: cfg.batch_points, max_frames: cfg.max_batch_frames };
    let producer = Producer::spawn(Arc::new(roots), sampler, cfg.data.clone(), cfg.net.clone(), limits, cfg.prefetch);
    let n_all = cfg.data.times(&cfg.net).len();
    let n_past = cfg.data.merged_frames - 1;
    // the host engine keeps the whole run's state between steps, written into burn's objects
    // before each validation and checkpoint
    let mut trainer = (engine == Engine::Host)
        .then(|| crate::host::HostTrainer::new(&model, &optim, average.as_ref(), &cfg.optim, &host));
    let sync = |trainer: &mut Option<crate::host::HostTrainer>,
                model: SogmNet,
                optim: &mut burn::optim::ModuleOptimizer,
                average: &mut Option<WeightAverage>| match trainer {
        Some(t) => t.write(model, optim, average.as_mut(), &host),
        None => model,
    };
    while state.epoch < cfg.epochs {
        while state.step_in_epoch < cfg.steps_per_epoch {
            let lr = cfg.optim.lr_at(state.epoch, state.global_step);
            if opts.stop.load(Ordering::SeqCst) {
                model = sync(&mut trainer, model, &mut optim, &mut average);
                save(out, &model, average.as_ref(), &optim, &state, &mut log)?;
                on_event(TrainEvent::Checkpoint(out.clone()));
                return Ok(TrainOutcome::Interrupted(state.global_step));
            }
            let clock = Instant::now();
            let batch: Batch = producer.next_batch()?;
            let b = batch.pyramid.batch;
            let input = crate::host::StepInput {
                pyramid: &batch.pyramid,
                labels_3d: &batch.labels_3d,
                sogm: &batch.sogm,
                times: n_all,
                now: n_past,
            };
            let mut rng = ChaCha8Rng::seed_from_u64(mix(cfg.seed, state.global_step));
            let parts = match &mut trainer {
                Some(t) => t.step(&input, &cfg.loss, lr, &mut rng, state.global_step + 1)?,
                None => {
                    let (stepped, parts) =
                        train_step(engine, model, &mut optim, &input, &cfg.loss, lr, &mut rng, &host)?;
                    model = stepped;
                    if let Some(a) = &mut average
                        && parts.total.is_finite()
                    {
                        a.update(&model, state.global_step + 1);
                    }
                    parts
                }
            };
            let loss = parts.total;
            if !loss.is_finite() {
                return Err(DataError::NonFiniteLoss {
                    loss,
                    epoch: state.epoch,
                    step: state.global_step,
                    frames: batch.frames.join(", "),
                });
            }
            let row = LogRow {
                epoch: state.epoch,
                step: state.global_step,
                loss,
                ce_3d: parts.ce_3d,
                init: parts.init,
                prop: parts.prop,
                lr,
                frames: b,
                points: batch.pyramid.num_points(),
                step_s: clock.elapsed().as_secs_f64(),
            };
            log.push(&row)?;
            on_event(TrainEvent::Step(row));
            state.global_step += 1;
            state.step_in_epoch += 1;
            state.sampler = batch.next_state;
        }
        model = sync(&mut trainer, model, &mut optim, &mut average);
        // `valid` also merges the batch-norm statistics' pending update (see `save`)
        let trained = model.valid();
        if !val.is_empty() {
            let valid = average.as_ref().map_or(trained, |a| a.model().clone());
            let report = evaluate(Some(&valid), &val_sessions, &val, &cfg.data, &cfg.net, &mut || {})?;
            let m = &report.methods[0];
            let (s, o) = (report.summary(m, false), report.summary(m, true));
            let recall = |t: f32| report.recall_at(m, t, 0.4);
            let row = ValRow {
                epoch: state.epoch,
                step: state.global_step,
                ap_total: s.total,
                ap_total_original: o.total,
                ap_at: [s.ap_1s, s.ap_2s, s.ap_3s],
                recall_p04: [recall(1.0), recall(2.0)],
            };
            log.push_val(&row)?;
            on_event(TrainEvent::Validation(row));
        }
        state.epoch += 1;
        state.step_in_epoch = 0;
        if state.epoch.is_multiple_of(cfg.checkpoint_every) || state.epoch == cfg.epochs {
            save(out, &model, average.as_ref(), &optim, &state, &mut log)?;
            on_event(TrainEvent::Checkpoint(out.clone()));
        }
    }
    Ok(TrainOutcome::Finished)
}

/// Where a run started with [`TrainOptions::init`] came from: `init.json` in the output
/// folder, with the weights' path and digest.
fn write_init_record(out: &Path, dir: &Path) -> DataResult<()> {
    let bpk = dir.join(files::MODEL).with_extension("bpk");
    let digest = foresee_io::digest::sha256_file(&bpk).map_err(io_err(&bpk))?;
    let record = serde_json::json!({ "init": dir.display().to_string(), "weights_sha256": digest });
    let path = out.join(files::INIT);
    let text = serde_json::to_string_pretty(&record).unwrap_or_default();
    foresee_io::atomic::write_bytes_atomic(&path, text.as_bytes()).map_err(io_err(&path))
}

/// The folder a checkpoint is written into before it replaces the one in the output folder.
const PENDING: &str = "checkpoint.partial";

/// Writes a checkpoint as one unit: the model(s), the optimiser and, last, the state (with the
/// digests of the other files) go into `out/checkpoint.partial/`, which then replaces the
/// files in `out` one by one, the state last. A run killed while writing the folder leaves the
/// previous checkpoint untouched; one killed between the renames is finished by
/// [`recover_checkpoint`] on the next start. With a weight average, the average is the model
/// and the trained weights go to `model_train`.
fn save(
    out: &Path,
    model: &SogmNet,
    average: Option<&WeightAverage>,
    optim: &burn::optim::ModuleOptimizer,
    state: &TrainState,
    log: &mut TrainLog,
) -> DataResult<()> {
    // burn's batch-norm running statistics lag one update behind until merged, and a saved
    // network keeps the unmerged value; `valid` merges them, so that a resumed run starts from
    // the statistics an uninterrupted one goes on with
    drop(model.valid());
    let pending = out.join(PENDING);
    if pending.exists() {
        std::fs::remove_dir_all(&pending).map_err(io_err(&pending))?;
    }
    std::fs::create_dir_all(&pending).map_err(io_err(&pending))?;
    let mut nets = vec![(average.map_or(model, WeightAverage::model), files::MODEL)];
    if average.is_some() {
        nets.push((model, files::TRAIN_MODEL));
    }
    let mut names = Vec::new();
    for (net, stem) in nets {
        save_checkpoint(net, &pending.join(stem))?;
        names.extend(["bpk", "json"].map(|ext| format!("{stem}.{ext}")));
    }
    let opath = pending.join(files::OPTIMIZER);
    optim.save(&opath).map_err(|e| DataError::BadFile { path: opath.clone(), reason: e.to_string() })?;
    names.push(files::OPTIMIZER.to_string());
    let mut state = state.clone();
    state.files.clear();
    for name in &names {
        let p = pending.join(name);
        state.files.insert(name.clone(), foresee_io::digest::sha256_file(&p).map_err(io_err(&p))?);
    }
    let spath = pending.join(files::STATE);
    let text = serde_json::to_string_pretty(&state).unwrap_or_default();
    foresee_io::atomic::write_bytes_atomic(&spath, text.as_bytes()).map_err(io_err(&spath))?;
    recover_checkpoint(out)?;
    log.plot()
}

/// Finishes a checkpoint commit: when `out/checkpoint.partial/` holds a state file (it is
/// written last), its files replace those in `out`, the state last; a folder without one is an
/// unfinished write and is removed (the previous checkpoint stands).
pub fn recover_checkpoint(out: &Path) -> DataResult<()> {
    let pending = out.join(PENDING);
    if !pending.is_dir() {
        return Ok(());
    }
    let spath = pending.join(files::STATE);
    if spath.exists() {
        let mut names: Vec<_> = std::fs::read_dir(&pending)
            .map_err(io_err(&pending))?
            .filter_map(|e| e.ok().map(|e| e.file_name()))
            .filter(|n| n != files::STATE)
            .collect();
        names.sort();
        for name in names {
            let to = out.join(&name);
            std::fs::rename(pending.join(&name), &to).map_err(io_err(&to))?;
        }
        let to = out.join(files::STATE);
        std::fs::rename(&spath, &to).map_err(io_err(&to))?;
    }
    std::fs::remove_dir_all(&pending).map_err(io_err(&pending))
}

/// Checks that the files of the checkpoint in `out` are the ones `state` was saved with
/// (states written before digests were kept name none, and pass).
pub fn verify_checkpoint(out: &Path, state: &TrainState) -> DataResult<()> {
    for (name, expected) in &state.files {
        let path = out.join(name);
        let found = foresee_io::digest::sha256_file(&path).map_err(io_err(&path))?;
        if &found != expected {
            return Err(DataError::BadFile {
                path,
                reason: format!(
                    "not the file {} was saved with (SHA-256 {found}, expected {expected}): the checkpoint is corrupted or mixed with another one",
                    files::STATE
                ),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn write(dir: &Path, files: &[(&str, &str)]) {
        std::fs::create_dir_all(dir).unwrap();
        for (n, t) in files {
            std::fs::write(dir.join(n), t).unwrap();
        }
    }

    fn read(dir: &Path, n: &str) -> String {
        std::fs::read_to_string(dir.join(n)).unwrap()
    }

    const NAMES: [&str; 4] = ["model.bpk", "model.json", "optimizer.bpk", files::STATE];

    #[test]
    fn a_checkpoint_commit_killed_between_renames_is_finished_on_the_next_start() {
        // every point of the commit: after 0..=3 of the four renames
        for done in 0..NAMES.len() {
            let out = tempfile::tempdir().unwrap();
            let old: Vec<_> = NAMES.iter().map(|n| (*n, "old")).collect();
            write(out.path(), &old);
            let pending = out.path().join(PENDING);
            let new: Vec<_> = NAMES.iter().map(|n| (*n, "new")).collect();
            write(&pending, &new);
            // the renames go in name order with the state last, as `recover_checkpoint` does
            let mut order: Vec<&str> = NAMES.iter().copied().filter(|n| *n != files::STATE).collect();
            order.sort();
            order.push(files::STATE);
            for n in &order[..done] {
                std::fs::rename(pending.join(n), out.path().join(n)).unwrap();
            }
            recover_checkpoint(out.path()).unwrap();
            for n in NAMES {
                assert_eq!(read(out.path(), n), "new", "{n} after {done} renames");
            }
            assert!(!pending.exists());
        }
    }

    #[test]
    fn an_unfinished_checkpoint_write_is_dropped() {
        let out = tempfile::tempdir().unwrap();
        let old: Vec<_> = NAMES.iter().map(|n| (*n, "old")).collect();
        write(out.path(), &old);
        // the state is written last: without it, the folder is incomplete
        write(&out.path().join(PENDING), &[("model.bpk", "half")]);
        recover_checkpoint(out.path()).unwrap();
        for n in NAMES {
            assert_eq!(read(out.path(), n), "old", "{n}");
        }
        assert!(!out.path().join(PENDING).exists());
    }

    #[test]
    fn digests_name_a_mixed_file() {
        let out = tempfile::tempdir().unwrap();
        write(out.path(), &[("model.bpk", "weights"), ("optimizer.bpk", "moments")]);
        let mut state = TrainState {
            epoch: 1,
            step_in_epoch: 0,
            global_step: 3,
            sampler: crate::sampler::SamplerState { draws: 0, potentials: Vec::new() },
            files: Default::default(),
        };
        verify_checkpoint(out.path(), &state).unwrap();
        for (n, t) in [("model.bpk", "weights"), ("optimizer.bpk", "moments")] {
            state.files.insert(n.into(), foresee_io::digest::sha256_hex(t.as_bytes()));
        }
        verify_checkpoint(out.path(), &state).unwrap();
        write(out.path(), &[("optimizer.bpk", "other moments")]);
        let err = verify_checkpoint(out.path(), &state).unwrap_err().to_string();
        assert!(err.contains("optimizer.bpk") && err.contains("corrupted"), "{err}");
    }
}
