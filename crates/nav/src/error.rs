//! Typed failures of the navigation crate.

use std::path::PathBuf;

/// Why a run, an experiment or a picture failed.
#[derive(Debug, thiserror::Error)]
pub enum NavError {
    /// A configuration value is invalid.
    #[error("invalid configuration '{field}': {reason}")]
    Config {
        /// The field.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The world or simulation cannot start.
    #[error(transparent)]
    Sim(#[from] foresee_sim::SimError),
    /// The world description is invalid.
    #[error(transparent)]
    World(#[from] foresee_sim::WorldError),
    /// The lidar failed on a frame.
    #[error("lidar frame {frame}: {cause}")]
    Scan {
        /// Frame index.
        frame: usize,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: foresee_lidar::ScanError,
    },
    /// The SRM rejected a SOGM.
    #[error("SRM at frame {frame}: {cause}")]
    Risk {
        /// Frame index.
        frame: usize,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: foresee_risk::RiskError,
    },
    /// The global planner found no path.
    #[error("global path to waypoint {waypoint} ({x:.2}, {y:.2}): {cause}")]
    GlobalPath {
        /// Tour waypoint index.
        waypoint: usize,
        /// Waypoint x, m.
        x: f64,
        /// Waypoint y, m.
        y: f64,
        /// The planner's error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: foresee_plan::PlanError,
    },
    /// The planner configuration is invalid.
    #[error("planner: {0}")]
    Planner(foresee_plan::PlanError),
    /// A predictor's SOGMs do not have the navigation's geometry.
    #[error(transparent)]
    Geometry(#[from] foresee_sogm::SogmError),
    /// A method needs a prediction source the caller did not supply.
    #[error("method {method} needs a DeepSOGM predictor factory (none given)")]
    MissingPredictor {
        /// The method.
        method: String,
    },
    /// Reading or writing a file.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: std::io::Error,
    },
    /// A JSON file could not be encoded or decoded.
    #[error("{path}: {reason}")]
    Json {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A picture could not be written.
    #[error(transparent)]
    Viz(#[from] foresee_viz::VizError),
}
