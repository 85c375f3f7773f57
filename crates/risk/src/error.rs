//! Errors of the SRM conversion.

/// Why a SOGM or a configuration cannot be turned into a risk map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RiskError {
    /// The SOGM is malformed (sizes, geometry or a non-finite value).
    #[error(transparent)]
    Sogm(#[from] foresee_sogm::SogmError),
    /// A configuration field is out of its valid range.
    #[error("invalid SRM config: {field} = {value} ({reason})")]
    Config {
        /// Field name.
        field: &'static str,
        /// Offending value.
        value: f64,
        /// What the valid range is.
        reason: &'static str,
    },
}
