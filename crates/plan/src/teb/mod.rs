//! The Timed Elastic Band: a band of poses and time intervals optimised by
//! Levenberg–Marquardt over the TEB costs plus the two risk costs of the paper (Fig. 9).

mod band;
mod config;
mod edges;
mod optimize;
mod penalty;
mod solver;

pub use band::Band;
pub use config::{LinearSolver, TebConfig};
pub use optimize::{RiskContext, TebProblem, optimize_band};
pub use solver::{BandedCholesky, BandedMatrix};
