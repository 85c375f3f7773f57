//! ROS 1 data for foresee: a bag of `sensor_msgs/PointCloud2` and `nav_msgs/Odometry` (or
//! tf) imported as a session of the UTIn3D layout ([`import::import_rosbag`]).
//!
//! The container is read with the `rosbag` crate ([`bag`]); the payloads are decoded here from
//! the ROS 1 serialization ([`wire`], [`msg`]) by pure functions over byte slices, and a cloud
//! becomes a [`foresee_core::PointCloud`] in [`cloud`].

pub mod bag;
pub mod cloud;
pub mod defs;
pub mod encode;
pub mod import;
pub mod msg;
pub mod wire;

pub use bag::{Bag, BagError};
pub use cloud::{Layout, LayoutError};
pub use import::{ImportError, ImportOptions, ImportSummary, OdometrySource, import_rosbag};
