//! Errors of the annotation pipeline; each names the session, file or frame concerned.

use std::path::PathBuf;

/// Why a map could not be built or a session could not be annotated.
#[derive(Debug, thiserror::Error)]
pub enum AnnotateError {
    /// A configuration field is out of range.
    #[error("annotate config: field '{field}' {reason}")]
    Config {
        /// The field.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// A map name that is not a plain folder name.
    #[error("map name '{name}': {reason}")]
    MapName {
        /// The name given.
        name: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The dataset store (missing root or session, bad file names).
    #[error(transparent)]
    Store(#[from] foresee_io::StoreError),
    /// A PLY file could not be read or written (the error names the file).
    #[error(transparent)]
    Ply(#[from] foresee_io::ply::PlyError),
    /// A pose file could not be read (the error names the file).
    #[error(transparent)]
    PoseFile(#[from] foresee_io::poses::PoseFileError),
    /// A configuration file could not be read or written (the error names the file).
    #[error(transparent)]
    ConfigFile(#[from] foresee_io::config::ConfigError),
    /// A session has no frames.
    #[error("session '{session}': no frames in {dir}")]
    NoFrames {
        /// The session.
        session: String,
        /// Its frame folder.
        dir: PathBuf,
    },
    /// A frame lacks a field the pipeline needs, or is malformed.
    #[error("session '{session}': frame {frame}: {reason}")]
    BadFrame {
        /// The session.
        session: String,
        /// The frame file.
        frame: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The session's poses do not match its frames.
    #[error("session '{session}': {path}: {reason}")]
    Poses {
        /// The session.
        session: String,
        /// The pose file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// PointMap refused a frame.
    #[error("session '{session}': frame {frame}: PointMap: {cause}")]
    Slam {
        /// The session.
        session: String,
        /// The frame file (or the step when not a frame).
        frame: String,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: foresee_slam::SlamError,
    },
    /// PointRay refused a frame or the map.
    #[error("session '{session}': {frame}: PointRay: {cause}")]
    Ray {
        /// The session.
        session: String,
        /// The frame file (or "map").
        frame: String,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: foresee_ray::RayError,
    },
    /// A morphology step failed.
    #[error("{step}: morphology: {cause}")]
    Morpho {
        /// Which step.
        step: String,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: foresee_morpho::MorphoError,
    },
    /// No map to annotate with.
    #[error(
        "{root}: no map '{map}' (expected slam_offline/{map}/map_update_XXXX.ply; maps present: {available}); run `foresee map build` first"
    )]
    NoMap {
        /// The dataset root.
        root: PathBuf,
        /// The map name asked for.
        map: String,
        /// Maps present.
        available: String,
    },
    /// Several maps and none chosen.
    #[error("{root} has several maps ({available}): choose one with --map")]
    SeveralMaps {
        /// The dataset root.
        root: PathBuf,
        /// Maps present.
        available: String,
    },
    /// The map file has no usable point.
    #[error("map {path}: {reason}")]
    BadMap {
        /// The map file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The session could not be aligned on the map.
    #[error(
        "session '{session}': alignment on the map failed: only {:.0}% of the non-ground points lie near the map (need {:.0}%); is the map of this building?",
        fitness * 100.0,
        min * 100.0
    )]
    AlignmentFailed {
        /// The session.
        session: String,
        /// Measured fitness.
        fitness: f32,
        /// Required fitness.
        min: f32,
    },
    /// A file or folder operation failed.
    #[error("{path}: {cause}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: std::io::Error,
    },
}

/// `map_err` helper for I/O on a path.
pub(crate) fn io_err(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> AnnotateError {
    let path = path.into();
    move |cause| AnnotateError::Io { path, cause }
}
