//! `foresee-net`: the SOGM network of Thomas, Zhang & Barfoot, "The Foreseeable Future"
//! (T-RO 2022, §IV-C/D) in burn 0.22.
//!
//! * [`NetConfig`] with the `paper`, `cpu` and `tiny` presets → [`NetConfig::init`] →
//!   [`SogmNet`] → [`SogmNet::forward`] on an [`InputPyramid`] → [`SogmOutput`] logits.
//! * [`InputPyramid::build`] makes the network input of a batch of sensor-centred clouds
//!   (grid subsampling with barycentres, cell-grid radius neighbours, the 2D pooling rows).
//! * [`loss`]: the 3D cross-entropy, the init/merged BCE and the masked propagation loss.
//! * [`optim`]: the reference SGD and learning-rate schedule; [`checkpoint`]: `.bpk` weights
//!   plus a JSON config file.
//! * [`info`]: the per-layer parameter table.
//! * [`data`]: sessions → examples (merging, rectification, subsampling, augmentation, SOGM
//!   labels); [`sampler`] and [`batcher`]: frame sampling and the producer thread;
//!   [`train`]: the training loop with checkpoints and exact resumption.
//! * [`eval`]: SOGM AP (standard and the original variant, [`foresee_sogm::metrics`]) with the
//!   [`baselines`]; [`predict`]: `.npy` outputs ([`npy`]) and pictures; [`calibrate`]: the
//!   per-step decision thresholds of the dynamic channel (`DeepSOGM_cal` in navigation).
//! * [`predictor`]: the trained network as a [`foresee_sogm::Predictor`] (what the closed
//!   loop's DeepSOGM runs).
//!
//! "ref §x" in the docs means `reference/network-annotation-sim.md` section x.

pub mod average;
pub mod backbone;
pub mod baselines;
pub mod batcher;
pub mod calibrate;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod device;
pub mod error;
pub mod eval;
pub mod fast;
pub mod grid2d;
pub mod host;
pub mod infer;
pub mod info;
pub mod kernel_points;
pub mod kpconv;
pub mod loss;
pub mod model;
pub mod neighbors;
pub mod npy;
pub mod optim;
pub mod predict;
pub mod predictor;
pub mod projection;
pub mod pyramid;
pub mod sampler;
pub mod subsample;
pub mod synthetic;
pub mod train;
pub mod train_config;
pub mod train_log;
pub mod unet;

pub use checkpoint::{load_checkpoint, save_checkpoint};
pub use config::{BackboneConfig, GridConfig, NetConfig, PRESETS, PropagationConfig, UnetConfig};
pub use device::ComputeDevice;
pub use error::{NetError, Result};
pub use grid2d::Grid2d;

pub use info::{LayerRow, LayerTable, info, info_for};
pub use loss::{LossConfig, LossParts, SogmTargets};
pub use model::{SogmNet, SogmOutput};
pub use optim::OptimConfig;
pub use pyramid::{InputPyramid, PyramidLevel};
pub use subsample::{Cloud, grid_subsample};
