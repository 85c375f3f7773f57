//! Errors of the data pipeline, training, evaluation and prediction: each names the session,
//! the frame or the file it is about.

use std::path::PathBuf;

use crate::error::NetError;

/// Everything that can go wrong between the dataset on disk and a trained model.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// Another process is writing the same output folder.
    #[error(transparent)]
    Locked(#[from] foresee_io::lock::LockError),
    /// The dataset store refused a root or a session.
    #[error(transparent)]
    Store(#[from] foresee_io::StoreError),
    /// A PLY file could not be read or written.
    #[error(transparent)]
    Ply(#[from] foresee_io::ply::PlyError),
    /// A pose file is unusable.
    #[error(transparent)]
    Poses(#[from] foresee_io::poses::PoseFileError),
    /// A session has no annotations where the pipeline needs them.
    #[error("session `{session}`: no {what} in {dir} (run `foresee annotate` first)")]
    NotAnnotated {
        /// The session.
        session: String,
        /// What is missing ("annotated frames", "SOGM points").
        what: &'static str,
        /// The folder that should hold them.
        dir: PathBuf,
    },
    /// A frame that cannot make a training or evaluation example.
    #[error("session `{session}`, frame {stamp}: {reason}")]
    Frame {
        /// The session.
        session: String,
        /// The frame stamp (file-name form).
        stamp: String,
        /// Why.
        reason: String,
    },
    /// No usable frame at all where some were needed.
    #[error("{what}: no usable frame ({reason})")]
    NoFrames {
        /// What was being built (the roots, the validation sessions …).
        what: String,
        /// Why the frames were rejected.
        reason: String,
    },
    /// A malformed text file (actors.csv, session.toml, a config).
    #[error("{path}: {reason}")]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line where known.
        reason: String,
    },
    /// A file-system error.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// An invalid training, data or evaluation option.
    #[error("invalid option `{field}`: {reason}")]
    Option {
        /// The dotted field name.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The model refused a batch or a checkpoint.
    #[error(transparent)]
    Net(#[from] NetError),
    /// A non-finite loss: training stopped.
    #[error(
        "non-finite loss {loss} at epoch {epoch}, step {step} (batch of {frames}); the last good checkpoint is kept"
    )]
    NonFiniteLoss {
        /// The loss value.
        loss: f32,
        /// Epoch (0-based).
        epoch: usize,
        /// Global step.
        step: u64,
        /// The frames of the batch, `session/stamp` comma separated.
        frames: String,
    },
    /// A picture could not be written.
    #[error(transparent)]
    Viz(#[from] foresee_viz::VizError),
}

/// Shorthand for results of the data pipeline.
pub type DataResult<T> = std::result::Result<T, DataError>;

/// `map_err` helper for I/O on `path`.
pub(crate) fn io_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> DataError + '_ {
    move |source| DataError::Io { path: path.to_path_buf(), source }
}
