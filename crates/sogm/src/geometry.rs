//! The one definition of a SOGM's geometry.

use serde::{Deserialize, Serialize};

use crate::SogmError;

/// Geometry of a square SOGM: `cells × cells` cells of `cell_m`, and `t_steps` time layers
/// `dt_s` apart. Layer `j` predicts `stamp + (j + 1)·dt_s` (the network's convention: layers
/// t = 0.1 … 4.0 s). `Default` is the paper's (ref §3.1, §3.3: 95 cells of 0.12 m, 40 layers
/// of 0.1 s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SogmGeometry {
    /// Cells per side. Default 95 (`arange(−R/√2, R/√2, 0.12)` with R = 8 m has 95 ticks).
    pub cells: usize,
    /// Cell size, m. Default 0.12 (`dl_2D`).
    pub cell_m: f64,
    /// Time layers. Default 40.
    pub t_steps: usize,
    /// Time between layers, s. Default 0.1 (T_2D = 4 s / 40).
    pub dt_s: f64,
}

impl Default for SogmGeometry {
    fn default() -> Self {
        SogmGeometry { cells: 95, cell_m: 0.12, t_steps: 40, dt_s: 0.1 }
    }
}

/// Relative tolerance of [`SogmGeometry::check_matches`] on lengths and times: a value
/// written as f32 and read back as f64 (0.12 → 0.11999999731779099) still matches.
const REL_TOLERANCE: f64 = 1e-6;

impl SogmGeometry {
    /// Time of layer `j` after the stamp, s: `(j + 1)·dt_s`.
    pub fn layer_time_s(&self, j: usize) -> f64 {
        (j + 1) as f64 * self.dt_s
    }

    /// The horizon, s: `t_steps·dt_s`.
    pub fn horizon_s(&self) -> f64 {
        self.t_steps as f64 * self.dt_s
    }

    /// Side of the grid, m.
    pub fn side_m(&self) -> f64 {
        self.cells as f64 * self.cell_m
    }

    /// Checks that every size is positive and every length and time finite and positive.
    pub fn validate(&self) -> Result<(), SogmError> {
        if self.cells == 0 || self.t_steps == 0 {
            return Err(SogmError::EmptyGrid { t_steps: self.t_steps, h: self.cells, w: self.cells });
        }
        for (field, value) in [("cell_m", self.cell_m), ("dt_s", self.dt_s)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SogmError::Geometry { field, value });
            }
        }
        Ok(())
    }

    /// Checks that predictions of this geometry (made by `producer`) can be used where
    /// `expected` is (by `consumer`): the same cell size, the same time step and the same number
    /// of layers. The cell count may differ: a prediction is resampled onto the consumer's
    /// window, and cells outside the prediction read as zero.
    pub fn check_matches(&self, expected: &SogmGeometry, producer: &str, consumer: &str) -> Result<(), SogmError> {
        let close = |a: f64, b: f64| (a - b).abs() <= REL_TOLERANCE * a.abs().max(b.abs());
        let mismatch = |field, produced, expected| SogmError::Mismatch {
            field,
            produced,
            expected,
            producer: producer.to_owned(),
            consumer: consumer.to_owned(),
        };
        if !close(self.cell_m, expected.cell_m) {
            return Err(mismatch("cell_m", self.cell_m, expected.cell_m));
        }
        if !close(self.dt_s, expected.dt_s) {
            return Err(mismatch("dt_s", self.dt_s, expected.dt_s));
        }
        if self.t_steps != expected.t_steps {
            return Err(mismatch("t_steps", self.t_steps as f64, expected.t_steps as f64));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_geometry_spans_four_seconds_and_eleven_metres() {
        let g = SogmGeometry::default();
        assert!((g.horizon_s() - 4.0).abs() < 1e-12);
        assert!((g.layer_time_s(0) - 0.1).abs() < 1e-12 && (g.layer_time_s(39) - 4.0).abs() < 1e-12);
        assert!((g.side_m() - 11.4).abs() < 1e-12);
        g.validate().unwrap();
    }

    #[test]
    fn mismatches_name_the_field_and_both_sides() {
        let nav = SogmGeometry::default();
        // f32 round trip of the network's config: still the same geometry
        let net = SogmGeometry { cell_m: f64::from(0.12f32), dt_s: f64::from(0.1f32), cells: 61, ..nav };
        net.check_matches(&nav, "checkpoint", "navigation config").unwrap();
        let slow = SogmGeometry { dt_s: 0.2, ..nav };
        let err = slow.check_matches(&nav, "checkpoint out/a", "navigation config").unwrap_err();
        assert_eq!(
            err,
            SogmError::Mismatch {
                field: "dt_s",
                produced: 0.2,
                expected: 0.1,
                producer: "checkpoint out/a".into(),
                consumer: "navigation config".into()
            }
        );
        assert_eq!(
            err.to_string(),
            "SOGM geometry mismatch: dt_s is 0.2 in the checkpoint out/a but 0.1 in the navigation config"
        );
        let short = SogmGeometry { t_steps: 20, ..nav };
        assert!(matches!(short.check_matches(&nav, "a", "b"), Err(SogmError::Mismatch { field: "t_steps", .. })));
        let coarse = SogmGeometry { cell_m: 0.2, ..nav };
        assert!(matches!(coarse.check_matches(&nav, "a", "b"), Err(SogmError::Mismatch { field: "cell_m", .. })));
    }

    #[test]
    fn validate_refuses_empty_and_non_finite_geometry() {
        let g = SogmGeometry::default();
        assert!(matches!(SogmGeometry { cells: 0, ..g }.validate(), Err(SogmError::EmptyGrid { .. })));
        assert!(matches!(
            SogmGeometry { dt_s: f64::NAN, ..g }.validate(),
            Err(SogmError::Geometry { field: "dt_s", .. })
        ));
        assert!(matches!(
            SogmGeometry { cell_m: -0.1, ..g }.validate(),
            Err(SogmError::Geometry { field: "cell_m", .. })
        ));
    }
}
