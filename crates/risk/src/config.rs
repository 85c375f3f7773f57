//! SRM parameters. `Default` is the paper (§V-A); [`SrmConfig::original`] is the
//! onboard code (`fast_collider.py::get_diffused_risk`, reference
//! network-annotation-sim.md §6).

use serde::{Deserialize, Serialize};

use crate::RiskError;

/// Which formulation of the risk map to compute.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SrmVariant {
    /// Paper eqs. 3–7: threshold (eq. 3), diffusion (eqs. 4–5), normalised diffusion (eq. 6),
    /// root (eq. 7), for the dynamic channel and (space only) for the static channels.
    #[default]
    Paper,
    /// The onboard code (reference network-annotation-sim.md §6 steps 1–5):
    /// soft hysteresis on the probabilities, a static risk from the *continuous*
    /// max(permanent, movable) probabilities, an extra "low-risk" dynamic term
    /// `0.4 * (K_d * D)^(1/p) / max`, combined with the thresholded term by `max`,
    /// and everything scaled by `output_scale`.
    Original,
}

/// Border handling of the time diffusion (eq. 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TimePadding {
    /// Sum only over the layers that exist (eq. 5 read literally).
    #[default]
    Zero,
    /// Repeat the first/last layer (the original's `Conv3d(padding_mode='replicate')`).
    Replicate,
}

/// Parameters of the SOGM → SRM conversion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SrmConfig {
    /// Formulation. Default `paper`.
    pub variant: SrmVariant,
    /// τ_risk: probability above which a cell is risky (eq. 3). Unitless, default 0.4
    /// (paper §V-A; same value in the original code).
    pub risk_threshold: f32,
    /// d0 of the dynamic spatial kernel (eq. 4), metres. Default 1.2 (paper §V-A; original 1.2).
    pub dynamic_range_m: f64,
    /// d0 of the static spatial kernel, metres. Default 0.9 (paper §V-A); the onboard code uses 1.1.
    pub static_range_m: f64,
    /// Δ0 of the time kernel (eq. 5), seconds. Default 1.0 (paper §V-A; original 1.0).
    pub time_range_s: f64,
    /// Power p of the kernels and 1/p root (eqs. 4–7). Default 3 (paper §V-A); the
    /// "SOGM_p1" ablation (paper Table V) uses 1.
    pub power: f32,
    /// Diffuse the dynamic risk in time (eqs. 5–6). Default true; false is the paper's
    /// "no time diffusion" ablation (Table V).
    pub time_diffusion: bool,
    /// Border handling of the time kernel. Default `zero` (paper); `replicate` in the original.
    pub time_padding: TimePadding,
    /// Soft hysteresis lower bound (original variant only): p ≤ this becomes 0. Default 0.15.
    pub hysteresis_low: f32,
    /// Soft hysteresis upper bound (original variant only): for low < p < high,
    /// `p *= (1 - ((p - high)/(high - low))²)²`. Default 0.2.
    pub hysteresis_high: f32,
    /// Maximum of the low-risk dynamic term (original variant only). Default 0.4.
    pub low_risk_max: f32,
    /// Final multiplier of every risk value (original variant only; 1/1.1 in the code).
    /// Default 1/1.1. The paper variant uses 1.
    pub output_scale: f32,
    /// ε added to divisors in the original variant (`+ 1e-6`). Default 1e-6.
    pub epsilon: f32,
}

impl Default for SrmConfig {
    fn default() -> Self {
        SrmConfig {
            variant: SrmVariant::Paper,
            risk_threshold: 0.4,
            dynamic_range_m: 1.2,
            static_range_m: 0.9,
            time_range_s: 1.0,
            power: 3.0,
            time_diffusion: true,
            time_padding: TimePadding::Zero,
            hysteresis_low: 0.15,
            hysteresis_high: 0.2,
            low_risk_max: 0.4,
            output_scale: 1.0 / 1.1,
            epsilon: 1e-6,
        }
    }
}

impl SrmConfig {
    /// The paper's configuration (same as `Default`).
    pub fn paper() -> Self {
        Self::default()
    }

    /// The onboard code's configuration (`fast_collider.py`): original variant,
    /// static range 1.1 m, replicate time padding.
    pub fn original() -> Self {
        SrmConfig {
            variant: SrmVariant::Original,
            static_range_m: 1.1,
            time_padding: TimePadding::Replicate,
            ..Self::default()
        }
    }

    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), RiskError> {
        let positive = [
            ("dynamic_range_m", self.dynamic_range_m),
            ("static_range_m", self.static_range_m),
            ("time_range_s", self.time_range_s),
            ("power", f64::from(self.power)),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(RiskError::Config { field, value, reason: "must be finite and > 0" });
            }
        }
        let unit = [
            ("risk_threshold", self.risk_threshold),
            ("hysteresis_low", self.hysteresis_low),
            ("hysteresis_high", self.hysteresis_high),
            ("low_risk_max", self.low_risk_max),
        ];
        for (field, value) in unit {
            if !(0.0..=1.0).contains(&value) {
                let value = f64::from(value);
                return Err(RiskError::Config { field, value, reason: "must be in [0, 1]" });
            }
        }
        if self.hysteresis_high <= self.hysteresis_low {
            let value = f64::from(self.hysteresis_high);
            return Err(RiskError::Config { field: "hysteresis_high", value, reason: "must exceed hysteresis_low" });
        }
        if !(self.output_scale.is_finite() && self.output_scale > 0.0) {
            let value = f64::from(self.output_scale);
            return Err(RiskError::Config { field: "output_scale", value, reason: "must be finite and > 0" });
        }
        if !(self.epsilon.is_finite() && self.epsilon >= 0.0) {
            let value = f64::from(self.epsilon);
            return Err(RiskError::Config { field: "epsilon", value, reason: "must be finite and >= 0" });
        }
        Ok(())
    }
}
