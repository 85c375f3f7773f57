//! Map building (`foresee map build`; paper §IV-A, reference §8.1–8.2, `slam-ray-teb.md` §1.9):
//! SLAM with loop closure on the mapping session, PointRay cleaning of its dynamic points,
//! refinement sessions localized on the map and ray-traced to remove the movable objects
//! (maximum free ratio over the sessions), the ground as the z = 0 plane, optional map limits.
//! Output: `slam_offline/<map>/map_update_XXXX.ply` (x, y, z, nx, ny, nz, scores, classif ∈
//! {1 ground, 2 permanent}); `0000` after the mapping session, `0001` after the refinement.
//!
//! Not done (differences with the reference): the two rounds of barycentre-map re-alignment
//! of `init_map` step 6 (our 3 cm SLAM map is already consistent), and manual loop edges
//! (loop closure is automatic).

use crate::error::io_err;
use crate::ground::flat_ground;
use crate::inputs::{FramePose, SessionInputs};
use crate::passes::{self, Tick};
use crate::pipeline::{ProgressEvent, Stage};
use crate::{AnnotateError, MapBuildConfig};
use foresee_core::{Label, PointCloud};
use foresee_io::Dataset;
use foresee_io::ply::PlyFormat;
use foresee_io::store::MapLimits;
use foresee_ray::PointRay;
use foresee_slam::Map;
use std::path::PathBuf;
use std::time::Instant;

/// The record of a build in `slam_offline/<map>/` (a [`MapBuildReport`] as JSON).
pub const BUILD_RECORD: &str = "map_build.json";

/// The sessions a map was built from (`map_build.json`); empty for a map without that record
/// (built elsewhere). An unreadable or malformed record is an error naming the file.
pub fn build_sessions(dataset: &Dataset, map: &str) -> Result<Vec<String>, AnnotateError> {
    let path = dataset.map_dir(map).join(BUILD_RECORD);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io_err(&path)(e)),
    };
    let v = serde_json::from_str::<serde_json::Value>(&text)
        .map_err(|e| AnnotateError::BadMap { path: path.clone(), reason: format!("malformed build record: {e}") })?;
    let mut out: Vec<String> =
        v["refine"].as_array().into_iter().flatten().filter_map(|s| s.as_str().map(String::from)).collect();
    if let Some(m) = v["mapping"].as_str() {
        out.push(m.to_string());
    }
    Ok(out)
}

/// What to build.
#[derive(Debug, Clone)]
pub struct MapBuildOptions {
    /// The mapping session.
    pub mapping: String,
    /// Refinement sessions (furniture moved).
    pub refine: Vec<String>,
    /// Map name (folder under `slam_offline/`); default the mapping session's name.
    pub map_name: Option<String>,
    /// Build from the mapping session's `gt_pose.ply` instead of SLAM (debugging).
    pub use_gt_poses: bool,
    /// Build from this base_link trajectory of the mapping session instead of running SLAM
    /// again: a pose PLY as `foresee slam` writes it (`traj_slam.ply`, loop closure applied).
    pub poses: Option<std::path::PathBuf>,
    /// Rebuild even when the output exists.
    pub force: bool,
    /// Seed of the ICP sampling.
    pub seed: u64,
}

/// What a build did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MapBuildReport {
    /// Map name.
    pub map: String,
    /// The mapping session.
    pub mapping: String,
    /// The refinement sessions.
    pub refine: Vec<String>,
    /// The final map file.
    pub path: PathBuf,
    /// True when the output existed and nothing was done.
    pub skipped: bool,
    /// Points of the SLAM map.
    pub slam_points: usize,
    /// Points removed as dynamic by the mapping session's PointRay.
    pub removed_dynamic: usize,
    /// Points removed as movable by the refinement sessions.
    pub removed_movable: usize,
    /// Points of the final map, ground and permanent.
    pub ground_points: usize,
    /// Permanent points of the final map.
    pub permanent_points: usize,
    /// Seconds per stage: slam, ray (mapping), refine (localize + ray), write.
    pub stage_s: Vec<(String, f64)>,
}

/// A map being cleaned: points, normals, scores.
struct Cloud {
    points: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    scores: Vec<f32>,
}

impl Cloud {
    fn from_map(m: &Map) -> Cloud {
        Cloud { points: m.points().to_vec(), normals: m.normals().to_vec(), scores: m.scores().to_vec() }
    }

    fn keep(&mut self, keep: &[bool]) {
        let mut k = 0;
        self.points.retain(|_| {
            k += 1;
            keep[k - 1]
        });
        let mut k = 0;
        self.normals.retain(|_| {
            k += 1;
            keep[k - 1]
        });
        let mut k = 0;
        self.scores.retain(|_| {
            k += 1;
            keep[k - 1]
        });
    }

    fn to_point_cloud(&self) -> PointCloud {
        cloud_with_normals(&self.points, &self.normals, &self.scores)
    }
}

/// Free ratio `1 − o/n` of every point, −1 when seen fewer than `n_min` times.
fn free_ratios(occ: &foresee_ray::Occupancy, n_min: u32) -> Vec<f32> {
    occ.seen
        .iter()
        .zip(&occ.occupied)
        .map(|(&n, &o)| if n >= n_min.max(1) { 1.0 - o as f32 / n as f32 } else { -1.0 })
        .collect()
}

fn ray_map(
    name: &str,
    cloud: &Cloud,
    cfg: &MapBuildConfig,
    inputs: &SessionInputs,
    poses: &[FramePose],
    tick: Tick<'_>,
) -> Result<Vec<f32>, AnnotateError> {
    let mut ray = PointRay::new(cfg.ray.clone(), &cloud.points, &cloud.normals, cfg.slam.map.voxel_m)
        .map_err(|cause| AnnotateError::Ray { session: name.to_string(), frame: "map".into(), cause })?;
    let mut occ = ray.new_occupancy();
    passes::raytrace(inputs, poses, &mut ray, &mut occ, cfg.ray_every_frames, tick)?;
    Ok(free_ratios(&occ, cfg.ray.n_min))
}

fn ground_mask(cloud: &Cloud, cfg: &MapBuildConfig) -> Result<Vec<bool>, AnnotateError> {
    flat_ground(&cloud.points, &vec![true; cloud.points.len()], cfg.ground_max_abs_z_m, cfg.ground_clearance_m)
        .map_err(|cause| AnnotateError::Morpho { step: "map ground".into(), cause })
}

/// Builds (or, when it exists, skips) the map. `progress` gets one event per frame of each stage.
pub fn build_map(
    dataset: &Dataset,
    cfg: &MapBuildConfig,
    opts: &MapBuildOptions,
    progress: &(dyn Fn(ProgressEvent<'_>) + Sync),
) -> Result<MapBuildReport, AnnotateError> {
    cfg.validate()?;
    let map_name = opts.map_name.clone().unwrap_or_else(|| opts.mapping.clone());
    check_map_name(&map_name)?;
    let dir = dataset.map_dir(&map_name);
    let commit = MapCommit::new(&dir);
    commit.recover()?;
    let final_index = if opts.refine.is_empty() { 0 } else { 1 };
    let final_path = dataset.map_update_path(&map_name, final_index);
    let mut report = MapBuildReport {
        map: map_name.clone(),
        mapping: opts.mapping.clone(),
        refine: opts.refine.clone(),
        path: final_path.clone(),
        skipped: false,
        slam_points: 0,
        removed_dynamic: 0,
        removed_movable: 0,
        ground_points: 0,
        permanent_points: 0,
        stage_s: Vec::new(),
    };
    if final_path.exists() && !opts.force {
        report.skipped = true;
        return Ok(report);
    }
    // the build goes into a staging folder that replaces the map only once complete: a failed
    // or killed build changes nothing, and an existing map stays until the new one is there
    commit.begin()?;
    let built = build_into(dataset, cfg, opts, &commit.stage, report, progress);
    match built {
        Ok(report) => {
            commit.finish()?;
            Ok(report)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&commit.stage);
            Err(e)
        }
    }
}

/// A plain folder name: not empty, no path separator, not `.` or `..`, not hidden.
fn check_map_name(name: &str) -> Result<(), AnnotateError> {
    let bad = |reason| Err(AnnotateError::MapName { name: name.to_string(), reason });
    if name.is_empty() {
        return bad("empty");
    }
    if name.contains(['/', '\\', '\0']) {
        return bad("must be a plain folder name under slam_offline/ (no path separators)");
    }
    if name.starts_with('.') {
        return bad("must not start with '.' (such names are the builder's staging folders)");
    }
    Ok(())
}

/// The replacement of `slam_offline/<map>/` by a complete build: the build is written into
/// `.<map>.partial/`; the old map is then renamed to `.<map>.old/`, the build into place, and
/// the old map removed. [`MapCommit::recover`] undoes or finishes a commit that was killed.
struct MapCommit {
    dir: PathBuf,
    stage: PathBuf,
    old: PathBuf,
}

impl MapCommit {
    fn new(dir: &std::path::Path) -> MapCommit {
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let hidden = |suffix: &str| dir.with_file_name(format!(".{name}.{suffix}"));
        MapCommit { dir: dir.to_path_buf(), stage: hidden("partial"), old: hidden("old") }
    }

    /// Before a build: a staging folder left by a killed build is removed; an old map whose
    /// replacement never arrived is put back; one whose replacement did is removed.
    fn recover(&self) -> Result<(), AnnotateError> {
        if self.stage.exists() {
            std::fs::remove_dir_all(&self.stage).map_err(io_err(&self.stage))?;
        }
        if self.old.exists() {
            if self.dir.exists() {
                std::fs::remove_dir_all(&self.old).map_err(io_err(&self.old))?;
            } else {
                std::fs::rename(&self.old, &self.dir).map_err(io_err(&self.dir))?;
            }
        }
        Ok(())
    }

    fn begin(&self) -> Result<(), AnnotateError> {
        std::fs::create_dir_all(&self.stage).map_err(io_err(&self.stage))
    }

    fn finish(&self) -> Result<(), AnnotateError> {
        if self.dir.exists() {
            std::fs::rename(&self.dir, &self.old).map_err(io_err(&self.old))?;
        }
        std::fs::rename(&self.stage, &self.dir).map_err(io_err(&self.dir))?;
        if self.old.exists() {
            std::fs::remove_dir_all(&self.old).map_err(io_err(&self.old))?;
        }
        Ok(())
    }
}

/// Builds the map into `dir` (the staging folder); the report names the final paths.
fn build_into(
    dataset: &Dataset,
    cfg: &MapBuildConfig,
    opts: &MapBuildOptions,
    dir: &std::path::Path,
    mut report: MapBuildReport,
    progress: &(dyn Fn(ProgressEvent<'_>) + Sync),
) -> Result<MapBuildReport, AnnotateError> {
    let staged = |index: u32| dir.join(format!("map_update_{index:04}.ply"));
    let final_index = if opts.refine.is_empty() { 0 } else { 1 };
    let final_path = report.path.clone();
    let limits = read_limits(dataset)?;

    // 1. SLAM (or known poses) on the mapping session.
    let inputs = SessionInputs::load(dataset.session(&opts.mapping)?)?;
    let n = inputs.frames.len();
    let name = inputs.name().to_string();
    let ev = |stage: Stage, done: usize, total: usize| progress(ProgressEvent { session: &name, stage, done, total });
    let t0 = Instant::now();
    let tick_slam = |d: usize| ev(Stage::Align, d, n);
    let given = match &opts.poses {
        Some(path) if !opts.use_gt_poses => {
            let first = inputs.frames[0].stamp;
            let t = foresee_io::poses::read_poses(path, Some(first)).map_err(|e| AnnotateError::Poses {
                session: name.clone(),
                path: path.clone(),
                reason: e.to_string(),
            })?;
            Some(t)
        }
        _ => None,
    };
    let (traj, poses, map) = if opts.use_gt_poses || given.is_some() {
        let base = match &given {
            Some(t) => t,
            None => inputs.truth.as_ref().ok_or_else(|| AnnotateError::Poses {
                session: name.clone(),
                path: inputs.session.gt_pose_path(),
                reason: "--use-gt-poses needs this file".into(),
            })?,
        };
        let traj = inputs.to_sensor(base);
        let (poses, map) = passes::map_from_trajectory(&inputs, &cfg.slam, &traj, opts.seed, &tick_slam)?;
        (traj, poses, map)
    } else {
        passes::slam(&inputs, &cfg.slam, opts.seed, &tick_slam)?
    };
    let first_stage = if given.is_some() { "poses" } else { "slam" };
    report.stage_s.push((first_stage.into(), t0.elapsed().as_secs_f64()));
    foresee_io::poses::write_poses(&dir.join("traj_slam.ply"), &inputs.to_base(&traj))?;
    let mut cloud = Cloud::from_map(&map);
    drop(map);
    report.slam_points = cloud.points.len();
    if cloud.points.is_empty() {
        return Err(AnnotateError::BadMap { path: final_path, reason: "the SLAM map is empty".into() });
    }

    // 2. PointRay on the mapping session: remove the dynamic points (never the ground).
    let t0 = Instant::now();
    let free = ray_map(&name, &cloud, cfg, &inputs, &poses, &|d| ev(Stage::Ray, d, n))?;
    let ground = ground_mask(&cloud, cfg)?;
    let keep: Vec<bool> = (0..free.len()).map(|i| ground[i] || free[i] < cfg.max_free_ratio).collect();
    report.removed_dynamic = keep.iter().filter(|k| !**k).count();
    cloud.keep(&keep);
    report.stage_s.push(("ray".into(), t0.elapsed().as_secs_f64()));
    write_map(&staged(0), &cloud, cfg, limits.as_ref())?;

    // 3. Refinement sessions: localize, ray-trace, maximum free ratio over sessions.
    if !opts.refine.is_empty() {
        let t0 = Instant::now();
        let mut max_free = vec![-1.0f32; cloud.points.len()];
        for s in &opts.refine {
            let inputs = SessionInputs::load(dataset.session(s)?)?;
            let n = inputs.frames.len();
            let sname = inputs.name().to_string();
            let evs = |stage: Stage, done: usize| progress(ProgressEvent { session: &sname, stage, done, total: n });
            let map = Map::from_cloud(&cloud.to_point_cloud(), &cfg.slam.map);
            let mut loc = cfg.slam.clone();
            loc.loop_closure.enabled = false;
            let aligned = passes::localize(&inputs, &loc, map, false, opts.seed, &|d| evs(Stage::Align, d))?;
            let free = ray_map(&sname, &cloud, cfg, &inputs, &aligned.poses, &|d| evs(Stage::Ray, d))?;
            for (m, f) in max_free.iter_mut().zip(free) {
                *m = m.max(f);
            }
        }
        let ground = ground_mask(&cloud, cfg)?;
        let keep: Vec<bool> = (0..max_free.len()).map(|i| ground[i] || max_free[i] < cfg.max_free_ratio).collect();
        report.removed_movable = keep.iter().filter(|k| !**k).count();
        cloud.keep(&keep);
        report.stage_s.push(("refine".into(), t0.elapsed().as_secs_f64()));
    }
    let t0 = Instant::now();
    let (g, p) = write_map(&staged(final_index), &cloud, cfg, limits.as_ref())?;
    report.ground_points = g;
    report.permanent_points = p;
    foresee_io::config::save_toml(&dir.join("map_build_config.toml"), cfg)?;
    report.stage_s.push(("write".into(), t0.elapsed().as_secs_f64()));
    let path = dir.join(BUILD_RECORD);
    let text = serde_json::to_string_pretty(&report).map_err(|e| io_err(&path)(std::io::Error::other(e)))?;
    foresee_io::atomic::write_bytes_atomic(&path, text.as_bytes()).map_err(io_err(&path))?;
    Ok(report)
}

/// `calibration/map_limits.txt` when present.
pub fn read_limits(dataset: &Dataset) -> Result<Option<MapLimits>, AnnotateError> {
    let p = dataset.map_limits_path();
    if p.exists() { Ok(Some(foresee_io::store::read_map_limits(&p)?)) } else { Ok(None) }
}

/// Classifies (ground z := 0, classif 1; else 2), crops to the limits and writes the map.
/// Returns (ground, permanent) counts.
fn write_map(
    path: &std::path::Path,
    cloud: &Cloud,
    cfg: &MapBuildConfig,
    limits: Option<&MapLimits>,
) -> Result<(usize, usize), AnnotateError> {
    let ground = ground_mask(cloud, cfg)?;
    let inside =
        |p: &[f32; 3]| limits.is_none_or(|l| (0..3).all(|k| f64::from(p[k]) >= l[k][0] && f64::from(p[k]) <= l[k][1]));
    let mut out = PointCloud::with_capacity(cloud.points.len());
    let mut normals: [Vec<f32>; 3] = Default::default();
    let (mut scores, mut labels) = (Vec::new(), Vec::new());
    let (mut g, mut p) = (0, 0);
    for (i, (q, &is_ground)) in cloud.points.iter().zip(&ground).enumerate() {
        if !inside(q) {
            continue;
        }
        out.x.push(q[0]);
        out.y.push(q[1]);
        out.z.push(if is_ground { 0.0 } else { q[2] });
        for (k, n) in normals.iter_mut().enumerate() {
            n.push(cloud.normals[i][k]);
        }
        scores.push(cloud.scores[i]);
        labels.push(if is_ground { Label::Ground } else { Label::Permanent });
        if is_ground {
            g += 1;
        } else {
            p += 1;
        }
    }
    out.normal = Some(normals);
    out.score = Some(scores);
    out.label = Some(labels);
    foresee_io::ply::write_cloud(path, &out, PlyFormat::BinaryLittleEndian)?;
    Ok((g, p))
}

/// A point cloud with normals and scores from row-wise arrays (map exports).
pub(crate) fn cloud_with_normals(points: &[[f32; 3]], normals: &[[f32; 3]], scores: &[f32]) -> PointCloud {
    let mut c = PointCloud::with_capacity(points.len());
    for p in points {
        c.x.push(p[0]);
        c.y.push(p[1]);
        c.z.push(p[2]);
    }
    c.normal = Some(std::array::from_fn(|k| normals.iter().map(|n| n[k]).collect()));
    c.score = Some(scores.to_vec());
    c
}
