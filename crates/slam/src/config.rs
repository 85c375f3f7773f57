//! PointMap parameters. `Default` is the paper's Table I where it gives a value, otherwise the
//! original code's value (`slam-ray-teb.md` §1, "ref §1.x" below). Values that are ours (no
//! source) say so.

use serde::{Deserialize, Serialize};

/// Every PointMap parameter, grouped by stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PointMapConfig {
    /// Frame filters, normals, ground plane, ICP weights (Table I "Filters"; ref §1.2).
    pub preprocess: PreprocessConfig,
    /// Voxel map and its neighbour index (paper §III-A; ref §1.1).
    pub map: MapConfig,
    /// Frame-to-map ICP (Table I; ref §1.3–1.8).
    pub icp: IcpConfig,
    /// Loop-closure detection, validation and pose graph (paper §IV-A; ours where noted).
    pub loop_closure: LoopClosureConfig,
}

impl Default for PointMapConfig {
    fn default() -> Self {
        Self::paper()
    }
}

impl PointMapConfig {
    /// The paper's values (Table I, 3 cm map, 12 cm frame grid, 600 samples, 100 iterations).
    pub fn paper() -> Self {
        PointMapConfig {
            preprocess: PreprocessConfig::default(),
            map: MapConfig::default(),
            icp: IcpConfig::default(),
            loop_closure: LoopClosureConfig::default(),
        }
    }

    /// The online ROS node (`point_slam.launch`, ref §1.1, §1.3): 6 cm map, 500 samples,
    /// 50 iterations, no final averaging.
    pub fn online() -> Self {
        let mut c = Self::paper();
        c.map.voxel_m = 0.06;
        c.icp.n_samples = 500;
        c.icp.max_iterations = 50;
        c.icp.avg_steps = 1;
        c
    }

    /// Localization on a prior map: Table I (12 cm frame grid, 600 samples, 2 m / 12 cm
    /// rejection, 0.01 m / 0.001 rad, 100 iterations) with the reference's online localization
    /// setting of no final averaging (`icp_avg_steps 1`, ref §1.3: the averaging window of 5
    /// belongs to the offline mapping runs; with it ICP needs ≥ 11 iterations instead of ~4,
    /// for the same ATE, see `foresee/examples/loc_bench.rs`), and the approximate far search
    /// of [`NnIndexKind::GridApprox`] (exact within 0.2 m).
    pub fn localize() -> Self {
        let mut c = Self::paper();
        c.icp.avg_steps = 1;
        c.map.nn_index = NnIndexKind::GridApprox;
        c
    }

    /// Ours, for speed on one core: Table I except a 0.3 m pairing distance (Table I: 2 m) with
    /// the fine neighbour grid covering it (3 shells of 0.1 m), so every query is answered by the
    /// fine grid. With an odometry or constant-velocity prior the correct pairs are within a few
    /// centimetres; the 2 m bound mostly admits far, expensive queries (people, clutter).
    pub fn fast() -> Self {
        let mut c = Self::paper();
        c.icp.max_pairing_dist_m = 0.3;
        c.map.nn_fine_shells = 3;
        c
    }

    /// The offline annotation run (`MyhalCollision.py::init_map`, ref §1.9): 9 cm frame grid.
    pub fn offline_annotation() -> Self {
        let mut c = Self::paper();
        c.preprocess.frame_voxel_m = 0.09;
        c
    }

    /// Checks ranges that would make the algorithms meaningless.
    pub fn validate(&self) -> Result<(), crate::SlamError> {
        let bad = |m: &str| Err(crate::SlamError::Config(m.to_string()));
        let p = &self.preprocess;
        if !positive(p.frame_voxel_m)
            || !positive(self.map.voxel_m)
            || !positive(self.map.nn_cell_m)
            || !positive(self.map.nn_fine_cell_m)
            || !positive(self.map.nn_far_voxel_m)
        {
            return bad("voxel sizes must be > 0");
        }
        if !positive(p.h_scale) || !positive(p.r_scale) {
            return bad("h_scale and r_scale must be > 0");
        }
        if self.icp.n_samples < 6 || self.icp.avg_steps == 0 {
            return bad("icp.n_samples must be >= 6 and icp.avg_steps >= 1");
        }
        if !positive(self.icp.max_pairing_dist_m as f32) || !positive(self.icp.max_planar_dist_m as f32) {
            return bad("icp rejection distances must be > 0");
        }
        Ok(())
    }
}

/// `v > 0` and not NaN.
fn positive(v: f32) -> bool {
    v > 0.0
}

/// How normals are estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormalMethod {
    /// Polar (ring/azimuth) neighbourhoods when the cloud has a `ring` field or rings can be
    /// detected from elevations together with a `time_s` field; k-NN otherwise.
    Auto,
    /// Scaled polar neighbourhoods on the raw frame (ref §1.2.2–1.2.6).
    Polar,
    /// k nearest neighbours in Cartesian space (for clouds that are not spinning-lidar frames).
    Knn,
}

/// Frame preprocessing (ref §1.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PreprocessConfig {
    /// Grid subsampling cell, m. Default 0.12 (Table I "12cm grid"; ref §1.2.5).
    pub frame_voxel_m: f32,
    /// Points closer than this to the sensor are dropped, m. Default 0.1 (ours; the reference
    /// only drops NaNs).
    pub min_range_m: f32,
    /// Frames with fewer valid points are rejected. Default 100 (ref §1.5, online readout).
    pub min_points: usize,
    /// Normal estimation method. Default `auto`.
    pub normals: NormalMethod,
    /// Elevations closer than this belong to the same ring, rad. Default 0.002 (ref §1.2.2).
    pub ring_merge_rad: f32,
    /// More rings than this means "not a spinning lidar": k-NN normals. Default 256 (ours).
    pub max_rings: usize,
    /// Per-ring polar radius = this × the smallest gap to a neighbour ring. Default 1.5 (ref §1.2.2).
    pub ring_radius_factor: f32,
    /// Lower bound of the per-ring polar radius, rad. Default 0.025 (ref §1.2.2 `min_theta_radius`).
    pub min_theta_radius_rad: f32,
    /// `polar_r = this × angular resolution` in the log-radius scaling. Default 1.5 (ref §1.2.3).
    pub polar_r_factor: f32,
    /// Azimuth scaling `φ' = φ / h_scale`. Default 0.5 (ref §1.2.4, online launch).
    pub h_scale: f32,
    /// Log-radius scaling divisor `r_scale`. Default 4.0 (ref §1.2.4, online launch).
    pub r_scale: f32,
    /// Neighbours for k-NN normals. Default 16 (ours).
    pub knn_k: usize,
    /// Minimum neighbours for a PCA normal, else the point is dropped. Default 4 (ref §1.2.6).
    pub min_normal_neighbors: usize,
    /// Points whose final normal score is below this are dropped. Default 1e-4 (ref §1.2.10).
    pub min_score: f32,
    /// Per-frame ground plane and ICP weights (ref §1.2.7, §1.2.9).
    pub ground: GroundConfig,
}

impl Default for PreprocessConfig {
    fn default() -> Self {
        PreprocessConfig {
            frame_voxel_m: 0.12,
            min_range_m: 0.1,
            min_points: 100,
            normals: NormalMethod::Auto,
            ring_merge_rad: 0.002,
            max_rings: 256,
            ring_radius_factor: 1.5,
            min_theta_radius_rad: 0.025,
            polar_r_factor: 1.5,
            h_scale: 0.5,
            r_scale: 4.0,
            knn_k: 16,
            min_normal_neighbors: 4,
            min_score: 1e-4,
            ground: GroundConfig::default(),
        }
    }
}

/// Per-frame ground plane by RANSAC and the ICP sampling weights that use it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundConfig {
    /// Ground candidates have a normal within this angle of vertical, deg. Default 20 (ref §1.2.7).
    pub vertical_thresh_deg: f32,
    /// Ground candidates have |z| below this in the sensor frame, m. Default 1.0 (ref §1.2.7, CBN).
    pub candidate_max_abs_z_m: f32,
    /// RANSAC inlier distance, m. Default 0.1 (ref §1.2.7).
    pub ransac_max_dist_m: f32,
    /// RANSAC iterations. Default 100 (ref §1.2.7).
    pub ransac_iterations: usize,
    /// Points below the ground plane by more than this get weight 0.01, m. Default 0.4 (ref §1.2.9).
    pub min_height_m: f32,
    /// Points higher than this above the ground plane get weight 0.01, m. Default 1.8 (ref §1.2.9).
    pub max_height_m: f32,
    /// Horizontal surfaces farther than this from the ground (tables) get weight 0.01, m.
    /// Default 0.15 (ref §1.2.9).
    pub table_height_m: f32,
    /// "Horizontal surface" means a normal within this angle of vertical, deg. Default 45 (ref §1.2.9).
    pub table_normal_deg: f32,
}

impl Default for GroundConfig {
    fn default() -> Self {
        GroundConfig {
            vertical_thresh_deg: 20.0,
            candidate_max_abs_z_m: 1.0,
            ransac_max_dist_m: 0.1,
            ransac_iterations: 100,
            min_height_m: 0.4,
            max_height_m: 1.8,
            table_height_m: 0.15,
            table_normal_deg: 45.0,
        }
    }
}

/// Neighbour structure used for ICP queries on the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NnIndexKind {
    /// kiddo mutable k-d tree, updated incrementally (the reference uses a dynamic nanoflann tree).
    KdTree,
    /// Hash grid of `nn_cell_m` cells with box-distance pruning (ours; exact within `nn_cell_m`
    /// × `nn_max_shells`). A fine grid (`nn_fine_cell_m`, `nn_fine_shells`) is searched first.
    VoxelGrid,
    /// The fine grid first, then a k-d tree (rebuilt after each update that adds points: for
    /// static prior maps, where it makes far queries cheap). Exact.
    GridKdTree,
    /// The fine grid first (exact within its shells), then, for farther queries, the nearest
    /// of a sparse representative subset (one map point per `nn_far_voxel_m` voxel) in a k-d
    /// tree: approximate beyond the fine radius, with the returned point at most
    /// `√3·nn_far_voxel_m` farther than the true nearest. Far queries cost ~0.3 µs instead of
    /// ~9 µs for the exact tree on a million-point map (a k-d tree must visit every leaf
    /// within the answer's distance). Like KISS-ICP's voxel-hash search, the far pairs are
    /// mostly people and unmapped clutter; `examples/loc_bench.rs` measures that the ATE does
    /// not change. For static prior maps (localization).
    GridApprox,
}

/// The voxel point map (paper §III-A; ref §1.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapConfig {
    /// Map voxel, m. Default 0.03 (paper §III-A "dl_map = 3cm"; ref §1.1).
    pub voxel_m: f32,
    /// Neighbour index. Default `voxel_grid` (measured faster, see `examples/slam_bench.rs`).
    pub nn_index: NnIndexKind,
    /// Cell of the voxel-grid neighbour index, m. Default 0.25 (ours).
    pub nn_cell_m: f32,
    /// The voxel-grid search stops after this many shells of cells around the query.
    /// Default 8 (ours; with 0.25 m cells, exact up to the 2 m pairing distance).
    pub nn_max_shells: u32,
    /// Cell of the fine voxel grid searched first, m. Default 0.1 (ours: a few 3 cm voxels per
    /// cell, so a query near a surface scans tens of points, not hundreds).
    pub nn_fine_cell_m: f32,
    /// Shells of the fine grid; beyond them the coarse grid answers. Default 2 (ours).
    pub nn_fine_shells: u32,
    /// Voxel of the representative subset of [`NnIndexKind::GridApprox`], m. Default 0.15 (ours).
    pub nn_far_voxel_m: f32,
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            voxel_m: 0.03,
            nn_index: NnIndexKind::VoxelGrid,
            nn_cell_m: 0.25,
            nn_max_shells: 8,
            nn_fine_cell_m: 0.1,
            nn_fine_shells: 2,
            nn_far_voxel_m: 0.15,
        }
    }
}

/// Frame-to-map point-to-plane ICP (Table I; ref §1.3–1.8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IcpConfig {
    /// Points drawn per iteration by weight. Default 600 (Table I; ref §1.3 offline).
    pub n_samples: usize,
    /// Draw at most this × `n_samples` candidates per iteration. Default 10 (ref §1.3, CBN).
    pub sample_tries_factor: usize,
    /// Only points with an ICP weight above this are drawn. Default 0.05 (ref §1.3).
    pub min_sample_weight: f32,
    /// Reject pairs farther apart than this, m. Default 2.0 (Table I).
    pub max_pairing_dist_m: f64,
    /// Reject pairs whose point-to-plane distance exceeds this, m. Default 0.12 (Table I).
    pub max_planar_dist_m: f64,
    /// The planar threshold is this × `max_planar_dist_m` for the first `avg_steps/2 + 1`
    /// iterations. Default 4 (ref §1.3, CBN).
    pub first_steps_factor: f64,
    /// Window of the convergence running mean and of the final averaging. Default 5 (ref §1.3, §1.6).
    pub avg_steps: usize,
    /// Maximum iterations (0 = do not register, keep the initial pose). Default 100 (Table I).
    pub max_iterations: usize,
    /// Convergence: mean relative translation below this, m. Default 0.01 (Table I).
    pub trans_diff_thresh_m: f64,
    /// Convergence: mean relative rotation below this, rad. Default 0.001 (Table I; the code
    /// uses 0.1° = 0.001745, ref §1.3).
    pub rot_diff_thresh_rad: f64,
    /// Ground-plane heuristic: points with ICP weight above `ground_weight_thresh` are matched to
    /// the plane z = `ground_z_m`. Default true (ref §1.7, `force_flat_ground`).
    pub ground_heuristic: bool,
    /// ICP weight above which a sample is "ground". Default 9.0 (ref §1.7 `ground_w`).
    pub ground_weight_thresh: f32,
    /// Height of the ground plane in the map frame, m. Default 0 (paper §III-A).
    pub ground_z_m: f64,
    /// Motion-distortion correction inside the iterations (paper eq. 1). Default true.
    pub motion_distortion: bool,
    /// Fewer valid pairs than this fails the frame. Default 30 (ours; CBN throws below
    /// `n_samples`).
    pub min_matches: usize,
    /// A correction of the initial pose larger than this is divergence, m. Default 1.5 (ours).
    pub divergence_translation_m: f64,
    /// A correction of the initial rotation larger than this is divergence, rad. Default 0.5 (ours).
    pub divergence_rotation_rad: f64,
}

impl Default for IcpConfig {
    fn default() -> Self {
        IcpConfig {
            n_samples: 600,
            sample_tries_factor: 10,
            min_sample_weight: 0.05,
            max_pairing_dist_m: 2.0,
            max_planar_dist_m: 0.12,
            first_steps_factor: 4.0,
            avg_steps: 5,
            max_iterations: 100,
            trans_diff_thresh_m: 0.01,
            rot_diff_thresh_rad: 0.001,
            ground_heuristic: true,
            ground_weight_thresh: 9.0,
            ground_z_m: 0.0,
            motion_distortion: true,
            min_matches: 30,
            divergence_translation_m: 1.5,
            divergence_rotation_rad: 0.5,
        }
    }
}

/// Automatic loop closure (ours: the paper closes loops offline with Open3D, ref §1.9 picks
/// edges by hand; the detection rule and thresholds below are our choice).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopClosureConfig {
    /// Detect and close loops during SLAM. Default true.
    pub enabled: bool,
    /// A loop candidate is an earlier frame within this distance, m. Default 2.5.
    pub search_radius_m: f64,
    /// ... at least this far back along the path, m. Default 8.
    pub min_path_m: f64,
    /// ... and at least this long ago, s. Default 5.
    pub min_elapsed_s: f64,
    /// Frames between two closure attempts. Default 10.
    pub cooldown_frames: usize,
    /// The local map gathers the frames within this path distance of the candidate, m. Default 6.
    pub local_map_radius_m: f64,
    /// At most this many frames go into the local map (spread evenly). Default 40.
    pub local_map_max_frames: usize,
    /// Validation: inliers / samples in the final iteration at least this. Default 0.6.
    pub min_inlier_ratio: f64,
    /// Validation: point-to-plane RMS at most this, m. Default 0.04.
    pub max_rms_m: f64,
    /// Odometry edge sigmas (translation m, rotation rad). Default 0.02 / 0.005.
    pub odom_sigma: [f64; 2],
    /// Loop edge sigmas (translation m, rotation rad). Default 0.02 / 0.002.
    pub loop_sigma: [f64; 2],
    /// Levenberg–Marquardt iterations. Default 50.
    pub max_optimizer_iterations: usize,
    /// ICP iterations for loop registration (independent of `icp.max_iterations`, which may be
    /// 0 to replay given poses). Default 100 (Table I).
    pub icp_max_iterations: usize,
    /// A candidate is skipped when an accepted edge already joins its neighbourhood (older
    /// end within `local_map_radius_m` of path) to a frame less than this far back along the
    /// path: an edge adds information once per pass, and every extra edge is one more chance
    /// of a wrong one. Default 2 m (suppresses the repeats of a robot that lingers).
    pub min_edge_separation_m: f64,
    /// Validation: the registration is repeated from the initial guess moved by
    /// `check_offset` (translation m along x and y, yaw rad); both must agree within
    /// `check_agreement` (m, rad). Geometry that constrains the pose poorly (a corridor, a
    /// partial overlap with the local map) lets ICP slide, and two starts then land apart.
    /// Default 0.15 m, 0.02 rad / 0.01 m, 0.002 rad.
    pub check_offset: [f64; 2],
    /// See `check_offset`.
    pub check_agreement: [f64; 2],
}

impl Default for LoopClosureConfig {
    fn default() -> Self {
        LoopClosureConfig {
            enabled: true,
            search_radius_m: 2.5,
            min_path_m: 8.0,
            min_elapsed_s: 5.0,
            cooldown_frames: 10,
            local_map_radius_m: 6.0,
            local_map_max_frames: 40,
            min_inlier_ratio: 0.6,
            max_rms_m: 0.04,
            odom_sigma: [0.02, 0.005],
            loop_sigma: [0.02, 0.002],
            max_optimizer_iterations: 50,
            icp_max_iterations: 100,
            min_edge_separation_m: 2.0,
            check_offset: [0.15, 0.02],
            check_agreement: [0.01, 0.002],
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table_i() {
        let c = PointMapConfig::default();
        assert_eq!(c.preprocess.frame_voxel_m, 0.12);
        assert_eq!(c.map.voxel_m, 0.03);
        assert_eq!(c.icp.n_samples, 600);
        assert_eq!(c.icp.max_pairing_dist_m, 2.0);
        assert_eq!(c.icp.max_planar_dist_m, 0.12);
        assert_eq!(c.icp.max_iterations, 100);
        assert_eq!(c.icp.trans_diff_thresh_m, 0.01);
        assert_eq!(c.icp.rot_diff_thresh_rad, 0.001);
        assert!(c.validate().is_ok());
    }

    #[test]
    fn serde_round_trip_and_unknown_fields() {
        let c = PointMapConfig::online();
        let s = serde_json::to_string(&c).unwrap_or_default();
        let back: PointMapConfig = serde_json::from_str(&s).unwrap_or_default();
        assert_eq!(back, c);
        assert!(serde_json::from_str::<PointMapConfig>(r#"{"icp":{"n_sample":5}}"#).is_err());
        let partial: Result<PointMapConfig, _> = serde_json::from_str(r#"{"icp":{"n_samples":5}}"#);
        assert_eq!(partial.map(|p| p.icp.n_samples).ok(), Some(5));
    }
}
