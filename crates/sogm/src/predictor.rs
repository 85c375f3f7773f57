//! What a source of SOGM predictions from lidar frames implements.

use foresee_core::Stamp;

use crate::{CentredSogm, SogmGeometry};

/// One lidar frame as a predictor receives it: its points in the map frame (as the
/// localization places them) and the sensor's position.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    /// Stamp of the frame.
    pub stamp: Stamp,
    /// The lidar's position in the map frame, m.
    pub sensor_xyz: [f64; 3],
    /// Every point of the frame in the map frame, m.
    pub points: &'a [[f64; 3]],
}

/// Why a prediction could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PredictError {
    /// Fewer frames than [`Predictor::frames_needed`].
    #[error("the predictor needs {needed} frames, got {got}")]
    TooFewFrames {
        /// Frames the predictor needs.
        needed: usize,
        /// Frames it got.
        got: usize,
    },
    /// The model failed on these frames (e.g. no point near the sensor).
    #[error("prediction failed: {0}")]
    Model(#[source] Box<dyn std::error::Error + Send + Sync>),
}

/// A source of SOGM predictions from the last few lidar frames (the trained network).
/// Callers keep the frames: a closed loop, a dataset replay or a robot node hands over the
/// newest [`Predictor::frames_needed`] frames each time it wants a prediction.
pub trait Predictor: Send {
    /// A short name for reports and logs.
    fn name(&self) -> &str;
    /// The geometry of every prediction: compare it with the consumer's
    /// ([`SogmGeometry::check_matches`]) before the first one is used.
    fn geometry(&self) -> SogmGeometry;
    /// How many frames a prediction is made from.
    fn frames_needed(&self) -> usize;
    /// Predicts from `frames`, newest first (at least [`Predictor::frames_needed`]; the
    /// newest are used). The prediction is stamped with the newest frame's stamp and
    /// centred on its sensor.
    fn predict(&mut self, frames: &[Frame<'_>]) -> Result<CentredSogm, PredictError>;
}
