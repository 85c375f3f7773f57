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
    #[error("{path}: {cause}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: std::io::Error,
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
    move |cause| DataError::Io { path: path.to_path_buf(), cause }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The message of `e` and of every `source()` below it joined by ": ", as anyhow prints an
    /// error chain with `{:#}`.
    fn chain(e: &dyn std::error::Error) -> String {
        let mut parts = vec![e.to_string()];
        let mut next = e.source();
        while let Some(cause) = next {
            parts.push(cause.to_string());
            next = cause.source();
        }
        parts.join(": ")
    }

    #[test]
    fn an_io_error_is_named_once_in_a_printed_error_chain() {
        let path = std::path::Path::new("/nonexistent/foresee/actors.csv");
        let e = std::fs::read_to_string(path).map_err(io_err(path)).unwrap_err();
        assert!(matches!(&e, DataError::Io { .. }), "{e}");
        let printed = chain(&e);
        assert!(printed.contains("/nonexistent/foresee/actors.csv"), "{printed}");
        assert_eq!(printed.matches("(os error").count(), 1, "{printed}");
        // the same through the model's checkpoint errors
        let e = DataError::from(NetError::Io { path: path.to_path_buf(), cause: std::io::Error::from_raw_os_error(2) });
        let printed = chain(&e);
        assert_eq!(printed.matches("(os error").count(), 1, "{printed}");
    }
}
