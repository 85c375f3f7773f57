//! Crowds at 60 Hz: Flow Followers (ref §9.1), standers, Bouncers and Wanderers.
//!
//! A step has three phases so that results never depend on the thread count:
//! 1. sequential, with the RNG: goal switching, stander timers, wanderer headings;
//! 2. per actor, pure (in parallel from `parallel_min_actors` actors on): forces from the
//!    previous snapshot of every actor, integration, obstacle margin;
//! 3. the new snapshot replaces the old one.

mod forces;
mod hash;
mod spawn;
mod state;

pub use forces::ActorExtra;
pub use hash::{NeighbourSearch, SpatialHash};
pub use state::{ActorState, Behaviour};

use crate::config::CrowdConfig;
use crate::world::WorldInstance;
use forces::{StepInput, advance, flow_driven, flow_force};
use nalgebra::{Point2, Vector2};
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;
use rayon::prelude::*;
use std::sync::Arc;

/// A crowd of actors in one world instance.
#[derive(Debug, Clone)]
pub struct Crowd {
    world: Arc<WorldInstance>,
    cfg: CrowdConfig,
    states: Vec<ActorState>,
    extras: Vec<ActorExtra>,
    hash: SpatialHash,
    search: NeighbourSearch,
    flow_force: Vec<Vector2<f64>>,
    next: Vec<(ActorState, ActorExtra)>,
    goal_switches: u64,
}

impl Crowd {
    /// A crowd from explicit actors (e.g. a replay or a test scene).
    pub fn from_actors(world: Arc<WorldInstance>, cfg: CrowdConfig, actors: Vec<(ActorState, ActorExtra)>) -> Crowd {
        let (states, extras) = actors.into_iter().unzip();
        let hash = SpatialHash::new(world.bounds_min, world.bounds_max, cfg.actor_margin_m);
        Crowd {
            world,
            cfg,
            states,
            extras,
            hash,
            search: NeighbourSearch::Grid,
            flow_force: Vec::new(),
            next: Vec::new(),
            goal_switches: 0,
        }
    }

    /// The actors' current states, in id order.
    pub fn states(&self) -> &[ActorState] {
        &self.states
    }

    /// The actors' hidden states (speed limits, timers).
    pub fn extras(&self) -> &[ActorExtra] {
        &self.extras
    }

    /// Number of actors.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// True without actors.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// Goal switches so far (all actors).
    pub fn goal_switches(&self) -> u64 {
        self.goal_switches
    }

    /// The world the crowd walks in.
    pub fn world(&self) -> &Arc<WorldInstance> {
        &self.world
    }

    /// The configuration.
    pub fn config(&self) -> &CrowdConfig {
        &self.cfg
    }

    /// Chooses the neighbour search (the grid by default; brute force for benchmarks).
    pub fn set_neighbour_search(&mut self, search: NeighbourSearch) {
        self.search = search;
    }

    /// Advances every actor by `dt_s`. `robot` is the robot's position and velocity
    /// (the reference's avoidance uses the position only).
    pub fn step<R: Rng + ?Sized>(&mut self, dt_s: f64, robot: Option<(Point2<f64>, Vector2<f64>)>, rng: &mut R) {
        self.random_events(dt_s, rng);
        let world = &*self.world;
        self.flow_force.clear();
        self.flow_force.extend(self.states.iter().zip(&self.extras).map(|(s, e)| flow_force(world, &self.cfg, s, e)));
        self.hash.rebuild(self.states.iter().map(|s| s.position));
        let inp = StepInput {
            world,
            cfg: &self.cfg,
            states: &self.states,
            extras: &self.extras,
            flow_force: &self.flow_force,
            hash: &self.hash,
            search: self.search,
            robot,
            dt_s,
        };
        let n = self.states.len();
        if n >= self.cfg.parallel_min_actors {
            (0..n).into_par_iter().map_init(Vec::new, |buf, i| advance(&inp, i, buf)).collect_into_vec(&mut self.next);
        } else {
            let mut buf = Vec::new();
            self.next.clear();
            self.next.extend((0..n).map(|i| advance(&inp, i, &mut buf)));
        }
        for (k, (s, e)) in self.next.iter().enumerate() {
            self.states[k] = *s;
            self.extras[k] = *e;
        }
    }

    /// Phase 1 of a step: everything random, in actor order.
    fn random_events<R: Rng + ?Sized>(&mut self, dt_s: f64, rng: &mut R) {
        let cfg = self.cfg;
        for (s, e) in self.states.iter_mut().zip(self.extras.iter_mut()) {
            match s.behaviour {
                Behaviour::Stander => {
                    e.timer_s -= dt_s;
                    if e.timer_s <= 0.0 {
                        e.standing = !e.standing;
                        e.timer_s = uniform(rng, if e.standing { cfg.stand_duration_s } else { cfg.walk_duration_s });
                        if e.standing {
                            s.velocity = Vector2::zeros();
                        }
                    }
                }
                Behaviour::Wanderer => {
                    let z: f64 = rng.sample(StandardNormal);
                    e.wander_heading_rad += z * cfg.wander_turn_std_rad * dt_s.sqrt();
                }
                _ => {}
            }
            if flow_driven(s, e) && switch_goal(&self.world, &cfg, s, rng) {
                self.goal_switches += 1;
            }
        }
    }
}

/// A uniform draw in `[r0, r1)` (r0 when the range is empty).
pub(crate) fn uniform<R: Rng + ?Sized>(rng: &mut R, r: [f64; 2]) -> f64 {
    if r[1] > r[0] { rng.random_range(r[0]..r[1]) } else { r[0] }
}

/// `CheckGoal` (ref §9.1.2.1): when V < `goal_reached_m` or the goal is unreachable,
/// switch to a random other goal reachable from here (and not reached already).
fn switch_goal<R: Rng + ?Sized>(world: &WorldInstance, cfg: &CrowdConfig, s: &mut ActorState, rng: &mut R) -> bool {
    let v = world.goals.get(s.goal as usize).map_or(f64::INFINITY, |g| g.field.value_at(s.position));
    if v >= cfg.goal_reached_m && v.is_finite() {
        return false;
    }
    let options = world.goals.iter().enumerate().filter(|&(k, g)| {
        k != s.goal as usize && {
            let w = g.field.value_at(s.position);
            w.is_finite() && w >= cfg.goal_reached_m
        }
    });
    let count = options.clone().count();
    if count == 0 {
        return false;
    }
    let pick = rng.random_range(0..count);
    if let Some((k, _)) = options.clone().nth(pick) {
        s.goal = k as u32;
        return true;
    }
    false
}
