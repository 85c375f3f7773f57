//! `foresee slam …` and `foresee register …`: PointMap on sessions and cloud pairs.
//!
//! Frames convention (UTIn3D / our recorder): each frame is in the sensor frame at each point's
//! firing time, stamped at the start of the turn; `loc_pose.ply` / `gt_pose.ply` hold
//! `map_from_base_link`. PointMap works with `world_from_sensor`; we convert with the lidar
//! mount `base_from_sensor` (from `sim/session.toml` `[lidar] mount_height_m`, else
//! `--mount-height`).

use crate::progress;
use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use foresee_core::{Iso3, PointCloud, Stamp, Trajectory};
use foresee_io::ply::{PlyFormat, PlyReader};
use foresee_io::{Dataset, FrameEntry, Session};
use foresee_slam::eval::{self, Ate, Rpe};
use foresee_slam::{
    FrameResult, IcpStatus, Map, MapBuilder, NormalMethod, PointMap, PointMapConfig, StageTimings, register_pair,
};
use nalgebra::{Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `slam` does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Localize + map update + loop closure, from an empty map.
    Slam,
    /// Localize on the prior map given with --map (the prior map is not modified; the map
    /// written is built from the aligned frames).
    Localize,
    /// No registration: build the map from the session's poses (gt_pose.ply, else loc_pose.ply).
    Map,
}

/// Named PointMap parameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    /// Table I: 3 cm map, 12 cm frame grid, 600 samples, 100 iterations, averaging of the last 5
    /// steps (the offline runs); the default of slam and map modes.
    Paper,
    /// Table I as the online localization node (no final averaging) with the approximate far
    /// neighbour search; the default of localize mode.
    Localize,
    /// The online ROS node: 6 cm map, 500 samples, 50 iterations.
    Online,
    /// The offline annotation run: 9 cm frame grid.
    Offline,
    /// Table I with a 0.3 m pairing distance instead of 2 m (faster; ours).
    Fast,
}

impl PresetArg {
    fn config(self) -> PointMapConfig {
        match self {
            PresetArg::Paper => PointMapConfig::paper(),
            PresetArg::Localize => PointMapConfig::localize(),
            PresetArg::Online => PointMapConfig::online(),
            PresetArg::Offline => PointMapConfig::offline_annotation(),
            PresetArg::Fast => PointMapConfig::fast(),
        }
    }
}

/// Arguments of `slam`.
#[derive(Debug, Args)]
pub struct SlamArgs {
    /// Dataset root.
    pub root: PathBuf,
    /// Session name.
    pub session: String,
    /// Prior map (PLY with x, y, z, nx, ny, nz and optionally scores) for localization.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Mode (default: localize with --map, slam without).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Output folder (default `<root>/slam_offline/<session>/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Initial base_link pose in the map frame for localization, `x,y,yaw` (m, m, rad).
    /// Default: the first loc_pose, else the first gt pose.
    #[arg(long, allow_hyphen_values = true)]
    pub init: Option<String>,
    /// Lidar height above base_link, m, when the session has no `sim/session.toml`
    /// (default: the Jackal's base_link → velodyne).
    #[arg(long, default_value_t = 0.5767)]
    pub mount_height: f64,
    /// Localize mode: do not build and write the map of the aligned frames (the secondary map;
    /// saves its update time per frame).
    #[arg(long)]
    pub no_map: bool,
    /// Parameter preset (default: `localize` in localize mode, `paper` otherwise).
    #[arg(long, value_enum)]
    pub preset: Option<PresetArg>,
    /// A TOML file with PointMap parameters (sections `preprocess`, `map`, `icp`,
    /// `loop_closure`), applied over the defaults; overrides --preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Do not use loc_pose.ply as odometry for the initial guess (constant velocity instead).
    #[arg(long)]
    pub no_odometry: bool,
    /// Disable loop closure in slam mode.
    #[arg(long)]
    pub no_loop_closure: bool,
    /// Process only the first N frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    #[command(flatten)]
    pub run: super::RunFlags,
}

/// Arguments of `register`.
#[derive(Debug, Args)]
#[command(long_about = "Registers SOURCE on TARGET with PointMap's point-to-plane ICP and prints the 4x4 transform \
                  target_from_source (it maps source points into the target's frame), its fitness and RMSE.\n\n\
                  Fitness = the fraction of the source's preprocessed points (12 cm grid subsample with a valid \
                  normal) whose nearest target point lies within --inlier-dist after the transform (1 = all \
                  source points overlap the target). RMSE = the RMS distance of those inlier points to their \
                  nearest target point, m.\n\n\
                  Normals: a target with nx, ny, nz (e.g. a map) keeps them; otherwise they are estimated on \
                  lidar rings (polar neighbourhoods) when the cloud has a ring or time field, else by k nearest \
                  neighbours. ICP starts from --init (default identity) and needs a start within about a metre \
                  and a few tens of degrees.")]
pub struct RegisterArgs {
    /// The cloud to move.
    pub source: PathBuf,
    /// The cloud to align it to.
    pub target: PathBuf,
    /// Initial target_from_source: 16 numbers row-major (spaces or commas), or a file holding them.
    #[arg(long, allow_hyphen_values = true)]
    pub init: Option<String>,
    /// Inlier distance for the fitness, m.
    #[arg(long, default_value_t = 0.1)]
    pub inlier_dist: f64,
    /// Force k-NN normals (for clouds with ring/time fields that are no longer in their sensor frame).
    #[arg(long)]
    pub knn: bool,
    /// Seed of the ICP sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print JSON: {"transform": [[4 rows of 4]], "fitness": …, "rmse": …, …}.
    #[arg(long)]
    pub json: bool,
}

/// A frame with a problem worth reporting.
struct Flagged {
    stamp: Stamp,
    reasons: Vec<&'static str>,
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

fn load_session(a: &SlamArgs) -> Result<SessionInputs> {
    let dataset = Dataset::open(&a.root)?;
    let session = dataset.session(&a.session)?;
    let mut frames = session.frames()?;
    if frames.is_empty() {
        bail!("no frames in {}", session.frames_dir().display());
    }
    if let Some(n) = a.max_frames {
        frames.truncate(n.max(1));
    }
    let (mount, mount_source) = mount_height(&session, a.mount_height)?;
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

/// `[lidar] mount_height_m` of `sim/session.toml` (the rule shared with annotation), else the default.
fn mount_height(session: &Session, default_m: f64) -> Result<(f64, String)> {
    Ok(match foresee_annotate::inputs::lidar_mount_height(session)? {
        Some(h) => (h, session.sim_dir().join("session.toml").display().to_string()),
        None => (default_m, "--mount-height".into()),
    })
}

fn resolve_config(a: &SlamArgs, mode: ModeArg) -> Result<PointMapConfig> {
    let mut cfg = match &a.config {
        Some(p) => foresee_io::config::load_toml::<PointMapConfig>(p)?,
        None => {
            a.preset.unwrap_or(if mode == ModeArg::Localize { PresetArg::Localize } else { PresetArg::Paper }).config()
        }
    };
    if a.no_loop_closure || mode != ModeArg::Slam {
        cfg.loop_closure.enabled = false;
    }
    cfg.validate()?;
    Ok(cfg)
}

fn parse_xy_yaw(s: &str) -> Result<Iso3> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--init '{s}': expected x,y,yaw"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        bail!("--init '{s}': expected three finite numbers x,y,yaw");
    }
    Ok(Iso3::new(Vector3::new(v[0], v[1], 0.0), Vector3::new(0.0, 0.0, v[2])))
}

fn read_frame(reader: &mut PlyReader, entry: &FrameEntry) -> Result<PointCloud> {
    let cloud = reader.read_cloud(&entry.path).with_context(|| format!("reading frame {}", entry.path.display()))?;
    if cloud.is_empty() {
        bail!("frame {} has no points", entry.path.display());
    }
    Ok(cloud)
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
    fn add(&mut self, r: &FrameResult, dt_s: f64, path: &Path, bar: &indicatif::ProgressBar) {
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
                bar.suspend(|| {
                    eprintln!("warning: {} has no 'time' field: frames are processed without de-skew", path.display())
                });
            }
        }
        match r.icp.status {
            IcpStatus::Failed(why) => {
                reasons.push("ICP failed");
                bar.suspend(|| eprintln!("warning: frame {}: ICP failed ({why:?}); pose kept", path.display()));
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

/// Runs `slam`.
pub fn slam(a: SlamArgs) -> Result<()> {
    let mode = a.mode.unwrap_or(if a.map.is_some() { ModeArg::Localize } else { ModeArg::Slam });
    if mode == ModeArg::Localize && a.map.is_none() {
        bail!("--mode localize needs --map <map.ply>");
    }
    let cfg = resolve_config(&a, mode)?;
    let inputs = load_session(&a)?;
    let out_dir = a.out.clone().unwrap_or_else(|| {
        Dataset::open(&a.root).map_or_else(|_| a.root.join("slam_offline").join(&a.session), |d| d.map_dir(&a.session))
    });
    let quiet = a.run.hide_bars();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a.run.seed);
    let odometry = if a.no_odometry { None } else { inputs.odometry.as_ref() };
    let sensor_from_base = inputs.base_from_sensor.inverse();
    let to_sensor = |t: &Trajectory| -> Result<Trajectory> {
        Ok(Trajectory::new(t.stamps().to_vec(), t.poses().iter().map(|p| p * inputs.base_from_sensor).collect())?)
    };
    let odom_sensor = odometry.map(to_sensor).transpose()?;
    let first_stamp = inputs.frames[0].stamp;
    let bar = progress::bar(quiet, inputs.frames.len() as u64, &format!("{mode:?}").to_lowercase(), "frames");
    let mut tally = Tally::default();
    let mut reader = PlyReader::new();
    let t_all = Instant::now();

    let (traj_sensor, map): (Trajectory, Option<Map>) = match mode {
        ModeArg::Slam | ModeArg::Localize => {
            let mut pm = if mode == ModeArg::Slam {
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
                let map_path = a.map.as_deref().unwrap_or(Path::new(""));
                let prior = load_map(map_path, &cfg)?;
                let init_base = match &a.init {
                    Some(s) => parse_xy_yaw(s)?,
                    None => inputs
                        .odometry
                        .as_ref()
                        .and_then(|o| o.at(first_stamp))
                        .or_else(|| inputs.truth.as_ref().and_then(|t| t.at(first_stamp)))
                        .context("no initial pose: the session has no loc_pose.ply / gt_pose.ply covering the first frame; give --init x,y,yaw")?,
                };
                PointMap::new_localization(cfg.clone(), prior, init_base * inputs.base_from_sensor, !a.no_map)?
            };
            let mut stamps = Vec::with_capacity(inputs.frames.len());
            let mut poses = Vec::with_capacity(inputs.frames.len());
            for entry in &inputs.frames {
                let cloud = read_frame(&mut reader, entry)?;
                let odom = odom_sensor.as_ref().and_then(|o| o.at(entry.stamp));
                let t0 = Instant::now();
                let r = if mode == ModeArg::Slam {
                    pm.slam(&cloud, entry.stamp, odom, &mut rng)
                } else {
                    pm.localize(&cloud, entry.stamp, odom, &mut rng)
                }
                .with_context(|| format!("frame {}", entry.path.display()))?;
                tally.add(&r, t0.elapsed().as_secs_f64(), &entry.path, &bar);
                if !foresee_core::pose::pose_is_finite(&r.world_from_sensor) {
                    bail!("frame {}: non-finite pose (bug)", entry.path.display());
                }
                stamps.push(entry.stamp);
                poses.push(r.world_from_sensor);
                bar.inc(1);
            }
            let traj = if mode == ModeArg::Slam { pm.slam_trajectory()? } else { Trajectory::new(stamps, poses)? };
            let map = match pm.into_maps() {
                (m, _) if mode == ModeArg::Slam => Some(m),
                (_, secondary) => secondary,
            };
            (traj, map)
        }
        ModeArg::Map => {
            let source = inputs.truth.as_ref().or(inputs.odometry.as_ref()).with_context(|| {
                format!(
                    "--mode map needs {} or {}",
                    inputs.session.gt_pose_path().display(),
                    inputs.session.loc_pose_path().display()
                )
            })?;
            let traj = to_sensor(source)?;
            let mut builder = MapBuilder::new(&cfg)?;
            let (mut stamps, mut poses) = (Vec::new(), Vec::new());
            for entry in &inputs.frames {
                let cloud = read_frame(&mut reader, entry)?;
                if cloud.time_s.is_none() && !tally.warned_no_time {
                    tally.warned_no_time = true;
                    bar.suspend(|| eprintln!("warning: {} has no 'time' field: no de-skew", entry.path.display()));
                }
                let t0 = Instant::now();
                builder
                    .add_frame(&cloud, entry.stamp, &traj, &mut rng)
                    .with_context(|| format!("frame {}", entry.path.display()))?;
                tally.process_s += t0.elapsed().as_secs_f64();
                if let Some(p) = traj.at(entry.stamp) {
                    stamps.push(entry.stamp);
                    poses.push(p);
                } else {
                    tally.flagged.push(Flagged { stamp: entry.stamp, reasons: vec!["outside the pose file's span"] });
                }
                bar.inc(1);
            }
            (Trajectory::new(stamps, poses)?, Some(builder.into_map()))
        }
    };
    bar.finish_and_clear();
    let wall_s = t_all.elapsed().as_secs_f64();
    let traj_base = Trajectory::new(
        traj_sensor.stamps().to_vec(),
        traj_sensor.poses().iter().map(|p| p * sensor_from_base).collect(),
    )?;

    // outputs
    std::fs::create_dir_all(&out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let traj_ply = out_dir.join("traj_slam.ply");
    let traj_tum = out_dir.join("traj_slam.tum");
    let map_ply = out_dir.join("map_update_0001.ply");
    foresee_io::poses::write_poses(&traj_ply, &traj_base)?;
    foresee_io::tum::write_tum(&traj_tum, &traj_base)?;
    if let Some(map) = &map {
        foresee_io::ply::write_cloud(&map_ply, &map.to_cloud(), PlyFormat::BinaryLittleEndian)?;
    }
    foresee_io::config::save_toml(&out_dir.join("slam_config.toml"), &cfg)?;

    // accuracy against the ground truth
    let metrics = inputs.truth.as_ref().map(|gt| {
        let pairs = eval::associate(&traj_base, gt);
        (eval::ate(&pairs), eval::ate_aligned(&pairs), eval::rpe_per_metre(&pairs, 5.0))
    });
    let n = inputs.frames.len();
    let fps = n as f64 / tally.process_s.max(1e-9);
    let fps_wall = n as f64 / wall_s.max(1e-9);
    if a.run.json {
        let per = |s: f64| s / n as f64 * 1e3;
        let st = &tally.stages;
        let v = json!({
            "session": a.session,
            "mode": format!("{mode:?}").to_lowercase(),
            "frames": n,
            "flagged": tally.flagged.iter().map(|f| json!({"stamp": f.stamp.as_secs_f64(), "reasons": f.reasons})).collect::<Vec<_>>(),
            "fps": fps,
            "fps_wall": fps_wall,
            "wall_s": wall_s,
            "loops_closed": tally.loops,
            "icp_iterations_mean": tally.icp_iterations as f64 / tally.icp_frames.max(1) as f64,
            "icp_drawn_last_iteration_mean": tally.icp_drawn as f64 / tally.icp_frames.max(1) as f64,
            "icp_inliers_last_iteration_mean": tally.icp_inliers as f64 / tally.icp_frames.max(1) as f64,
            "map_points": map.as_ref().map(Map::len),
            "mount_height_m": inputs.base_from_sensor.translation.z,
            "stage_ms_per_frame": {
                "setup": per(st.setup_s), "subsample": per(st.subsample_s), "normals": per(st.normals_s),
                "weights": per(st.weights_s), "icp": per(st.icp_s), "map_update": per(st.map_update_s),
                "loop_closure": per(st.loop_closure_s),
            },
            "outputs": {"trajectory_ply": traj_ply, "trajectory_tum": traj_tum, "map": map.as_ref().map(|_| &map_ply)},
            "ate": metrics.as_ref().map(|m| ate_json(&m.0)),
            "ate_aligned": metrics.as_ref().map(|m| ate_json(&m.1)),
            "rpe": metrics.as_ref().map(|m| rpe_json(&m.2)),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for f in &tally.flagged {
            println!("flagged {:.6}: {}", f.stamp.as_secs_f64(), f.reasons.join(", "));
        }
        let mut line = format!(
            "{}: {n} frames, {} flagged, {fps:.1} frames/s ({fps_wall:.1} with I/O), {} loops closed{}",
            format!("{mode:?}").to_lowercase(),
            tally.flagged.len(),
            tally.loops,
            map.as_ref().map_or(String::new(), |m| format!(", map {} points", m.len()))
        );
        if let Some((ate, ali, _)) = &metrics {
            line += &format!(
                ", ATE {:.2} cm / {:.3}° (aligned {:.2} cm / {:.3}°)",
                ate.rmse_m * 100.0,
                ate.rot_rmse_deg,
                ali.rmse_m * 100.0,
                ali.rot_rmse_deg
            );
        }
        println!("{line}");
        if !quiet {
            println!("lidar mount from {}; outputs in {}", inputs.mount_source, out_dir.display());
        }
    }
    Ok(())
}

fn ate_json(a: &Ate) -> Value {
    json!({"rmse_m": a.rmse_m, "mean_m": a.mean_m, "max_m": a.max_m, "rot_rmse_deg": a.rot_rmse_deg,
           "rot_max_deg": a.rot_max_deg, "pairs": a.pairs})
}

fn rpe_json(r: &Rpe) -> Value {
    json!({"segment_m": r.segment_m, "segments": r.segments, "trans_per_m": r.trans_per_m, "rot_deg_per_m": r.rot_deg_per_m})
}

/// A prior map: PLY with normals.
fn load_map(path: &Path, cfg: &PointMapConfig) -> Result<Map> {
    let cloud = foresee_io::ply::read_cloud(path).with_context(|| format!("reading map {}", path.display()))?;
    if cloud.normal.is_none() {
        bail!(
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
        bail!("map {} has no finite point", path.display());
    }
    Ok(map)
}

/// Runs `register`.
pub fn register(a: RegisterArgs) -> Result<()> {
    let read = |p: &Path, what: &str| -> Result<PointCloud> {
        let c = foresee_io::ply::read_cloud(p).with_context(|| format!("reading {what} {}", p.display()))?;
        if c.is_empty() {
            bail!("{what} {} has no points", p.display());
        }
        Ok(c)
    };
    let source = read(&a.source, "source")?;
    let target = read(&a.target, "target")?;
    let init = match &a.init {
        Some(s) => parse_matrix(s)?,
        None => Iso3::identity(),
    };
    if !a.inlier_dist.is_finite() || a.inlier_dist <= 0.0 {
        bail!("--inlier-dist must be > 0");
    }
    let mut cfg = PointMapConfig::paper();
    if a.knn {
        cfg.preprocess.normals = NormalMethod::Knn;
    }
    // a pair of clouds may be far apart from the initial guess: no divergence limit
    cfg.icp.divergence_translation_m = f64::MAX;
    cfg.icp.divergence_rotation_rad = f64::MAX;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a.seed);
    let r = register_pair(&cfg, &target, &source, init, a.inlier_dist, &mut rng).map_err(|e| {
        let file = match &e {
            foresee_slam::SlamError::TooFewPoints { frame_index: 0, .. }
            | foresee_slam::SlamError::NoNormals { frame_index: 0 }
            | foresee_slam::SlamError::InvalidCloud { frame_index: 0, .. }
            | foresee_slam::SlamError::EmptyMap => format!("target {}", a.target.display()),
            _ => format!("source {}", a.source.display()),
        };
        anyhow::anyhow!("{file}: {e}")
    })?;
    if let IcpStatus::Failed(why) = r.icp.status {
        bail!("registration of {} on {} failed: {why:?}", a.source.display(), a.target.display());
    }
    let m = r.icp.world_from_end.to_homogeneous();
    let rows: Vec<Vec<f64>> = (0..4).map(|i| (0..4).map(|j| m[(i, j)]).collect()).collect();
    if a.json {
        let v = json!({
            "transform": rows,
            "fitness": r.fitness,
            "rmse": r.inlier_rmse_m,
            "converged": r.icp.converged(),
            "iterations": r.icp.iterations,
            "pt2pl_rms_m": r.icp.rms_pt2pl_m,
            "source_points": r.source_points,
            "target_points": r.reference_points,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("target_from_source:");
        for row in &rows {
            println!("  {:>12.6} {:>12.6} {:>12.6} {:>12.6}", row[0], row[1], row[2], row[3]);
        }
        let (roll, pitch, yaw) = r.icp.world_from_end.rotation.euler_angles();
        let t = r.icp.world_from_end.translation.vector;
        println!(
            "translation {:.4} {:.4} {:.4} m, roll/pitch/yaw {:.3}/{:.3}/{:.3}°",
            t.x,
            t.y,
            t.z,
            roll.to_degrees(),
            pitch.to_degrees(),
            yaw.to_degrees()
        );
        println!(
            "fitness {:.4} (inliers within {} m), rmse {:.4} m, {} ({} iterations)",
            r.fitness,
            a.inlier_dist,
            r.inlier_rmse_m,
            if r.icp.converged() { "converged" } else { "not converged" },
            r.icp.iterations
        );
    }
    Ok(())
}

/// 16 numbers row-major (or a file holding them) → a rigid transform.
fn parse_matrix(s: &str) -> Result<Iso3> {
    let parse = |text: &str| -> Option<Vec<f64>> {
        text.split(|c: char| c.is_whitespace() || c == ',' || c == '[' || c == ']')
            .filter(|t| !t.is_empty())
            .map(|t| t.parse::<f64>().ok())
            .collect()
    };
    let values = match parse(s) {
        Some(v) if v.len() == 16 => v,
        _ => {
            let path = Path::new(s);
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("--init '{s}': neither 16 numbers nor a readable file"))?;
            match parse(&text) {
                Some(v) if v.len() == 16 => v,
                _ => bail!("--init file {}: expected 16 numbers (a 4x4 matrix, row-major)", path.display()),
            }
        }
    };
    if values.iter().any(|v| !v.is_finite()) {
        bail!("--init: non-finite value");
    }
    let m = Matrix4::from_row_slice(&values);
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into();
    if (r.transpose() * r - Matrix3::identity()).norm() > 1e-3 || r.determinant() < 0.0 {
        bail!("--init: the upper-left 3x3 block is not a rotation");
    }
    if (m.fixed_view::<1, 4>(3, 0) - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0)).norm() > 1e-9 {
        bail!("--init: the last row must be 0 0 0 1");
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r));
    Ok(Iso3::from_parts(Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]), rot))
}
