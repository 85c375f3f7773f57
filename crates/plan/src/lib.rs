//! Global planning (A* on an inflated costmap) and local planning (a risk-aware Timed
//! Elastic Band optimised by Levenberg–Marquardt, with homotopy classes), after the
//! navigation system of paper §V (Figs. 8–9, 13) and the `teb_risk_map_planner` fork of TEB
//! (reference slam-ray-teb.md §4).
//!
//! Algorithm crate: no I/O, parameters passed in, plain data in and out, deterministic
//! (rayon is used only over independent bands, collected in order).

mod astar;
mod costmap;
mod error;
mod geometry;
mod homotopy;
mod planner;
pub mod teb;

pub use astar::{AstarConfig, astar, path_length};
pub use costmap::Costmap;
pub use error::PlanError;
pub use geometry::{Pose2, VelocityCommand, normalize_angle};
pub use homotopy::{HomotopyConfig, winding_signature};
pub use planner::{CandidateSummary, CycleConfig, LocalPlanner, PlanInput, PlanOutput, PlannerConfig, TimedPose};
pub use teb::{LinearSolver, TebConfig};
