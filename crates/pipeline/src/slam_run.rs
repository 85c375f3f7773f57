//! PointMap on a stored session: SLAM from an empty map, localization on a prior map, or a
//! map from the session's poses, with the trajectory, the map and the accuracy against the
//! truth written to a folder.
//!
//! Frames convention (UTIn3D / our recorder): each frame is in the sensor frame at each point's
//! firing time, stamped at the start of the turn; `loc_pose.ply` / `gt_pose.ply` hold
//! `map_from_base_link`. PointMap works with `world_from_sensor`; we convert with the lidar
//! mount `base_from_sensor` (from `sim/session.toml` `[lidar] mount_height_m`, else the run's
//! default).

use std::path::{Path, PathBuf};
use std::time::Instant;

use foresee_core::{Iso3, PointCloud, Stamp, Trajectory};
use foresee_io::ply::{PlyFormat, PlyReader};
use foresee_io::{Dataset, FrameEntry, Session};
use foresee_slam::eval::{self, Ate, Rpe};
use foresee_slam::{FrameResult, IcpStatus, Map, MapBuilder, PointMap, PointMapConfig, StageTimings};
use nalgebra::{Translation3, UnitQuaternion};
use rand::SeedableRng;
use serde_json::{Value, json};

use crate::error::{PipelineError, Result, Within};
use crate::observe::{Observer, Task};
use crate::refuse;

/// What a run does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlamMode {
    /// Localize + map update + loop closure, from an empty map.
    Slam,
    /// Localize on a prior map (not modified; the map written is built from the aligned frames).
    Localize,
    /// No registration: the map from the session's poses (gt_pose.ply, else loc_pose.ply).
    Map,
}

impl SlamMode {
    /// The mode's name (`slam`, `localize`, `map`).
    pub fn name(self) -> &'static str {
        match self {
            SlamMode::Slam => "slam",
            SlamMode::Localize => "localize",
            SlamMode::Map => "map",
        }
    }
}

/// A run of PointMap on one session.
#[derive(Debug, Clone)]
pub struct SlamRun {
    /// Dataset root.
    pub root: PathBuf,
    /// Session name.
    pub session: String,
    /// The mode (default: localize with a map, slam without).
    pub mode: Option<SlamMode>,
    /// The prior map of localization (PLY with normals).
    pub map: Option<PathBuf>,
    /// Output folder (default `<root>/slam_offline/<session>/`).
    pub out: Option<PathBuf>,
    /// Initial base_link pose in the map frame for localization (default: the first
    /// loc_pose, else the first gt pose).
    pub init: Option<Iso3>,
    /// Lidar height above base_link, m, when the session has no `sim/session.toml`.
    pub mount_height_m: f64,
    /// Localization: do not build the map of the aligned frames.
    pub no_map: bool,
    /// PointMap's parameters (default: `localize` in localize mode, `paper` otherwise).
    pub config: Option<PointMapConfig>,
    /// Do not use loc_pose.ply as odometry for the initial guess.
    pub no_odometry: bool,
    /// Disable loop closure in slam mode.
    pub no_loop_closure: bool,
    /// Process only the first N frames.
    pub max_frames: Option<usize>,
    /// Seed of the ICP sampling.
    pub seed: u64,
}

impl SlamRun {
    /// A slam run of `session` with every default (the Jackal's mount height, 0.5767 m).
    pub fn new(root: &Path, session: &str) -> SlamRun {
        SlamRun {
            root: root.to_path_buf(),
            session: session.to_string(),
            mode: None,
            map: None,
            out: None,
            init: None,
            mount_height_m: 0.5767,
            no_map: false,
            config: None,
            no_odometry: false,
            no_loop_closure: false,
            max_frames: None,
            seed: 0,
        }
    }
}

/// A frame with a problem worth reporting.
#[derive(Debug, Clone)]
pub struct Flagged {
    /// The frame.
    pub stamp: Stamp,
    /// What was wrong.
    pub reasons: Vec<&'static str>,
}

/// What a run did and measured.
#[derive(Debug, Clone)]
pub struct SlamOutcome {
    /// The session.
    pub session: String,
    /// The mode it ran in.
    pub mode: SlamMode,
    /// Frames processed.
    pub frames: usize,
    /// Frames with a problem.
    pub flagged: Vec<Flagged>,
    /// Seconds in PointMap (no I/O).
    pub process_s: f64,
    /// Wall seconds of the frame loop.
    pub wall_s: f64,
    /// Loop closures.
    pub loops: usize,
    /// Mean ICP iterations, drawn points and inliers of the last iteration, over the frames that ran ICP.
    pub icp_means: [f64; 3],
    /// Points of the map written, if any.
    pub map_points: Option<usize>,
    /// The lidar's height above base_link, m, and where it was read.
    pub mount: (f64, String),
    /// Per-stage times summed over the frames.
    pub stages: StageTimings,
    /// The output folder and files.
    pub out_dir: PathBuf,
    /// The trajectory (PLY and TUM) and the map, if one was written.
    pub outputs: (PathBuf, PathBuf, Option<PathBuf>),
    /// ATE, aligned ATE and RPE per metre against the session's truth, when it has one.
    pub metrics: Option<(Ate, Ate, Rpe)>,
}

/// The inputs of a session run.
struct SessionInputs {
    session: Session,
    frames: Vec<FrameEntry>,
    base_from_sensor: Iso3,
    mount_source: String,
    odometry: Option<Trajectory>,
    truth: Option<Trajectory>,
}

fn load_session(r: &SlamRun) -> Result<SessionInputs> {
    let dataset = Dataset::open(&r.root)?;
    let session = dataset.session(&r.session)?;
    let mut frames = session.frames()?;
    if frames.is_empty() {
        refuse!("no frames in {}", session.frames_dir().display());
    }
    if let Some(n) = r.max_frames {
        frames.truncate(n.max(1));
    }
    let (mount, mount_source) = match foresee_annotate::inputs::lidar_mount_height(&session)? {
        Some(h) => (h, session.sim_dir().join("session.toml").display().to_string()),
        None => (r.mount_height_m, "--mount-height".into()),
    };
    let base_from_sensor = Iso3::from_parts(Translation3::new(0.0, 0.0, mount), UnitQuaternion::identity());
    let first = frames[0].stamp;
    let read = |p: PathBuf| -> Result<Option<Trajectory>> {
        if !p.exists() {
            return Ok(None);
        }
        Ok(Some(foresee_io::poses::read_poses(&p, Some(first))?))
    };
    let odometry = read(session.loc_pose_path())?;
    let truth = read(session.gt_pose_path())?;
    Ok(SessionInputs { session, frames, base_from_sensor, mount_source, odometry, truth })
}

fn read_frame(reader: &mut PlyReader, entry: &FrameEntry) -> Result<PointCloud> {
    let cloud = reader.read_cloud(&entry.path).within_with(|| format!("reading frame {}", entry.path.display()))?;
    if cloud.is_empty() {
        refuse!("frame {} has no points", entry.path.display());
    }
    Ok(cloud)
}

/// A prior map: PLY with normals, indexed for far queries.
pub fn load_map(path: &Path, cfg: &PointMapConfig) -> Result<Map> {
    let cloud = foresee_io::ply::read_cloud(path).within_with(|| format!("reading map {}", path.display()))?;
    if cloud.normal.is_none() {
        refuse!(
            "map {} has no normals (needs nx, ny, nz; e.g. a map_update_*.ply written by foresee slam)",
            path.display()
        );
    }
    // a prior map is static: the fine grid with a k-d tree fallback answers far queries fastest
    let mut map_cfg = cfg.map.clone();
    if map_cfg.nn_index == foresee_slam::NnIndexKind::VoxelGrid {
        map_cfg.nn_index = foresee_slam::NnIndexKind::GridKdTree;
    }
    let map = Map::from_cloud(&cloud, &map_cfg);
    if map.is_empty() {
        refuse!("map {} has no finite point", path.display());
    }
    Ok(map)
}

/// Per-frame bookkeeping shared by the modes.
#[derive(Default)]
struct Tally {
    stages: StageTimings,
    process_s: f64,
    flagged: Vec<Flagged>,
    warned_no_time: bool,
    loops: usize,
    icp_iterations: usize,
    icp_frames: usize,
    icp_drawn: usize,
    icp_inliers: usize,
}

impl Tally {
    fn add(&mut self, r: &FrameResult, dt_s: f64, path: &Path, obs: &dyn Observer) {
        self.stages.accumulate(&r.timings);
        self.process_s += dt_s;
        if r.icp.iterations > 0 {
            self.icp_iterations += r.icp.iterations;
            self.icp_frames += 1;
            self.icp_drawn += r.icp.drawn;
            self.icp_inliers += r.icp.inliers;
        }
        let mut reasons = Vec::new();
        if r.flags.no_per_point_time {
            reasons.push("no per-point time (no de-skew)");
            if !self.warned_no_time {
                self.warned_no_time = true;
                obs.warn(&format!("{} has no 'time' field: frames are processed without de-skew", path.display()));
            }
        }
        match r.icp.status {
            IcpStatus::Failed(why) => {
                reasons.push("ICP failed");
                obs.warn(&format!("frame {}: ICP failed ({why:?}); pose kept", path.display()));
            }
            IcpStatus::NotConverged => reasons.push("ICP not converged"),
            _ => {}
        }
        if r.flags.loop_closed {
            self.loops += 1;
        }
        if !reasons.is_empty() {
            self.flagged.push(Flagged { stamp: r.stamp, reasons });
        }
    }
}

/// The configuration of `run` in `mode`: its own, else the mode's preset; loop closure only in slam mode.
fn resolve_config(run: &SlamRun, mode: SlamMode) -> Result<PointMapConfig> {
    let mut cfg = run.config.clone().unwrap_or_else(|| {
        if mode == SlamMode::Localize { PointMapConfig::localize() } else { PointMapConfig::paper() }
    });
    if run.no_loop_closure || mode != SlamMode::Slam {
        cfg.loop_closure.enabled = false;
    }
    cfg.validate()?;
    Ok(cfg)
}

/// Runs PointMap on the session and writes `traj_slam.ply`, `traj_slam.tum`,
/// `map_update_0001.ply` (when a map is built) and `slam_config.toml`.
pub fn run_slam(run: &SlamRun, obs: &dyn Observer) -> Result<SlamOutcome> {
    let mode = run.mode.unwrap_or(if run.map.is_some() { SlamMode::Localize } else { SlamMode::Slam });
    if mode == SlamMode::Localize && run.map.is_none() {
        refuse!("--mode localize needs --map <map.ply>");
    }
    let cfg = resolve_config(run, mode)?;
    let inputs = load_session(run)?;
    let out_dir = run.out.clone().unwrap_or_else(|| {
        Dataset::open(&run.root)
            .map_or_else(|_| run.root.join("slam_offline").join(&run.session), |d| d.map_dir(&run.session))
    });
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(run.seed);
    let odometry = if run.no_odometry { None } else { inputs.odometry.as_ref() };
    let sensor_from_base = inputs.base_from_sensor.inverse();
    let to_sensor = |t: &Trajectory| -> Result<Trajectory> {
        Ok(Trajectory::new(t.stamps().to_vec(), t.poses().iter().map(|p| p * inputs.base_from_sensor).collect())?)
    };
    let odom_sensor = odometry.map(to_sensor).transpose()?;
    let first_stamp = inputs.frames[0].stamp;
    let mut task = Task::new(obs, mode.name(), inputs.frames.len() as u64, "frames");
    let mut tally = Tally::default();
    let mut reader = PlyReader::new();
    let t_all = Instant::now();

    let (traj_sensor, map): (Trajectory, Option<Map>) = match mode {
        SlamMode::Slam | SlamMode::Localize => {
            let mut pm = if mode == SlamMode::Slam {
                // start in the odometry frame, so the trajectory is comparable without alignment
                let init = odom_sensor.as_ref().and_then(|o| o.at(first_stamp)).unwrap_or(inputs.base_from_sensor);
                let mut pm = PointMap::new_slam_at(cfg.clone(), init)?;
                // de-skew the first frame with the odometry over the next frame period
                let next = inputs.frames.get(1).map_or(first_stamp.offset(0.1), |f| f.stamp);
                if let Some((o0, o1)) = odom_sensor.as_ref().and_then(|o| Some((o.at(first_stamp)?, o.at(next)?))) {
                    pm.set_first_frame_motion(o0.inverse() * o1, next.seconds_since(first_stamp));
                }
                pm
            } else {
                let map_path = run.map.as_deref().unwrap_or(Path::new(""));
                let prior = load_map(map_path, &cfg)?;
                let init_base = match run.init {
                    Some(p) => p,
                    None => inputs
                        .odometry
                        .as_ref()
                        .and_then(|o| o.at(first_stamp))
                        .or_else(|| inputs.truth.as_ref().and_then(|t| t.at(first_stamp)))
                        .ok_or_else(|| PipelineError::refused(
                            "no initial pose: the session has no loc_pose.ply / gt_pose.ply covering the first frame; give --init x,y,yaw",
                        ))?,
                };
                PointMap::new_localization(cfg.clone(), prior, init_base * inputs.base_from_sensor, !run.no_map)?
            };
            let mut stamps = Vec::with_capacity(inputs.frames.len());
            let mut poses = Vec::with_capacity(inputs.frames.len());
            for entry in &inputs.frames {
                let cloud = read_frame(&mut reader, entry)?;
                let odom = odom_sensor.as_ref().and_then(|o| o.at(entry.stamp));
                let t0 = Instant::now();
                let r = if mode == SlamMode::Slam {
                    pm.slam(&cloud, entry.stamp, odom, &mut rng)
                } else {
                    pm.localize(&cloud, entry.stamp, odom, &mut rng)
                }
                .within_with(|| format!("frame {}", entry.path.display()))?;
                tally.add(&r, t0.elapsed().as_secs_f64(), &entry.path, obs);
                if !foresee_core::pose::pose_is_finite(&r.world_from_sensor) {
                    refuse!("frame {}: non-finite pose (bug)", entry.path.display());
                }
                stamps.push(entry.stamp);
                poses.push(r.world_from_sensor);
                task.inc();
            }
            let traj = if mode == SlamMode::Slam { pm.slam_trajectory()? } else { Trajectory::new(stamps, poses)? };
            let map = match pm.into_maps() {
                (m, _) if mode == SlamMode::Slam => Some(m),
                (_, secondary) => secondary,
            };
            (traj, map)
        }
        SlamMode::Map => {
            let source = inputs.truth.as_ref().or(inputs.odometry.as_ref()).ok_or_else(|| {
                PipelineError::refused(format!(
                    "--mode map needs {} or {}",
                    inputs.session.gt_pose_path().display(),
                    inputs.session.loc_pose_path().display()
                ))
            })?;
            let traj = to_sensor(source)?;
            let mut builder = MapBuilder::new(&cfg)?;
            let (mut stamps, mut poses) = (Vec::new(), Vec::new());
            for entry in &inputs.frames {
                let cloud = read_frame(&mut reader, entry)?;
                if cloud.time_s.is_none() && !tally.warned_no_time {
                    tally.warned_no_time = true;
                    obs.warn(&format!("{} has no 'time' field: no de-skew", entry.path.display()));
                }
                let t0 = Instant::now();
                builder
                    .add_frame(&cloud, entry.stamp, &traj, &mut rng)
                    .within_with(|| format!("frame {}", entry.path.display()))?;
                tally.process_s += t0.elapsed().as_secs_f64();
                if let Some(p) = traj.at(entry.stamp) {
                    stamps.push(entry.stamp);
                    poses.push(p);
                } else {
                    tally.flagged.push(Flagged { stamp: entry.stamp, reasons: vec!["outside the pose file's span"] });
                }
                task.inc();
            }
            (Trajectory::new(stamps, poses)?, Some(builder.into_map()))
        }
    };
    drop(task);
    let wall_s = t_all.elapsed().as_secs_f64();
    let traj_base = Trajectory::new(
        traj_sensor.stamps().to_vec(),
        traj_sensor.poses().iter().map(|p| p * sensor_from_base).collect(),
    )?;

    std::fs::create_dir_all(&out_dir).within_with(|| format!("creating {}", out_dir.display()))?;
    let traj_ply = out_dir.join("traj_slam.ply");
    let traj_tum = out_dir.join("traj_slam.tum");
    let map_ply = out_dir.join("map_update_0001.ply");
    foresee_io::poses::write_poses(&traj_ply, &traj_base)?;
    foresee_io::tum::write_tum(&traj_tum, &traj_base)?;
    if let Some(map) = &map {
        foresee_io::ply::write_cloud(&map_ply, &map.to_cloud(), PlyFormat::BinaryLittleEndian)?;
    }
    foresee_io::config::save_toml(&out_dir.join("slam_config.toml"), &cfg)?;

    let metrics = inputs.truth.as_ref().map(|gt| {
        let pairs = eval::associate(&traj_base, gt);
        (eval::ate(&pairs), eval::ate_aligned(&pairs), eval::rpe_per_metre(&pairs, 5.0))
    });
    let per_icp = |x: usize| x as f64 / tally.icp_frames.max(1) as f64;
    Ok(SlamOutcome {
        session: run.session.clone(),
        mode,
        frames: inputs.frames.len(),
        icp_means: [per_icp(tally.icp_iterations), per_icp(tally.icp_drawn), per_icp(tally.icp_inliers)],
        flagged: tally.flagged,
        process_s: tally.process_s,
        wall_s,
        loops: tally.loops,
        map_points: map.as_ref().map(Map::len),
        mount: (inputs.base_from_sensor.translation.z, inputs.mount_source),
        stages: tally.stages,
        out_dir,
        outputs: (traj_ply, traj_tum, map.as_ref().map(|_| map_ply)),
        metrics,
    })
}

fn ate_json(a: &Ate) -> Value {
    json!({"rmse_m": a.rmse_m, "mean_m": a.mean_m, "max_m": a.max_m, "rot_rmse_deg": a.rot_rmse_deg,
           "rot_max_deg": a.rot_max_deg, "pairs": a.pairs})
}

fn rpe_json(r: &Rpe) -> Value {
    json!({"segment_m": r.segment_m, "segments": r.segments, "trans_per_m": r.trans_per_m, "rot_deg_per_m": r.rot_deg_per_m})
}

impl SlamOutcome {
    /// Frames per second in PointMap, and with the I/O.
    pub fn fps(&self) -> (f64, f64) {
        let n = self.frames as f64;
        (n / self.process_s.max(1e-9), n / self.wall_s.max(1e-9))
    }

    /// The run as JSON (the `--json` output of `foresee slam`).
    pub fn json(&self) -> Value {
        let n = self.frames as f64;
        let per = |s: f64| s / n * 1e3;
        let st = &self.stages;
        let (fps, fps_wall) = self.fps();
        json!({
            "session": self.session,
            "mode": self.mode.name(),
            "frames": self.frames,
            "flagged": self.flagged.iter().map(|f| json!({"stamp": f.stamp.as_secs_f64(), "reasons": f.reasons})).collect::<Vec<_>>(),
            "fps": fps,
            "fps_wall": fps_wall,
            "wall_s": self.wall_s,
            "loops_closed": self.loops,
            "icp_iterations_mean": self.icp_means[0],
            "icp_drawn_last_iteration_mean": self.icp_means[1],
            "icp_inliers_last_iteration_mean": self.icp_means[2],
            "map_points": self.map_points,
            "mount_height_m": self.mount.0,
            "stage_ms_per_frame": {
                "setup": per(st.setup_s), "subsample": per(st.subsample_s), "normals": per(st.normals_s),
                "weights": per(st.weights_s), "icp": per(st.icp_s), "map_update": per(st.map_update_s),
                "loop_closure": per(st.loop_closure_s),
            },
            "outputs": {"trajectory_ply": self.outputs.0, "trajectory_tum": self.outputs.1, "map": self.outputs.2},
            "ate": self.metrics.as_ref().map(|m| ate_json(&m.0)),
            "ate_aligned": self.metrics.as_ref().map(|m| ate_json(&m.1)),
            "rpe": self.metrics.as_ref().map(|m| rpe_json(&m.2)),
        })
    }

    /// The one-line summary: frames, flags, speed, loops, map size and ATE.
    pub fn summary_line(&self) -> String {
        let (fps, fps_wall) = self.fps();
        let mut line = format!(
            "{}: {} frames, {} flagged, {fps:.1} frames/s ({fps_wall:.1} with I/O), {} loops closed{}",
            self.mode.name(),
            self.frames,
            self.flagged.len(),
            self.loops,
            self.map_points.map_or(String::new(), |m| format!(", map {m} points"))
        );
        if let Some((ate, ali, _)) = &self.metrics {
            line += &format!(
                ", ATE {:.2} cm / {:.3}° (aligned {:.2} cm / {:.3}°)",
                ate.rmse_m * 100.0,
                ate.rot_rmse_deg,
                ali.rmse_m * 100.0,
                ali.rot_rmse_deg
            );
        }
        line
    }
}
