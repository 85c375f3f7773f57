//! One actor's update over one step, a pure function of the crowd's previous state
//! (so it can run in parallel in any order): the Flow-Follower forces of the reference
//! (§9.1.2: flow, actor avoidance with a passing term, robot avoidance with slow-down),
//! the kinematics of Bouncers and Wanderers, and the obstacle margin.

use super::hash::{NeighbourSearch, SpatialHash};
use super::state::{ActorState, Behaviour};
use crate::config::CrowdConfig;
use crate::geom2::wrap_angle;
use crate::world::WorldInstance;
use nalgebra::{Point2, Vector2};
use std::f64::consts::TAU;

/// Per-actor state that is not part of the public snapshot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActorExtra {
    /// This actor's speed limit, m/s (drawn at spawn).
    pub max_speed_mps: f64,
    /// Time left in the current walking or standing phase (standers), s.
    pub timer_s: f64,
    /// Standing now (standers).
    pub standing: bool,
    /// Wanderer heading, rad.
    pub wander_heading_rad: f64,
}

/// What one step reads.
pub(crate) struct StepInput<'a> {
    pub world: &'a WorldInstance,
    pub cfg: &'a CrowdConfig,
    pub states: &'a [ActorState],
    pub extras: &'a [ActorExtra],
    /// Flow force of each actor (zero when not flow-driven), N.
    pub flow_force: &'a [Vector2<f64>],
    pub hash: &'a SpatialHash,
    pub search: NeighbourSearch,
    pub robot: Option<(Point2<f64>, Vector2<f64>)>,
    pub dt_s: f64,
}

/// True when the actor walks along its flow field now.
pub(crate) fn flow_driven(s: &ActorState, e: &ActorExtra) -> bool {
    match s.behaviour {
        Behaviour::FlowFollower => true,
        Behaviour::Stander => !e.standing,
        Behaviour::Bouncer | Behaviour::Wanderer => false,
    }
}

/// The flow force `gain·max_force·(−∇V)`, clamped to `max_force` (ref §9.1.2.2).
pub(crate) fn flow_force(world: &WorldInstance, cfg: &CrowdConfig, s: &ActorState, e: &ActorExtra) -> Vector2<f64> {
    if !flow_driven(s, e) {
        return Vector2::zeros();
    }
    let Some(goal) = world.goals.get(s.goal as usize) else { return Vector2::zeros() };
    clamp_norm(goal.field.flow_at(s.position) * (cfg.flow_force_gain * cfg.max_force_n), cfg.max_force_n)
}

fn clamp_norm(v: Vector2<f64>, max: f64) -> Vector2<f64> {
    let n = v.norm();
    if n > max { v * (max / n) } else { v }
}

/// Angle between two unit vectors, rad.
fn angle(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.perp(&b).atan2(a.dot(&b))
}

/// Actor–actor force on actor `i` (ref §9.1.2.3): a radial Gaussian repulsion from every
/// actor within the margin, and for two flow-driven actors heading at each other a
/// tangential push to the right of the line joining them (both keep right, so the
/// passing side is consistent), weighted by exp(−a²)·exp(−b²) where a (b) is the angle
/// between one's flow and the direction to the other. Clamped to `max_force`.
fn actor_force(inp: &StepInput<'_>, i: usize, buf: &mut Vec<u32>) -> Vector2<f64> {
    let cfg = inp.cfg;
    let p = inp.states[i].position;
    match inp.search {
        NeighbourSearch::Grid => inp.hash.candidates(p, buf),
        NeighbourSearch::BruteForce => {
            buf.clear();
            buf.extend(0..inp.states.len() as u32);
        }
    }
    let fi = inp.flow_force[i];
    let fi_n = fi.norm();
    let width = cfg.actor_margin_m / 4.0;
    let mut f = Vector2::zeros();
    for &j in buf.iter() {
        let j = j as usize;
        let d_vec = inp.states[j].position - p;
        let d = d_vec.norm();
        if j == i || d >= cfg.actor_margin_m || d < 1e-9 {
            continue;
        }
        let e = d_vec / d;
        let x = (d - cfg.actor_repulsion_offset_m) / width;
        f -= e * (cfg.actor_repulsion_gain * cfg.max_force_n * (-x * x).exp());
        let fj = inp.flow_force[j];
        let fj_n = fj.norm();
        if fi_n > 1e-9 && fj_n > 1e-9 {
            let a = angle(fi / fi_n, e);
            let b = angle(fj / fj_n, -e);
            let right = Vector2::new(e.y, -e.x);
            f += right * (cfg.passing_gain * fi_n * (-a * a).exp() * (-b * b).exp());
        }
    }
    clamp_norm(f, cfg.max_force_n)
}

/// Robot avoidance (ref §9.1.2.4): force away from the robot and the speed factor.
fn robot_force(cfg: &CrowdConfig, p: Point2<f64>, robot: Option<(Point2<f64>, Vector2<f64>)>) -> (Vector2<f64>, f64) {
    let Some((r, _)) = robot else { return (Vector2::zeros(), 1.0) };
    let w = p - r;
    let raw = w.norm();
    let d = raw - cfg.robot_distance_offset_m;
    if d >= cfg.robot_margin_m || raw < 1e-9 {
        return (Vector2::zeros(), 1.0);
    }
    let slow = if cfg.robot_slow_flow { (0.4 + d / cfg.robot_margin_m).clamp(0.5, 1.0) } else { 1.0 };
    let x = d / (cfg.robot_margin_m / 2.0);
    let f = (w / raw) * (cfg.robot_repulsion_gain * cfg.max_force_n * (-x * x).exp());
    (clamp_norm(f, cfg.max_force_n), slow)
}

/// Actor `i` after one step.
pub(crate) fn advance(inp: &StepInput<'_>, i: usize, buf: &mut Vec<u32>) -> (ActorState, ActorExtra) {
    let (s, mut e) = (inp.states[i], inp.extras[i]);
    let cfg = inp.cfg;
    let dt = inp.dt_s;
    let margin = cfg.obstacle_margin_m;
    let (pos, vel) = match s.behaviour {
        Behaviour::Stander if e.standing => (s.position, Vector2::zeros()),
        Behaviour::FlowFollower | Behaviour::Stander => {
            let fa = actor_force(inp, i, buf);
            let (fr, slow) = robot_force(cfg, s.position, inp.robot);
            let v = clamp_norm(s.velocity + (inp.flow_force[i] + fa + fr) * (dt / cfg.mass_kg), e.max_speed_mps * slow);
            match inp.world.obstacles.project_out(s.position + v * dt, margin) {
                Some(q) if inp.world.is_free(q, margin - 1e-6) => (q, v),
                _ => (s.position, Vector2::zeros()),
            }
        }
        Behaviour::Bouncer | Behaviour::Wanderer => {
            let heading = if s.behaviour == Behaviour::Wanderer {
                e.wander_heading_rad
            } else {
                s.velocity.y.atan2(s.velocity.x)
            };
            let v = Vector2::new(heading.cos(), heading.sin()) * e.max_speed_mps;
            let q = s.position + v * dt;
            if inp.world.is_free(q, margin) {
                (q, v)
            } else {
                // Plane bounce: mirror the velocity about the obstacle's surface, stay put.
                let n = inp.world.obstacles.nearest(q).map_or(-v.normalize(), |n| n.normal);
                let r = if v.dot(&n) < 0.0 { v - n * (2.0 * v.dot(&n)) } else { -v };
                e.wander_heading_rad = r.y.atan2(r.x);
                (s.position, r)
            }
        }
    };
    let speed = vel.norm();
    let still = speed < cfg.still_speed_mps;
    let heading_rad = if still {
        s.heading_rad
    } else {
        wrap_angle(s.heading_rad + cfg.yaw_smoothing * wrap_angle(vel.y.atan2(vel.x) - s.heading_rad))
    };
    let walked = (pos - s.position).norm();
    let gait_phase_rad = (s.gait_phase_rad + TAU * walked / cfg.stride_m).rem_euclid(TAU);
    (ActorState { position: pos, velocity: vel, heading_rad, speed_mps: speed, gait_phase_rad, still, ..s }, e)
}
