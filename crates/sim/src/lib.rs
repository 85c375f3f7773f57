//! The foresee simulator: a building, crowds of Flow Followers and a Jackal-like robot.
//! The lidar and the geometry it sees live in `foresee-lidar` (only its `geom` solids are
//! used here).
//!
//! - [`world`]: the TOML building description, validation, random furniture, built-in
//!   worlds and a generator; [`world::WorldInstance`] holds the solids and flow fields.
//! - [`flow`]: costmap, Dijkstra value function and Farid–Simoncelli flow fields.
//! - [`crowd`]: Flow Followers, standers, Bouncers and Wanderers at 60 Hz.
//! - [`robot`]: differential drive with acceleration limits, arc integration, drifting
//!   odometry; [`tour`]: the scripted tour controller and its A* planner.
//! - [`sim`]: the [`Simulation`] loop owning all of it.
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod astar;
pub mod config;
pub mod crowd;
pub mod error;
pub mod flow;
pub mod geom2;
pub mod grid;
pub mod obstacles;
pub mod robot;
pub mod sim;
pub mod tour;
pub mod world;

pub use config::{CrowdConfig, OdometryConfig, RobotConfig, SimConfig, TourConfig};
pub use crowd::{ActorState, Behaviour, Crowd};
pub use error::{SimError, WorldError};
pub use robot::{Contact, DiffDrive, Odometry, Pose2, RobotState};
pub use sim::Simulation;
pub use tour::{TourController, TourStatus};
pub use world::{FloorKind, World, WorldInstance, builtin_world, generate_floor, generate_world};
