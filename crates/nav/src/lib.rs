//! The navigation system in closed loop in the simulator and the paper's simulation
//! experiment protocol (T-RO 2022 §V–VI, Figs. 10–12).
//!
//! - [`predict`]: the prediction sources (NoPreds, IgnoreDyn, LinSOGM, GtSOGM, a DeepSOGM
//!   closure) and the 250 ms [`predict::DelayLine`];
//! - [`closed_loop`]: one run ([`run_navigation`]): lidar at 10 Hz → SOGM → SRM → TEB →
//!   commands, the simulator at 60 Hz;
//! - [`metrics`]: T_f, %C, %R, AAS, %S, ALS, %B and the real-robot encounter metrics;
//! - [`experiment`]: methods × seeds in parallel, resumable, with reports and box plots;
//! - [`replay`]: run traces and their top-view GIFs.
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod closed_loop;
pub mod config;
pub mod crowd_record;
pub mod error;
pub mod global;
pub mod grid;
pub mod metrics;
pub mod observe;
pub mod predict;
pub mod replay;

pub use closed_loop::{CrowdSource, RunOutcome, RunSetup, StageTimings, run_navigation, standard_predictor};
pub use config::{Ablation, Method, NavConfig, PredictionConfig, Source};
pub use crowd_record::CrowdRecord;
pub use error::NavError;
pub use metrics::{
    EncounterConfig, EncounterMetrics, NavMetrics, NavSample, encounter_distances, encounter_metrics,
    navigation_metrics,
};
pub use observe::{GroundTruthLocalization, Localization};
pub use predict::{DeepSogm, DelayLine, PredictInput, PredictionSource};
pub use replay::{ReplayOptions, RunTrace, render_trace_gif};
pub mod experiment;
pub mod plot;
pub mod report;

pub use experiment::{
    ExperimentConfig, ExperimentResults, Progress, RunRecord, run_experiment, run_experiment_with, run_one,
};
