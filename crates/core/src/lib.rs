//! Core types of foresee: the data that flows between the pipeline stages.
//!
//! Nothing here does I/O. Conventions (see `ARCHITECTURE.md`):
//! - positions are `Point3`, directions `Vector3`; transforms are named `target_from_source`;
//! - timestamps are [`Stamp`] (integer nanoseconds); durations and per-point times are `f64`/`f32`
//!   seconds with an `_s` suffix;
//! - angles are radians.

pub mod bench;
pub mod cloud;
pub mod label;
pub mod memory;
pub mod pose;
pub mod stamp;
pub mod voxel;

pub use cloud::{CloudError, PointCloud};
pub use label::{Label, SimCategory};
pub use pose::{Trajectory, TrajectoryError, align_2d, interpolate_pose};
pub use stamp::{Stamp, StampError};

/// Rigid transform used for every pose: `Isometry3<f64>`.
pub type Iso3 = nalgebra::Isometry3<f64>;
