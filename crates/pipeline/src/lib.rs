//! The whole runs the `foresee` command starts, as library functions: PointMap on a stored
//! session ([`slam_run`]), the demo's eight stages ([`demo`]), the lifelong-learning study of
//! the paper's Table IV ([`lifelong`]), the generalization study on generated buildings
//! ([`generalize`]), the DeepSOGM factory of the closed loop ([`deep`]), the
//! demo's HTML report ([`report`]) and a session as one coloured PLY ([`export_ply`]).
//!
//! They sit above the algorithm crates and below the command line: each takes its options as
//! a struct, reports what it does to an [`Observer`] (lines of text and the progress of named
//! tasks; the command line draws progress bars, tests collect the lines), and returns a typed
//! [`PipelineError`]. Every stage skips the outputs that exist, so a second run resumes.

pub mod deep;
pub mod demo;
mod error;
pub mod export_ply;
pub mod generalize;
pub mod lifelong;
pub mod net_bench;
mod observe;
pub mod onboard;
pub mod pictures;
pub mod report;
pub mod slam_run;
pub mod stages;

pub use error::{PipelineError, Result, Within};
pub use observe::{Observer, Progress, Recorder, Silent};
