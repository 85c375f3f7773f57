//! The two training engines over 200 optimiser steps from the same weights, batches and seed:
//! their loss curves stay within the noise of one another.
//!
//! (Per-tensor gradient agreement is tested in `foresee_net::training`'s unit tests; this is the
//! whole loop: burn's SGD with momentum, weight decay and clipping applying each engine's
//! gradients, and the batch-norm statistics carried from step to step.)

use burn::prelude::*;
use foresee_net::Grid2d;
use foresee_net::synthetic::Scene;
use foresee_net::training::StepInput;
use foresee_net::training::TrainConfig;
use foresee_net::training::{Engine, train_step};
use foresee_net::{InputPyramid, NetConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct Owned {
    pyramid: InputPyramid,
    labels: Vec<u8>,
    sogm: Vec<f32>,
}

/// Eight different one-frame batches of the `tiny` network.
fn batches(cfg: &TrainConfig) -> Vec<Owned> {
    let net = &cfg.net;
    let grid = Grid2d::from_config(&net.grid);
    let now = cfg.data.merged_frames - 1;
    let times = cfg.data.times(net).len();
    (0..8)
        .map(|i| {
            let scene = Scene::random(100 + i, 1.0);
            let cloud = scene.cloud(2500, i, net);
            let sogm: Vec<f32> =
                (0..times).flat_map(|t| scene.target(&grid, (t as f32 - now as f32) * net.propagation.dt_s)).collect();
            let labels = cloud.labels.clone();
            Owned { pyramid: InputPyramid::build(&[cloud], net).expect("pyramid"), labels, sogm }
        })
        .collect()
}

/// The losses of `steps` optimiser steps; `seed` seeds each step's random negatives.
fn losses(engine: Engine, cfg: &TrainConfig, data: &[Owned], steps: usize, seed: u64) -> Vec<f32> {
    let host = Device::flex();
    let mut model = cfg.net.init(&host.clone().autodiff()).expect("model");
    let mut optim = cfg.optim.init();
    let (times, now) = (cfg.data.times(&cfg.net).len(), cfg.data.merged_frames - 1);
    (0..steps)
        .map(|k| {
            let b = &data[k % data.len()];
            let input = StepInput { pyramid: &b.pyramid, labels_3d: &b.labels, sogm: &b.sogm, times, now };
            let mut rng = ChaCha8Rng::seed_from_u64(seed * 1_000_003 + k as u64);
            let lr = cfg.optim.lr_at(0, k as u64);
            let (m, v) =
                train_step(engine, model.clone(), &mut optim, &input, &cfg.loss, lr, &mut rng, &host).expect("step");
            model = m;
            v.total
        })
        .collect()
}

fn mean(v: &[f32]) -> f32 {
    v.iter().sum::<f32>() / v.len() as f32
}

/// The mean over windows of 25 steps of the relative difference of two loss curves.
fn distance(a: &[f32], b: &[f32]) -> f32 {
    let windows: Vec<f32> = (0..a.len() / 25)
        .map(|w| (mean(&a[w * 25..][..25]) - mean(&b[w * 25..][..25])).abs() / mean(&b[w * 25..][..25]))
        .collect();
    mean(&windows)
}

/// "Within noise": the two engines' curves are no farther apart than each engine's own curve
/// is from itself with other random negatives (another seed of the propagation loss's
/// sampling). The problem is ill-conditioned in float32: the host engine's gradients agree
/// with burn's to about 1e-3 (the gradient tests' bound), its second loss differs from
/// burn's by 7e-4 and its fifth by 12 % on the `tiny` preset, while burn's curve with other
/// negatives is identical for nine steps and parts only after. One such distance is a noisy
/// number (0.05 to 0.15 here), so the bound is twice the larger of the two engines' seed
/// spreads. An engine that learned differently (another learning rate, a missing gradient)
/// moves both of its curves away from the other engine's together and fails it. From six
/// independent initial networks (`loss_windows_over_six_initial_networks`) the two engines'
/// curves cross: over steps 25–50 the host's is above burn's from three starts and below from
/// three, and its mean over the six is lower at the end.
#[test]
fn first_200_steps_agree() {
    let cfg = TrainConfig { net: NetConfig::tiny(), ..TrainConfig::default() };
    let data = batches(&cfg);
    let burn = losses(Engine::Burn, &cfg, &data, 200, 0);
    let host = losses(Engine::Host, &cfg, &data, 200, 0);
    let burn_other = losses(Engine::Burn, &cfg, &data, 200, 1);
    let host_other = losses(Engine::Host, &cfg, &data, 200, 1);
    // the same weights and batch: the same first loss
    assert!((burn[0] - host[0]).abs() <= 1e-4 * burn[0], "{} vs {}", burn[0], host[0]);
    // all four train (the last steps well below the first)
    for l in [&burn, &host, &burn_other, &host_other] {
        assert!(mean(&l[150..]) < 0.5 * mean(&l[..10]), "{:?}", &l[..10]);
    }
    let across = distance(&host, &burn).max(distance(&host_other, &burn_other));
    let spread = distance(&burn_other, &burn).max(distance(&host_other, &host));
    eprintln!(
        "mean relative distance between loss curves over windows of 25 steps: across engines {across:.3}, \
         within an engine with other negatives {spread:.3}"
    );
    assert!(across <= 2.0 * spread + 0.02, "across engines {across:.3} against the seed spread {spread:.3}");
}

/// The host engine's resident training state (weights, velocities, running statistics and
/// weight average on the host) steps exactly as the host engine under burn's optimiser and
/// average, and survives a round trip through burn's objects (a checkpoint's contents).
#[test]
fn resident_trainer_equals_burn_optimiser_and_round_trips() {
    use foresee_net::training::HostTrainer;
    use foresee_net::training::WeightAverage;
    let mut cfg = TrainConfig { net: NetConfig::tiny(), ..TrainConfig::default() };
    cfg.optim.ema_decay = Some(0.9);
    let data = batches(&cfg);
    let host = Device::flex();
    let (times, now) = (cfg.data.times(&cfg.net).len(), cfg.data.merged_frames - 1);
    let input = |k: usize| {
        let b = &data[k % data.len()];
        StepInput { pyramid: &b.pyramid, labels_3d: &b.labels, sogm: &b.sogm, times, now }
    };
    let rng = |k: usize| ChaCha8Rng::seed_from_u64(k as u64);
    // burn's optimiser and average applying the host engine's gradients
    let mut model = cfg.net.init(&host.clone().autodiff()).expect("model");
    let mut optim = cfg.optim.init();
    let mut average = WeightAverage::new(0.9, &model);
    let mut reference = Vec::new();
    for k in 0..12 {
        let (m, v) =
            train_step(Engine::Host, model, &mut optim, &input(k), &cfg.loss, 0.01, &mut rng(k), &host).expect("step");
        model = m;
        average.update(&model, k as u64 + 1);
        reference.push(v.total);
    }
    // the resident trainer, written into burn's objects after 6 steps and taken up again
    let mut model2 = cfg.net.init(&host.clone().autodiff()).expect("model");
    let mut optim2 = cfg.optim.init();
    let mut average2 = Some(WeightAverage::new(0.9, &model2));
    let mut trainer = HostTrainer::new(&model2, &optim2, average2.as_ref(), &cfg.optim, &host);
    let mut resident = Vec::new();
    for k in 0..12 {
        if k == 6 {
            model2 = trainer.write(model2, &mut optim2, average2.as_mut(), &host);
            trainer = HostTrainer::new(&model2, &optim2, average2.as_ref(), &cfg.optim, &host);
        }
        let v = trainer.step(&input(k), &cfg.loss, 0.01, &mut rng(k), k as u64 + 1).expect("step");
        resident.push(v.total);
    }
    for (k, (a, b)) in reference.iter().zip(&resident).enumerate() {
        assert!((a - b).abs() <= 1e-4 * a.abs(), "step {k}: burn's optimiser {a}, resident {b}");
    }
    // the written weights, statistics and average are burn's after the same steps
    model2 = trainer.write(model2, &mut optim2, average2.as_mut(), &host);
    let values = |m: &foresee_net::SogmNet| {
        struct All(Vec<f32>);
        impl burn::module::ModuleVisitor for All {
            fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
                self.0.extend(p.val().into_data().iter::<f32>());
            }
        }
        let mut all = All(Vec::new());
        burn::module::Module::visit(&m.valid(), &mut all);
        all.0
    };
    let close = |a: &[f32], b: &[f32], what: &str| {
        assert_eq!(a.len(), b.len());
        let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs() / (1.0 + y.abs())).fold(0.0f32, f32::max);
        assert!(worst <= 1e-3, "{what}: {worst}");
    };
    close(&values(&model2), &values(&model), "weights and statistics");
    let avg2 = average2.expect("average");
    close(&values(avg2.model()), &values(average.model()), "average");
}

/// A diagnostic, not a check (`cargo test --release --test engines -- --ignored --nocapture`):
/// the two engines' loss curves from six initial networks (network seeds), as means over
/// windows of 25 steps, and the mean across them of each window. The negatives' seed does not
/// separate the early trajectories (they are the same for about nine steps); the network's
/// does, so a difference of the same sign from every start is the engines', not chance's.
#[test]
#[ignore]
fn loss_windows_over_six_initial_networks() {
    let windows = |l: &[f32]| -> Vec<f32> { (0..l.len() / 25).map(|w| mean(&l[w * 25..][..25])).collect() };
    for engine in [Engine::Burn, Engine::Host] {
        let curves: Vec<Vec<f32>> = (0..6)
            .map(|seed| {
                let mut net = NetConfig::tiny();
                net.seed = 42 + seed;
                let cfg = TrainConfig { net, ..TrainConfig::default() };
                let data = batches(&cfg);
                windows(&losses(engine, &cfg, &data, 200, 0))
            })
            .collect();
        for (seed, c) in curves.iter().enumerate() {
            let text: Vec<String> = c.iter().map(|v| format!("{v:6.3}")).collect();
            println!("{engine:?} seed {seed}: {}", text.join(" "));
        }
        let means: Vec<String> = (0..curves[0].len())
            .map(|w| format!("{:6.3}", mean(&curves.iter().map(|c| c[w]).collect::<Vec<_>>())))
            .collect();
        println!("{engine:?} mean:   {}", means.join(" "));
    }
}

/// The host engine's gradients equal burn's not only at initialisation (the host engine's unit
/// tests) but along a training: after 0, 20, 40 and 60 burn steps, every parameter tensor's
/// gradient on the same batch and negatives, with the same losses. Measured: the worst
/// tensor's relative difference is 3e-5 or less.
#[test]
fn gradients_agree_along_a_training() {
    use burn::optim::GradientsParams;
    use foresee_net::training::HostNet;
    use foresee_net::training::sogm_loss;
    let cfg = TrainConfig { net: NetConfig::tiny(), ..TrainConfig::default() };
    let data = batches(&cfg);
    let host = Device::flex();
    let mut model = cfg.net.init(&host.clone().autodiff()).expect("model");
    let mut optim = cfg.optim.init();
    let (times, now) = (cfg.data.times(&cfg.net).len(), cfg.data.merged_frames - 1);
    for k in 0..61 {
        let b = &data[k % data.len()];
        let input = StepInput { pyramid: &b.pyramid, labels_3d: &b.labels, sogm: &b.sogm, times, now };
        if k % 20 == 0 {
            let g = cfg.net.grid.size_cells;
            let steps = cfg.net.propagation.steps;
            let all = Tensor::<5>::from_data(TensorData::new(b.sogm.clone(), [1, times, 3, g, g]), &model.device());
            let targets = foresee_net::training::SogmTargets {
                labels_3d: b.labels.clone(),
                now: all.clone().narrow(1, now, 1).reshape([1, 3, g, g]),
                future: all.narrow(1, now + 1, steps),
            };
            let out = model.forward(&b.pyramid).unwrap();
            let parts = sogm_loss(&out, &targets, &cfg.loss, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
            let burn_grads = GradientsParams::from_grads(parts.total.backward(), &model);
            let mut h = HostNet::new(&model);
            let v = h.step(&input, &cfg.loss, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
            let burn_total = parts.total.clone().into_scalar::<f32>();
            assert!((v.total - burn_total).abs() <= 1e-5 * burn_total.abs(), "step {k}: {} vs {burn_total}", v.total);
            let mut rows: Vec<(f64, String)> = Vec::new();
            for (id, shape, hv) in h.gradient_values() {
                let bv: Option<Vec<f32>> = match shape.len() {
                    1 => burn_grads.get::<1>(id).map(|t| t.into_data().iter::<f32>().collect()),
                    2 => burn_grads.get::<2>(id).map(|t| t.into_data().iter::<f32>().collect()),
                    3 => burn_grads.get::<3>(id).map(|t| t.into_data().iter::<f32>().collect()),
                    _ => burn_grads.get::<4>(id).map(|t| t.into_data().iter::<f32>().collect()),
                };
                let Some(bv) = bv else {
                    rows.push((f64::INFINITY, format!("{shape:?}: no burn gradient")));
                    continue;
                };
                let d: f64 = hv.iter().zip(&bv).map(|(a, b)| f64::from(a - b).powi(2)).sum::<f64>().sqrt();
                let n: f64 = bv.iter().map(|b| f64::from(*b).powi(2)).sum::<f64>().sqrt();
                let nh: f64 = hv.iter().map(|b| f64::from(*b).powi(2)).sum::<f64>().sqrt();
                rows.push((d / n.max(1e-12), format!("{shape:?} |burn| {n:.3e} |host| {nh:.3e}")));
            }
            rows.sort_by(|a, b| b.0.total_cmp(&a.0));
            assert!(rows.len() > 100, "step {k}: {} tensors", rows.len());
            assert!(
                rows[0].0 <= 1e-3,
                "step {k}: worst relative gradient difference {:.2e} ({})",
                rows[0].0,
                rows[0].1
            );
        }
        let mut rng = ChaCha8Rng::seed_from_u64(k as u64);
        let lr = cfg.optim.lr_at(0, k as u64);
        let (m, _) =
            train_step(Engine::Burn, model.clone(), &mut optim, &input, &cfg.loss, lr, &mut rng, &host).expect("step");
        model = m;
    }
}
