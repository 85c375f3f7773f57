//! Checks of a world description, each failure naming the item at fault.

use super::furniture::{Tables, resolve};
use super::instance::{grid_bounds, obstacles_and_occupancy, room_polygon};
use super::spec::{Wall, World};
use crate::error::WorldError;
use crate::flow::FlowConfig;
use crate::geom2::polygon_area;
use nalgebra::Point2;
use std::collections::HashSet;

/// Robot radius used to check the start and tour points, m (Jackal footprint, §9.3).
const ROBOT_RADIUS_M: f64 = 0.35;

impl World {
    /// Parses a TOML world and validates it; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<World, WorldError> {
        let world: World =
            toml::from_str(text).map_err(|e| WorldError::Parse { file: file.to_string(), message: e.to_string() })?;
        world.validate()?;
        Ok(world)
    }

    /// The world as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Checks numbers, names, wall overlaps, and (with every table slot filled, so that
    /// any seed is fine) goals, robot start and tour against the obstacles.
    pub fn validate(&self) -> Result<(), WorldError> {
        self.check_numbers()?;
        self.check_names()?;
        check_wall_overlaps(self.walls.iter().chain(&self.doors))?;
        if self.goals.len() < 2 {
            return Err(WorldError::TooFewGoals { count: self.goals.len() });
        }
        self.check_placements()
    }

    fn check_numbers(&self) -> Result<(), WorldError> {
        let mut c = Checker::default();
        c.item("bounds".into()).finite("min", &self.bounds.min).finite("max", &self.bounds.max);
        if c.err.is_none() && (self.bounds.max[0] <= self.bounds.min[0] || self.bounds.max[1] <= self.bounds.min[1]) {
            c.invalid("bounds", "max must exceed min on both axes");
        }
        c.item("table_probability".into()).unit("table_probability", self.table_probability);
        for (k, w) in self
            .walls
            .iter()
            .enumerate()
            .map(|(k, w)| (format!("walls[{k}] '{}'", w.name), w))
            .chain(self.doors.iter().enumerate().map(|(k, w)| (format!("doors[{k}] '{}'", w.name), w)))
        {
            c.item(k)
                .finite("from", &w.from)
                .finite("to", &w.to)
                .positive("thickness", w.thickness)
                .positive("height", w.height);
        }
        for (k, b) in self.boxes.iter().enumerate() {
            c.item(format!("boxes[{k}] '{}'", b.name))
                .finite("center", &b.center)
                .finite("yaw_deg", &[b.yaw_deg])
                .finite("z_min", &[b.z_min]);
            c.positive("size", b.size[0]).positive("size", b.size[1]).positive("size", b.size[2]);
        }
        for (k, y) in self.cylinders.iter().enumerate() {
            c.item(format!("cylinders[{k}] '{}'", y.name))
                .finite("center", &y.center)
                .finite("z_min", &[y.z_min])
                .positive("radius", y.radius)
                .positive("height", y.height);
        }
        for (k, t) in self.table_slots.iter().enumerate() {
            c.item(format!("table_slots[{k}] '{}'", t.name))
                .finite("center", &t.center)
                .finite("yaw_deg", &[t.yaw_deg]);
            c.positive("size", t.size[0])
                .positive("size", t.size[1])
                .positive("height", t.height)
                .unit("chair_probability", t.chair_probability);
        }
        for (k, g) in self.goals.iter().enumerate() {
            c.item(format!("goals[{k}] '{}'", g.name)).finite("position", &g.position);
        }
        c.item("robot".into()).finite("position", &self.robot.position).finite("yaw_deg", &[self.robot.yaw_deg]);
        for (k, w) in self.tour.waypoints.iter().enumerate() {
            c.item(format!("tour.waypoints[{k}]")).finite("waypoints", w);
        }
        for (k, r) in self.rooms.iter().enumerate() {
            let item = format!("rooms[{k}] '{}'", r.name);
            c.item(item.clone()).positive("density_scale", r.density_scale);
            if let Some(rect) = &r.rect {
                c.finite("rect", &rect.min).finite("rect", &rect.max);
            }
            for v in r.polygon.iter().flatten() {
                c.finite("polygon", v);
            }
            if c.err.is_none() {
                match (&r.rect, &r.polygon) {
                    (Some(_), Some(_)) | (None, None) => c.invalid(&item, "give exactly one of 'rect' and 'polygon'"),
                    _ if polygon_area(&room_polygon(r)) <= 0.0 => c.invalid(&item, "the room has no area"),
                    _ => {}
                }
            }
        }
        c.err.map_or(Ok(()), Err)
    }

    fn check_names(&self) -> Result<(), WorldError> {
        let mut seen = HashSet::new();
        let names = (self.walls.iter().chain(&self.doors).map(|w| &w.name))
            .chain(self.rooms.iter().map(|r| &r.name))
            .chain(self.boxes.iter().map(|b| &b.name))
            .chain(self.cylinders.iter().map(|c| &c.name))
            .chain(self.table_slots.iter().map(|t| &t.name))
            .chain(self.goals.iter().map(|g| &g.name));
        for n in names {
            if !seen.insert(n.as_str()) {
                return Err(WorldError::DuplicateName { name: n.clone() });
            }
        }
        Ok(())
    }

    fn check_placements(&self) -> Result<(), WorldError> {
        let flow = FlowConfig::default();
        let (solids, obstacles, occ) = obstacles_and_occupancy(self, resolve(self, Tables::All), &flow);
        drop(solids);
        let name_at = |p: Point2<f64>| {
            obstacles.nearest_brute(p).map(|n| obstacles.items()[n.index].name.clone()).unwrap_or_default()
        };
        let (lo, hi) = grid_bounds(self, &flow);
        let inside = |p: Point2<f64>| p.x > lo.x && p.y > lo.y && p.x < hi.x && p.y < hi.y;
        for g in &self.goals {
            let p = Point2::from(g.position);
            if !inside(p) {
                return Err(WorldError::Invalid {
                    item: format!("goal '{}'", g.name),
                    reason: "outside the bounds".into(),
                });
            }
            if occ.cell_of(p).is_none_or(|(i, j)| occ.data[occ.idx(i, j)]) {
                return Err(WorldError::GoalInObstacle { goal: g.name.clone(), obstacle: name_at(p) });
            }
        }
        let in_bounds = |p: Point2<f64>| {
            p.x > self.bounds.min[0] && p.y > self.bounds.min[1] && p.x < self.bounds.max[0] && p.y < self.bounds.max[1]
        };
        if !in_bounds(Point2::from(self.robot.position)) {
            return Err(WorldError::Invalid { item: "robot".into(), reason: "the start is outside the bounds".into() });
        }
        if let Some(k) = self.tour.waypoints.iter().position(|w| !in_bounds(Point2::from(*w))) {
            return Err(WorldError::Invalid {
                item: format!("tour.waypoints[{k}]"),
                reason: "outside the bounds".into(),
            });
        }
        let blocked = |p: Point2<f64>| {
            obstacles
                .nearest_brute(p)
                .filter(|n| n.distance_m < ROBOT_RADIUS_M)
                .map(|n| obstacles.items()[n.index].name.clone())
        };
        if let Some(obstacle) = blocked(Point2::from(self.robot.position)) {
            return Err(WorldError::RobotStartInObstacle { obstacle });
        }
        // Goals must be reachable from the robot's start: the free region it stands in, not
        // the largest one (outside a building that does not fill its bounds, the largest
        // free region can be the outdoors).
        let comps = occ.components();
        let label_at =
            |p: Point2<f64>| comps.cell_of(p).map(|(i, j)| comps.data[comps.idx(i, j)]).filter(|&l| l != u32::MAX);
        let start = label_at(Point2::from(self.robot.position)).or_else(|| {
            // a start on an inflated cell (its disc is clear): the largest region
            let mut sizes = std::collections::BTreeMap::<u32, usize>::new();
            for &l in comps.data.iter().filter(|&&l| l != u32::MAX) {
                *sizes.entry(l).or_default() += 1;
            }
            sizes.iter().max_by_key(|&(l, n)| (*n, std::cmp::Reverse(*l))).map(|(l, _)| *l)
        });
        for g in &self.goals {
            if label_at(Point2::from(g.position)) != start {
                return Err(WorldError::GoalUnreachable { goal: g.name.clone() });
            }
        }
        for (index, w) in self.tour.waypoints.iter().enumerate() {
            if let Some(obstacle) = blocked(Point2::from(*w)) {
                return Err(WorldError::WaypointInObstacle { index, obstacle });
            }
        }
        Ok(())
    }
}

/// Collinear walls whose segments share more than a point.
fn check_wall_overlaps<'a>(walls: impl Iterator<Item = &'a Wall>) -> Result<(), WorldError> {
    let walls: Vec<&Wall> = walls.collect();
    for (i, a) in walls.iter().enumerate() {
        for b in &walls[i + 1..] {
            if collinear_overlap(a, b) {
                return Err(WorldError::OverlappingWalls { a: a.name.clone(), b: b.name.clone() });
            }
        }
    }
    Ok(())
}

fn collinear_overlap(a: &Wall, b: &Wall) -> bool {
    let (a0, a1) = (Point2::from(a.from), Point2::from(a.to));
    let (b0, b1) = (Point2::from(b.from), Point2::from(b.to));
    let d = a1 - a0;
    let len = d.norm();
    if len < 1e-9 {
        return false;
    }
    let u = d / len;
    let off = |p: Point2<f64>| (p - a0).perp(&u).abs();
    if off(b0) > 1e-6 || off(b1) > 1e-6 {
        return false;
    }
    let (t0, t1) = ((b0 - a0).dot(&u), (b1 - a0).dot(&u));
    let (lo, hi) = (t0.min(t1), t0.max(t1));
    hi.min(len) - lo.max(0.0) > 1e-6
}

/// Accumulates the first numeric error.
#[derive(Default)]
struct Checker {
    item: String,
    err: Option<WorldError>,
}

impl Checker {
    fn item(&mut self, item: String) -> &mut Self {
        self.item = item;
        self
    }
    fn set(&mut self, e: WorldError) {
        if self.err.is_none() {
            self.err = Some(e);
        }
    }
    fn finite(&mut self, field: &'static str, v: &[f64]) -> &mut Self {
        if v.iter().any(|x| !x.is_finite()) {
            self.set(WorldError::NonFinite { item: self.item.clone(), field });
        }
        self
    }
    fn positive(&mut self, field: &'static str, v: f64) -> &mut Self {
        if !v.is_finite() {
            self.set(WorldError::NonFinite { item: self.item.clone(), field });
        } else if v <= 0.0 {
            self.set(WorldError::NegativeSize { item: self.item.clone(), field, value: v });
        }
        self
    }
    fn unit(&mut self, field: &'static str, v: f64) -> &mut Self {
        if !v.is_finite() {
            self.set(WorldError::NonFinite { item: self.item.clone(), field });
        } else if !(0.0..=1.0).contains(&v) {
            self.set(WorldError::Invalid {
                item: self.item.clone(),
                reason: format!("'{field}' must be a probability in [0, 1], got {v}"),
            });
        }
        self
    }
    fn invalid(&mut self, item: &str, reason: &str) {
        self.set(WorldError::Invalid { item: item.to_string(), reason: reason.to_string() });
    }
}
