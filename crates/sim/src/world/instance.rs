//! A world with its random furniture resolved: the solids the lidar sees, the obstacle
//! footprints, the costmap and one flow field per goal.

use super::furniture::{Resolved, Tables, resolve};
use super::spec::World;
use crate::error::WorldError;
use crate::flow::{FlowConfig, FlowField, cost_map};
use crate::geom2::polygon_area;
use crate::grid::Grid;
use crate::obstacles::Obstacles;
use foresee_lidar::geom::Solid;
use nalgebra::Point2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Obstacle queries are exact up to this distance, m (covers the robot radius 0.35 m
/// plus its tour planning clearance and the actors' 0.25 m margin).
pub const OBSTACLE_REACH_M: f64 = 0.6;

/// A room of an instance, as a polygon.
#[derive(Debug, Clone, PartialEq)]
pub struct RoomArea {
    /// Name.
    pub name: String,
    /// Vertices, counter-clockwise or not.
    pub polygon: Vec<Point2<f64>>,
    /// Area, m².
    pub area_m2: f64,
    /// Density multiplier.
    pub density_scale: f64,
}

/// A named goal with its flow field.
#[derive(Debug, Clone)]
pub struct GoalField {
    /// Name.
    pub name: String,
    /// The flow field to the goal.
    pub field: FlowField,
}

/// A concrete world: everything the crowd, the robot and the lidar need.
#[derive(Debug, Clone)]
pub struct WorldInstance {
    /// World name.
    pub name: String,
    /// Seed the furniture was drawn with.
    pub seed: u64,
    /// Lower-left corner of the bounds, m.
    pub bounds_min: Point2<f64>,
    /// Upper-right corner of the bounds, m.
    pub bounds_max: Point2<f64>,
    /// Static solids (walls, doors, furniture) for the lidar.
    pub solids: Vec<Solid>,
    /// Obstacle footprints with a near-distance index.
    pub obstacles: Obstacles,
    /// Rooms for spawning.
    pub rooms: Vec<RoomArea>,
    /// Goals and their flow fields.
    pub goals: Vec<GoalField>,
    /// Robot start position, m.
    pub robot_start: Point2<f64>,
    /// Robot start heading, rad.
    pub robot_start_yaw_rad: f64,
    /// Tour waypoints, m.
    pub tour: Vec<Point2<f64>>,
    /// Repeat the tour.
    pub tour_repeat: bool,
    /// The flow costmap's occupancy (obstacles inflated by `flow.inflation_m`).
    pub occupancy: Grid<bool>,
    /// Per-cell traversal cost of the flow fields, m.
    pub cost: Grid<f64>,
    /// The flow parameters used.
    pub flow: FlowConfig,
}

impl World {
    /// Resolves the random furniture with `seed` and computes the flow fields with the
    /// reference parameters. The world must be valid ([`World::validate`]).
    pub fn instantiate(&self, seed: u64) -> Result<WorldInstance, WorldError> {
        self.instantiate_with(seed, &FlowConfig::default())
    }

    /// [`World::instantiate`] with explicit flow parameters.
    pub fn instantiate_with(&self, seed: u64, flow: &FlowConfig) -> Result<WorldInstance, WorldError> {
        self.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let resolved = resolve(self, Tables::Random(&mut rng));
        build_instance(self, seed, resolved, flow)
    }
}

/// Grid bounds: the world bounds plus the flow margin.
pub(crate) fn grid_bounds(world: &World, flow: &FlowConfig) -> (Point2<f64>, Point2<f64>) {
    let m = flow.bounds_margin_m;
    (
        Point2::new(world.bounds.min[0] - m, world.bounds.min[1] - m),
        Point2::new(world.bounds.max[0] + m, world.bounds.max[1] + m),
    )
}

pub(crate) fn obstacles_and_occupancy(
    world: &World,
    resolved: Resolved,
    flow: &FlowConfig,
) -> (Vec<Solid>, Obstacles, Grid<bool>) {
    let (lo, hi) = grid_bounds(world, flow);
    let obstacles = Obstacles::new(resolved.obstacles, lo, hi, OBSTACLE_REACH_M);
    let occupancy = Grid::occupancy(lo, hi, flow.resolution_m, &obstacles, flow.inflation_m, flow.obstacle_below_m);
    (resolved.solids, obstacles, occupancy)
}

fn build_instance(
    world: &World,
    seed: u64,
    resolved: Resolved,
    flow: &FlowConfig,
) -> Result<WorldInstance, WorldError> {
    let (solids, obstacles, occupancy) = obstacles_and_occupancy(world, resolved, flow);
    let cost = cost_map(&occupancy, &occupancy.distance_transform(), flow);
    let mut goals = Vec::with_capacity(world.goals.len());
    for g in &world.goals {
        let p = Point2::from(g.position);
        let field = FlowField::new(&cost, p).ok_or_else(|| WorldError::Invalid {
            item: format!("goal '{}'", g.name),
            reason: "outside the bounds".into(),
        })?;
        goals.push(GoalField { name: g.name.clone(), field });
    }
    let rooms = world
        .rooms
        .iter()
        .map(|r| {
            let polygon = room_polygon(r);
            RoomArea { name: r.name.clone(), area_m2: polygon_area(&polygon), polygon, density_scale: r.density_scale }
        })
        .collect();
    Ok(WorldInstance {
        name: world.name.clone(),
        seed,
        bounds_min: Point2::from(world.bounds.min),
        bounds_max: Point2::from(world.bounds.max),
        solids,
        obstacles,
        rooms,
        goals,
        robot_start: Point2::from(world.robot.position),
        robot_start_yaw_rad: world.robot.yaw_deg.to_radians(),
        tour: world.tour.waypoints.iter().map(|&w| Point2::from(w)).collect(),
        tour_repeat: world.tour.repeat,
        occupancy,
        cost,
        flow: *flow,
    })
}

/// The polygon of a room (a rectangle becomes its four corners).
pub(crate) fn room_polygon(r: &super::spec::Room) -> Vec<Point2<f64>> {
    match (&r.rect, &r.polygon) {
        (Some(rect), _) => vec![
            Point2::new(rect.min[0], rect.min[1]),
            Point2::new(rect.max[0], rect.min[1]),
            Point2::new(rect.max[0], rect.max[1]),
            Point2::new(rect.min[0], rect.max[1]),
        ],
        (None, Some(p)) => p.iter().map(|&v| Point2::from(v)).collect(),
        (None, None) => Vec::new(),
    }
}

impl WorldInstance {
    /// Static solids for the lidar.
    pub fn static_solids(&self) -> &[Solid] {
        &self.solids
    }

    /// True when `p` is inside the bounds and at least `margin_m` from every obstacle.
    pub fn is_free(&self, p: Point2<f64>, margin_m: f64) -> bool {
        p.x > self.bounds_min.x
            && p.y > self.bounds_min.y
            && p.x < self.bounds_max.x
            && p.y < self.bounds_max.y
            && self.obstacles.is_clear(p, margin_m)
    }

    /// Signed distance from `p` to the nearest obstacle footprint, m (brute force).
    pub fn distance_to_obstacles(&self, p: Point2<f64>) -> f64 {
        self.obstacles.nearest_brute(p).map_or(f64::INFINITY, |n| n.distance_m)
    }
}
