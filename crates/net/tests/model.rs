//! Whole-model tests: shapes, parameter count, overfitting, checkpoints, pyramid checks.

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use foresee_net::synthetic::{Scene, targets};
use foresee_net::training::OptimConfig;
use foresee_net::training::{LossConfig, SogmTargets, sogm_loss};
use foresee_net::{InputPyramid, NetConfig, NetError, info, load_checkpoint, save_checkpoint};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn tiny_batch(config: &NetConfig, b: usize) -> (InputPyramid, Vec<Scene>, Vec<u8>) {
    let scenes: Vec<Scene> = (0..b).map(|i| Scene::random(i as u64, 0.9)).collect();
    let clouds: Vec<_> = scenes.iter().enumerate().map(|(i, s)| s.cloud(1500, i as u64 + 10, config)).collect();
    let labels = clouds.iter().flat_map(|c| c.labels.iter().copied()).collect();
    (InputPyramid::build(&clouds, config).expect("pyramid"), scenes, labels)
}

/// The reference's module counts minus its dead batch-norm-wrapper parameters; see the
/// `foresee_net::info` module doc for why this is 18,870,726 − 132.
#[test]
fn paper_parameter_count() {
    let t = info("paper").unwrap();
    assert_eq!(t.total, 18_870_594);
    let g = |name: &str| t.groups.iter().find(|(n, _)| n == name).map(|x| x.1).unwrap();
    assert_eq!(g("encoder"), 12_145_600 - 12_672);
    assert_eq!(g("decoder"), 4_175_488 - 1_920);
    assert_eq!(g("head_mlp"), 16_768 - 256);
    assert_eq!(g("head_softmax"), 524 - 8);
    assert_eq!(g("initial_net"), 1_107_456);
    assert_eq!(g("init_head") + g("merge_head"), 2 * 387);
    assert_eq!(g("prop_net"), 1_423_360);
    assert_eq!(g("head_softmax_2D"), 15_480);
    assert_eq!(info("cpu").unwrap().total, 1_148_530);
    assert_eq!(info("tiny").unwrap().total, 20_734);
}

#[test]
fn forward_shapes_and_errors() {
    let config = NetConfig::tiny();
    let device = Device::flex();
    let model = config.init(&device).unwrap();
    let (pyr, _, _) = tiny_batch(&config, 2);
    let out = model.forward(&pyr).unwrap();
    let (g, t) = (config.grid.size_cells, config.propagation.steps);
    assert_eq!(out.logits_3d.dims(), [pyr.num_points(), 4]);
    assert_eq!(out.sogm_init.dims(), [2, 3, g, g]);
    assert_eq!(out.sogm_merged.dims(), [2, 3, g, g]);
    assert_eq!(out.sogm_future.dims(), [2, t, 3, g, g]);
    let mut bad = pyr.clone();
    bad.levels[1].neighbors[0] = 1_000_000;
    assert!(matches!(model.forward(&bad), Err(NetError::BadPyramid { level: 1, field: "neighbors", .. })));
    let mut bad = pyr;
    bad.features.pop();
    assert!(matches!(model.forward(&bad), Err(NetError::BadPyramid { field: "features", .. })));
}

#[test]
fn tiny_model_overfits() {
    let config = NetConfig::tiny();
    let device = Device::flex().autodiff();
    let mut model = config.init(&device).unwrap();
    let (pyr, scenes, labels) = tiny_batch(&config, 2);
    let (now, future) = targets(&scenes, &config, &device);
    let tg = SogmTargets { labels_3d: labels, now, future };
    let mut optim = OptimConfig::default().init();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut losses = Vec::new();
    for _ in 0..40 {
        let out = model.forward(&pyr).unwrap();
        let parts = sogm_loss(&out, &tg, &LossConfig::default(), &mut rng).unwrap();
        losses.push(parts.total.clone().into_scalar::<f32>());
        let grads = GradientsParams::from_grads(parts.total.backward(), &model);
        model = optim.step(0.01, model, grads);
    }
    eprintln!("tiny overfit losses: {losses:?}");
    let first = losses[0];
    let last = losses[losses.len() - 3..].iter().sum::<f32>() / 3.0;
    assert!(last < first / 3.0, "loss {first} → {last}: {losses:?}");
}

#[test]
fn checkpoint_round_trip() {
    let config = NetConfig::tiny();
    let device = Device::flex();
    let model = config.init(&device).unwrap();
    let (pyr, _, _) = tiny_batch(&config, 1);
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("tiny");
    save_checkpoint(&model, &stem).unwrap();
    let mut other = config.clone();
    other.seed = 7; // different weights, same shapes
    let loaded = load_checkpoint(other.init(&device).unwrap(), &stem);
    assert!(matches!(loaded, Err(NetError::CheckpointMismatch { .. })), "config differs → refused");
    // same config, freshly initialised with other weights, then loaded
    let fresh = config.init(&device).unwrap().map(&mut Scale);
    let loaded = load_checkpoint(fresh, &stem).unwrap();
    let a = model.valid().forward(&pyr).unwrap().sogm_future.into_data();
    let b = loaded.valid().forward(&pyr).unwrap().sogm_future.into_data();
    assert_eq!(a, b);
    let wrong = NetConfig::cpu().init(&device).unwrap();
    let msg = load_checkpoint(wrong, &stem).unwrap_err().to_string();
    assert!(msg.contains("`tiny`") && msg.contains("`cpu`"), "{msg}");
}

/// Doubles every parameter, so a loaded checkpoint must overwrite them.
struct Scale;
impl burn::module::ModuleMapper for Scale {
    fn map_float<const D: usize>(&mut self, param: burn::module::Param<Tensor<D>>) -> burn::module::Param<Tensor<D>> {
        param.map(|t| t.mul_scalar(2.0))
    }
}
