//! File formats and the dataset store: PLY, the UTIn3D session layout, trajectory formats
//! (loc_pose.ply, TUM) and configuration files.

pub mod atomic;
pub mod config;
pub mod digest;
pub mod labels;
pub mod lock;
pub mod ply;
pub mod poses;
pub mod stats;
pub mod store;
pub mod tum;

pub use store::{Dataset, FrameEntry, Session, StoreError};
