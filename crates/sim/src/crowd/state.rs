//! The per-actor snapshot the lidar and the recorders read.

use crate::geom2::wrap_angle;
use foresee_core::SimCategory;
use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// How an actor moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Behaviour {
    /// Follows the flow field to its goal, switching goals on arrival (ref §9.1).
    FlowFollower,
    /// A Flow Follower that stops for a random while now and then.
    Stander,
    /// Walks straight, bouncing off obstacles like a ball (ICRA 2022).
    Bouncer,
    /// Walks with a random-walk heading, bouncing off obstacles (ICRA 2022).
    Wanderer,
}

/// State of one actor at one instant. `Copy`, for trajectories and interpolation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActorState {
    /// Index of the actor in the crowd (stable over the run).
    pub id: u32,
    /// Position of the body axis on the floor, world m.
    pub position: Point2<f64>,
    /// Velocity, m/s.
    pub velocity: Vector2<f64>,
    /// Body heading (smoothed direction of motion), rad.
    pub heading_rad: f64,
    /// |velocity|, m/s.
    pub speed_mps: f64,
    /// Body height, m.
    pub height_m: f64,
    /// Gait phase in [0, 2π): advances by 2π per stride walked.
    pub gait_phase_rad: f64,
    /// Behaviour.
    pub behaviour: Behaviour,
    /// Index of the current goal (flow-driven behaviours).
    pub goal: u32,
    /// True when the speed is below the still threshold.
    pub still: bool,
}

impl ActorState {
    /// The lidar category of the body.
    pub fn category(&self) -> SimCategory {
        if self.still { SimCategory::StillPerson } else { SimCategory::MovingPerson }
    }

    /// The state between `a` (α = 0) and `b` (α = 1), two consecutive steps of the same
    /// actor: positions and velocities linearly, the heading along the shortest arc, the
    /// gait phase forward (it never decreases), discrete fields from the nearer end.
    pub fn lerp(a: &ActorState, b: &ActorState, alpha: f64) -> ActorState {
        let t = alpha.clamp(0.0, 1.0);
        // The ends exactly (wrapping would change the last bit of the heading).
        if t == 0.0 {
            return *a;
        }
        if t == 1.0 {
            return *b;
        }
        let near = if t < 0.5 { a } else { b };
        let velocity = a.velocity + (b.velocity - a.velocity) * t;
        ActorState {
            id: a.id,
            position: a.position + (b.position - a.position) * t,
            velocity,
            heading_rad: wrap_angle(a.heading_rad + wrap_angle(b.heading_rad - a.heading_rad) * t),
            speed_mps: a.speed_mps + (b.speed_mps - a.speed_mps) * t,
            height_m: a.height_m + (b.height_m - a.height_m) * t,
            gait_phase_rad: (a.gait_phase_rad + (b.gait_phase_rad - a.gait_phase_rad).rem_euclid(TAU) * t)
                .rem_euclid(TAU),
            behaviour: near.behaviour,
            goal: near.goal,
            still: near.still,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lerp_wraps_heading_and_phase() {
        let a = ActorState {
            id: 0,
            position: Point2::new(0.0, 0.0),
            velocity: Vector2::new(1.0, 0.0),
            heading_rad: 3.1,
            speed_mps: 1.0,
            height_m: 1.7,
            gait_phase_rad: 6.2,
            behaviour: Behaviour::FlowFollower,
            goal: 0,
            still: false,
        };
        let b = ActorState { position: Point2::new(1.0, 0.0), heading_rad: -3.1, gait_phase_rad: 0.1, ..a };
        let m = ActorState::lerp(&a, &b, 0.5);
        assert!((m.position.x - 0.5).abs() < 1e-12);
        assert!(m.heading_rad.abs() > 3.1);
        let expect = (6.2 + (0.1 - 6.2f64).rem_euclid(TAU) * 0.5).rem_euclid(TAU);
        assert!((m.gait_phase_rad - expect).abs() < 1e-12);
        assert_eq!(ActorState::lerp(&a, &b, 0.0), a);
    }
}
