//! The error of a pipeline: the typed error of the crate that failed, inside the steps that
//! were running, or a refusal of the inputs.

use std::error::Error;
use std::fmt;

/// What went wrong in a pipeline.
#[derive(Debug)]
pub enum PipelineError {
    /// An error of a foresee crate, the OS or a format, as it was returned.
    Failed(Box<dyn Error + Send + Sync>),
    /// An error inside a named step (`map build`, `frame …/000123.ply`).
    In {
        /// The step.
        what: String,
        /// Its error.
        cause: Box<PipelineError>,
    },
    /// The inputs or the state on disk do not allow the run; the message says why.
    Refused(String),
}

impl PipelineError {
    /// A refusal with this message.
    pub fn refused(why: impl Into<String>) -> PipelineError {
        PipelineError::Refused(why.into())
    }
}

impl fmt::Display for PipelineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PipelineError::Failed(e) => e.fmt(f),
            PipelineError::In { what, .. } => f.write_str(what),
            PipelineError::Refused(why) => f.write_str(why),
        }
    }
}

impl Error for PipelineError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        match self {
            PipelineError::Failed(e) => e.source(),
            PipelineError::In { cause, .. } => Some(cause.as_ref()),
            PipelineError::Refused(_) => None,
        }
    }
}

/// The result of a pipeline step.
pub type Result<T, E = PipelineError> = std::result::Result<T, E>;

macro_rules! failed_from {
    ($($t:ty),* $(,)?) => {
        $(impl From<$t> for PipelineError {
            fn from(e: $t) -> Self {
                PipelineError::Failed(Box::new(e))
            }
        })*
    };
}

failed_from!(
    std::io::Error,
    serde_json::Error,
    foresee_core::TrajectoryError,
    foresee_io::StoreError,
    foresee_io::ply::PlyError,
    foresee_io::lock::LockError,
    foresee_io::config::ConfigError,
    foresee_io::poses::PoseFileError,
    foresee_io::stats::StatsError,
    foresee_sim::WorldError,
    foresee_record::RecordError,
    foresee_record::render::RenderError,
    foresee_slam::SlamError,
    foresee_annotate::AnnotateError,
    foresee_net::NetError,
    foresee_net::data::DataError,
    foresee_nav::NavError,
    foresee_sogm::SogmError,
    foresee_sogm::PredictError,
    foresee_risk::RiskError,
    foresee_viz::VizError,
);

/// Names the step a result comes from, as anyhow's `context` does.
pub trait Within<T> {
    /// The error, if any, happened in `what`.
    fn within(self, what: impl Into<String>) -> Result<T>;
    /// The same, the step's name made only on error.
    fn within_with<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T>;
}

impl<T, E: Into<PipelineError>> Within<T> for std::result::Result<T, E> {
    fn within(self, what: impl Into<String>) -> Result<T> {
        self.map_err(|e| PipelineError::In { what: what.into(), cause: Box::new(e.into()) })
    }

    fn within_with<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T> {
        self.map_err(|e| PipelineError::In { what: what().into(), cause: Box::new(e.into()) })
    }
}

/// Returns a [`PipelineError::Refused`] with a formatted message.
#[macro_export]
macro_rules! refuse {
    ($($arg:tt)*) => {
        return Err($crate::PipelineError::Refused(format!($($arg)*)))
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain(e: &dyn Error) -> Vec<String> {
        let mut out = vec![e.to_string()];
        let mut s = e.source();
        while let Some(c) = s {
            out.push(c.to_string());
            s = c.source();
        }
        out
    }

    #[test]
    fn steps_wrap_the_crate_error_and_the_chain_names_each_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let r: Result<()> = Err::<(), _>(io).within("reading frame 7").within("map build");
        let e = r.unwrap_err();
        assert_eq!(chain(&e), ["map build", "reading frame 7", "no such file"]);
        let f = || -> Result<()> { refuse!("session '{}' has no frames", "x") };
        assert_eq!(f().unwrap_err().to_string(), "session 'x' has no frames");
    }
}
