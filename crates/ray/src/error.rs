//! Errors of PointRay: bad maps, bad frames, bad poses and bad configurations.

/// Why PointRay refused its input. Each variant names what was wrong and where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RayError {
    /// A configuration field is out of its valid range.
    #[error("pointray config: field '{field}' = {value} {reason}")]
    Config {
        /// The offending field of [`crate::PointRayConfig`].
        field: &'static str,
        /// Its value, printed.
        value: String,
        /// What the valid range is.
        reason: &'static str,
    },
    /// The map has no point.
    #[error("pointray: the map is empty")]
    EmptyMap,
    /// Two arrays that must be aligned have different lengths.
    #[error("pointray: '{what}' has {got} values but {expected} were expected")]
    Length {
        /// Which array.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length it must have.
        expected: usize,
    },
    /// A map point or normal is NaN or infinite.
    #[error("pointray: map {what} {index} is not finite")]
    NonFiniteMap {
        /// "point" or "normal".
        what: &'static str,
        /// Index in the map.
        index: usize,
    },
    /// The map spans too many tiles for the dense tile grid.
    #[error(
        "pointray: the map spans {tiles_x} x {tiles_y} tiles (limit {limit} tiles in all); use a larger voxel or tile size"
    )]
    MapTooLarge {
        /// Tiles along x.
        tiles_x: usize,
        /// Tiles along y.
        tiles_y: usize,
        /// The largest tile count accepted.
        limit: usize,
    },
    /// A frame point (or its time) is NaN or infinite.
    #[error("pointray: frame point {index} has a non-finite {what}")]
    NonFiniteFrame {
        /// "coordinate" or "time".
        what: &'static str,
        /// Index in the frame.
        index: usize,
    },
    /// A frame field has the wrong length.
    #[error("pointray: frame field '{field}' has {got} values but the frame has {expected} points")]
    FrameField {
        /// The field.
        field: &'static str,
        /// Its length.
        got: usize,
        /// The number of points.
        expected: usize,
    },
    /// The pose callback returned a non-finite pose.
    #[error("pointray: the pose at frame time {time_s} s is not finite")]
    NonFinitePose {
        /// Time asked, seconds relative to the frame stamp.
        time_s: f32,
    },
    /// No ring model could be derived (no usable point in the first frame).
    #[error("pointray: cannot derive the lidar rings: {reason}")]
    Rings {
        /// Why.
        reason: &'static str,
    },
}
