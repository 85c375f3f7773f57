//! [`AnnotateConfig`] and [`MapBuildConfig`]: every parameter of the pipeline. `Default` = the
//! paper (T-RO 2022 §III-C, §IV-A) where it gives a value, else the original code (reference
//! `network-annotation-sim.md` §8 = "ref §8.x", §5.1), else ours (said so).

use crate::AnnotateError;
use foresee_ray::PointRayConfig;
use foresee_slam::PointMapConfig;
use serde::{Deserialize, Serialize};

/// Parameters of `map build` (ref §8.1, §8.2; `slam-ray-teb.md` §1.9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapBuildConfig {
    /// PointMap for the mapping session (SLAM with loop closure) and the localization of the
    /// refinement sessions. Default [`PointMapConfig::offline_annotation`] (3 cm map, 9 cm frame
    /// grid, ref §8.1) with loop closure on.
    pub slam: PointMapConfig,
    /// PointRay for map cleaning. Default [`PointRayConfig::map_building`] (dφ = 0.4°, ref §8.1
    /// step 4).
    pub ray: PointRayConfig,
    /// Ray-trace one frame out of this many (1 = all, the reference). Default 1.
    pub ray_every_frames: usize,
    /// A non-ground map point whose free ratio `1 − p` is at least this is removed, after the
    /// mapping session (dynamic points) and, as the maximum over refinement sessions, after the
    /// refinement (movable objects). Default 0.8 (ref §8.1 step 6, §8.2 step 3).
    pub max_free_ratio: f32,
    /// Flat-ground prior: a point is ground when `|z| <` this, m … Default 0.25 (ref §8.1
    /// `extract_flat_ground`).
    pub ground_max_abs_z_m: f32,
    /// … and no point with `|z| ≥ ground_max_abs_z_m` lies within this distance, m (the bases
    /// of walls and furniture are not ground). Default 0.24 (ref §8.1).
    pub ground_clearance_m: f32,
}

impl Default for MapBuildConfig {
    fn default() -> Self {
        let mut slam = PointMapConfig::offline_annotation();
        slam.loop_closure.enabled = true;
        MapBuildConfig {
            slam,
            ray: PointRayConfig::map_building(),
            ray_every_frames: 1,
            max_free_ratio: 0.8,
            ground_max_abs_z_m: 0.25,
            ground_clearance_m: 0.24,
        }
    }
}

impl MapBuildConfig {
    /// Checks the fields; the error names the first bad one.
    pub fn validate(&self) -> Result<(), AnnotateError> {
        self.slam.validate().map_err(|e| AnnotateError::Config { field: "slam", reason: e.to_string() })?;
        self.ray.validate().map_err(|e| AnnotateError::Config { field: "ray", reason: e.to_string() })?;
        check("ray_every_frames", self.ray_every_frames >= 1, "must be >= 1")?;
        check("max_free_ratio", in_unit(self.max_free_ratio), "must be in [0, 1]")?;
        check("ground_max_abs_z_m", positive(self.ground_max_abs_z_m), "must be > 0")?;
        check("ground_clearance_m", non_negative(self.ground_clearance_m), "must be >= 0")
    }
}

/// Parameters of `annotate` (paper §III-C; ref §8.4, §5.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnnotateConfig {
    /// PointMap localization of the session on the map (no map update; the secondary map is
    /// the buffer of new points). Default [`PointMapConfig::localize`] with the 9 cm frame grid
    /// of the reference's annotation run (ref §8.4 step 1: 3 cm map, 9 cm frames, 600 samples,
    /// 100 iterations), loop closure off. Unlike the reference's offline run (averaging over the
    /// last 5 steps), no final averaging: the same ATE with a third of the ICP iterations
    /// (`foresee/examples/loc_bench.rs`).
    pub localization: PointMapConfig,
    /// PointRay on the remaining buffer points. Default the paper (θ 0.33°, φ 0.5°, 16 slices,
    /// n_min 10; ref §8.4 step 3).
    pub ray: PointRayConfig,
    /// Voxel of the PointRay index of the buffer, m. Default 0.03 (ref `map_dl`).
    pub ray_voxel_m: f32,
    /// A secondary-map (session) point is new when no map point lies within this distance, m.
    /// Ours: the reference keeps the C++ day map's new voxels; 2 voxels of 3 cm. Default 0.06.
    pub new_point_dist_m: f32,
    /// The new points are thinned to one per voxel of this size, m, before the closings and
    /// PointRay (ours: the secondary map keeps the 9 cm frame samples in 3 cm voxels, so a
    /// crowd's trails give millions of new points; thinning them bounds the cost of the buffer
    /// and PointRay stages while the 0.3 m back-projection stays dense enough). 0 = keep all.
    /// Default 0.06.
    pub new_point_voxel_m: f32,
    /// Closing of the map's permanent points over the new points: dilation radius, m. Default
    /// 0.3 (ours; the paper's §III-C "r = 0.9 m" is [`AnnotateConfig::paper`], ref §8.4 step 2
    /// uses 0.95). The closing gives the permanent label to new points near permanent ones;
    /// 0.9 m reaches every person walking along a wall and every table or chair standing
    /// against one. Measured on a generated office floor (development world
    /// `random:offices:903`): 0.9 → 0.3 m takes the dynamic IoU from 0.838 to 0.993, the
    /// permanent from 0.959 to 0.994 and the SOGM cover from 0.71 to 0.95; the Atrium's labels
    /// stay within 0.003 (see `docs/results/annotation.md`).
    pub permanent_dilate_m: f32,
    /// … erosion radius, m. Default 0.25 (ours; the reference erodes 0.05 m less than it dilates).
    pub permanent_erode_m: f32,
    /// Closing of the map's ground points over the new points: dilation radius, m. Default 0.2
    /// (paper §III-C "r = 0.2 m").
    pub ground_dilate_m: f32,
    /// … erosion radius, m. Default 0.19 (ours, 0.99·r as the reference's movable closings).
    pub ground_erode_m: f32,
    /// Flat-ground prior on the new points: ground when `|z| <` this, m … Default 0.2
    /// (ref §8.4 step 2 `extract_flat_ground(0.2, 0.15)`).
    pub ground_max_abs_z_m: f32,
    /// … and no point with `|z| ≥ ground_max_abs_z_m` within this distance, m. Default 0.15
    /// (ref §8.4 step 2).
    pub ground_clearance_m: f32,
    /// Dynamic when the occupancy probability `p = o/n < ` this (paper τ_s = 0.3; the code's
    /// free ratio `> 0.7`). Default 0.3.
    pub dynamic_max_occupancy: f32,
    /// Movable when `p = o/n >` this (paper τ_m = 0.6; the code's free ratio `< 0.4`).
    /// Default 0.6.
    pub movable_min_occupancy: f32,
    /// First noise removal: closing of dynamic over movable, dilation radius, m. Default 0.12
    /// (paper §III-C; ref §8.4 step 4).
    pub dynamic_dilate_m: f32,
    /// … erosion radius, m. Default 0.1 (ref §8.4 step 4).
    pub dynamic_erode_m: f32,
    /// Second noise removal: closings of movable over dynamic with these dilation radii in turn,
    /// m. Default [0.9, 0.4, 0.2] (paper §III-C "r = 0.9 m"; ref §8.4 step 4).
    pub movable_dilate_m: Vec<f32>,
    /// … each eroding by this factor times its dilation radius. Default 0.99 (ref §8.4).
    pub movable_erode_factor: f32,
    /// A raw point farther than this from every buffer point is uncertain, m. Ours (the
    /// reference has no limit; every raw point has a buffer point within ~0.16 m). Default 0.3.
    pub max_backproject_dist_m: f32,
    /// Back-projection at the foot of walls, furniture and people: a raw point that would take
    /// a ground label but lies more than this above the flattened ground (z = 0) … m. Ours
    /// (0 = off, the reference). Default 0.01: the floor's raw points lie within ±4 mm of the
    /// plane (5th–95th percentiles, a generated office floor), and the 3 cm voxel shortcut
    /// otherwise gives every point of the bottom 3 cm of a wall the floor's label (measured:
    /// 70 % of the ground false positives there).
    pub ground_band_m: f32,
    /// … takes the label of the nearest non-ground buffer point instead, when one lies within
    /// this distance, m. Default 0.1 (the new points' 6 cm voxels, diagonal).
    pub ground_foot_radius_m: f32,
    /// SOGM points: grid size in x and y, m. Default 0.03 (paper §III-C; ref §5.1 `dl_2D`).
    pub sogm_dl_m: f32,
    /// SOGM points: grid size on the time axis, s. Default 0.03 (ref §5.1: "0.03 s").
    pub sogm_dt_s: f32,
    /// SOGM points: a dynamic cell with fewer than this many other dynamic cells of the frame
    /// within `sogm_isolated_radius_m` (2D) is removed. Ours (the paper's "isolated dynamic
    /// points"). Default 3.
    pub sogm_isolated_min_neighbors: usize,
    /// … that radius, m. Ours. Default 0.1.
    pub sogm_isolated_radius_m: f32,
    /// SOGM points: opening of dynamic by static (permanent + movable of the buffer, in 2D),
    /// erosion radius, m. Default 0.3 (paper §III-C; ref §5.1 `noise_margin`).
    pub sogm_open_erode_m: f32,
    /// … dilation radius, m. Default 0.27 (ref §5.1: 0.3 − 0.03).
    pub sogm_open_dilate_m: f32,
    /// Alignment check: the fraction of non-ground aligned points (`|z| > 0.3 m`) with a map
    /// point within 0.3 m, mean over the session, must reach this, else the session fails
    /// ("map from another building"). Ours. Default 0.5.
    pub min_alignment_fitness: f32,
    /// Ray-trace one frame out of this many (1 = all frames, the paper). Default 1.
    pub ray_every_frames: usize,
}

impl Default for AnnotateConfig {
    fn default() -> Self {
        let mut localization = PointMapConfig::localize();
        localization.preprocess.frame_voxel_m = PointMapConfig::offline_annotation().preprocess.frame_voxel_m;
        localization.loop_closure.enabled = false;
        AnnotateConfig {
            localization,
            ray: PointRayConfig::paper(),
            ray_voxel_m: 0.03,
            new_point_dist_m: 0.06,
            new_point_voxel_m: 0.06,
            permanent_dilate_m: 0.3,
            permanent_erode_m: 0.25,
            ground_dilate_m: 0.2,
            ground_erode_m: 0.19,
            ground_max_abs_z_m: 0.2,
            ground_clearance_m: 0.15,
            dynamic_max_occupancy: 0.3,
            movable_min_occupancy: 0.6,
            dynamic_dilate_m: 0.12,
            dynamic_erode_m: 0.1,
            movable_dilate_m: vec![0.9, 0.4, 0.2],
            movable_erode_factor: 0.99,
            max_backproject_dist_m: 0.3,
            ground_band_m: 0.01,
            ground_foot_radius_m: 0.1,
            sogm_dl_m: 0.03,
            sogm_dt_s: 0.03,
            sogm_isolated_min_neighbors: 3,
            sogm_isolated_radius_m: 0.1,
            sogm_open_erode_m: 0.3,
            sogm_open_dilate_m: 0.27,
            min_alignment_fitness: 0.5,
            ray_every_frames: 1,
        }
    }
}

impl AnnotateConfig {
    /// The paper's parameters where foresee's differ: the permanent closing of r = 0.9 m
    /// (erosion 0.85 m) and the back-projection without the foot rule.
    pub fn paper() -> AnnotateConfig {
        AnnotateConfig {
            permanent_dilate_m: 0.9,
            permanent_erode_m: 0.85,
            ground_band_m: 0.0,
            ..AnnotateConfig::default()
        }
    }

    /// Checks the fields; the error names the first bad one.
    pub fn validate(&self) -> Result<(), AnnotateError> {
        self.localization
            .validate()
            .map_err(|e| AnnotateError::Config { field: "localization", reason: e.to_string() })?;
        self.ray.validate().map_err(|e| AnnotateError::Config { field: "ray", reason: e.to_string() })?;
        let radii: [(&'static str, f32); 14] = [
            ("ray_voxel_m", self.ray_voxel_m),
            ("new_point_dist_m", self.new_point_dist_m),
            ("permanent_dilate_m", self.permanent_dilate_m),
            ("permanent_erode_m", self.permanent_erode_m),
            ("ground_dilate_m", self.ground_dilate_m),
            ("ground_erode_m", self.ground_erode_m),
            ("ground_max_abs_z_m", self.ground_max_abs_z_m),
            ("dynamic_dilate_m", self.dynamic_dilate_m),
            ("dynamic_erode_m", self.dynamic_erode_m),
            ("max_backproject_dist_m", self.max_backproject_dist_m),
            ("sogm_dl_m", self.sogm_dl_m),
            ("sogm_dt_s", self.sogm_dt_s),
            ("sogm_isolated_radius_m", self.sogm_isolated_radius_m),
            ("sogm_open_erode_m", self.sogm_open_erode_m),
        ];
        for (field, v) in radii {
            check(field, positive(v), "must be finite and > 0")?;
        }
        check("ground_clearance_m", non_negative(self.ground_clearance_m), "must be >= 0")?;
        check("ground_band_m", non_negative(self.ground_band_m), "must be >= 0")?;
        check("ground_foot_radius_m", non_negative(self.ground_foot_radius_m), "must be >= 0")?;
        check("new_point_voxel_m", non_negative(self.new_point_voxel_m), "must be >= 0")?;
        check("sogm_open_dilate_m", non_negative(self.sogm_open_dilate_m), "must be >= 0")?;
        check("dynamic_max_occupancy", in_unit(self.dynamic_max_occupancy), "must be in [0, 1]")?;
        check("movable_min_occupancy", in_unit(self.movable_min_occupancy), "must be in [0, 1]")?;
        check(
            "movable_min_occupancy",
            self.movable_min_occupancy >= self.dynamic_max_occupancy,
            "must be >= dynamic_max_occupancy",
        )?;
        check("movable_dilate_m", self.movable_dilate_m.iter().all(|&r| positive(r)), "radii must be > 0")?;
        check("movable_erode_factor", in_unit(self.movable_erode_factor), "must be in [0, 1]")?;
        check("min_alignment_fitness", in_unit(self.min_alignment_fitness), "must be in [0, 1]")?;
        check("ray_every_frames", self.ray_every_frames >= 1, "must be >= 1")
    }
}

fn check(field: &'static str, ok: bool, reason: &str) -> Result<(), AnnotateError> {
    if ok { Ok(()) } else { Err(AnnotateError::Config { field, reason: reason.to_string() }) }
}

fn positive(v: f32) -> bool {
    v.is_finite() && v > 0.0
}

fn non_negative(v: f32) -> bool {
    v.is_finite() && v >= 0.0
}

fn in_unit(v: f32) -> bool {
    (0.0..=1.0).contains(&v)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn defaults_valid_round_trip_and_unknown_fields_rejected() {
        let c = AnnotateConfig::default();
        c.validate().unwrap();
        let text = toml::to_string(&c).unwrap();
        assert_eq!(toml::from_str::<AnnotateConfig>(&text).unwrap(), c);
        assert!(toml::from_str::<AnnotateConfig>("bogus = 1").is_err());
        let m = MapBuildConfig::default();
        m.validate().unwrap();
        let text = toml::to_string(&m).unwrap();
        assert_eq!(toml::from_str::<MapBuildConfig>(&text).unwrap(), m);
        let bad = AnnotateConfig { movable_min_occupancy: 0.2, ..AnnotateConfig::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("movable_min_occupancy"));
    }
}
