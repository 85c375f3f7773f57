//! The crate's error type: every variant says what was wrong and where.

use std::path::PathBuf;

/// Everything that can go wrong in `foresee-net`.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// A preset name that [`crate::NetConfig::preset`] does not know.
    #[error("unknown network preset `{name}` (known: {known})")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The known names, comma separated.
        known: String,
    },
    /// A configuration value out of its valid range.
    #[error("invalid network config: field `{field}`: {reason}")]
    InvalidConfig {
        /// The dotted field path, e.g. `backbone.neighbor_limits`.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// An [`crate::InputPyramid`] whose arrays do not have the shapes the config implies.
    #[error("bad input pyramid: level {level}, `{field}`: expected {expected}, found {found}")]
    BadPyramid {
        /// Pyramid level (0 = finest); `usize::MAX` for fields outside the levels.
        level: usize,
        /// The offending field.
        field: &'static str,
        /// What was expected (a length, a bound …).
        expected: String,
        /// What was found.
        found: String,
    },
    /// A non-finite coordinate or feature where the pyramid is built or checked.
    #[error("non-finite value in `{field}` at element {index}")]
    NonFinite {
        /// The offending field.
        field: &'static str,
        /// Its flat element index.
        index: usize,
    },
    /// A target tensor whose shape does not match the network outputs.
    #[error("bad loss target `{field}`: expected shape {expected:?}, found {found:?}")]
    BadTarget {
        /// The offending field.
        field: &'static str,
        /// Expected dims.
        expected: Vec<usize>,
        /// Found dims.
        found: Vec<usize>,
    },
    /// A checkpoint written for another preset, config or format version.
    #[error(
        "checkpoint {path} was written for preset `{found_preset}` (format v{found_version}), \
         but the model is preset `{expected_preset}` (format v{expected_version}){detail}"
    )]
    CheckpointMismatch {
        /// The checkpoint's metadata file.
        path: PathBuf,
        /// Preset name stored in the checkpoint.
        found_preset: String,
        /// Format version stored in the checkpoint.
        found_version: u32,
        /// Preset name of the model we load into.
        expected_preset: String,
        /// Format version this crate writes.
        expected_version: u32,
        /// Extra detail (e.g. "same name, different config").
        detail: String,
    },
    /// A compute device this build or this machine cannot provide.
    #[error("device `{device}` is not available: {reason}")]
    DeviceUnavailable {
        /// The device asked for (`cuda:0` …).
        device: String,
        /// Why, and what to do.
        reason: String,
    },
    /// Reading or writing a checkpoint file failed.
    #[error("checkpoint I/O on {path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: std::io::Error,
    },
    /// The checkpoint metadata could not be parsed or written.
    #[error("checkpoint metadata {path}: {cause}")]
    Metadata {
        /// The file.
        path: PathBuf,
        /// The underlying error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: serde_json::Error,
    },
    /// A calibration file that does not fit the network it is used with.
    #[error("calibration {path}: {reason}")]
    BadCalibration {
        /// The `calibration.json` file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A file whose content is not the one its checkpoint recorded (corrupted, or from another
    /// checkpoint).
    #[error(
        "{path} is corrupted or belongs to another checkpoint: its SHA-256 is {found}, the checkpoint recorded {expected}"
    )]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// The recorded digest.
        expected: String,
        /// The file's digest.
        found: String,
    },
    /// burn's record store refused the weights file.
    #[error("checkpoint weights {path}: {message}")]
    Record {
        /// The `.bpk` file.
        path: PathBuf,
        /// burn's message.
        message: String,
    },
}

/// Shorthand for results of this crate.
pub type Result<T, E = NetError> = std::result::Result<T, E>;
