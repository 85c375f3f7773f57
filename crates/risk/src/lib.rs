//! SOGM → Spatiotemporal Risk Map (SRM), paper §V-A, eqs. 3–7.
//!
//! A [`Sogm`] (per-class occupancy probabilities on a 2D+t grid) becomes a [`RiskMap`]:
//! layer 0 is the static risk (permanent + movable classes, diffused in space only),
//! layers `1..` are the dynamic risk (dynamic class, diffused in space and time).
//! The planner reads risk values and gradients by bilinear interpolation
//! ([`RiskMap::sample_static`], [`RiskMap::sample_dynamic`]).
//!
//! Everything here is pure computation: no I/O, parameters passed in, deterministic.
//! [`naive`] holds a direct (slow) implementation of the equations, used by the tests
//! and the `srm_bench` example as the reference.

mod config;
mod diffuse;
mod error;
pub mod naive;
mod peaks;
mod risk_map;
mod srm;

pub use config::{SrmConfig, SrmVariant, TimePadding};
pub use error::RiskError;
pub use peaks::{PeakConfig, risk_peaks};
pub use risk_map::{RiskMap, RiskSample, TimeLookup};
pub use srm::SrmComputer;

use foresee_sogm::Sogm;

/// Converts a SOGM into a risk map with a one-off [`SrmComputer`].
///
/// Use an [`SrmComputer`] directly to reuse its scratch buffers across frames.
pub fn compute_srm(sogm: &Sogm, config: &SrmConfig) -> Result<RiskMap, RiskError> {
    SrmComputer::new(config.clone())?.compute(sogm)
}
