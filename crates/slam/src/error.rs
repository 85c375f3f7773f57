//! Typed errors of the PointMap crate.

/// What went wrong in PointMap, and on which frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SlamError {
    /// The frame has no point, or none left after removing non-finite and too-close points.
    #[error("frame {frame_index}: {valid} valid points out of {total}, at least {min} needed")]
    TooFewPoints {
        /// Index of the frame in the session (0 = first frame given to this PointMap).
        frame_index: usize,
        /// Points with finite coordinates beyond the minimum range.
        valid: usize,
        /// Points in the input cloud.
        total: usize,
        /// Minimum required ([`crate::PreprocessConfig::min_points`]).
        min: usize,
    },
    /// An optional field of the input cloud has the wrong length.
    #[error("frame {frame_index}: invalid cloud: {cause}")]
    InvalidCloud {
        /// Index of the frame.
        frame_index: usize,
        /// The inconsistency (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: foresee_core::CloudError,
    },
    /// After preprocessing, no point has a usable normal.
    #[error("frame {frame_index}: no point with a valid normal after preprocessing")]
    NoNormals {
        /// Index of the frame.
        frame_index: usize,
    },
    /// A pose given as input is NaN or infinite.
    #[error("{what}: pose is not finite")]
    NonFinitePose {
        /// Which input.
        what: &'static str,
    },
    /// Localization needs a map with points.
    #[error("localization needs a non-empty map")]
    EmptyMap,
    /// The number of frames and of poses differ.
    #[error("{frames} frames but {poses} poses")]
    LengthMismatch {
        /// Number of frames.
        frames: usize,
        /// Number of poses.
        poses: usize,
    },
    /// The configuration is inconsistent.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// The pose graph of the loop closure could not be optimized.
    #[error(transparent)]
    PoseGraph(#[from] crate::pose_graph::PoseGraphError),
}
