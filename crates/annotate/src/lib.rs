//! The self-supervised annotation pipeline of Thomas, Zhang, Barfoot (T-RO 2022, §III-B,
//! §III-C, §IV-A, Fig. 4; original code: reference `network-annotation-sim.md` §8 and §5.1).
//!
//! 1. [`mapping`]: the map of a building — PointMap SLAM with loop closure on a mapping
//!    session, PointRay cleaning of dynamic points, refinement sessions localized on the map
//!    and ray-traced to remove movable objects, the ground as the z = 0 plane (flat-ground
//!    prior): `slam_offline/<map>/map_update_XXXX.ply` (classif 1 ground, 2 permanent).
//! 2. [`pipeline`]: per session, alignment on the map, the buffer of new points, closings of
//!    the permanent (r = 0.9 m) and ground (r = 0.2 m) points, PointRay on the remaining points
//!    ([`labels`]: dynamic / movable / uncertain), the two noise-removal closings, and the
//!    back-projection of the labels to every raw point ([`backproject`], each point placed with
//!    its own time's pose).
//! 3. [`sogm`]: per frame, the 2D+t obstacle points (reference §5.1).
//! 4. [`eval`]: labels and SOGM points measured against the simulator's ground truth.
//!
//! The algorithmic steps ([`ground`], [`labels`], [`backproject`], [`sogm`], the metric
//! accumulators of [`eval`]) are pure functions on plain data; [`pipeline`] and [`mapping`] do
//! the dataset I/O through `foresee-io` and report progress through a callback.
//!
//! Occupancy thresholds: the paper labels a buffer point dynamic when its occupancy
//! probability `p_i = o_i / n_i < τ_s = 0.3` and movable when `p_i > τ_m = 0.6`. The original
//! code computes the free ratio `p_free = 1 − p_i` and tests `p_free > 0.7` (dynamic) and
//! `1 − p_free > 0.6`, i.e. `p_free < 0.4` (movable): the same two tests. We keep the paper's
//! form on `p_i` ([`AnnotateConfig::dynamic_max_occupancy`] = 0.3,
//! [`AnnotateConfig::movable_min_occupancy`] = 0.6); points seen fewer than `n_min` = 10 times
//! stay uncertain.

pub mod backproject;
pub mod config;
pub mod error;
pub mod eval;
pub mod ground;
pub mod inputs;
pub mod labels;
pub mod mapping;
pub mod passes;
pub mod pipeline;
pub mod sogm;

pub use config::{AnnotateConfig, MapBuildConfig};
pub use error::AnnotateError;
pub use eval::{
    ClassMetrics, Confusion, EvalReport, NeverAbsent, SogmMetrics, evaluate_session, evaluate_session_with,
};
pub use inputs::SessionInputs;
pub use mapping::{MapBuildOptions, MapBuildReport, build_map};
pub use pipeline::{
    AnnotateOptions, LoadedMap, ProgressEvent, SessionOutcome, SessionReport, Stage, StageSeconds, annotate_session,
    annotate_sessions,
};
