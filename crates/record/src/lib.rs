//! Recording simulated sessions in the UTIn3D layout, and looking at them.
//!
//! [`record_session`] runs a [`foresee_sim::Simulation`] at 60 Hz and scans its lidar at
//! 10 Hz, every column at its own time against the world at that time
//! ([`scene::HistoryScene`]), and writes:
//!
//! ```text
//! runs/<s>/velodyne_frames/<stamp>.ply  x y z intensity ring time   (sensor frame, as a real Velodyne)
//! runs/<s>/gt_frames/<stamp>.ply        cat                         (true category of each raw point)
//! runs/<s>/loc_pose.ply                 drifting wheel odometry, base_link in the map frame
//! runs/<s>/gt_pose.ply                  true base_link poses
//! runs/<s>/sim/actors.csv               every actor at every frame stamp
//! runs/<s>/sim/world.json               the world instance (solids, bounds, seeds)
//! runs/<s>/sim/session.toml             the resolved recording options
//! ```
//!
//! A session is written under a hidden temporary name and renamed when complete, so an
//! interrupted recording never looks finished; a finished one is skipped when asked again.

pub mod actors;
pub mod render;
pub mod scene;
pub mod session;
pub mod world_file;

pub use session::{
    DiskEstimate, MAX_DURATION_S, PlanEvent, PlannedSession, RecordError, RecordOptions, RecordSummary, SessionKind,
    check_space, record_plan, record_session,
};
