//! Errors of SOGM construction and of geometry checks.

/// Why a SOGM, a geometry or a pair of geometries is not usable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SogmError {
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
    /// A producer's geometry (a checkpoint's) differs from the one its consumer (a
    /// navigation config, a risk map) expects: the prediction would be used mis-timed or
    /// mis-scaled.
    #[error("SOGM geometry mismatch: {field} is {produced} in the {producer} but {expected} in the {consumer}")]
    Mismatch {
        /// The differing field (`cell_m`, `dt_s`, `t_steps`).
        field: &'static str,
        /// Its value on the producing side.
        produced: f64,
        /// Its value on the consuming side.
        expected: f64,
        /// What produced the SOGM (e.g. `checkpoint out/train`).
        producer: String,
        /// What consumes it (e.g. `navigation config`).
        consumer: String,
    },
}
