//! `foresee annotate`: per session (paper §III-C, Fig. 4; reference §8.4), alignment on the
//! map, the buffer of new points, the static closings, PointRay, the noise closings, the
//! back-projection to every raw point and the SOGM points.
//!
//! Outputs (each session's files are written under `*.partial` names and renamed when
//! complete, so an interrupted session is redone and a finished one skipped):
//! - `annotated_frames/<s>/<stamp>.ply`: `classif` per raw point, in the raw order;
//! - `collisions/<s>/<stamp>_2D.ply`: x, y, t, classif (SOGM points);
//! - `annotation/<s>/`: `correct_traj.ply` (loc_pose format) and `correct_traj.tum`, the
//!   labelled buffer `buffer.ply` (x, y, z, nx, ny, nz, scores, classif), the resolved
//!   `annotate_config.toml`, and `summary.json` (written last: the "finished" marker).

use crate::backproject::LabelIndex;
use crate::error::io_err;
use crate::inputs::SessionInputs;
use crate::labels::{MapTrees, classify, close_static, new_point_mask, remove_noise};
use crate::mapping::read_limits;
use crate::passes;
use crate::sogm::{StaticIndex, frame_sogm_points};
use crate::{AnnotateConfig, AnnotateError};
use foresee_core::{Label, PointCloud, Trajectory};
use foresee_io::Dataset;
use foresee_io::ply::{PlyFormat, PlyReader, TableRef};
use foresee_io::store::MapLimits;
use foresee_ray::PointRay;
use foresee_slam::Map;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// A stage of the per-session work, for progress bars.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// PointMap SLAM or localization on the map.
    Align,
    /// Buffer and static closings (one step).
    Buffer,
    /// PointRay over the frames.
    Ray,
    /// Back-projection, SOGM points and writing, per frame.
    Backproject,
}

impl Stage {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Align => "align",
            Stage::Buffer => "buffer",
            Stage::Ray => "pointray",
            Stage::Backproject => "backproject",
        }
    }
}

/// Progress of one stage of one session: `done` of `total` items.
#[derive(Debug, Clone, Copy)]
pub struct ProgressEvent<'a> {
    /// The session.
    pub session: &'a str,
    /// The stage.
    pub stage: Stage,
    /// Items done.
    pub done: usize,
    /// Items in all.
    pub total: usize,
}

/// Seconds per stage of a session.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageSeconds {
    /// Loading the map and localization (PointMap), reading the frames included.
    pub align_s: f64,
    /// Of which PointMap's own processing.
    pub align_pointmap_s: f64,
    /// Buffer of new points and the static closings.
    pub buffer_s: f64,
    /// PointRay over the frames, classification and noise closings.
    pub ray_s: f64,
    /// Of which the noise closings.
    #[serde(default)]
    pub ray_noise_s: f64,
    /// Back-projection, SOGM points and writing the per-frame files.
    pub backproject_s: f64,
    /// Writing the per-session files and renaming.
    pub write_s: f64,
}

impl StageSeconds {
    /// Sum of the stages.
    pub fn total_s(&self) -> f64 {
        self.align_s + self.buffer_s + self.ray_s + self.backproject_s + self.write_s
    }
}

/// How a session ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "status", content = "reason")]
pub enum SessionOutcome {
    /// Annotated in this run.
    Annotated,
    /// Already annotated (its `summary.json` exists); nothing done.
    Skipped,
    /// Failed; the reason.
    Failed(String),
}

/// Summary of a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionReport {
    /// The session.
    pub session: String,
    /// How it ended.
    pub outcome: SessionOutcome,
    /// Frames annotated.
    pub frames: usize,
    /// Mean alignment fitness (non-ground points near the map).
    pub fitness: f32,
    /// Frames whose ICP failed.
    pub icp_failed: usize,
    /// Points of the buffer (map + new).
    pub buffer_points: usize,
    /// New points (not in the map).
    pub new_points: usize,
    /// New points left for PointRay after the static closings.
    pub ray_points: usize,
    /// Raw points per label (uncertain, ground, permanent, movable, dynamic).
    pub label_points: [u64; 5],
    /// SOGM points written.
    pub sogm_points: usize,
    /// Seconds per stage.
    pub stage_s: StageSeconds,
}

impl SessionReport {
    fn failed(session: &str, reason: String) -> SessionReport {
        SessionReport {
            session: session.to_string(),
            outcome: SessionOutcome::Failed(reason),
            frames: 0,
            fitness: 0.0,
            icp_failed: 0,
            buffer_points: 0,
            new_points: 0,
            ray_points: 0,
            label_points: [0; 5],
            sogm_points: 0,
            stage_s: StageSeconds::default(),
        }
    }
}

/// Options of a run.
#[derive(Debug, Clone, Default)]
pub struct AnnotateOptions {
    /// Redo finished sessions.
    pub force: bool,
    /// Seed of the ICP sampling.
    pub seed: u64,
}

/// The map annotation aligns on: `slam_offline/<map>/map_update_XXXX.ply` (the latest).
#[derive(Debug)]
pub struct LoadedMap {
    /// Map name.
    pub name: String,
    /// The file.
    pub path: PathBuf,
    /// Points (map frame).
    pub points: Vec<[f32; 3]>,
    /// Normals.
    pub normals: Vec<[f32; 3]>,
    /// Scores.
    pub scores: Vec<f32>,
    /// Ground or permanent.
    pub labels: Vec<Label>,
    /// `calibration/map_limits.txt`, if any.
    pub limits: Option<MapLimits>,
    /// Its k-d trees, shared by the sessions.
    pub trees: MapTrees,
}

impl LoadedMap {
    /// Loads map `name`, or the only map of the dataset when `None`, and indexes it.
    pub fn load(dataset: &Dataset, name: Option<&str>, cfg: &AnnotateConfig) -> Result<LoadedMap, AnnotateError> {
        let maps = available_maps(dataset)?;
        let no_map = |map: &str| AnnotateError::NoMap {
            root: dataset.root().to_path_buf(),
            map: map.to_string(),
            available: if maps.is_empty() { "none".into() } else { maps.join(", ") },
        };
        let name = match name {
            Some(n) => n.to_string(),
            None if maps.len() == 1 => maps[0].clone(),
            None if maps.is_empty() => return Err(no_map("<map name>")),
            None => {
                return Err(AnnotateError::SeveralMaps {
                    root: dataset.root().to_path_buf(),
                    available: maps.join(", "),
                });
            }
        };
        let path = dataset.latest_map_update(&name)?.ok_or_else(|| no_map(&name))?;
        let cloud = foresee_io::ply::read_cloud(&path)?;
        let bad = |reason: &str| AnnotateError::BadMap { path: path.clone(), reason: reason.to_string() };
        let normal = cloud.normal.as_ref().ok_or_else(|| bad("no normals (nx, ny, nz)"))?;
        let labels = cloud.label.clone().ok_or_else(|| bad("no 'classif' field (1 ground, 2 permanent)"))?;
        if cloud.is_empty() {
            return Err(bad("no points"));
        }
        let points: Vec<[f32; 3]> = (0..cloud.len()).map(|i| [cloud.x[i], cloud.y[i], cloud.z[i]]).collect();
        let normals: Vec<[f32; 3]> = (0..cloud.len()).map(|i| [normal[0][i], normal[1][i], normal[2][i]]).collect();
        if points.iter().chain(&normals).any(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(bad("non-finite point or normal"));
        }
        let scores = cloud.score.clone().unwrap_or_else(|| vec![1.0; points.len()]);
        let labels: Vec<Label> =
            labels.into_iter().map(|l| if l == Label::Ground { l } else { Label::Permanent }).collect();
        let trees = MapTrees::new(&points, &labels, cfg)
            .map_err(|cause| AnnotateError::Morpho { step: format!("map {}", path.display()), cause })?;
        Ok(LoadedMap { name, path, points, normals, scores, labels, limits: read_limits(dataset)?, trees })
    }

    fn to_map(&self, cfg: &AnnotateConfig) -> Map {
        let c = crate::mapping::cloud_with_normals(&self.points, &self.normals, &self.scores);
        Map::from_cloud(&c, &cfg.localization.map)
    }
}

/// Maps present under `slam_offline/` (folders holding a `map_update_*.ply`).
pub fn available_maps(dataset: &Dataset) -> Result<Vec<String>, AnnotateError> {
    let dir = dataset.root().join("slam_offline");
    let mut out = Vec::new();
    if dir.is_dir() {
        for e in std::fs::read_dir(&dir).map_err(io_err(&dir))? {
            let p = e.map_err(io_err(&dir))?.path();
            let has = std::fs::read_dir(&p).ok().is_some_and(|mut it| {
                it.any(|f| {
                    f.ok().and_then(|f| f.file_name().to_str().map(|n| n.starts_with("map_update_"))).unwrap_or(false)
                })
            });
            // hidden folders are `map build`'s staging and replaced maps
            if has && let Some(n) = p.file_name().and_then(|n| n.to_str()).filter(|n| !n.starts_with('.')) {
                out.push(n.to_string());
            }
        }
    }
    out.sort();
    Ok(out)
}

/// The three output folders of a session, their temporary twins and the commit journal.
struct OutDirs {
    frames: (PathBuf, PathBuf),
    collisions: (PathBuf, PathBuf),
    annotation: (PathBuf, PathBuf),
    /// Present from before the first rename of a commit to after the last one.
    journal: PathBuf,
}

fn partial(p: &Path) -> PathBuf {
    let mut name = p.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    p.with_file_name(name)
}

impl OutDirs {
    fn new(session: &foresee_io::Session) -> OutDirs {
        let pair = |p: PathBuf| (partial(&p), p);
        OutDirs {
            frames: pair(session.annotated_frames_dir()),
            collisions: pair(session.collisions_dir()),
            annotation: pair(session.annotation_dir()),
            journal: session.annotation_commit_path(),
        }
    }

    fn all(&self) -> [&(PathBuf, PathBuf); 3] {
        [&self.frames, &self.collisions, &self.annotation]
    }

    fn clear_partial(&self) -> Result<(), AnnotateError> {
        for (tmp, _) in self.all() {
            if tmp.exists() {
                std::fs::remove_dir_all(tmp).map_err(io_err(tmp))?;
            }
        }
        Ok(())
    }

    fn create_partial(&self) -> Result<(), AnnotateError> {
        self.clear_partial()?;
        for (tmp, _) in self.all() {
            std::fs::create_dir_all(tmp).map_err(io_err(tmp))?;
        }
        Ok(())
    }

    /// Replaces the final folders by the temporary ones as one step: the journal is written
    /// first, so that a run killed between the renames is finished by [`OutDirs::recover`]
    /// instead of leaving a mix of old and new folders.
    fn commit(&self) -> Result<(), AnnotateError> {
        self.commit_until(usize::MAX)
    }

    /// [`OutDirs::commit`] stopping (as a kill would) after `renames` folder renames.
    fn commit_until(&self, renames: usize) -> Result<(), AnnotateError> {
        let j = &self.journal;
        foresee_io::atomic::write_bytes_atomic(j, b"annotation commit in progress\n").map_err(io_err(j))?;
        for (k, (tmp, fin)) in self.all().into_iter().enumerate() {
            if k == renames {
                return Ok(());
            }
            roll_forward(tmp, fin)?;
        }
        std::fs::remove_file(j).map_err(io_err(j))
    }

    /// Finishes a commit that was interrupted (journal present): every temporary folder still
    /// there replaces its final one. Without a journal, nothing is done.
    fn recover(&self) -> Result<bool, AnnotateError> {
        if !self.journal.exists() {
            return Ok(false);
        }
        for (tmp, fin) in self.all() {
            roll_forward(tmp, fin)?;
        }
        std::fs::remove_file(&self.journal).map_err(io_err(&self.journal))?;
        Ok(true)
    }
}

/// Moves a complete temporary folder over its final one (when the temporary one is there).
fn roll_forward(tmp: &Path, fin: &Path) -> Result<(), AnnotateError> {
    if !tmp.exists() {
        return Ok(());
    }
    if fin.exists() {
        std::fs::remove_dir_all(fin).map_err(io_err(fin))?;
    }
    std::fs::rename(tmp, fin).map_err(io_err(fin))
}

const SUMMARY: &str = "summary.json";

/// Annotates the sessions in parallel; a failing session is reported, the others go on.
pub fn annotate_sessions(
    dataset: &Dataset,
    sessions: &[String],
    map: &LoadedMap,
    cfg: &AnnotateConfig,
    opts: &AnnotateOptions,
    progress: &(dyn Fn(ProgressEvent<'_>) + Sync),
) -> Vec<SessionReport> {
    sessions
        .par_iter()
        .with_max_len(1)
        .map(|s| {
            annotate_session(dataset, s, map, cfg, opts, progress)
                .unwrap_or_else(|e| SessionReport::failed(s, e.to_string()))
        })
        .collect()
}

/// Annotates one session (or skips it when finished).
pub fn annotate_session(
    dataset: &Dataset,
    name: &str,
    map: &LoadedMap,
    cfg: &AnnotateConfig,
    opts: &AnnotateOptions,
    progress: &(dyn Fn(ProgressEvent<'_>) + Sync),
) -> Result<SessionReport, AnnotateError> {
    cfg.validate()?;
    let session = dataset.session(name)?;
    let dirs = OutDirs::new(&session);
    // a commit killed half way is finished first: its folders were complete
    dirs.recover()?;
    let summary_path = dirs.annotation.1.join(SUMMARY);
    if !opts.force
        && dirs.frames.1.is_dir()
        && let Ok(text) = std::fs::read_to_string(&summary_path)
        && let Ok(mut r) = serde_json::from_str::<SessionReport>(&text)
    {
        r.outcome = SessionOutcome::Skipped;
        return Ok(r);
    }
    let result = run_session(session, &dirs, map, cfg, opts, progress);
    if result.is_err() {
        let _ = dirs.clear_partial();
    }
    result
}

fn run_session(
    session: foresee_io::Session,
    dirs: &OutDirs,
    map: &LoadedMap,
    cfg: &AnnotateConfig,
    opts: &AnnotateOptions,
    progress: &(dyn Fn(ProgressEvent<'_>) + Sync),
) -> Result<SessionReport, AnnotateError> {
    let name = session.name().to_string();
    let inputs = SessionInputs::load(session)?;
    let n = inputs.frames.len();
    let ev = |stage: Stage, done: usize, total: usize| progress(ProgressEvent { session: &name, stage, done, total });
    dirs.create_partial()?;
    let mut st = StageSeconds::default();

    // 1. Alignment on the map; the secondary map collects the session's points.
    let t0 = Instant::now();
    let aligned =
        passes::localize(&inputs, &cfg.localization, map.to_map(cfg), true, opts.seed, &|d| ev(Stage::Align, d, n))?;
    if aligned.fitness < cfg.min_alignment_fitness {
        return Err(AnnotateError::AlignmentFailed {
            session: name.clone(),
            fitness: aligned.fitness,
            min: cfg.min_alignment_fitness,
        });
    }
    st.align_s = t0.elapsed().as_secs_f64();
    st.align_pointmap_s = aligned.slam_s;

    // 2. Buffer = map points + new points; closings of permanent and ground over new points.
    let t0 = Instant::now();
    let morpho = |step: &str| {
        let step = format!("session '{name}': {step}");
        move |cause| AnnotateError::Morpho { step, cause }
    };
    let secondary = aligned.secondary.as_ref().map(|m| (m.points(), m.normals(), m.scores()));
    let (sec_pts, sec_nrm, sec_sc) = secondary.unwrap_or((&[], &[], &[]));
    let inside = |p: &[f32; 3]| {
        map.limits.is_none_or(|l| (0..3).all(|k| f64::from(p[k]) >= l[k][0] && f64::from(p[k]) <= l[k][1]))
    };
    // Thin the session's points first (one per voxel of new_point_voxel_m), then keep the new
    // ones: both steps bound the cost of the closings and of PointRay.
    let mut cand: Vec<usize> = (0..sec_pts.len()).filter(|&i| inside(&sec_pts[i])).collect();
    if cfg.new_point_voxel_m > 0.0 {
        let inv = 1.0 / cfg.new_point_voxel_m;
        let mut seen = foresee_slam::geom::KeyMap::<()>::with_capacity_and_hasher(cand.len(), Default::default());
        cand.retain(|&i| {
            seen.insert(foresee_slam::geom::pack_cell(foresee_slam::geom::cell_of(sec_pts[i], inv)), ()).is_none()
        });
    }
    let cand_pts: Vec<[f32; 3]> = cand.iter().map(|&i| sec_pts[i]).collect();
    let is_new = new_point_mask(&map.trees, &cand_pts, cfg.new_point_dist_m);
    let new_idx: Vec<usize> = cand.iter().zip(&is_new).filter(|(_, n)| **n).map(|(&i, _)| i).collect();
    let new_pts: Vec<[f32; 3]> = new_idx.iter().map(|&i| sec_pts[i]).collect();
    let new_labels = close_static(&map.trees, &new_pts, cfg).map_err(morpho("static closings"))?;
    let mut points = map.points.clone();
    points.extend_from_slice(&new_pts);
    let mut normals = map.normals.clone();
    normals.extend(new_idx.iter().map(|&i| sec_nrm[i]));
    let mut scores = map.scores.clone();
    scores.extend(new_idx.iter().map(|&i| sec_sc[i]));
    let labels: Vec<Option<Label>> = map.labels.iter().map(|&l| Some(l)).chain(new_labels).collect();
    let ray_idx: Vec<usize> = (0..labels.len()).filter(|&i| labels[i].is_none()).collect();
    st.buffer_s = t0.elapsed().as_secs_f64();
    ev(Stage::Buffer, 1, 1);

    // 3. PointRay on the remaining points, labels from the occupancy, noise closings.
    let t0 = Instant::now();
    let mut final_labels: Vec<Label> = labels.iter().map(|l| l.unwrap_or(Label::Uncertain)).collect();
    if !ray_idx.is_empty() {
        let rp: Vec<[f32; 3]> = ray_idx.iter().map(|&i| points[i]).collect();
        let rn: Vec<[f32; 3]> = ray_idx.iter().map(|&i| normals[i]).collect();
        let mut ray = PointRay::new(cfg.ray.clone(), &rp, &rn, cfg.ray_voxel_m)
            .map_err(|cause| AnnotateError::Ray { session: name.clone(), frame: "buffer".into(), cause })?;
        let mut occ = ray.new_occupancy();
        passes::raytrace(&inputs, &aligned.poses, &mut ray, &mut occ, cfg.ray_every_frames, &|d| ev(Stage::Ray, d, n))?;
        let mut rl = classify(&occ, cfg.ray.n_min, cfg);
        let t_noise = Instant::now();
        remove_noise(&rp, &mut rl, cfg).map_err(morpho("noise closings"))?;
        st.ray_noise_s = t_noise.elapsed().as_secs_f64();
        for (&i, l) in ray_idx.iter().zip(rl) {
            final_labels[i] = l;
        }
    }
    st.ray_s = t0.elapsed().as_secs_f64();

    // 4. Back-projection to every raw point and SOGM points, per frame in parallel.
    let t0 = Instant::now();
    let index = LabelIndex::new(&points, final_labels.clone(), cfg.ray_voxel_m, cfg.max_backproject_dist_m, map.limits)
        .and_then(|i| i.with_feet(&points, cfg.ground_band_m, cfg.ground_foot_radius_m))
        .map_err(morpho("label index"))?;
    let statics_xy: Vec<[f32; 2]> = points
        .iter()
        .zip(&final_labels)
        .filter(|(_, l)| matches!(l, Label::Permanent | Label::Movable))
        .map(|(p, _)| [p[0], p[1]])
        .collect();
    let statics = StaticIndex::new(&statics_xy, cfg.sogm_dl_m).map_err(morpho("static 2D index"))?;
    let done = AtomicUsize::new(0);
    let per_frame: Vec<Result<([u64; 5], usize), AnnotateError>> = (0..n)
        .into_par_iter()
        .with_max_len(1)
        .map_init(PlyReader::new, |reader, i| {
            let entry = &inputs.frames[i];
            let cloud = inputs.read_frame(reader, i)?;
            let world = aligned.poses[i].to_world(&cloud);
            let lab = index.label(&world);
            let fname = |p: PathBuf| p.file_name().map(|f| f.to_os_string()).unwrap_or_default();
            foresee_io::labels::write_labels(
                &dirs.frames.0.join(fname(inputs.session.annotated_frame_path(entry.stamp))),
                &lab,
            )?;
            let times = cloud.time_s.as_deref().unwrap_or(&[]);
            let sogm = frame_sogm_points(&world, times, &lab, &statics, cfg).map_err(morpho("SOGM points"))?;
            write_sogm(&dirs.collisions.0.join(fname(inputs.session.collisions_path(entry.stamp))), &sogm)?;
            let mut hist = [0u64; 5];
            for l in &lab {
                hist[l.as_u8() as usize] += 1;
            }
            ev(Stage::Backproject, done.fetch_add(1, Ordering::Relaxed) + 1, n);
            Ok((hist, sogm.len()))
        })
        .collect();
    let mut label_points = [0u64; 5];
    let mut sogm_points = 0;
    for r in per_frame {
        let (h, s) = r?;
        for k in 0..5 {
            label_points[k] += h[k];
        }
        sogm_points += s;
    }
    st.backproject_s = t0.elapsed().as_secs_f64();

    // 5. Per-session files, then the rename.
    let t0 = Instant::now();
    let ann = &dirs.annotation.0;
    let inv = inputs.base_from_sensor.inverse();
    let traj = Trajectory::new(
        inputs.frames.iter().map(|f| f.stamp).collect(),
        aligned.poses.iter().map(|p| p.world_from_sensor * inv).collect(),
    )
    .map_err(|e| AnnotateError::Poses {
        session: name.clone(),
        path: ann.join("correct_traj.ply"),
        reason: e.to_string(),
    })?;
    foresee_io::poses::write_poses(&ann.join("correct_traj.ply"), &traj)?;
    foresee_io::tum::write_tum(&ann.join("correct_traj.tum"), &traj)?;
    let mut buf = PointCloud::with_capacity(points.len());
    for p in &points {
        buf.x.push(p[0]);
        buf.y.push(p[1]);
        buf.z.push(p[2]);
    }
    buf.normal = Some(std::array::from_fn(|k| normals.iter().map(|v| v[k]).collect()));
    buf.score = Some(scores);
    buf.label = Some(final_labels);
    foresee_io::ply::write_cloud(&ann.join("buffer.ply"), &buf, PlyFormat::BinaryLittleEndian)?;
    foresee_io::config::save_toml(&ann.join("annotate_config.toml"), cfg)?;
    st.write_s = t0.elapsed().as_secs_f64();
    let report = SessionReport {
        session: name.clone(),
        outcome: SessionOutcome::Annotated,
        frames: n,
        fitness: aligned.fitness,
        icp_failed: aligned.icp_failed,
        buffer_points: points.len(),
        new_points: new_idx.len(),
        ray_points: ray_idx.len(),
        label_points,
        sogm_points,
        stage_s: st,
    };
    let text = serde_json::to_string_pretty(&report)
        .map_err(|e| AnnotateError::Io { path: ann.join(SUMMARY), cause: std::io::Error::other(e) })?;
    let summary = ann.join(SUMMARY);
    foresee_io::atomic::write_bytes_atomic(&summary, text.as_bytes()).map_err(io_err(&summary))?;
    dirs.commit()?;
    Ok(report)
}

/// Writes SOGM points (x, y, t float32; classif int32), atomically.
pub fn write_sogm(path: &Path, points: &[crate::sogm::SogmPoint]) -> Result<(), AnnotateError> {
    let x: Vec<f32> = points.iter().map(|p| p.x).collect();
    let y: Vec<f32> = points.iter().map(|p| p.y).collect();
    let t: Vec<f32> = points.iter().map(|p| p.t).collect();
    let c: Vec<i32> = points.iter().map(|p| i32::from(p.label.as_u8())).collect();
    let table = TableRef::new("vertex", x.len())
        .column("x", &x[..])
        .column("y", &y[..])
        .column("t", &t[..])
        .column("classif", &c[..]);
    foresee_io::ply::write_ply(path, PlyFormat::BinaryLittleEndian, &[], &[table])?;
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn dirs(root: &Path) -> OutDirs {
        let pair = |p: PathBuf| (partial(&p), p);
        OutDirs {
            frames: pair(root.join("annotated_frames/s")),
            collisions: pair(root.join("collisions/s")),
            annotation: pair(root.join("annotation/s")),
            journal: root.join("annotation/s.commit"),
        }
    }

    fn fill(d: &OutDirs, fin: bool, text: &str) {
        for (tmp, f) in d.all() {
            let p = if fin { f } else { tmp };
            std::fs::create_dir_all(p).unwrap();
            std::fs::write(p.join("x"), text).unwrap();
        }
    }

    fn contents(d: &OutDirs) -> Vec<String> {
        d.all().iter().map(|(_, f)| std::fs::read_to_string(f.join("x")).unwrap()).collect()
    }

    #[test]
    fn a_commit_killed_between_renames_is_finished_by_the_next_run() {
        for renames in 0..3 {
            let root = tempfile::tempdir().unwrap();
            let d = dirs(root.path());
            fill(&d, true, "old");
            fill(&d, false, "new");
            d.commit_until(renames).unwrap();
            // the mixed state is visible as pending, never as a finished annotation
            assert!(d.journal.exists(), "after {renames} renames");
            assert!(d.recover().unwrap());
            assert_eq!(contents(&d), ["new"; 3], "after {renames} renames");
            assert!(!d.journal.exists());
            assert!(d.all().iter().all(|(tmp, _)| !tmp.exists()));
            assert!(!d.recover().unwrap(), "nothing to recover twice");
        }
    }

    #[test]
    fn a_whole_commit_leaves_no_journal() {
        let root = tempfile::tempdir().unwrap();
        let d = dirs(root.path());
        fill(&d, true, "old");
        fill(&d, false, "new");
        d.commit().unwrap();
        assert_eq!(contents(&d), ["new"; 3]);
        assert!(!d.journal.exists());
    }
}
