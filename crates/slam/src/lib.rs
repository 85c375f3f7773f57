//! PointMap (Thomas, Zhang, Barfoot, T-RO 2022, §III-A and Table I): lidar frame preprocessing,
//! point-to-plane ICP with motion-distortion correction inside the iterations (eq. 1), a 3 cm
//! voxel point map, localization / mapping / SLAM modes, and automatic loop closure with an
//! SE(3) pose graph.
//!
//! Algorithm crate: no file or terminal I/O; parameters ([`PointMapConfig`]) and RNG are passed
//! in, data in and out is plain. The original code's exact rules are cited as "ref §x" =
//! `reference/slam-ray-teb.md` §x.
//!
//! Entry points: [`PointMap::new_slam`] + [`PointMap::slam`], [`PointMap::new_localization`] +
//! [`PointMap::localize`], [`map_from_poses`], [`register_clouds`],
//! [`loop_closure::close_loops`], [`register_pair`]; trajectory metrics in [`eval`].

pub mod config;
pub mod error;
pub mod eval;
pub mod geom;
pub mod icp;
pub mod loop_closure;
pub mod map;
pub mod normals;
pub mod pose_graph;
pub mod preprocess;
pub mod slam;
pub mod solve;
pub mod subsample;
pub mod synthetic;

pub use config::{
    GroundConfig, IcpConfig, LoopClosureConfig, MapConfig, NnIndexKind, NormalMethod, PointMapConfig, PreprocessConfig,
};
pub use error::SlamError;
pub use icp::{Icp, IcpFailure, IcpInput, IcpResult, IcpStatus};
pub use map::{Map, MapMatch};
pub use preprocess::{PreparedFrame, Preprocessor};
pub use slam::{
    FrameFlags, FrameResult, MapBuilder, PairRegistration, PointMap, StageTimings, map_from_poses, register_clouds,
    register_pair,
};
