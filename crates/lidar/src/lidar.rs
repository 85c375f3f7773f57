//! The spinning-lidar configuration, its validation and its presets.
//!
//! # Frames, spin and time (read this before using the points)
//!
//! - **Sensor frame**: x forward, y left, z up (ROS REP 103), origin at the optical centre
//!   (all beams are emitted from the origin; the few-centimetre offsets of the real
//!   emitters are neglected).
//! - **Columns and azimuth**: a turn has [`LidarConfig::columns`] firing columns; column
//!   `c` points at azimuth `φ_c = start_azimuth + s · 2π · c / columns` (azimuth measured
//!   from +x towards +y, i.e. counter-clockwise seen from above), with `s = −1` for
//!   [`Spin::Clockwise`] (the default, like a real Velodyne) and `s = +1` otherwise. With
//!   the default start azimuth of 180° the turn starts and ends behind the robot, so the
//!   seam between consecutive frames is behind it.
//! - **Rings**: ring `k` fires at `elevations_deg[k]`, the table sorted ascending: ring 0
//!   is the lowest beam. All the rings of a column fire at the column's time.
//! - **Time and stamp**: the *frame stamp is the start of the turn*. Column `c` fires at
//!   `t_c = stamp + c / (columns · rotation_hz)`, so per-point `time_s` (relative to the
//!   stamp) lies in `[0, 1 / rotation_hz)`, i.e. `[0, 0.1)` s by default — the convention
//!   of the Velodyne ROS driver's `time` field, relative to the message stamp at the
//!   start of the packet sequence.
//! - **Points** are expressed in the sensor frame *at their own firing time* (as a real
//!   spinning lidar reports them; a moving sensor therefore produces motion distortion).

use crate::beams;
use foresee_core::Iso3;
use nalgebra::Translation3;
use serde::{Deserialize, Serialize};

/// Which way the head spins, seen from above.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Spin {
    /// Azimuth decreases with time (real Velodyne sensors).
    #[default]
    Clockwise,
    /// Azimuth increases with time (Gazebo's ray sensors sweep this way).
    CounterClockwise,
}

/// A lidar configuration field that is not acceptable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LidarConfigError {
    /// A value is NaN or infinite.
    #[error("lidar config: field '{field}' is not finite ({value})")]
    NonFinite {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A value that must be positive is not.
    #[error("lidar config: field '{field}' must be > 0 (got {value})")]
    NotPositive {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A value that must be ≥ 0 is negative.
    #[error("lidar config: field '{field}' must be >= 0 (got {value})")]
    Negative {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// `min_range_m` is not below `max_range_m`.
    #[error("lidar config: min_range_m ({min}) must be < max_range_m ({max})")]
    RangeOrder {
        /// The minimum range.
        min: f64,
        /// The maximum range.
        max: f64,
    },
    /// The elevation table is empty or has more beams than ring numbers.
    #[error("lidar config: field 'elevations_deg' must hold 1 to 65535 beams (got {count})")]
    BeamCount {
        /// Number of beams given.
        count: usize,
    },
    /// The elevation table is not strictly ascending or leaves (−90°, 90°).
    #[error(
        "lidar config: field 'elevations_deg'[{index}] = {value} must be in (-90, 90) and above the previous beam (ring 0 = lowest)"
    )]
    BadElevation {
        /// Index (ring) of the offending beam.
        index: usize,
        /// Its elevation, degrees.
        value: f64,
    },
    /// A probability outside [0, 1].
    #[error("lidar config: field '{field}' must be a probability in [0, 1] (got {value})")]
    Probability {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// `dynamic_chunks` is 0 or more than the number of columns.
    #[error("lidar config: field 'dynamic_chunks' must be in 1..=columns ({columns}), got {chunks}")]
    Chunks {
        /// The chunk count given.
        chunks: u32,
        /// The number of columns.
        columns: u32,
    },
}

/// Configuration of the spinning lidar. `Default` is the simulated sensor of the paper
/// (see [`LidarConfig::sim32`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarConfig {
    /// Beam elevations, degrees, strictly ascending; index = ring (0 = lowest).
    /// Default: 32 beams uniformly over −25°…+15° (`jackal_velodyne.urdf.xacro`
    /// L346-357; network-annotation-sim §9.2).
    pub elevations_deg: Vec<f64>,
    /// Firing columns per turn. Default 1024 (Gazebo `samples`, same source).
    pub columns: u32,
    /// Turns per second, Hz; the frame period is `1 / rotation_hz`. Default 10 Hz (same
    /// source).
    pub rotation_hz: f64,
    /// Returns nearer than this are dropped (the beam is blocked, no return), metres.
    /// Default 0.2 m (same source).
    pub min_range_m: f64,
    /// Returns farther than this are dropped (no return), metres. Default 30 m (same
    /// source).
    pub max_range_m: f64,
    /// Standard deviation of the Gaussian noise added to each range, metres; 0 disables
    /// it. Default 0.008 m (Gazebo `<noise>` stddev, same source).
    pub range_noise_std_m: f64,
    /// Height of the sensor's optical centre above the ground when the robot stands on
    /// flat floor, metres: the z of [`LidarConfig::base_from_sensor`]. Default 0.577 m =
    /// base_link → support_link3 0.539 m + 0.0377 m (network-annotation-sim §9.2).
    pub mount_height_m: f64,
    /// Spin direction. Default clockwise seen from above (real Velodyne; our choice, the
    /// original Gazebo sensor fired all columns at once).
    pub spin: Spin,
    /// Azimuth of column 0 in the sensor frame, degrees from +x towards +y. Default 180°
    /// (behind the robot; our choice, so that the frame seam is behind it).
    pub start_azimuth_deg: f64,
    /// Number of time chunks per turn at which the dynamic solids are sampled (the sensor
    /// pose stays exact per column). The solids of chunk `k` are those at the firing time
    /// of the chunk's middle column; with 32 chunks of a 0.1 s turn a person walking at
    /// 1.5 m/s is off by at most ~2.3 mm. Chunks are also the unit of parallel work.
    /// Default 32 (our choice).
    pub dynamic_chunks: u32,
    /// What makes a real sensor's returns worse than a clean ray cast (range noise that grows
    /// with range, dropouts, beam divergence, mixed pixels at edges, intensity noise). Default:
    /// none, the paper's simulated sensor; [`Imperfections::realistic`] for a real one.
    #[serde(skip_serializing_if = "Imperfections::is_none")]
    pub imperfections: Imperfections,
}

/// A real lidar's imperfections, on top of [`LidarConfig::range_noise_std_m`]. Every field 0
/// (the default) turns its effect off, and then no random number is drawn for it: the scans
/// are those of the clean sensor, byte for byte. Each ray's draws are a pure function of
/// (frame noise key, column, ring), so scans stay identical whatever the thread count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Imperfections {
    /// Range noise that grows with range: a Gaussian of σ = this × range, m per m.
    pub range_noise_per_m: f64,
    /// Probability that a ray gives no return, whatever it hits.
    pub dropout: f64,
    /// Extra probability of no return at grazing incidence: `grazing_dropout · (1 − cos θ)⁴`
    /// (θ the angle between the beam and the surface normal).
    pub grazing_dropout: f64,
    /// Full-angle beam divergence, mrad: the footprint's radius `r · div / 2` on a surface
    /// inclined by θ spreads the range by a Gaussian of σ = `r · div / 2 · tan θ` (tan θ
    /// capped at 10).
    pub divergence_mrad: f64,
    /// Probability of a mixed pixel where a ray's range differs by more than `edge_m` from
    /// the same ring's previous column (an edge): the return lies at a uniform point between
    /// the two surfaces.
    pub mixed_pixel: f64,
    /// The range jump between neighbouring columns that makes an edge, m.
    pub edge_m: f64,
    /// Relative intensity noise: intensity × (1 + this · N(0, 1)), at least 0.
    pub intensity_noise: f64,
}

impl Imperfections {
    /// True when every effect is off.
    pub fn is_none(&self) -> bool {
        *self == Imperfections::default()
    }

    /// Magnitudes of a 16–32 beam Velodyne (VLP-16 / HDL-32E data sheets and the usual
    /// reports on them): range error within about ±3 cm at 10–30 m, 3 mrad beam divergence,
    /// a few percent of lost returns, more at grazing incidence, mixed pixels at half of the
    /// edges, 10 % intensity noise. Not fitted to a sensor's data: a margin, not a model of
    /// one unit.
    pub fn realistic() -> Imperfections {
        Imperfections {
            range_noise_per_m: 0.001,
            dropout: 0.02,
            grazing_dropout: 0.5,
            divergence_mrad: 3.0,
            mixed_pixel: 0.5,
            edge_m: 0.3,
            intensity_noise: 0.1,
        }
    }

    /// Checks the fields; the error names the first bad one.
    pub fn validate(&self) -> Result<(), LidarConfigError> {
        for (field, value) in [
            ("imperfections.range_noise_per_m", self.range_noise_per_m),
            ("imperfections.divergence_mrad", self.divergence_mrad),
            ("imperfections.edge_m", self.edge_m),
            ("imperfections.intensity_noise", self.intensity_noise),
        ] {
            if !value.is_finite() {
                return Err(LidarConfigError::NonFinite { field, value });
            }
            if value < 0.0 {
                return Err(LidarConfigError::Negative { field, value });
            }
        }
        for (field, value) in [
            ("imperfections.dropout", self.dropout),
            ("imperfections.grazing_dropout", self.grazing_dropout),
            ("imperfections.mixed_pixel", self.mixed_pixel),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(LidarConfigError::Probability { field, value });
            }
        }
        if self.mixed_pixel > 0.0 && self.edge_m <= 0.0 {
            return Err(LidarConfigError::NotPositive { field: "imperfections.edge_m", value: self.edge_m });
        }
        Ok(())
    }
}

impl Default for LidarConfig {
    fn default() -> Self {
        LidarConfig::sim32()
    }
}

impl LidarConfig {
    /// The simulated sensor of the paper: 32 beams uniformly over −25°…+15°, 1024
    /// columns, 10 Hz, 0.2–30 m, σ = 8 mm, 0.577 m above the ground.
    pub fn sim32() -> Self {
        LidarConfig {
            elevations_deg: beams::sim32_deg(),
            columns: 1024,
            rotation_hz: 10.0,
            min_range_m: 0.2,
            max_range_m: 30.0,
            range_noise_std_m: 0.008,
            mount_height_m: 0.539 + 0.0377,
            spin: Spin::Clockwise,
            start_azimuth_deg: 180.0,
            dynamic_chunks: 32,
            imperfections: Imperfections::default(),
        }
    }

    /// [`sim32`](Self::sim32) with the Velodyne HDL-32E elevation table
    /// ([`beams::hdl32e_deg`]); every other field unchanged.
    pub fn hdl32e() -> Self {
        LidarConfig { elevations_deg: beams::hdl32e_deg(), ..LidarConfig::sim32() }
    }

    /// [`sim32`](Self::sim32) with the Velodyne VLP-32C elevation table
    /// ([`beams::vlp32c_deg`]); every other field unchanged.
    pub fn vlp32c() -> Self {
        LidarConfig { elevations_deg: beams::vlp32c_deg(), ..LidarConfig::sim32() }
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), LidarConfigError> {
        let finite = |field: &'static str, value: f64| {
            if value.is_finite() { Ok(()) } else { Err(LidarConfigError::NonFinite { field, value }) }
        };
        for (field, v) in [
            ("rotation_hz", self.rotation_hz),
            ("min_range_m", self.min_range_m),
            ("max_range_m", self.max_range_m),
            ("range_noise_std_m", self.range_noise_std_m),
            ("mount_height_m", self.mount_height_m),
            ("start_azimuth_deg", self.start_azimuth_deg),
        ] {
            finite(field, v)?;
        }
        if self.rotation_hz <= 0.0 {
            return Err(LidarConfigError::NotPositive { field: "rotation_hz", value: self.rotation_hz });
        }
        if self.columns == 0 {
            return Err(LidarConfigError::NotPositive { field: "columns", value: 0.0 });
        }
        if self.min_range_m < 0.0 {
            return Err(LidarConfigError::Negative { field: "min_range_m", value: self.min_range_m });
        }
        if self.range_noise_std_m < 0.0 {
            return Err(LidarConfigError::Negative { field: "range_noise_std_m", value: self.range_noise_std_m });
        }
        if self.min_range_m >= self.max_range_m {
            return Err(LidarConfigError::RangeOrder { min: self.min_range_m, max: self.max_range_m });
        }
        let n = self.elevations_deg.len();
        if n == 0 || n > u16::MAX as usize {
            return Err(LidarConfigError::BeamCount { count: n });
        }
        let mut prev = f64::NEG_INFINITY;
        for (index, &value) in self.elevations_deg.iter().enumerate() {
            if !(value.is_finite() && value > -90.0 && value < 90.0 && value > prev) {
                return Err(LidarConfigError::BadElevation { index, value });
            }
            prev = value;
        }
        if self.dynamic_chunks == 0 || self.dynamic_chunks > self.columns {
            return Err(LidarConfigError::Chunks { chunks: self.dynamic_chunks, columns: self.columns });
        }
        self.imperfections.validate()
    }

    /// Number of beams (rings).
    pub fn beams(&self) -> usize {
        self.elevations_deg.len()
    }

    /// Duration of one turn (one frame), seconds.
    pub fn period_s(&self) -> f64 {
        1.0 / self.rotation_hz
    }

    /// Firing time of column `c` relative to the frame stamp (start of the turn), seconds.
    pub fn column_time_s(&self, c: u32) -> f64 {
        c as f64 / (self.columns as f64 * self.rotation_hz)
    }

    /// Azimuth of column `c` in the sensor frame, radians from +x towards +y.
    pub fn column_azimuth_rad(&self, c: u32) -> f64 {
        let s = match self.spin {
            Spin::Clockwise => -1.0,
            Spin::CounterClockwise => 1.0,
        };
        self.start_azimuth_deg.to_radians() + s * std::f64::consts::TAU * c as f64 / self.columns as f64
    }

    /// Columns `[start, end)` of time chunk `k` (chunks split the turn as evenly as
    /// integers allow).
    pub fn chunk_columns(&self, k: u32) -> (u32, u32) {
        let (n, m) = (self.columns as u64, self.dynamic_chunks as u64);
        ((k as u64 * n / m) as u32, ((k as u64 + 1) * n / m) as u32)
    }

    /// The sensor in the robot base frame: straight up by `mount_height_m`, axes aligned.
    pub fn base_from_sensor(&self) -> Iso3 {
        Iso3::from_parts(Translation3::new(0.0, 0.0, self.mount_height_m), nalgebra::UnitQuaternion::identity())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_paper_sensor_and_valid() {
        let c = LidarConfig::default();
        assert_eq!(c, LidarConfig::sim32());
        assert_eq!((c.beams(), c.columns), (32, 1024));
        assert!((c.mount_height_m - 0.5767).abs() < 1e-12);
        for p in [LidarConfig::sim32(), LidarConfig::hdl32e(), LidarConfig::vlp32c()] {
            assert_eq!(p.validate(), Ok(()));
        }
        assert!((c.column_time_s(1024) - 0.1).abs() < 1e-15);
        assert!((c.column_azimuth_rad(0) - std::f64::consts::PI).abs() < 1e-15);
        // Clockwise from behind: a quarter turn later it points left (+y).
        assert!((c.column_azimuth_rad(256) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(c.chunk_columns(0), (0, 32));
        assert_eq!(c.chunk_columns(31), (992, 1024));
    }

    #[test]
    fn serde_round_trip_and_unknown_fields() {
        let c = LidarConfig::vlp32c();
        let text = serde_json::to_string(&c).unwrap();
        assert_eq!(serde_json::from_str::<LidarConfig>(&text).unwrap(), c);
        let partial: LidarConfig = serde_json::from_str(r#"{"columns": 512, "spin": "counter_clockwise"}"#).unwrap();
        assert_eq!((partial.columns, partial.spin, partial.beams()), (512, Spin::CounterClockwise, 32));
        assert!(serde_json::from_str::<LidarConfig>(r#"{"colums": 512}"#).is_err());
    }

    #[test]
    fn errors_name_the_field() {
        let bad = |f: fn(&mut LidarConfig)| {
            let mut c = LidarConfig::default();
            f(&mut c);
            c.validate().unwrap_err()
        };
        assert_eq!(bad(|c| c.min_range_m = 40.0), LidarConfigError::RangeOrder { min: 40.0, max: 30.0 });
        assert_eq!(bad(|c| c.columns = 0), LidarConfigError::NotPositive { field: "columns", value: 0.0 });
        assert!(matches!(bad(|c| c.rotation_hz = f64::NAN), LidarConfigError::NonFinite { field: "rotation_hz", .. }));
        assert!(matches!(bad(|c| c.elevations_deg.swap(0, 1)), LidarConfigError::BadElevation { index: 1, .. }));
        assert_eq!(bad(|c| c.elevations_deg.clear()), LidarConfigError::BeamCount { count: 0 });
        assert_eq!(bad(|c| c.dynamic_chunks = 0), LidarConfigError::Chunks { chunks: 0, columns: 1024 });
        assert!(bad(|c| c.range_noise_std_m = -1.0).to_string().contains("range_noise_std_m"));
    }
}
