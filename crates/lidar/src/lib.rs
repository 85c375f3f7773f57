//! Geometry and the lidar of the foresee simulator: solid primitives, ray casting with an
//! acceleration structure, articulated pedestrian bodies and the spinning-lidar model.

#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod beams;
pub mod body;
pub mod bvh;
pub mod fan;
pub mod geom;
pub mod lidar;
pub mod noise;
pub mod raycast;
pub mod scan;
pub mod synthetic;

pub use body::{
    BODY_SOLIDS, BodyState, BoundingCylinder, advance_gait_phase, body_solids, gait_phase_rate, stride_length_m,
};
pub use bvh::Bvh;
pub use fan::{Fan, FanScratch};
pub use geom::{Aabb, Shape, Solid};
pub use lidar::{Imperfections, LidarConfig, LidarConfigError, Spin};
pub use noise::noise_key;
pub use raycast::{
    BruteForce, Hit, HitTarget, PreparedShape, Ray, RayByRay, RayCaster, SurfaceHit, intersect_floor, intersect_shape,
};
pub use scan::{FrameRequest, ScanError, ScanScratch, ScanStats, SceneAtTime, intensity, scan_frame};
