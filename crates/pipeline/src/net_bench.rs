//! `foresee net bench`: online latency (three aligned frames → SOGM on the host, every
//! pre-processing step included) of the host inference engine against burn's forward, where
//! each spends its time, and the training step time of a preset.

use std::path::PathBuf;
use std::time::Instant;

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use foresee_io::Dataset;
use foresee_io::ply::PlyReader;
use foresee_net::NetConfig;
use foresee_net::data::example::online_cloud;
use foresee_net::data::{DataConfig, SessionData};
use foresee_net::inference::{FastNet, predict_clouds};
use foresee_net::layers::Stages;
use foresee_net::training::OptimConfig;

use crate::error::{PipelineError, Result};
use crate::refuse;

/// What to time.
#[derive(Clone, Debug)]
pub struct NetBench {
    /// Preset: paper, cpu, tiny.
    pub preset: String,
    /// Dataset root with a recorded session (none: a synthetic scene of 3 × 50k points).
    pub root: Option<PathBuf>,
    /// Session (default: the first).
    pub session: Option<String>,
    /// Timed repetitions (medians reported), after one warm-up.
    pub reps: usize,
    /// Also time training steps (forward + backward + SGD) on one frame.
    pub train: bool,
    /// Also time each stage of both engines.
    pub profile: bool,
}

/// What was measured.
#[derive(Clone, Debug)]
pub struct NetBenchReport {
    /// The preset.
    pub preset: String,
    /// Raw points in the three frames.
    pub raw_points: usize,
    /// Points of the network's input after cropping and subsampling.
    pub points: usize,
    /// The first subsampling cell, m.
    pub subsampling_m: f32,
    /// Timed repetitions.
    pub reps: usize,
    /// Median online latency with the host engine, ms (pre-processing included).
    pub host_ms: f64,
    /// Median crop + subsample time, ms.
    pub preprocess_ms: f64,
    /// Median online latency with burn's forward, ms (pre-processing included).
    pub burn_ms: f64,
    /// Rayon threads.
    pub threads: usize,
    /// Per engine, the median ms of each stage (with `profile`).
    pub profiles: Vec<(&'static str, Stages)>,
    /// Median training step, s (with `train`).
    pub train_step_s: Option<f64>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The median time of each stage over `reps` runs of `run` (after one warm-up run).
fn stage_medians(reps: usize, mut run: impl FnMut() -> Result<Stages>) -> Result<Stages> {
    let mut rows: Vec<(&'static str, Vec<f64>)> = Vec::new();
    for rep in 0..=reps.max(1) {
        let stages = run()?;
        if rep == 0 {
            rows = stages.iter().map(|(n, _)| (*n, Vec::new())).collect();
            continue;
        }
        for (row, (_, ms)) in rows.iter_mut().zip(stages) {
            row.1.push(ms);
        }
    }
    Ok(rows.into_iter().map(|(n, v)| (n, median(v))).collect())
}

/// Runs the benchmark.
pub fn net_bench(a: &NetBench) -> Result<NetBenchReport> {
    let net = NetConfig::preset(&a.preset)?;
    let data = DataConfig::default();
    // Three aligned frames in the map frame, newest first, and the sensor position.
    let (frames, centre): (Vec<Vec<[f64; 3]>>, [f64; 3]) = match &a.root {
        Some(root) => {
            let ds = Dataset::open(root)?;
            let name = match &a.session {
                Some(s) => s.clone(),
                None => ds
                    .sessions()?
                    .into_iter()
                    .next()
                    .ok_or_else(|| PipelineError::refused(format!("no session in {}", root.display())))?,
            };
            let sd = SessionData::open(&ds, &name)?;
            if sd.frames.len() < 3 {
                refuse!("session {name} has fewer than 3 frames");
            }
            let f = sd.frames.len() / 2;
            let mut reader = PlyReader::new();
            let mut frames = Vec::new();
            for k in 0..3 {
                let fr = sd.load_frame(&mut reader, f - k, false)?;
                frames.push(fr.points.iter().map(|p| [p.x, p.y, p.z]).collect());
            }
            let c = sd.world_from_sensor(sd.stamp(f)).translation.vector;
            (frames, [c.x, c.y, c.z])
        }
        None => {
            let raw = foresee_net::synthetic::Scene::random(1, 7.0).raw_cloud(150_000, 1);
            let mut frames = vec![Vec::new(); 3];
            for (p, f) in raw.points.iter().zip(raw.features.chunks(3)) {
                let k = f.iter().position(|&v| v > 0.5).unwrap_or(0);
                frames[2 - k].push([f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]);
            }
            (frames, [0.0; 3])
        }
    };
    let refs: Vec<&[[f64; 3]]> = frames.iter().map(|f| f.as_slice()).collect();
    let raw_points: usize = frames.iter().map(Vec::len).sum();
    let model = net.init(&Device::flex())?.valid();
    let fast = FastNet::new(&model);
    // both engines on the same frames, interleaved, so the ratio is fair
    let (mut pre, mut burn_ms, mut fast_ms) = (Vec::new(), Vec::new(), Vec::new());
    let mut n0 = 0;
    for rep in 0..=a.reps.max(1) {
        let t = Instant::now();
        let cloud = online_cloud(&refs, centre, &data, &net);
        let t_pre = t.elapsed().as_secs_f64() * 1e3;
        n0 = cloud.points.len();
        let t = Instant::now();
        std::hint::black_box(fast.predict_clouds(std::slice::from_ref(&cloud))?);
        let t_fast = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        std::hint::black_box(predict_clouds(&model, std::slice::from_ref(&cloud))?);
        let t_burn = t.elapsed().as_secs_f64() * 1e3;
        if rep > 0 {
            pre.push(t_pre);
            fast_ms.push(t_pre + t_fast);
            burn_ms.push(t_pre + t_burn);
        }
    }
    let (fast_total, burn_total) = (median(fast_ms), median(burn_ms));
    let pre_ms = median(pre);
    let mut report = NetBenchReport {
        preset: a.preset.clone(),
        raw_points,
        points: n0,
        subsampling_m: net.backbone.first_subsampling_dl_m,
        reps: a.reps.max(1),
        host_ms: fast_total,
        preprocess_ms: pre_ms,
        burn_ms: burn_total,
        threads: rayon::current_num_threads(),
        profiles: Vec::new(),
        train_step_s: None,
    };
    if a.profile {
        let cloud = online_cloud(&refs, centre, &data, &net);
        let build = || foresee_net::InputPyramid::build(std::slice::from_ref(&cloud), &net);
        let burn_stages = stage_medians(a.reps, || {
            let t = Instant::now();
            let pyr = build()?;
            let mut stages = vec![("pyramid (neighbours, pools)", t.elapsed().as_secs_f64() * 1e3)];
            let (out, net_stages) = model.forward_profiled(&pyr)?;
            stages.extend(net_stages);
            let t = Instant::now();
            std::hint::black_box(burn::tensor::activation::sigmoid(out.sogm_future).into_data());
            stages.push(("sigmoid + read back", t.elapsed().as_secs_f64() * 1e3));
            Ok(stages)
        })?;
        let fast_stages = stage_medians(a.reps, || Ok(fast.predict_profiled(&build()?)?.1))?;
        report.profiles = vec![("the host engine", fast_stages), ("burn's forward", burn_stages)];
    }
    if a.train {
        let device = Device::flex().autodiff();
        let mut model = net.init(&device)?;
        let mut optim = OptimConfig::default().init();
        let cloud = online_cloud(&refs, centre, &data, &net);
        let mut times = Vec::new();
        for rep in 0..=a.reps.clamp(1, 3) {
            let t = Instant::now();
            let pyr = foresee_net::InputPyramid::build(std::slice::from_ref(&cloud), &net)?;
            let out = model.forward(&pyr)?;
            use burn::tensor::activation::sigmoid;
            let loss = sigmoid(out.sogm_future).mean() + sigmoid(out.sogm_init).mean() + out.logits_3d.mean();
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(1e-4, model, grads);
            if rep > 0 {
                times.push(t.elapsed().as_secs_f64());
            }
        }
        report.train_step_s = Some(median(times));
    }
    Ok(report)
}
