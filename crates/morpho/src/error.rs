//! Errors of the morphology operators.

/// Why a morphology operator refused its input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MorphoError {
    /// A radius is negative, NaN or infinite.
    #[error("morphology: radius '{name}' = {value} must be finite and >= 0")]
    Radius {
        /// Which radius (`r`, `dilate_r`, `erode_r`).
        name: &'static str,
        /// Its value.
        value: f32,
    },
    /// A point coordinate is NaN or infinite.
    #[error("morphology: {set} point {index} has a non-finite coordinate")]
    NonFinite {
        /// "positive", "negative" or "points".
        set: &'static str,
        /// Index in that set.
        index: usize,
    },
    /// A mask does not have one value per point.
    #[error("morphology: mask '{mask}' has {got} values but there are {expected} points")]
    MaskLength {
        /// Which mask.
        mask: &'static str,
        /// Its length.
        got: usize,
        /// The number of points.
        expected: usize,
    },
    /// A point is in both the positive and the negative mask.
    #[error("morphology: point {index} is in both the positive and the negative mask")]
    Overlap {
        /// Index of the first such point.
        index: usize,
    },
    /// The k-d tree could not be built.
    #[error("morphology: k-d tree construction failed: {reason}")]
    Tree {
        /// kiddo's message.
        reason: String,
    },
    /// A raster has inconsistent dimensions.
    #[error("raster: {w} x {h} needs {expected} pixels, got {got}")]
    RasterSize {
        /// Width, pixels.
        w: usize,
        /// Height, pixels.
        h: usize,
        /// `w · h`.
        expected: usize,
        /// Pixels given.
        got: usize,
    },
}
