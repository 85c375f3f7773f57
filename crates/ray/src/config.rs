//! [`PointRayConfig`]: every parameter of PointRay, `Default` = the paper (T-RO 2022 §III-B).

use crate::RayError;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// How the free-space margin of cond_A (eq. 2) is computed from the frustum range `ρ0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarginRule {
    /// Paper eq. 2: `margin(ρ0) = ρ0 · max(dθ, dφ) / 2` (dθ = the lookup resolution).
    Paper,
    /// Crystal_Ball_Nav `update_movable_pts` (reference `slam-ray-teb.md` §2 step 6):
    /// `margin(ρ0) = 2 · max(dl, ρ0 · Δθ_ring)`, `Δθ_ring` = the larger gap of the cell's ring
    /// to its neighbours, `dl` the map voxel size.
    Cbn,
}

/// Which map points are projected into the slices of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MapSearch {
    /// Only the points of the 2D map tiles crossed by the slice's rays (paper §III-B: "only
    /// projecting map points that are in the slice area"). The cost follows the frame.
    Tiles,
    /// Every map point into every slice: the brute-force baseline of the benchmark and the
    /// oracle of the differential tests. Gives exactly the same counts as `Tiles`.
    Exhaustive,
}

/// Parameters of PointRay. Angles named `_deg` mirror the paper's units; the rest are SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PointRayConfig {
    /// Resolution of the elevation lookup grid, degrees. Each lookup cell maps to the nearest
    /// lidar ring (via the midpoints between ring elevations), so the frustum rows are the rings.
    /// Default 0.33 (paper §III-B "dθ = 0.33°"; reference §2 `theta_dl`).
    pub theta_res_deg: f64,
    /// Azimuth resolution of the frustum grid, degrees. Default 0.5 (paper §III-B, reference
    /// `annotation_process`); the reference's map building (`init_map`, `refine_map`) uses 0.4.
    pub phi_res_deg: f64,
    /// Number of time (= azimuth) slices a frame is cut into, each projected with its median
    /// pose. 1..=64. Default 16 (paper §III-B `n_slices`).
    pub n_slices: usize,
    /// cond_B incidence threshold α_max, radians: a non-horizontal surface is freed only if the
    /// ray meets it at an incidence `α < α_max`. Default 5π/12 (paper eq. 2).
    pub alpha_max_rad: f64,
    /// cond_B normal threshold β_min, radians: a surface with `|n_z| > cos β_min` is freed at any
    /// incidence. Default π/3 (paper eq. 2, Deep-Collison-Checker); Crystal_Ball_Nav uses 5π/12.
    pub beta_min_rad: f64,
    /// Margin rule of cond_A. Default [`MarginRule::Paper`] (eq. 2).
    pub margin: MarginRule,
    /// Minimum seen count for a valid probability, `p = 0.5` below. Default 10 (paper `n_min`).
    pub n_min: u32,
    /// Half-width of the hit neighbourhood in voxels: a map voxel within this Chebyshev distance
    /// of a voxel holding a frame point is occupied. Default 1 = the 3×3×3 adjacency (reference
    /// §2 step 2).
    pub hit_adjacency_voxels: u32,
    /// Map points closer to the slice origin than this many voxels are never freed. Default 2
    /// (reference §2 step 8: free only if `2·dl < r`).
    pub min_free_range_voxels: f64,
    /// Elevation gap that separates two rings when they are derived from a frame without a
    /// `ring` field, radians. Default 0.002 (reference `get_lidar_angles`).
    pub ring_gap_rad: f64,
    /// Side of the square 2D map tiles, in voxels. Default 32 (0.96 m at 3 cm; the reference
    /// uses 0.5 m tiles). Engineering choice: tiles only bound the work.
    pub tile_voxels: u32,
    /// Which map points are tested for free space. Default [`MapSearch::Tiles`].
    pub search: MapSearch,
}

impl Default for PointRayConfig {
    fn default() -> Self {
        PointRayConfig {
            theta_res_deg: 0.33,
            phi_res_deg: 0.5,
            n_slices: 16,
            alpha_max_rad: 5.0 * PI / 12.0,
            beta_min_rad: PI / 3.0,
            margin: MarginRule::Paper,
            n_min: 10,
            hit_adjacency_voxels: 1,
            min_free_range_voxels: 2.0,
            ring_gap_rad: 0.002,
            tile_voxels: 32,
            search: MapSearch::Tiles,
        }
    }
}

impl PointRayConfig {
    /// The paper's values (same as `Default`).
    pub fn paper() -> Self {
        Self::default()
    }

    /// The final Crystal_Ball_Nav code: cond_B with both thresholds at 5π/12 and the
    /// `2·max(dl, ρ0·Δθ_ring)` margin (reference §2 steps 6 and 8, pitfall §7.1-2).
    pub fn crystal_ball_nav() -> Self {
        PointRayConfig { beta_min_rad: 5.0 * PI / 12.0, margin: MarginRule::Cbn, ..Self::default() }
    }

    /// The map-building variant: the paper's values with dφ = 0.4° (reference `init_map`).
    pub fn map_building() -> Self {
        PointRayConfig { phi_res_deg: 0.4, ..Self::default() }
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), RayError> {
        fn bad(field: &'static str, value: impl ToString, reason: &'static str) -> Result<(), RayError> {
            Err(RayError::Config { field, value: value.to_string(), reason })
        }
        let angle_ok = |v: f64, hi: f64| v.is_finite() && v > 0.0 && v <= hi;
        if !angle_ok(self.theta_res_deg, 10.0) {
            return bad("theta_res_deg", self.theta_res_deg, "must be in (0, 10] degrees");
        }
        if !angle_ok(self.phi_res_deg, 10.0) {
            return bad("phi_res_deg", self.phi_res_deg, "must be in (0, 10] degrees");
        }
        if !(1..=64).contains(&self.n_slices) {
            return bad("n_slices", self.n_slices, "must be in 1..=64");
        }
        if !angle_ok(self.alpha_max_rad, PI / 2.0) {
            return bad("alpha_max_rad", self.alpha_max_rad, "must be in (0, π/2]");
        }
        if !angle_ok(self.beta_min_rad, PI / 2.0) {
            return bad("beta_min_rad", self.beta_min_rad, "must be in (0, π/2]");
        }
        if self.hit_adjacency_voxels > 8 {
            return bad("hit_adjacency_voxels", self.hit_adjacency_voxels, "must be in 0..=8");
        }
        if !(self.min_free_range_voxels.is_finite() && self.min_free_range_voxels >= 0.0) {
            return bad("min_free_range_voxels", self.min_free_range_voxels, "must be finite and >= 0");
        }
        if !angle_ok(self.ring_gap_rad, 0.1) {
            return bad("ring_gap_rad", self.ring_gap_rad, "must be in (0, 0.1] radians");
        }
        if !(1..=1024).contains(&self.tile_voxels) {
            return bad("tile_voxels", self.tile_voxels, "must be in 1..=1024");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        for c in [PointRayConfig::paper(), PointRayConfig::crystal_ball_nav(), PointRayConfig::map_building()] {
            c.validate().unwrap();
            let text = serde_json::to_string(&c).unwrap();
            let back: PointRayConfig = serde_json::from_str(&text).unwrap();
            assert_eq!(back, c);
        }
    }

    #[test]
    fn bad_fields_are_named() {
        let err = PointRayConfig { n_slices: 0, ..Default::default() }.validate().unwrap_err();
        assert!(err.to_string().contains("n_slices"));
        let err = PointRayConfig { phi_res_deg: f64::NAN, ..Default::default() }.validate().unwrap_err();
        assert!(err.to_string().contains("phi_res_deg"));
        assert!(serde_json::from_str::<PointRayConfig>(r#"{"bogus": 1}"#).is_err());
    }
}
