//! Training-step throughput of the two engines on the same batches: burn's autodiff on the
//! CPU backend (the reference) against the host engine (`foresee_net::training`). A step is the
//! whole optimiser step: forward, the three losses, backward and burn's SGD update. Prints
//! steps/s, level-0 points/s and the ratio, measured in this run.
//!
//! ```sh
//! cargo run --release -p foresee-net --example train_bench                 # synthetic frames
//! cargo run --release -p foresee-net --example train_bench -- <root> <session>[,<session>…] [steps]
//! ```
//!
//! With a dataset root, the batches are the training pipeline's (one frame a batch, as the
//! demo's and the shipped network's trainings), drawn once and given to both engines.

use std::sync::Arc;
use std::time::Instant;

use foresee_core::bench::median;
use foresee_net::Grid2d;
use foresee_net::data::RootIndex;
use foresee_net::synthetic::Scene;
use foresee_net::training::Sampler;
use foresee_net::training::TrainConfig;
use foresee_net::training::{BatchLimits, Producer};
use foresee_net::training::{Engine, train_step};
use foresee_net::training::{HostTrainer, StepInput};
use foresee_net::{InputPyramid, NetConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A batch, owned.
struct Owned {
    pyramid: InputPyramid,
    labels: Vec<u8>,
    sogm: Vec<f32>,
}

fn synthetic(cfg: &TrainConfig, n: usize) -> Vec<Owned> {
    let net = &cfg.net;
    let grid = Grid2d::from_config(&net.grid);
    let now = cfg.data.merged_frames - 1;
    let times = cfg.data.times(net).len();
    (0..n)
        .map(|i| {
            let scene = Scene::random(i as u64, 7.0);
            let cloud = scene.cloud(150_000, i as u64, net);
            let sogm: Vec<f32> =
                (0..times).flat_map(|t| scene.target(&grid, (t as f32 - now as f32) * net.propagation.dt_s)).collect();
            let labels = cloud.labels.clone();
            Owned { pyramid: InputPyramid::build(&[cloud], net).expect("pyramid"), labels, sogm }
        })
        .collect()
}

fn real(cfg: &TrainConfig, root: &str, sessions: &[String], n: usize) -> Vec<Owned> {
    let index = RootIndex::build(root.into(), sessions, &[], &cfg.data, &cfg.net).expect("dataset");
    let roots = Arc::new(vec![index]);
    let sampler = Sampler::for_roots(&cfg.sampler, &roots, cfg.seed).expect("sampler");
    let limits = BatchLimits { max_points: cfg.batch_points, max_frames: cfg.max_batch_frames };
    let producer = Producer::spawn(roots, sampler, cfg.data.clone(), cfg.net.clone(), limits, 2);
    let t = Instant::now();
    let out = (0..n)
        .map(|_| {
            let b = producer.next_batch().expect("batch");
            Owned { pyramid: b.pyramid, labels: b.labels_3d, sogm: b.sogm }
        })
        .collect();
    println!(
        "the data pipeline made {n} batches in {:.2} s ({:.0} ms a batch, alone)",
        t.elapsed().as_secs_f64(),
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    );
    out
}

/// How a step is run.
#[derive(Clone, Copy, PartialEq)]
enum Path {
    /// [`train_step`] with this engine: burn's model and optimiser between steps.
    Step(Engine),
    /// The host engine's resident state ([`HostTrainer`]), as `foresee train` runs it.
    Resident,
}

/// Runs every batch once from the same initial weights: per-step seconds and the losses.
fn run(path: Path, cfg: &TrainConfig, batches: &[Owned]) -> (Vec<f64>, Vec<f32>) {
    let host = burn::prelude::Device::flex();
    let mut model = cfg.net.init(&host.clone().autodiff()).expect("model");
    let mut optim = cfg.optim.init();
    let mut trainer = (path == Path::Resident).then(|| HostTrainer::new(&model, &optim, None, &cfg.optim, &host));
    let (times, now) = (cfg.data.times(&cfg.net).len(), cfg.data.merged_frames - 1);
    let mut secs = Vec::new();
    let mut losses = Vec::new();
    for (k, b) in batches.iter().enumerate() {
        let input = StepInput { pyramid: &b.pyramid, labels_3d: &b.labels, sogm: &b.sogm, times, now };
        let mut rng = ChaCha8Rng::seed_from_u64(k as u64);
        let t = Instant::now();
        let v = match (&mut trainer, path) {
            (Some(tr), _) => tr.step(&input, &cfg.loss, 0.01, &mut rng, k as u64 + 1).expect("step"),
            (None, Path::Step(engine)) => {
                let (m, v) =
                    train_step(engine, model, &mut optim, &input, &cfg.loss, 0.01, &mut rng, &host).expect("step");
                model = m;
                v
            }
            (None, Path::Resident) => unreachable!("a resident path has its trainer"),
        };
        secs.push(t.elapsed().as_secs_f64());
        losses.push(v.total);
    }
    (secs, losses)
}

fn main() {
    // as `foresee` runs (both engines alike); `TRAIN_BENCH_GLIBC_DEFAULTS=1`: glibc's defaults
    if std::env::var_os("TRAIN_BENCH_GLIBC_DEFAULTS").is_none() {
        foresee_core::memory::retain_freed_memory();
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cfg = TrainConfig { net: NetConfig::cpu(), max_batch_frames: 1, ..TrainConfig::default() };
    let steps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(12);
    let batches = match args.first() {
        Some(root) => {
            let sessions: Vec<String> =
                args.get(1).map(|s| s.split(',').map(String::from).collect()).unwrap_or_default();
            real(&cfg, root, &sessions, steps)
        }
        None => synthetic(&cfg, steps),
    };
    let points: usize = batches.iter().map(|b| b.pyramid.num_points()).sum();
    println!(
        "{} batches of 1 frame, {:.0} level-0 points on average, `cpu` preset, {} rayon threads",
        batches.len(),
        points as f64 / batches.len() as f64,
        rayon::current_num_threads()
    );
    let mut rows = Vec::new();
    // `TRAIN_BENCH_HOST_ONLY=1`: the host engine alone (for a profiler)
    let paths: &[(Path, &str)] = if std::env::var_os("TRAIN_BENCH_HOST_ONLY").is_some() {
        &[(Path::Resident, "host")]
    } else {
        &[
            (Path::Step(Engine::Burn), "burn"),
            (Path::Step(Engine::Host), "host, burn's optimiser"),
            (Path::Resident, "host"),
        ]
    };
    for &(path, engine) in paths {
        let (secs, losses) = run(path, &cfg, &batches);
        // the first step includes one-off allocations: left out of the rates
        let rest = &secs[1.min(secs.len() - 1)..];
        let total: f64 = rest.iter().sum();
        let pts: usize = batches[1.min(batches.len() - 1)..].iter().map(|b| b.pyramid.num_points()).sum();
        let (sps, pps) = (rest.len() as f64 / total, pts as f64 / total);
        println!(
            "{engine:>22}: median step {:7.1} ms | {sps:6.2} steps/s | {pps:8.0} points/s | losses {:?}",
            1e3 * median(rest),
            losses.iter().take(4).map(|l| (l * 1e4).round() / 1e4).collect::<Vec<_>>()
        );
        rows.push(sps);
    }
    if let [burn, step, resident] = rows[..] {
        println!(
            "host / burn: ×{:.2} steps per second (host under burn's optimiser: ×{:.2})",
            resident / burn,
            step / burn
        );
    }
    profile(&cfg, &batches);
}

/// Where the host engine's step goes, on the last batch (median of 3), with the copy of the
/// weights and the optimiser step around it.
fn profile(cfg: &TrainConfig, batches: &[Owned]) {
    let host = burn::prelude::Device::flex();
    let mut model = cfg.net.init(&host.clone().autodiff()).expect("model");
    let mut optim = cfg.optim.init();
    let (times, now) = (cfg.data.times(&cfg.net).len(), cfg.data.merged_frames - 1);
    let Some(b) = batches.last() else { return };
    let input = StepInput { pyramid: &b.pyramid, labels_3d: &b.labels, sogm: &b.sogm, times, now };
    let mut runs: Vec<Vec<(&'static str, f64)>> = Vec::new();
    for k in 0..3 {
        let t = Instant::now();
        let mut net = foresee_net::training::HostNet::new(&model);
        let mut stages = vec![("copy of the weights", t.elapsed().as_secs_f64() * 1e3)];
        let (_, s) = net.step_profiled(&input, &cfg.loss, &mut ChaCha8Rng::seed_from_u64(k)).expect("step");
        stages.extend(s);
        let t = Instant::now();
        let grads = net.gradients(&host);
        model = optim.step(0.01, model, grads);
        stages.push(("gradients + optimiser", t.elapsed().as_secs_f64() * 1e3));
        runs.push(stages);
    }
    println!("host engine, by stage (ms, median of 3, {} points):", b.pyramid.num_points());
    for (i, (name, _)) in runs[0].iter().enumerate() {
        let v: Vec<f64> = runs.iter().map(|r| r[i].1).collect();
        println!("  {name:<24} {:7.1}", median(&v));
    }
}
