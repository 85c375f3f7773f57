//! The simulation loop: world instance, crowd, robot, odometry and the tour, stepped
//! at a fixed rate, with the last two states kept for interpolation at any time in
//! between (the lidar samples its rays at their own times).

use crate::config::SimConfig;
use crate::crowd::{ActorState, Crowd};
use crate::error::SimError;
use crate::robot::{Contact, DiffDrive, Odometry, Pose2, RobotState};
use crate::tour::TourController;
use crate::world::{World, WorldInstance};
use foresee_core::Iso3;
use nalgebra::{Point2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// Random streams split from the seed: stream 0 draws the furniture
/// (`World::instantiate(seed)`), these the rest.
const CROWD_STREAM: u64 = 1;
const ODOMETRY_STREAM: u64 = 2;

/// The robot at the start of the last step and what it executed during it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Executed {
    start: RobotState,
    odom_start: Pose2,
    v_mps: f64,
    w_radps: f64,
    odom_v_mps: f64,
    odom_w_radps: f64,
}

/// A running simulation.
#[derive(Debug, Clone)]
pub struct Simulation {
    cfg: SimConfig,
    world: Arc<WorldInstance>,
    crowd: Crowd,
    robot: DiffDrive,
    odometry: Odometry,
    tour: Option<TourController>,
    command: Option<(f64, f64)>,
    rng: ChaCha8Rng,
    steps: u64,
    previous_actors: Vec<ActorState>,
    last: Executed,
    last_contact: Option<Contact>,
    contacts: u64,
}

impl Simulation {
    /// Instantiates `world` with `seed` and starts a simulation.
    pub fn new(world: &World, cfg: SimConfig, seed: u64) -> Result<Simulation, SimError> {
        let instance = world.instantiate_with(seed, &cfg.flow)?;
        Simulation::from_instance(Arc::new(instance), cfg, seed)
    }

    /// A simulation in an existing instance (its crowd and odometry drawn from `seed`).
    pub fn from_instance(world: Arc<WorldInstance>, cfg: SimConfig, seed: u64) -> Result<Simulation, SimError> {
        if !(cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0) {
            return Err(SimError::Config {
                field: "rate_hz",
                reason: format!("must be positive, got {}", cfg.rate_hz),
            });
        }
        let stream = |s| {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            r.set_stream(s);
            r
        };
        let mut rng = stream(CROWD_STREAM);
        let start = Pose2 { position: world.robot_start, yaw_rad: world.robot_start_yaw_rad };
        let crowd = Crowd::spawn(world.clone(), cfg.crowd, Some(start.position), &mut rng);
        let tour = if cfg.drive_tour && !world.tour.is_empty() {
            Some(TourController::plan(&world, &cfg.robot, cfg.tour, start.position, &world.tour, world.tour_repeat)?)
        } else {
            None
        };
        let robot = DiffDrive::new(cfg.robot, start);
        let last = Executed {
            start: *robot.state(),
            odom_start: start,
            v_mps: 0.0,
            w_radps: 0.0,
            odom_v_mps: 0.0,
            odom_w_radps: 0.0,
        };
        Ok(Simulation {
            cfg,
            previous_actors: crowd.states().to_vec(),
            world,
            crowd,
            robot,
            odometry: Odometry::new(cfg.odometry, start, stream(ODOMETRY_STREAM)),
            tour,
            command: None,
            rng,
            steps: 0,
            last,
            last_contact: None,
            contacts: 0,
        })
    }

    /// Replaces the tour (e.g. other waypoints), planned from the robot's current position.
    pub fn set_tour(&mut self, waypoints: &[Point2<f64>], repeat: bool) -> Result<(), SimError> {
        self.tour = Some(TourController::plan(
            &self.world,
            &self.cfg.robot,
            self.cfg.tour,
            self.robot.state().pose.position,
            waypoints,
            repeat,
        )?);
        Ok(())
    }

    /// Drives with explicit `(v m/s, ω rad/s)` targets from now on (`None`: back to the tour).
    pub fn set_velocity_command(&mut self, command: Option<(f64, f64)>) {
        self.command = command;
    }

    /// The step length, s.
    pub fn dt_s(&self) -> f64 {
        1.0 / self.cfg.rate_hz
    }

    /// Simulated time, s (steps × dt, no accumulated rounding).
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.dt_s()
    }

    /// Time of the previous step, s (the start of the interpolation interval).
    pub fn previous_time_s(&self) -> f64 {
        self.steps.saturating_sub(1) as f64 * self.dt_s()
    }

    /// Steps done.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Advances by one step.
    pub fn step(&mut self) {
        let dt = self.dt_s();
        let state = *self.robot.state();
        let (v, w) = match (self.command, self.tour.as_mut()) {
            (Some(c), _) => c,
            (None, Some(t)) => t.command(&state, self.crowd.states()),
            (None, None) => (0.0, 0.0),
        };
        self.robot.set_command(v, w);
        self.previous_actors.clear();
        self.previous_actors.extend_from_slice(self.crowd.states());
        self.crowd.step(dt, Some((state.pose.position, state.velocity())), &mut self.rng);
        let odom_start = self.odometry.pose();
        self.last_contact = self.robot.step(dt, &self.world.obstacles, self.world.bounds_min, self.world.bounds_max);
        self.contacts += u64::from(self.last_contact.is_some());
        let after = *self.robot.state();
        let (ev, ew) = if self.last_contact.is_some() { (0.0, 0.0) } else { (after.v_mps, after.w_radps) };
        let (ov, ow) = self.odometry.update(ev, ew, dt);
        self.last = Executed { start: state, odom_start, v_mps: ev, w_radps: ew, odom_v_mps: ov, odom_w_radps: ow };
        self.steps += 1;
    }

    /// Steps until `time_s() >= t_s`.
    pub fn run_until(&mut self, t_s: f64) {
        while self.time_s() < t_s - 1e-9 {
            self.step();
        }
    }

    /// The world instance.
    pub fn world(&self) -> &Arc<WorldInstance> {
        &self.world
    }

    /// The crowd.
    pub fn crowd(&self) -> &Crowd {
        &self.crowd
    }

    /// The tour controller, if touring.
    pub fn tour(&self) -> Option<&TourController> {
        self.tour.as_ref()
    }

    /// The actors now.
    pub fn actor_states(&self) -> &[ActorState] {
        self.crowd.states()
    }

    /// The actors at the previous step.
    pub fn previous_actor_states(&self) -> &[ActorState] {
        &self.previous_actors
    }

    /// The actors at `t_s`, interpolated between the last two steps (clamped to them).
    pub fn actor_states_at(&self, t_s: f64, out: &mut Vec<ActorState>) {
        let alpha = self.alpha(t_s);
        out.clear();
        out.extend(self.previous_actors.iter().zip(self.crowd.states()).map(|(a, b)| ActorState::lerp(a, b, alpha)));
    }

    fn alpha(&self, t_s: f64) -> f64 {
        if self.steps == 0 { 1.0 } else { ((t_s - self.previous_time_s()) / self.dt_s()).clamp(0.0, 1.0) }
    }

    /// The robot's true state now.
    pub fn robot_state(&self) -> &RobotState {
        self.robot.state()
    }

    /// The robot's true pose now, `world_from_base` (z = 0).
    pub fn world_from_base(&self) -> Iso3 {
        self.robot.state().pose.to_iso3()
    }

    /// The true pose at `t_s` within the last step, exactly on the executed arc.
    pub fn world_from_base_at(&self, t_s: f64) -> Iso3 {
        let tau = self.alpha(t_s) * self.dt_s();
        if self.steps == 0 {
            return self.world_from_base();
        }
        self.last.start.pose.integrate_arc(self.last.v_mps, self.last.w_radps, tau).to_iso3()
    }

    /// The odometry estimate now, in the world frame (odometry starts at the true start pose).
    pub fn odom_world_from_base(&self) -> Iso3 {
        self.odometry.pose().to_iso3()
    }

    /// The odometry estimate at `t_s` within the last step.
    pub fn odom_world_from_base_at(&self, t_s: f64) -> Iso3 {
        if self.steps == 0 {
            return self.odom_world_from_base();
        }
        let tau = self.alpha(t_s) * self.dt_s();
        self.last.odom_start.integrate_arc(self.last.odom_v_mps, self.last.odom_w_radps, tau).to_iso3()
    }

    /// The robot's world-frame velocity (m/s) and yaw rate (rad/s) now.
    pub fn robot_velocity(&self) -> (Vector2<f64>, f64) {
        let s = self.robot.state();
        (s.velocity(), s.w_radps)
    }

    /// The contact of the last step, if the robot was stopped by an obstacle.
    pub fn last_contact(&self) -> Option<Contact> {
        self.last_contact
    }

    /// Steps refused by a contact so far.
    pub fn contact_count(&self) -> u64 {
        self.contacts
    }
}
