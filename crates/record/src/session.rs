//! Recording one session: simulator + lidar → the UTIn3D layout (see the crate docs).

use crate::actors;
use crate::scene::{HistoryScene, Snapshot};
use crate::world_file::{SolidRecord, WorldRecord};
use foresee_core::{Iso3, Stamp, Trajectory, interpolate_pose};
use foresee_io::ply::{PlyError, PlyFormat, write_cloud};
use foresee_io::{Dataset, StoreError};
use foresee_lidar::{Bvh, FrameRequest, LidarConfig, ScanError, ScanScratch, noise_key, scan_frame};
use foresee_sim::{ActorState, SimConfig, SimError, Simulation, World};
use serde::{Deserialize, Serialize};
use std::io::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// What a session is for (paper §IV-A: map building needs an empty building first, then
/// refinement sessions where the furniture has moved).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SessionKind {
    /// No people: for building the map.
    Mapping,
    /// Few people (0.02 /m² unless a density is given), furniture drawn anew.
    Refinement,
    /// A crowd at the given density (Flow2 = 0.14 /m² by default).
    Crowd,
}

impl SessionKind {
    /// The crowd density used when none is given, people per m².
    pub fn default_density_per_m2(self) -> f64 {
        match self {
            SessionKind::Mapping => 0.0,
            SessionKind::Refinement => 0.02,
            SessionKind::Crowd => 0.14,
        }
    }

    /// Offset of the default session name, so that kinds recorded with the same seed do
    /// not collide, minutes.
    fn name_offset_min(self) -> i64 {
        match self {
            SessionKind::Mapping => 0,
            SessionKind::Refinement => 10,
            SessionKind::Crowd => 20,
        }
    }
}

/// Everything that defines a recording. Written to `sim/session.toml`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordOptions {
    /// World name (built-in name or file stem), for the record.
    pub world_name: String,
    /// The world description.
    #[serde(skip)]
    pub world: Option<Arc<World>>,
    /// Seed of the furniture draw (tables and chairs). Sessions of one map share the
    /// building; their furniture differs with this seed.
    pub furniture_seed: u64,
    /// Seed of the crowd, odometry and lidar noise.
    pub seed: u64,
    /// Length of the recording, s (positive).
    pub duration_s: f64,
    /// Simulated time before the first frame, s (lets the crowd spread out).
    pub warmup_s: f64,
    /// The session's purpose.
    pub kind: SessionKind,
    /// Crowd density override, people per m² (default: the kind's).
    pub density_per_m2: Option<f64>,
    /// Session name; default `YYYY-MM-DD_HH-MM-SS` derived from the seed and kind.
    pub name: Option<String>,
    /// Simulator parameters.
    pub sim: SimConfig,
    /// Lidar parameters.
    pub lidar: LidarConfig,
}

impl RecordOptions {
    /// Options for a world with the paper's simulator and lidar.
    pub fn new(world_name: &str, world: World, kind: SessionKind, seed: u64, duration_s: f64) -> RecordOptions {
        RecordOptions {
            world_name: world_name.to_string(),
            world: Some(Arc::new(world)),
            furniture_seed: seed,
            seed,
            duration_s,
            warmup_s: 2.0,
            kind,
            density_per_m2: None,
            name: None,
            sim: SimConfig::paper(),
            lidar: LidarConfig::default(),
        }
    }

    /// The session name: the given one or a date derived from the seed.
    pub fn session_name(&self) -> String {
        self.name.clone().unwrap_or_else(|| {
            // 2025-01-01 00:00:00 UTC + one hour per seed + the kind's offset.
            let epoch = 1_735_689_600 + self.seed as i64 % 100_000 * 3600 + self.kind.name_offset_min() * 60;
            crate::session::date_name(epoch)
        })
    }

    fn density(&self) -> f64 {
        self.density_per_m2.unwrap_or_else(|| self.kind.default_density_per_m2())
    }

    /// Checks the options as [`record_session`] does before it writes anything: duration
    /// (positive, at most [`MAX_DURATION_S`]), warm-up, density, name and lidar.
    pub fn validate(&self) -> Result<(), RecordError> {
        validate(self)
    }

    /// Number of lidar frames the recording will hold.
    pub fn frames(&self) -> u64 {
        (self.duration_s / self.lidar.period_s() + 1e-9).floor() as u64
    }

    /// An upper bound of the bytes the recording writes for its lidar frames and their
    /// per-point ground truth: every beam of every column returns a point (fewer do, as
    /// beams without a hit give none). Poses, actors and the world file are left out.
    pub fn estimated_bytes(&self) -> DiskEstimate {
        let points_per_frame = self.lidar.beams() as u64 * u64::from(self.lidar.columns);
        let (bytes_per_point, bytes_per_frame) = frame_file_sizes();
        let frames = self.frames();
        let per_frame = points_per_frame.saturating_mul(bytes_per_point).saturating_add(bytes_per_frame);
        DiskEstimate { frames, points_per_frame, bytes_per_point, bytes: frames.saturating_mul(per_frame) }
    }
}

/// The longest recording [`record_session`] accepts, s (24 h): at the paper's lidar (32 × 1024
/// beams at 10 Hz) one day is up to about 0.8 TB on disk, and a longer recording is better
/// split into sessions. The free space of the output folder is not checked (the standard
/// library offers no way to ask for it).
pub const MAX_DURATION_S: f64 = 86_400.0;

/// What a recording is expected to write (see [`RecordOptions::estimated_bytes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DiskEstimate {
    /// Lidar frames.
    pub frames: u64,
    /// Points per frame at most (beams × columns).
    pub points_per_frame: u64,
    /// Bytes per point: the frame file's fields and the ground-truth category.
    pub bytes_per_point: u64,
    /// Bytes in all, at most.
    pub bytes: u64,
}

/// Bytes per point and per-file overhead (the two headers) of one frame as
/// [`record_session`] writes it: a binary PLY with the lidar's fields and a category file.
fn frame_file_sizes() -> (u64, u64) {
    let cloud = |n: usize| foresee_core::PointCloud {
        x: vec![0.0; n],
        y: vec![0.0; n],
        z: vec![0.0; n],
        intensity: Some(vec![0.0; n]),
        ring: Some(vec![0; n]),
        time_s: Some(vec![0.0; n]),
        ..foresee_core::PointCloud::default()
    };
    let frame = |n: usize| {
        foresee_io::ply::cloud_to_vec(&cloud(n), PlyFormat::BinaryLittleEndian).map_or(0, |v| v.len() as u64)
    };
    let categories = |n: usize| {
        let v = vec![0i32; n];
        let table = foresee_io::ply::TableRef::new("vertex", n).column("cat", &v[..]);
        foresee_io::ply::write_ply_to_vec(PlyFormat::BinaryLittleEndian, &[], &[table]).map_or(0, |v| v.len() as u64)
    };
    let overhead = frame(0) + categories(0);
    ((frame(1) + categories(1)).saturating_sub(overhead), overhead)
}

/// `bytes` in a unit a reader takes in at a glance (kB, MB, GB, TB, PB, decimal).
pub fn human_bytes(bytes: u64) -> String {
    let mut v = bytes as f64;
    for unit in ["B", "kB", "MB", "GB", "TB"] {
        if v < 1000.0 {
            return format!("{v:.1} {unit}");
        }
        v /= 1000.0;
    }
    format!("{v:.1} PB")
}

/// What was recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordSummary {
    /// Session name.
    pub session: String,
    /// Frames written.
    pub frames: usize,
    /// Points written.
    pub points: u64,
    /// Actors in the crowd.
    pub actors: usize,
    /// Steps in which the robot touched an obstacle.
    pub contacts: u64,
    /// False when the session existed and was skipped.
    pub recorded: bool,
    /// Wall time spent stepping the simulator (crowd, robot), s.
    pub sim_wall_s: f64,
    /// Wall time spent scanning, s.
    pub scan_wall_s: f64,
    /// Wall time spent writing files, s.
    pub write_wall_s: f64,
}

impl RecordSummary {
    fn empty() -> RecordSummary {
        RecordSummary {
            session: String::new(),
            frames: 0,
            points: 0,
            actors: 0,
            contacts: 0,
            recorded: true,
            sim_wall_s: 0.0,
            scan_wall_s: 0.0,
            write_wall_s: 0.0,
        }
    }
}

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// An option is invalid.
    #[error("invalid recording option '{field}': {reason}")]
    Option {
        /// The option.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The world or simulation cannot start.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The world is invalid.
    #[error(transparent)]
    World(#[from] foresee_sim::WorldError),
    /// The lidar failed.
    #[error("frame {frame}: {cause}")]
    Scan {
        /// Frame index.
        frame: usize,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: ScanError,
    },
    /// Writing a PLY failed.
    #[error(transparent)]
    Ply(#[from] PlyError),
    /// The dataset layout.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The duration is over [`MAX_DURATION_S`].
    #[error(
        "duration {duration_s} s is over the limit of {max_s} s (24 h) for one recording: its {} frames would take up to {} on disk ({} points per frame × {} bytes, ground truth included); record several shorter sessions",
        estimate.frames, human_bytes(estimate.bytes), estimate.points_per_frame, estimate.bytes_per_point
    )]
    TooLong {
        /// The duration asked for, s.
        duration_s: f64,
        /// The limit, s.
        max_s: f64,
        /// What the recording would write.
        estimate: DiskEstimate,
    },
    /// The output file system has less free space than the recording may need.
    #[error(
        "{path}: {} free, but the recording's {} frames may take up to {} ({} points per frame × {} bytes, ground truth included): free some space, shorten --duration or record elsewhere",
        human_bytes(*available), estimate.frames, human_bytes(estimate.bytes), estimate.points_per_frame, estimate.bytes_per_point
    )]
    NoSpace {
        /// The dataset root.
        path: PathBuf,
        /// Free bytes there.
        available: u64,
        /// What the recording may write.
        estimate: DiskEstimate,
    },
    /// A session of this name exists, recorded with other parameters.
    #[error(
        "session '{session}' is already recorded with {field} = {recorded}, not {asked} ({path}): give another --name or --seed, or remove the session"
    )]
    Mismatch {
        /// The session.
        session: String,
        /// Its `sim/session.toml`.
        path: PathBuf,
        /// The first parameter that differs (a dotted TOML path).
        field: String,
        /// Its recorded value.
        recorded: String,
        /// The value asked for now.
        asked: String,
    },
    /// Another file.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: std::io::Error,
    },
}

fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> RecordError + '_ {
    move |cause| RecordError::Io { path: path.to_path_buf(), cause }
}

/// `YYYY-MM-DD_HH-MM-SS` of a Unix time (UTC).
pub fn date_name(epoch_s: i64) -> String {
    foresee_io::store::session_name_of_epoch(epoch_s)
}

/// Unix time of a `YYYY-MM-DD_HH-MM-SS` name (UTC), if it is one.
pub fn epoch_of_name(name: &str) -> Option<i64> {
    foresee_io::store::parse_session_date(name)?;
    let n = |a: usize, b: usize| name.get(a..b).and_then(|s| s.parse::<i64>().ok());
    let (y, m, d) = (n(0, 4)?, n(5, 7)?, n(8, 10)?);
    let (hh, mm, ss) = (n(11, 13)?, n(14, 16)?, n(17, 19)?);
    if !(1..=12).contains(&m) || !(1..=31).contains(&d) || hh > 23 || mm > 59 || ss > 60 {
        return None;
    }
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y.rem_euclid(400);
    let mp = if m > 2 { m - 3 } else { m + 9 };
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Some(days * 86_400 + hh * 3600 + mm * 60 + ss)
}

fn validate(opts: &RecordOptions) -> Result<(), RecordError> {
    let bad = |field: &'static str, reason: String| Err(RecordError::Option { field, reason });
    if !(opts.duration_s.is_finite() && opts.duration_s > 0.0) {
        return bad("duration", format!("must be a positive number of seconds, got {}", opts.duration_s));
    }
    opts.lidar.validate().map_err(|e| RecordError::Option { field: "lidar", reason: e.to_string() })?;
    if opts.duration_s > MAX_DURATION_S {
        return Err(RecordError::TooLong {
            duration_s: opts.duration_s,
            max_s: MAX_DURATION_S,
            estimate: opts.estimated_bytes(),
        });
    }
    if !(opts.warmup_s.is_finite() && opts.warmup_s >= 0.0) {
        return bad("warmup", format!("must be ≥ 0 s, got {}", opts.warmup_s));
    }
    let density = opts.density();
    if !(density.is_finite() && (0.0..=2.0).contains(&density)) {
        return bad("density", format!("must be in [0, 2] people per m², got {density}"));
    }
    let name = opts.session_name();
    if name.is_empty() || name.starts_with('.') || name.contains(['/', '\\']) {
        return bad("name", format!("'{name}' is not a usable folder name"));
    }
    Ok(())
}

/// Refuses a recording that may not fit in the free space of `root`'s file system (the
/// estimate is an upper bound: every beam of every column returning). A file system whose
/// free space cannot be read is not checked.
pub fn check_space(root: &std::path::Path, estimate: DiskEstimate) -> Result<(), RecordError> {
    match fs4::available_space(root) {
        Ok(available) if available < estimate.bytes => {
            Err(RecordError::NoSpace { path: root.to_path_buf(), available, estimate })
        }
        _ => Ok(()),
    }
}

/// One session of a [`record_plan`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedSession {
    /// Mapping, refinement or crowd.
    pub kind: SessionKind,
    /// The run seed; the furniture seed too (the mapping session fixes the map's furniture,
    /// the others move it).
    pub seed: u64,
    /// Duration, s.
    pub duration_s: f64,
}

/// What [`record_plan`] reports while it works.
#[derive(Debug, Clone, Copy)]
pub enum PlanEvent<'a> {
    /// A session starts (`name`, its place in the plan).
    Start {
        /// Session name.
        name: &'a str,
        /// The planned session.
        session: &'a PlannedSession,
    },
    /// Frames recorded of the current session.
    Frames {
        /// Done.
        done: usize,
        /// In all.
        total: usize,
    },
    /// The session is recorded, or was there already (`summary.recorded` false).
    Done {
        /// The planned session.
        session: &'a PlannedSession,
        /// What was recorded.
        summary: &'a RecordSummary,
    },
}

/// Records the sessions of `plan` in `world` into `dataset` in order, each skipped when it
/// is recorded already: the options of each come from [`RecordOptions::new`] with the furniture
/// seed set to the run seed, then `adjust` (e.g. a crowd density). Returns the summaries in
/// plan order.
pub fn record_plan(
    dataset: &Dataset,
    world_name: &str,
    world: &World,
    plan: &[PlannedSession],
    adjust: &dyn Fn(&mut RecordOptions),
    events: &mut dyn FnMut(PlanEvent<'_>),
) -> Result<Vec<RecordSummary>, RecordError> {
    let mut out = Vec::with_capacity(plan.len());
    for p in plan {
        let mut opts = RecordOptions::new(world_name, world.clone(), p.kind, p.seed, p.duration_s);
        opts.furniture_seed = p.seed;
        adjust(&mut opts);
        let name = opts.session_name();
        events(PlanEvent::Start { name: &name, session: p });
        let summary = record_session(dataset, &opts, &mut |done, total| events(PlanEvent::Frames { done, total }))?;
        events(PlanEvent::Done { session: p, summary: &summary });
        out.push(summary);
    }
    Ok(out)
}

/// Records a session into `dataset`, calling `progress(done, total)` after each frame.
/// A complete session of the same name is left as it is (`recorded: false`).
pub fn record_session(
    dataset: &Dataset,
    opts: &RecordOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RecordSummary, RecordError> {
    validate(opts)?;
    let name = opts.session_name();
    let final_session = dataset.session_unchecked(&name);
    let complete_marker = final_session.sim_dir().join("session.toml");
    if complete_marker.exists() {
        check_same_recording(&name, &complete_marker, opts)?;
        let frames = final_session.frames()?.len();
        return Ok(RecordSummary { session: name, frames, recorded: false, ..RecordSummary::empty() });
    }
    let world = opts.world.as_ref().ok_or(RecordError::Option { field: "world", reason: "no world given".into() })?;
    check_space(dataset.root(), opts.estimated_bytes())?;
    let tmp_name = format!(".{name}.partial");
    let session = dataset.session_unchecked(&tmp_name);
    if session.run_dir().exists() {
        std::fs::remove_dir_all(session.run_dir()).map_err(io(&session.run_dir()))?;
    }
    for dir in [session.frames_dir(), session.gt_frames_dir(), session.sim_dir()] {
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    }

    let mut sim_cfg = opts.sim;
    sim_cfg.crowd.density_per_m2 = opts.density();
    if opts.density() == 0.0 {
        sim_cfg.crowd.density_jitter_per_m2 = 0.0;
    }
    let instance = Arc::new(world.instantiate_with(opts.furniture_seed, &sim_cfg.flow)?);
    write_world(&session.sim_dir().join("world.json"), opts, &instance)?;
    let mut sim = Simulation::from_instance(instance.clone(), sim_cfg, opts.seed)?;
    let statics = Bvh::new(instance.solids.clone());

    let period = opts.lidar.period_s();
    let n_frames = (opts.duration_s / period + 1e-9).floor() as usize;
    let epoch = epoch_of_name(&name).unwrap_or(0);
    let base_from_sensor = opts.lidar.base_from_sensor();
    let mut summary =
        RecordSummary { session: name.clone(), actors: sim.actor_states().len(), ..RecordSummary::empty() };

    let actors_path = session.sim_dir().join("actors.csv");
    let mut actors_out = std::io::BufWriter::new(std::fs::File::create(&actors_path).map_err(io(&actors_path))?);
    writeln!(actors_out, "{}", actors::HEADER).map_err(io(&actors_path))?;

    sim.run_until(opts.warmup_s);
    let mut snapshots: Vec<Snapshot> = vec![snapshot(&sim)];
    let mut odom: Vec<(f64, Iso3)> = vec![(sim.time_s(), sim.odom_world_from_base())];
    let (mut gt_stamps, mut gt_poses, mut loc_poses) = (Vec::new(), Vec::new(), Vec::new());
    let mut cloud = foresee_core::PointCloud::default();
    let mut scratch = ScanScratch::default();
    let mut rows = String::new();
    let mut interp = Vec::new();
    for k in 0..n_frames {
        let t0 = opts.warmup_s + k as f64 * period;
        let t1 = t0 + period;
        let clock = Instant::now();
        while sim.time_s() < t1 - 1e-9 {
            sim.step();
            snapshots.push(snapshot(&sim));
            odom.push((sim.time_s(), sim.odom_world_from_base()));
        }
        summary.sim_wall_s += clock.elapsed().as_secs_f64();
        // Keep the last snapshot at or before t0 and everything after.
        let keep_from = snapshots.partition_point(|s| s.t_s <= t0 + 1e-9).saturating_sub(1);
        snapshots.drain(..keep_from);
        let keep_from = odom.partition_point(|s| s.0 <= t0 + 1e-9).saturating_sub(1);
        odom.drain(..keep_from);

        let clock = Instant::now();
        let scene = HistoryScene { snapshots: &snapshots, base_from_sensor };
        scan_frame(
            &opts.lidar,
            &statics,
            &scene,
            FrameRequest { start_s: t0, noise_key: noise_key(opts.seed, k as u64) },
            &mut cloud,
            &mut scratch,
        )
        .map_err(|cause| RecordError::Scan { frame: k, cause })?;
        summary.scan_wall_s += clock.elapsed().as_secs_f64();
        let clock = Instant::now();

        let stamp = Stamp(epoch * 1_000_000_000).offset(t0 - opts.warmup_s);
        let categories = cloud.category.take().unwrap_or_default();
        write_cloud(&session.frame_path(stamp), &cloud, PlyFormat::BinaryLittleEndian)?;
        foresee_io::labels::write_categories(&session.gt_frame_path(stamp), &categories)?;
        cloud.category = Some(categories);

        gt_stamps.push(stamp);
        gt_poses.push(pose_at(&snapshots, t0));
        loc_poses.push(odom_at(&odom, t0));
        actors_at(&snapshots, t0, &mut interp);
        rows.clear();
        actors::append_rows(&mut rows, stamp, &interp);
        actors_out.write_all(rows.as_bytes()).map_err(io(&actors_path))?;
        summary.write_wall_s += clock.elapsed().as_secs_f64();

        summary.frames += 1;
        summary.points += cloud.len() as u64;
        progress(k + 1, n_frames);
    }
    actors_out.flush().map_err(io(&actors_path))?;
    drop(actors_out);
    summary.contacts = sim.contact_count();

    let traj = |poses: Vec<Iso3>| {
        Trajectory::new(gt_stamps.clone(), poses)
            .map_err(|e| RecordError::Option { field: "duration", reason: e.to_string() })
    };
    // the odometry frame starts at the robot's true pose of the first frame (the drift of the
    // warm-up would otherwise offset the whole session, and SLAM, started in the odometry frame,
    // would inherit it as a constant map-frame error)
    if let (Some(g0), Some(o0)) = (gt_poses.first(), loc_poses.first()) {
        let anchor = g0 * o0.inverse();
        loc_poses.iter_mut().for_each(|p| *p = anchor * *p);
    }
    foresee_io::poses::write_poses(&session.gt_pose_path(), &traj(gt_poses)?)?;
    foresee_io::poses::write_poses(&session.loc_pose_path(), &traj(loc_poses)?)?;
    let meta =
        toml::to_string_pretty(opts).map_err(|e| RecordError::Option { field: "options", reason: e.to_string() })?;
    let meta_path = session.sim_dir().join("session.toml");
    std::fs::write(&meta_path, meta).map_err(io(&meta_path))?;

    if final_session.run_dir().exists() {
        // An incomplete earlier session of this name (no session.toml): replace it.
        std::fs::remove_dir_all(final_session.run_dir()).map_err(io(&final_session.run_dir()))?;
    }
    std::fs::rename(session.run_dir(), final_session.run_dir()).map_err(io(&final_session.run_dir()))?;
    Ok(summary)
}

/// Refuses to skip a recorded session whose parameters (all but its name) differ from `opts`.
fn check_same_recording(session: &str, path: &std::path::Path, opts: &RecordOptions) -> Result<(), RecordError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let recorded: toml::Value = toml::from_str(&text)
        .map_err(|e| RecordError::Option { field: "session.toml", reason: format!("{}: {e}", path.display()) })?;
    let asked =
        toml::Value::try_from(opts).map_err(|e| RecordError::Option { field: "options", reason: e.to_string() })?;
    let strip = |mut v: toml::Value| {
        if let Some(t) = v.as_table_mut() {
            t.remove("name");
        }
        v
    };
    match foresee_io::config::first_difference(&strip(recorded), &strip(asked)) {
        None => Ok(()),
        Some((field, recorded, asked)) => Err(RecordError::Mismatch {
            session: session.to_string(),
            path: path.to_path_buf(),
            field,
            recorded,
            asked,
        }),
    }
}

fn snapshot(sim: &Simulation) -> Snapshot {
    Snapshot { t_s: sim.time_s(), world_from_base: sim.world_from_base(), actors: sim.actor_states().to_vec() }
}

fn bracket(times: impl Fn(usize) -> f64, n: usize, t: f64) -> (usize, f64) {
    let mut j = 1;
    while j < n - 1 && times(j) < t {
        j += 1;
    }
    let (a, b) = (times(j - 1), times(j));
    (j - 1, ((t - a) / (b - a)).clamp(0.0, 1.0))
}

fn pose_at(s: &[Snapshot], t: f64) -> Iso3 {
    if s.len() < 2 {
        return s[0].world_from_base;
    }
    let (i, a) = bracket(|k| s[k].t_s, s.len(), t);
    interpolate_pose(&s[i].world_from_base, &s[i + 1].world_from_base, a)
}

fn odom_at(s: &[(f64, Iso3)], t: f64) -> Iso3 {
    if s.len() < 2 {
        return s[0].1;
    }
    let (i, a) = bracket(|k| s[k].0, s.len(), t);
    interpolate_pose(&s[i].1, &s[i + 1].1, a)
}

fn actors_at(s: &[Snapshot], t: f64, out: &mut Vec<ActorState>) {
    out.clear();
    if s.len() < 2 {
        out.extend_from_slice(&s[0].actors);
        return;
    }
    let (i, a) = bracket(|k| s[k].t_s, s.len(), t);
    out.extend(s[i].actors.iter().zip(&s[i + 1].actors).map(|(x, y)| ActorState::lerp(x, y, a)));
}

fn write_world(
    path: &std::path::Path,
    opts: &RecordOptions,
    w: &foresee_sim::WorldInstance,
) -> Result<(), RecordError> {
    let rec = WorldRecord {
        name: opts.world_name.clone(),
        furniture_seed: opts.furniture_seed,
        bounds_min: [w.bounds_min.x, w.bounds_min.y],
        bounds_max: [w.bounds_max.x, w.bounds_max.y],
        solids: w.solids.iter().map(SolidRecord::from_solid).collect(),
    };
    let text =
        serde_json::to_string(&rec).map_err(|e| RecordError::Option { field: "world", reason: e.to_string() })?;
    std::fs::write(path, text).map_err(io(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_round_trip() {
        assert_eq!(date_name(0), "1970-01-01_00-00-00");
        assert_eq!(date_name(1_638_806_400), "2021-12-06_16-00-00");
        assert_eq!(epoch_of_name("2021-12-06_16-00-00"), Some(1_638_806_400));
        for e in [951_782_400i64, 1_709_164_800, 1_735_689_600 + 86_399] {
            assert_eq!(epoch_of_name(&date_name(e)), Some(e));
        }
        assert_eq!(epoch_of_name("2021-13-06_16-00-00"), None);
        assert_eq!(epoch_of_name("nope"), None);
    }
}
