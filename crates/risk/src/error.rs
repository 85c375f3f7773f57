//! Errors of the SRM conversion.

/// Why a SOGM or a configuration cannot be turned into a risk map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RiskError {
    /// `data.len()` does not match `t_steps * 3 * h * w`.
    #[error("SOGM data has {actual} values, expected t_steps*3*h*w = {expected}")]
    DataSize {
        /// Expected number of values.
        expected: usize,
        /// Actual number of values.
        actual: usize,
    },
    /// A grid dimension is zero.
    #[error("SOGM grid is empty (t_steps={t_steps}, h={h}, w={w})")]
    EmptyGrid {
        /// Number of time layers.
        t_steps: usize,
        /// Rows.
        h: usize,
        /// Columns.
        w: usize,
    },
    /// A geometric parameter (cell size, time step, origin) is not finite or not positive.
    #[error("invalid SOGM geometry: {field} = {value}")]
    Geometry {
        /// Field name.
        field: &'static str,
        /// Offending value.
        value: f64,
    },
    /// A probability is NaN or infinite.
    #[error("SOGM value at index {index} (t={t}, class={class}) is not finite: {value}")]
    NonFinite {
        /// Flat index into `data`.
        index: usize,
        /// Time layer.
        t: usize,
        /// Class channel.
        class: usize,
        /// The value.
        value: f32,
    },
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
