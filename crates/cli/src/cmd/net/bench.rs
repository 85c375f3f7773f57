//! `foresee net bench`: online latency (three aligned frames → SOGM on the host, every
//! pre-processing step included) and training step time of a preset.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use clap::Args;
use foresee_io::Dataset;
use foresee_io::ply::PlyReader;
use foresee_net::NetConfig;
use foresee_net::data::example::online_cloud;
use foresee_net::data::{DataConfig, SessionData};
use foresee_net::inference::FastNet;
use foresee_net::inference::predict_clouds;
use foresee_net::training::OptimConfig;

/// Arguments of `net bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Preset: paper, cpu, tiny.
    #[arg(long, default_value = "cpu")]
    pub preset: String,
    /// Dataset root with a recorded session (default: a synthetic scene of 3 × 50k points).
    #[arg(long)]
    pub root: Option<PathBuf>,
    /// Session (default: the first).
    #[arg(long)]
    pub session: Option<String>,
    /// Timed repetitions (median reported).
    #[arg(long, default_value_t = 5)]
    pub reps: usize,
    /// Also time training steps (forward + backward + SGD) on one frame.
    #[arg(long)]
    pub train: bool,
    /// Also print where the online latency goes, stage by stage (medians).
    #[arg(long)]
    pub profile: bool,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The median time of each stage over `reps` runs of `run` (after one warm-up run).
fn stage_medians(
    reps: usize,
    mut run: impl FnMut() -> Result<foresee_net::layers::Stages>,
) -> Result<foresee_net::layers::Stages> {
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
pub fn run(a: BenchArgs) -> Result<()> {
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
                    .ok_or_else(|| anyhow::anyhow!("no session in {}", root.display()))?,
            };
            let sd = SessionData::open(&ds, &name)?;
            if sd.frames.len() < 3 {
                bail!("session {name} has fewer than 3 frames");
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
    println!(
        "preset {}: {raw_points} raw points in 3 frames → {n0} points at {} m; online latency (median of {}): {:.1} ms \
         with the host engine (crop + subsample {:.1} ms; pyramid + network + sigmoid {:.1} ms), {:.1} ms with burn's \
         forward (×{:.2}); {} rayon threads",
        a.preset,
        net.backbone.first_subsampling_dl_m,
        a.reps.max(1),
        fast_total,
        median(pre.clone()),
        fast_total - median(pre),
        burn_total,
        burn_total / fast_total,
        rayon::current_num_threads()
    );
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
        for (engine, stages) in [("the host engine", fast_stages), ("burn's forward", burn_stages)] {
            println!("where {engine} spends its time (median ms of {} runs, {n0} points):", a.reps.max(1));
            for (name, ms) in stages {
                println!("  {name:<28} {ms:8.1}");
            }
        }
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
        println!(
            "preset {}: training step on one {n0}-point frame (pyramid + fwd + bwd + SGD): {:.2} s (median)",
            a.preset,
            median(times)
        );
    }
    Ok(())
}
