//! One navigation run in closed loop (paper §V, Fig. 8): lidar frames at 10 Hz → the
//! prediction source → SRM → delay line (0.25 s) → TEB → velocity commands at 10 Hz of
//! simulated time, the simulator stepping at 60 Hz in between → metrics.
//!
//! Timing within one frame period `[kT, (k+1)T]` (T = 0.1 s):
//! - at `kT` a metrics sample is taken (true pose, true actors);
//! - at `kT + 0.05 s` the control cycle runs: it sees the obstacle points of frame k − 1
//!   (complete at kT) and the SRM of frame k − 2, released at `(k−2)T + 0.25 s`;
//! - at `(k+1)T` frame k (the turn over `[kT, (k+1)T]`) is scanned, predicted, converted.

use crate::config::{Method, NavConfig, Source};
use crate::crowd_record::CrowdRecord;
use crate::error::NavError;
use crate::global::{GlobalPlanner, PathProgress};
use crate::grid::StaticRaster;
use crate::metrics::{NavMetrics, NavSample, NavThresholds, navigation_metrics};
use crate::observe::{Localization, ObservedFrame, obstacle_points};
use crate::predict::{DelayLine, GtSogm, IgnoreDyn, LinSogm, NoPreds, PredictInput, PredictionSource, StaticChannels};
use crate::replay::{RiskThumb, RunTrace, TraceFrame};
use foresee_core::{Iso3, PointCloud, Stamp};
use foresee_lidar::{Bvh, FrameRequest, ScanScratch, SceneAtTime, noise_key, scan_frame};
use foresee_plan::{LocalPlanner, PlanError, PlanInput, PlanOutput, Pose2, VelocityCommand};
use foresee_record::scene::{HistoryScene, Snapshot};
use foresee_risk::{RiskMap, SrmComputer};
use foresee_sim::{ActorState, SimConfig, Simulation, WorldInstance};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;

/// Where the actors come from.
#[derive(Debug, Clone)]
pub enum CrowdSource {
    /// Simulated live: they react to the robot.
    Live,
    /// Replayed from a record: they do not react (LinSOGM, GtSOGM).
    Replay(Arc<CrowdRecord>),
}

/// Everything that defines one run.
#[derive(Debug, Clone)]
pub struct RunSetup {
    /// World instance (furniture of the seed).
    pub world: Arc<WorldInstance>,
    /// Seed of the crowd, odometry and lidar noise.
    pub seed: u64,
    /// Method (selects the planner weights and the SRM variant).
    pub method: Method,
    /// Parameters.
    pub config: NavConfig,
    /// Actors.
    pub crowd: CrowdSource,
    /// Record a trace for the replay GIF.
    pub record_trace: bool,
}

/// Wall time per stage, s (not deterministic; excluded from result comparisons).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StageTimings {
    /// Lidar scans.
    pub lidar_s: f64,
    /// Points to the world frame and obstacle extraction.
    pub observe_s: f64,
    /// Prediction sources.
    pub prediction_s: f64,
    /// SOGM → SRM.
    pub srm_s: f64,
    /// Local planner.
    pub planner_s: f64,
    /// Simulator steps (and replayed actors).
    pub sim_s: f64,
    /// Everything, including set-up.
    pub total_s: f64,
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// The metrics (paper §VI-A).
    pub metrics: NavMetrics,
    /// Simulated time at the end, s.
    pub sim_time_s: f64,
    /// The timeout that applied, s.
    pub timeout_s: f64,
    /// Lidar frames.
    pub frames: usize,
    /// Control cycles.
    pub cycles: u64,
    /// Cycles where the planner failed (safe stop).
    pub planner_failures: u64,
    /// Cycles without a released SOGM yet (safe stop).
    pub waiting_cycles: u64,
    /// Simulator steps refused by a robot–obstacle contact.
    pub contacts: u64,
    /// Global re-plans after leaving the path.
    pub replans: u64,
    /// Stage wall times.
    pub timings: StageTimings,
    /// The trace, if asked for.
    pub trace: Option<RunTrace>,
}

/// The standard prediction source of `method` (DeepSOGM has none: supply it yourself).
pub fn standard_predictor(
    method: Method,
    world: &WorldInstance,
    cfg: &NavConfig,
    record: Option<Arc<CrowdRecord>>,
) -> Result<Box<dyn PredictionSource>, NavError> {
    let statics = || {
        let raster = Arc::new(StaticRaster::from_world(world, cfg.prediction.geometry.cell_m));
        StaticChannels::new(cfg.prediction, raster)
    };
    Ok(match method.source {
        Source::NoPreds => Box::new(NoPreds),
        Source::IgnoreDyn => Box::new(IgnoreDyn(statics())),
        Source::LinSogm => Box::new(LinSogm(statics())),
        Source::GtSogm => {
            let record = record
                .ok_or(NavError::Config { field: "crowd", reason: "GtSOGM needs the replayed crowd record".into() })?;
            Box::new(GtSogm { statics: statics(), record })
        }
        Source::DeepSogm => return Err(NavError::MissingPredictor { method: method.to_string() }),
    })
}

fn validate(cfg: &NavConfig) -> Result<(usize, usize), NavError> {
    let bad = |field, reason: String| Err(NavError::Config { field, reason });
    cfg.lidar.validate().map_err(|e| NavError::Config { field: "lidar", reason: e.to_string() })?;
    let period = cfg.lidar.period_s();
    if (period - cfg.control_period_s).abs() > 1e-9 {
        return bad("control_period_s", format!("must equal the lidar period {period} s"));
    }
    let steps = period * cfg.sim.rate_hz;
    if (steps - steps.round()).abs() > 1e-6 || steps.round() < 1.0 {
        return bad("sim.rate_hz", format!("the lidar period must be a whole number of steps, got {steps}"));
    }
    let phase = cfg.control_phase_s * cfg.sim.rate_hz;
    if (phase - phase.round()).abs() > 1e-6 || phase.round() < 0.0 || phase.round() >= steps.round() {
        return bad("control_phase_s", format!("must be a whole number of steps within the period, got {phase}"));
    }
    if !(cfg.prediction.delay_s >= 0.0 && cfg.goal_tolerance_m > 0.0 && cfg.timeout_factor > 0.0) {
        return bad("prediction.delay_s", "delay ≥ 0, goal tolerance > 0 and timeout factor > 0 required".into());
    }
    Ok((steps.round() as usize, phase.round() as usize))
}

fn yaw_of(p: &Iso3) -> f64 {
    p.rotation.euler_angles().2
}

fn pose2(p: &Iso3) -> Pose2 {
    Pose2::new(p.translation.x, p.translation.y, yaw_of(p))
}

/// Mutable state of the navigation between cycles.
struct Navigator<'a> {
    setup: &'a RunSetup,
    goals: Vec<[f64; 2]>,
    leg: usize,
    progress: PathProgress,
    global: GlobalPlanner,
    planner: LocalPlanner,
    delay: DelayLine<RiskMap>,
    obstacles: Vec<[f64; 2]>,
    outcome: RunOutcome,
    finish_s: Option<f64>,
}

impl Navigator<'_> {
    /// One control cycle at `now_s`; returns the command.
    fn cycle(&mut self, now_s: f64, robot: Pose2, velocity: VelocityCommand, actors: &[ActorState]) -> VelocityCommand {
        let cfg = &self.setup.config;
        self.outcome.cycles += 1;
        let to_goal = (self.goals[self.leg][0] - robot.x).hypot(self.goals[self.leg][1] - robot.y);
        let last = self.leg + 1 == self.goals.len();
        if last && to_goal < cfg.goal_tolerance_m {
            self.finish_s = Some(now_s);
            return VelocityCommand::STOP;
        }
        if !last && to_goal < cfg.waypoint_tolerance_m {
            self.leg += 1;
            self.new_path(robot.xy());
        }
        if self.progress.update(robot.xy()) > cfg.replan_distance_m {
            self.outcome.replans += 1;
            self.new_path(robot.xy());
            self.progress.update(robot.xy());
        }
        let uses_sogm = self.setup.method.source != Source::NoPreds;
        let risk = if uses_sogm { self.delay.latest(now_s).map(|(_, m)| m) } else { None };
        let clock = Instant::now();
        let risk_missing = risk.is_none();
        let result = if uses_sogm && risk_missing {
            self.outcome.waiting_cycles += 1;
            None
        } else {
            let input = PlanInput {
                now: Stamp::from_secs_f64(now_s),
                robot,
                velocity,
                global_path: self.progress.remaining(),
                risk,
                obstacles: if uses_sogm { &[] } else { &self.obstacles },
                costmap: Some(&self.global.feasibility),
            };
            let planned = match self.planner.plan(&input) {
                Err(PlanError::StartInCollision { .. }) => self.planner.plan(&PlanInput { costmap: None, ..input }),
                other => other,
            };
            match planned {
                Ok(out) => Some(out),
                Err(_) => {
                    self.outcome.planner_failures += 1;
                    None
                }
            }
        };
        self.outcome.timings.planner_s += clock.elapsed().as_secs_f64();
        let command = result.as_ref().map_or_else(|| self.planner.safe_stop(velocity), |o| o.command);
        if self.setup.record_trace {
            let failed = result.is_none() && !(uses_sogm && risk_missing);
            self.trace_frame(now_s, robot, actors, result.as_ref(), command, failed);
        }
        command
    }

    fn new_path(&mut self, from: [f64; 2]) {
        let to = self.goals[self.leg];
        // A failure keeps the old path (the robot then re-tries at the next cycle).
        if let Ok(p) = self.global.path(from, to, self.leg) {
            self.progress = PathProgress::new(p);
        }
    }

    fn trace_frame(
        &mut self,
        now_s: f64,
        robot: Pose2,
        actors: &[ActorState],
        plan: Option<&PlanOutput>,
        command: VelocityCommand,
        failed: bool,
    ) {
        let released = self.delay.latest(now_s);
        let risk_stamp_s = released.map(|(s, _)| s);
        let risk = released.map(|(_, m)| RiskThumb::from_map(m, 3));
        let leg = self.leg;
        let Some(trace) = self.outcome.trace.as_mut() else { return };
        trace.frames.push(TraceFrame {
            t_s: now_s,
            robot: [robot.x as f32, robot.y as f32, robot.theta as f32],
            actors: actors.iter().map(|a| [a.position.x as f32, a.position.y as f32]).collect(),
            trajectory: plan
                .map_or_else(Vec::new, |p| p.trajectory.iter().map(|t| [t.pose.x as f32, t.pose.y as f32]).collect()),
            risk,
            risk_stamp_s,
            leg,
            command: [command.v_mps as f32, command.omega_radps as f32],
            failed,
        });
    }
}

/// The actors at the current simulator time.
fn current_actors(sim: &Simulation, crowd: &CrowdSource, out: &mut Vec<ActorState>) {
    match crowd {
        CrowdSource::Live => {
            out.clear();
            out.extend_from_slice(sim.actor_states());
        }
        CrowdSource::Replay(rec) => rec.states_at(sim.time_s(), out),
    }
}

fn nearest_actor(xy: [f64; 2], actors: &[ActorState]) -> f64 {
    actors.iter().map(|a| (a.position.x - xy[0]).hypot(a.position.y - xy[1])).fold(f64::INFINITY, f64::min)
}

/// Runs one tour of `setup.world.tour` with `predictor` and `localization`.
pub fn run_navigation(
    setup: &RunSetup,
    predictor: &mut dyn PredictionSource,
    localization: &mut dyn Localization,
) -> Result<RunOutcome, NavError> {
    let started = Instant::now();
    let cfg = &setup.config;
    let (steps_per_frame, phase_steps) = validate(cfg)?;
    let world = &setup.world;
    let mut sim_cfg = SimConfig { drive_tour: false, ..cfg.sim };
    if let CrowdSource::Replay(_) = setup.crowd {
        sim_cfg.crowd.density_per_m2 = 0.0;
        sim_cfg.crowd.density_jitter_per_m2 = 0.0;
    }
    let mut sim = Simulation::from_instance(world.clone(), sim_cfg, setup.seed)?;
    let goals: Vec<[f64; 2]> = world.tour.iter().map(|p| [p.x, p.y]).collect();
    if goals.is_empty() {
        return Err(NavError::Config { field: "world.tour", reason: "the world has no tour waypoints".into() });
    }
    let global = GlobalPlanner::new(world, cfg)?;
    let start = [world.robot_start.x, world.robot_start.y];
    let tour_m = global.tour_length(start, &goals)?;
    let timeout_s = (cfg.timeout_factor * tour_m / cfg.planner.teb.max_vel_x).max(cfg.timeout_min_s);
    let first_path = global.path(start, goals[0], 0)?;
    let planner =
        LocalPlanner::new(setup.method.planner_config(&cfg.planner, &cfg.no_preds_teb)).map_err(NavError::Planner)?;
    let mut srm =
        SrmComputer::new(setup.method.srm_config(&cfg.srm)).map_err(|cause| NavError::Risk { frame: 0, cause })?;
    let trace = setup.record_trace.then(|| RunTrace {
        world: world.name.clone(),
        seed: setup.seed,
        method: setup.method.to_string(),
        goals: goals.clone(),
        frames: Vec::new(),
    });
    let mut nav = Navigator {
        setup,
        goals,
        leg: 0,
        progress: PathProgress::new(first_path),
        global,
        planner,
        delay: DelayLine::new(cfg.prediction.delay_s),
        obstacles: Vec::new(),
        outcome: RunOutcome {
            metrics: navigation_metrics(&[], None, &NavThresholds::default()),
            sim_time_s: 0.0,
            timeout_s,
            frames: 0,
            cycles: 0,
            planner_failures: 0,
            waiting_cycles: 0,
            contacts: 0,
            replans: 0,
            timings: StageTimings::default(),
            trace,
        },
        finish_s: None,
    };

    let bvh = Bvh::new(world.solids.clone());
    let base_from_sensor = cfg.lidar.base_from_sensor();
    let period = cfg.lidar.period_s();
    let z_band = if setup.method.source.needs_full_frames() {
        [f64::NEG_INFINITY, f64::INFINITY]
    } else {
        [
            cfg.prediction.static_z_m[0].min(cfg.obstacle_points.z_m[0]),
            cfg.prediction.static_z_m[1].max(cfg.obstacle_points.z_m[1]),
        ]
    };
    let mut actors = Vec::new();
    current_actors(&sim, &setup.crowd, &mut actors);
    let mut snapshots = vec![Snapshot { t_s: 0.0, world_from_base: sim.world_from_base(), actors: actors.clone() }];
    let (mut cloud, mut scratch, mut observed) =
        (PointCloud::default(), ScanScratch::default(), ObservedFrame::default());
    let mut samples: Vec<NavSample> = Vec::new();
    'frames: for k in 0usize.. {
        let t0 = k as f64 * period;
        let truth = sim.world_from_base();
        let xy = [truth.translation.x, truth.translation.y];
        let last_actors = &snapshots[snapshots.len() - 1].actors;
        samples.push(NavSample {
            t_s: t0,
            xy,
            yaw_rad: yaw_of(&truth),
            nearest_actor_m: nearest_actor(xy, last_actors),
        });
        if t0 >= timeout_s {
            break;
        }
        for s in 0..steps_per_frame {
            if s == phase_steps {
                let now = sim.time_s();
                let truth = sim.world_from_base();
                let robot = pose2(&localization.world_from_base(now, &truth, None));
                let st = *sim.robot_state();
                let velocity = VelocityCommand { v_mps: st.v_mps, omega_radps: st.w_radps };
                let current = &snapshots[snapshots.len() - 1].actors;
                let command = nav.cycle(now, robot, velocity, current);
                if nav.finish_s.is_some() {
                    break 'frames;
                }
                sim.set_velocity_command(Some((command.v_mps, command.omega_radps)));
            }
            let clock = Instant::now();
            sim.step();
            current_actors(&sim, &setup.crowd, &mut actors);
            snapshots.push(Snapshot {
                t_s: sim.time_s(),
                world_from_base: sim.world_from_base(),
                actors: actors.clone(),
            });
            nav.outcome.timings.sim_s += clock.elapsed().as_secs_f64();
        }
        // Frame k: the turn over [t0, t0 + period] (snapshots[0] is at t0).
        let clock = Instant::now();
        let scene = HistoryScene { snapshots: &snapshots, base_from_sensor };
        scan_frame(
            &cfg.lidar,
            &bvh,
            &scene,
            FrameRequest { start_s: t0, noise_key: noise_key(setup.seed, k as u64) },
            &mut cloud,
            &mut scratch,
        )
        .map_err(|cause| NavError::Scan { frame: k, cause })?;
        nav.outcome.timings.lidar_s += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let truth0 = snapshots[0].world_from_base;
        let estimate0 = localization.world_from_base(t0, &truth0, Some(&cloud));
        let estimate_from_truth = estimate0 * truth0.inverse();
        observed.fill(t0, &cloud, |t| scene.world_from_sensor(t), &estimate_from_truth, z_band);
        let robot0 = [estimate0.translation.x, estimate0.translation.y];
        if setup.method.source == Source::NoPreds {
            obstacle_points(&observed, robot0, &cfg.obstacle_points, &mut nav.obstacles);
        }
        nav.outcome.timings.observe_s += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let input = PredictInput {
            stamp_s: t0,
            robot_xy: robot0,
            robot_yaw_rad: yaw_of(&estimate0),
            sensor_xyz: {
                let s = (estimate0 * base_from_sensor).translation.vector;
                [s.x, s.y, s.z]
            },
            frame: &observed,
            actors: &snapshots[0].actors,
        };
        let sogm = predictor.predict(&input);
        nav.outcome.timings.prediction_s += clock.elapsed().as_secs_f64();
        if let Some(mut sogm) = sogm {
            setup.method.truncate(&mut sogm);
            let clock = Instant::now();
            let map = srm.compute(&sogm).map_err(|cause| NavError::Risk { frame: k, cause })?;
            nav.delay.push(t0, map);
            nav.outcome.timings.srm_s += clock.elapsed().as_secs_f64();
        }
        nav.outcome.frames += 1;
        snapshots.drain(..snapshots.len() - 1);
    }
    let finish_s = nav.finish_s;
    let mut outcome = nav.outcome;
    outcome.metrics = navigation_metrics(&samples, finish_s, &NavThresholds::default());
    outcome.sim_time_s = sim.time_s();
    outcome.contacts = sim.contact_count();
    outcome.timings.total_s = started.elapsed().as_secs_f64();
    Ok(outcome)
}
