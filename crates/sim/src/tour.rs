//! The scripted tour: A*-planned paths between the world's tour points, followed with a
//! pure-pursuit target and a go-to-goal law; the robot stops while an actor is close in
//! front, so data can be collected before the navigation stack exists.

use crate::astar::PlanGrid;
use crate::config::{RobotConfig, TourConfig};
use crate::crowd::ActorState;
use crate::error::SimError;
use crate::geom2::wrap_angle;
use crate::robot::RobotState;
use crate::world::WorldInstance;
use nalgebra::{Point2, Vector2};

/// Where the tour stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TourStatus {
    /// Driving toward waypoint `index`.
    Driving {
        /// Waypoint index.
        index: usize,
    },
    /// Stopped behind an actor, heading to waypoint `index`.
    Waiting {
        /// Waypoint index.
        index: usize,
    },
    /// All waypoints reached.
    Finished,
}

/// Follows a planned path through the tour waypoints.
#[derive(Debug, Clone)]
pub struct TourController {
    cfg: TourConfig,
    robot_radius_m: f64,
    /// Path of each leg, leg k ends at waypoint k.
    legs: Vec<Vec<Point2<f64>>>,
    /// First leg of the loop when repeating (the leg from the last waypoint to the first).
    repeat: bool,
    leg: usize,
    cursor: usize,
    status: TourStatus,
    reached: usize,
}

impl TourController {
    /// Plans the legs start → w₀ → w₁ … (→ w₀ again when `repeat`) on the robot's grid.
    pub fn plan(
        world: &WorldInstance,
        robot: &RobotConfig,
        cfg: TourConfig,
        start: Point2<f64>,
        waypoints: &[Point2<f64>],
        repeat: bool,
    ) -> Result<TourController, SimError> {
        let m = Vector2::new(1.0, 1.0);
        let grid = PlanGrid::new(
            &world.obstacles,
            world.bounds_min - m,
            world.bounds_max + m,
            cfg.plan_resolution_m,
            robot.radius_m,
            cfg.plan_clearance_m,
        );
        let mut points = vec![start];
        points.extend_from_slice(waypoints);
        if repeat && waypoints.len() > 1 {
            points.push(waypoints[0]);
        }
        let mut legs = Vec::new();
        for k in 1..points.len() {
            let path = grid.plan(points[k - 1], points[k]).ok_or(SimError::NoTourPath { from: k - 1, to: k })?;
            legs.push(path);
        }
        let status = if legs.is_empty() { TourStatus::Finished } else { TourStatus::Driving { index: 0 } };
        Ok(TourController {
            cfg,
            robot_radius_m: robot.radius_m,
            legs,
            repeat: repeat && waypoints.len() > 1,
            leg: 0,
            cursor: 0,
            status,
            reached: 0,
        })
    }

    /// The current status.
    pub fn status(&self) -> TourStatus {
        self.status
    }

    /// Waypoints reached so far.
    pub fn reached(&self) -> usize {
        self.reached
    }

    /// The planned legs.
    pub fn legs(&self) -> &[Vec<Point2<f64>>] {
        &self.legs
    }

    /// True when an actor's centre is within `stop_distance` of the robot's front edge
    /// and inside the corridor ahead.
    fn blocked(&self, robot: &RobotState, actors: &[ActorState]) -> bool {
        let (s, c) = robot.pose.yaw_rad.sin_cos();
        let reach = self.robot_radius_m + self.cfg.stop_distance_m;
        let half = self.robot_radius_m + self.cfg.stop_corridor_m;
        actors.iter().any(|a| {
            let d = a.position - robot.pose.position;
            let (x, y) = (c * d.x + s * d.y, -s * d.x + c * d.y);
            x > 0.0 && x < reach && y.abs() < half
        })
    }

    /// The velocity command `(v, ω)` for this step.
    pub fn command(&mut self, robot: &RobotState, actors: &[ActorState]) -> (f64, f64) {
        let index = match self.status {
            TourStatus::Finished => return (0.0, 0.0),
            TourStatus::Driving { index } | TourStatus::Waiting { index } => index,
        };
        let p = robot.pose.position;
        let path = &self.legs[self.leg];
        let goal = path[path.len() - 1];
        if (goal - p).norm() < self.cfg.waypoint_tolerance_m {
            self.advance_leg(index);
            return (0.0, 0.0);
        }
        // Closest path point ahead of the cursor (a bounded window keeps it monotone).
        let end = (self.cursor + 40).min(path.len());
        self.cursor = (self.cursor..end)
            .min_by(|&a, &b| (path[a] - p).norm().total_cmp(&(path[b] - p).norm()))
            .unwrap_or(self.cursor);
        let target =
            path[self.cursor..].iter().copied().find(|q| (q - p).norm() >= self.cfg.lookahead_m).unwrap_or(goal);
        if self.blocked(robot, actors) {
            self.status = TourStatus::Waiting { index };
            return (0.0, 0.0);
        }
        self.status = TourStatus::Driving { index };
        let to = target - p;
        let alpha = wrap_angle(to.y.atan2(to.x) - robot.pose.yaw_rad);
        let w = self.cfg.heading_gain * alpha;
        if alpha.abs() > 0.8 {
            return (0.0, w);
        }
        // Slow down over the last metre before a waypoint.
        let slow = (goal - p).norm().clamp(0.3, 1.0);
        (self.cfg.cruise_mps * alpha.cos() * slow, w)
    }

    fn advance_leg(&mut self, index: usize) {
        self.reached += 1;
        self.cursor = 0;
        if self.leg + 1 < self.legs.len() {
            self.leg += 1;
            let n = self.legs.len();
            let next = if self.repeat && self.leg == n - 1 { 0 } else { index + 1 };
            self.status = TourStatus::Driving { index: next };
        } else if self.repeat {
            // The loop leg ended at waypoint 0; continue with leg 1 (w₀ → w₁).
            self.leg = 1;
            self.status = TourStatus::Driving { index: 1 };
        } else {
            self.status = TourStatus::Finished;
        }
    }
}
