//! The global planner: A* on the costmap of the world's static obstacles (walls, doors,
//! pillars and this seed's furniture), and the progress of the robot along the path.

use crate::config::NavConfig;
use crate::error::NavError;
use foresee_plan::{AstarConfig, Costmap, PlanError, astar, path_length};
use foresee_sim::WorldInstance;
use nalgebra::Point2;

/// Costmaps sharing one distance transform of the static obstacles.
#[derive(Debug, Clone)]
pub struct GlobalPlanner {
    /// Inflated by `global_inflation_m`: the A* map.
    pub planning: Costmap,
    /// Inflated by just over the robot radius: the A* fallback in tight places.
    pub tight: Costmap,
    /// Inflated by `feasibility_inflation_m`: the TEB's start and feasibility checks.
    pub feasibility: Costmap,
}

impl GlobalPlanner {
    /// Rasterises the obstacle footprints of `world` at `costmap_resolution_m`.
    pub fn new(world: &WorldInstance, cfg: &NavConfig) -> Result<GlobalPlanner, NavError> {
        let res = cfg.costmap_resolution_m;
        let margin = 1.0;
        let lo = [world.bounds_min.x - margin, world.bounds_min.y - margin];
        let hi = [world.bounds_max.x + margin, world.bounds_max.y + margin];
        let (w, h) = (((hi[0] - lo[0]) / res).ceil() as usize, ((hi[1] - lo[1]) / res).ceil() as usize);
        let mut points = Vec::new();
        for r in 0..h {
            for c in 0..w {
                let p = Point2::new(lo[0] + (c as f64 + 0.5) * res, lo[1] + (r as f64 + 0.5) * res);
                if world.obstacles.nearest(p).is_some_and(|n| n.distance_m <= 0.5 * res) {
                    points.push([p.x, p.y]);
                }
            }
        }
        let planning = Costmap::from_points(&points, res, lo, hi, cfg.global_inflation_m)
            .map_err(|e| NavError::Config { field: "costmap", reason: e.to_string() })?;
        let with = |inflation_m: f64| {
            let mut map = planning.clone();
            map.inflation_m = inflation_m;
            map
        };
        let robot_r = cfg.planner.teb.robot_radius_m;
        Ok(GlobalPlanner { tight: with(robot_r + 0.01), feasibility: with(cfg.feasibility_inflation_m), planning })
    }

    /// A* from `from` to waypoint `index` at `to` (the tight map if the inflated one fails).
    pub fn path(&self, from: [f64; 2], to: [f64; 2], index: usize) -> Result<Vec<[f64; 2]>, NavError> {
        let cfg = AstarConfig::default();
        match astar(&self.planning, from, to, &cfg) {
            Ok(p) => Ok(p),
            Err(
                PlanError::StartInCollision { .. }
                | PlanError::GoalInCollision { .. }
                | PlanError::GoalUnreachable { .. },
            ) => {
                astar(&self.tight, from, to, &cfg).or_else(|e| {
                    // Started against an obstacle: plan from the nearest free cell of the tight map.
                    match (e, nearest_free(&self.tight, from)) {
                        (PlanError::StartInCollision { .. }, Some(f)) => astar(&self.tight, f, to, &cfg),
                        (e, _) => Err(e),
                    }
                })
            }
            Err(e) => Err(e),
        }
        .map_err(|cause| NavError::GlobalPath { waypoint: index, x: to[0], y: to[1], cause })
    }

    /// The length of the tour `start → waypoints…` along A* paths, m.
    pub fn tour_length(&self, start: [f64; 2], waypoints: &[[f64; 2]]) -> Result<f64, NavError> {
        let mut from = start;
        let mut total = 0.0;
        for (i, &w) in waypoints.iter().enumerate() {
            total += path_length(&self.path(from, w, i)?);
            from = w;
        }
        Ok(total)
    }
}

/// The free cell centre of `map` nearest to `p` within 1 m, if any.
fn nearest_free(map: &Costmap, p: [f64; 2]) -> Option<[f64; 2]> {
    let res = map.resolution_m;
    let k = (1.0 / res).ceil() as i64;
    let (r0, c0) = map.cell_of(p[0], p[1])?;
    let mut best: Option<(f64, [f64; 2])> = None;
    for dr in -k..=k {
        for dc in -k..=k {
            let (r, c) = (r0 as i64 + dr, c0 as i64 + dc);
            if r < 0 || c < 0 || r >= map.h as i64 || c >= map.w as i64 || !map.is_free(r as usize, c as usize) {
                continue;
            }
            let q = map.cell_center(r as usize, c as usize);
            let d = (q[0] - p[0]).hypot(q[1] - p[1]);
            if best.is_none_or(|b| d < b.0) {
                best = Some((d, q));
            }
        }
    }
    best.map(|b| b.1)
}

/// A global path and how far along it the robot is.
#[derive(Debug, Clone, PartialEq)]
pub struct PathProgress {
    /// The path, world m.
    pub path: Vec<[f64; 2]>,
    cursor: usize,
}

impl PathProgress {
    /// At the start of `path`.
    pub fn new(path: Vec<[f64; 2]>) -> PathProgress {
        PathProgress { path, cursor: 0 }
    }

    /// Moves the cursor to the path point nearest to `robot_xy` among the next few metres
    /// (never backwards, so a path that comes back near itself is not short-cut) and
    /// returns the distance from the robot to that point.
    pub fn update(&mut self, robot_xy: [f64; 2]) -> f64 {
        let d = |p: &[f64; 2]| (p[0] - robot_xy[0]).hypot(p[1] - robot_xy[1]);
        let mut best = (self.cursor, f64::INFINITY);
        let mut along = 0.0;
        for i in self.cursor..self.path.len() {
            if i > self.cursor {
                along += (self.path[i][0] - self.path[i - 1][0]).hypot(self.path[i][1] - self.path[i - 1][1]);
            }
            if along > 3.0 {
                break;
            }
            let di = d(&self.path[i]);
            if di < best.1 {
                best = (i, di);
            }
        }
        self.cursor = best.0;
        best.1
    }

    /// The path from the cursor on.
    pub fn remaining(&self) -> &[[f64; 2]] {
        &self.path[self.cursor.min(self.path.len().saturating_sub(1))..]
    }
}
