//! `foresee-net`: the SOGM network of Thomas, Zhang & Barfoot, "The Foreseeable Future"
//! (T-RO 2022, §IV-C/D) in burn 0.22.
//!
//! * [`NetConfig`] with the `paper`, `cpu` and `tiny` presets → [`NetConfig::init`] →
//!   [`SogmNet`] → [`SogmNet::forward`] on an [`InputPyramid`] → [`SogmOutput`] logits.
//! * [`InputPyramid::build`] makes the network input of a batch of sensor-centred clouds
//!   (grid subsampling with barycentres, cell-grid radius neighbours, the 2D pooling rows).
//! * [`load_checkpoint`] / [`save_checkpoint`]: `.bpk` weights plus a JSON config file;
//!   [`info`]: the per-layer parameter table.
//! * [`layers`]: the KPConv backbone, kernel points, neighbours, the 2D projection and the
//!   U-Net with its propagation blocks.
//! * [`data`]: sessions → examples (merging, rectification, subsampling, augmentation, SOGM
//!   labels).
//! * [`training`]: the losses (3D cross-entropy, init/merged BCE, masked propagation loss),
//!   the reference SGD and schedule, frame sampling and the producer thread, the training
//!   loop with checkpoints and exact resumption, and the host training engine.
//! * [`inference`]: the host inference engine, batched prediction, `.npy` outputs and
//!   pictures, and [`inference::NetPredictor`], the trained network as a
//!   [`foresee_sogm::Predictor`] (what the closed loop's DeepSOGM runs).
//! * [`evaluation`]: SOGM AP (standard and the original variant, [`foresee_sogm::metrics`])
//!   with the LinSOGM / GtSOGM baselines, and the per-step decision thresholds of the dynamic
//!   channel (`DeepSOGM_cal` in navigation).
//!
//! The implementation modules are private; these five modules and the items below are the
//! crate's interface.
//!
//! "ref §x" in the docs means `reference/network-annotation-sim.md` section x.

mod average;
mod backbone;
mod baselines;
mod batcher;
mod calibrate;
mod checkpoint;
mod config;
pub mod data;
mod device;
mod error;
mod eval;
mod fast;
mod grid2d;
mod host;
mod infer;
mod info;
mod kernel_points;
mod kpconv;
mod loss;
mod model;
mod neighbors;
mod npy;
mod optim;
mod predict;
mod predictor;
mod projection;
mod pyramid;
mod sampler;
mod subsample;
pub mod synthetic;
mod train;
mod train_config;
mod train_log;
mod unet;

pub use checkpoint::{CHECKPOINT_VERSION, CheckpointMeta, load_checkpoint, read_meta, save_checkpoint};
pub use config::{BackboneConfig, GridConfig, NetConfig, PRESETS, PropagationConfig, UnetConfig};
pub use device::ComputeDevice;
pub use error::{NetError, Result};
pub use grid2d::Grid2d;
pub use info::{LayerRow, LayerTable, info, info_for};
pub use model::{SogmNet, SogmOutput};
pub use pyramid::{InputPyramid, PyramidLevel};
pub use subsample::{Cloud, grid_subsample};

/// The layers: the KPConv backbone (paper §IV-C), kernel points, cell-grid neighbours, the
/// projection to the 2D grid, and the U-Net with its propagation blocks (§IV-D).
pub mod layers {
    pub use crate::backbone::{Backbone, ConvBlock, UnaryBlock, encoder_channels, max_pool};
    pub use crate::kernel_points::{
        KernelPoints, MAX_KERNEL_POINTS, disposition_energy, layer_kernel_points, optimized_disposition,
    };
    pub use crate::kpconv::{KpConv, KpGeometry, Neighborhoods, influence_weights, kpconv_direct};
    pub use crate::model::Stages;
    pub use crate::neighbors::{CellGrid, NONE, Rows};
    pub use crate::projection::{SlotPools, project_to_grid};
    pub use crate::unet::{
        ConvBn, ConvCl, Gather, Gathers, Map, PropagationBlock, Resnet2d, Unet, batch_norm_rows, head,
        interpolation_matrix, upsample_bilinear,
    };
}

/// Training: the losses, the optimiser and its weight average, frame sampling and the batch
/// producer, the training loop with its checkpoints, logs and exact resumption, and the host
/// training engine.
pub mod training {
    pub use crate::average::WeightAverage;
    pub use crate::batcher::{Batch, BatchLimits, Producer};
    pub use crate::host::{HostNet, HostTrainer, LossValues, StepInput};
    pub use crate::loss::{
        LossConfig, LossParts, SogmTargets, coefficients, cross_entropy_3d, init_loss, merged_target, propagation_loss,
        propagation_loss_with_draws, soft_bce_with_logits, sogm_loss,
    };
    pub use crate::optim::OptimConfig;
    pub use crate::sampler::{Draw, Sampler, SamplerConfig, SamplerState};
    pub use crate::train::{
        Engine, TrainEvent, TrainOptions, TrainOutcome, files, recover_checkpoint, train, train_step, verify_checkpoint,
    };
    pub use crate::train_config::{TrainConfig, TrainState};
    pub use crate::train_log::{LogRow, TrainLog, ValRow};
}

/// Inference: the host inference engine, prediction on clouds and sessions, `.npy` outputs and
/// pictures, and the trained network as a [`foresee_sogm::Predictor`].
pub mod inference {
    pub use crate::fast::{FastNet, ROWS};
    pub use crate::infer::{Prediction, predict_clouds, predict_pyramid};
    pub use crate::npy::{NpyElement, npy_bytes, write_npy};
    pub use crate::predict::{PredictOptions, PredictSummary, data_config_of, predict_session, sogm_picture};
    pub use crate::predictor::{Engine, NetPredictor, load_trained};
}

/// Evaluation: SOGM average precision of the network and the baselines (Static, LinSOGM,
/// GtSOGM), and the per-step decision thresholds of the dynamic channel.
pub mod evaluation {
    pub use crate::baselines::{
        ACTOR_RADIUS_M, ActorRow, ActorTrack, VISIBLE_RADIUS_M, disks, gt_sogm, lin_sogm, seen,
    };
    pub use crate::calibrate::{Calibration, FILE as CALIBRATION_FILE, FORMAT as CALIBRATION_FORMAT, f_beta};
    pub use crate::eval::{MethodScores, SogmReport, Summary, eval_frames, evaluate};
}
