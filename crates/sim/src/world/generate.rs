//! Random rectangular worlds: a room with entrances and corridor stubs on its sides,
//! pillars, table slots, one goal per entrance plus an inner one, a robot start and a
//! tour. Every output passes [`World::validate`].

use super::spec::{CylinderItem, Goal, ItemCategory, Rect, RobotStart, Room, TableSlot, Tour, Wall, World};
use crate::error::WorldError;
use nalgebra::{Point2, Vector2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Ranges of the generated layouts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorParams {
    /// Room width range `[min, max]` along x, m. Default `[18, 35]`.
    pub size_x_m: [f64; 2],
    /// Room depth range along y, m. Default `[14, 25]`.
    pub size_y_m: [f64; 2],
    /// Number of entrances `[min, max]`. Default `[3, 5]`.
    pub entrances: [u32; 2],
    /// Entrance (doorway) width, m. Default 2.5.
    pub entrance_width_m: f64,
    /// Corridor stub length, m. Default 3.
    pub stub_length_m: f64,
    /// Number of pillars `[min, max]`. Default `[0, 6]`.
    pub pillars: [u32; 2],
    /// Number of table slots `[min, max]`. Default `[4, 12]`.
    pub table_slots: [u32; 2],
    /// Number of tour waypoints. Default 5.
    pub tour_points: u32,
    /// Table probability written into the world. Default 0.5.
    pub table_probability: f64,
}

impl Default for GeneratorParams {
    fn default() -> Self {
        GeneratorParams {
            size_x_m: [18.0, 35.0],
            size_y_m: [14.0, 25.0],
            entrances: [3, 5],
            entrance_width_m: 2.5,
            stub_length_m: 3.0,
            pillars: [0, 6],
            table_slots: [4, 12],
            tour_points: 5,
            table_probability: 0.5,
        }
    }
}

/// A random valid world; retries internal draws until one validates (at most 50 times).
pub fn generate_world(seed: u64, params: &GeneratorParams) -> Result<World, WorldError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut last = WorldError::Invalid { item: "generator".into(), reason: "no attempt".into() };
    for attempt in 0..50 {
        let w = draw(&mut rng, params, seed, attempt);
        match w.validate() {
            Ok(()) => return Ok(w),
            Err(e) => last = e,
        }
    }
    Err(last)
}

fn range_f(rng: &mut ChaCha8Rng, r: [f64; 2]) -> f64 {
    if r[1] > r[0] { rng.random_range(r[0]..r[1]) } else { r[0] }
}

pub(super) fn range_u(rng: &mut ChaCha8Rng, r: [u32; 2]) -> u32 {
    if r[1] > r[0] { rng.random_range(r[0]..=r[1]) } else { r[0] }
}

/// Discs kept free of new items.
pub(super) struct Reserved(pub(super) Vec<(Point2<f64>, f64)>);

impl Reserved {
    pub(super) fn free(&self, p: Point2<f64>, r: f64) -> bool {
        self.0.iter().all(|(c, rc)| (p - c).norm() > r + rc)
    }

    /// A free disc of radius `r` in the box `[lo, hi]` shrunk by 1 m (200 draws at most),
    /// reserved with `keep` metres more around it.
    pub(super) fn place(
        &mut self,
        rng: &mut ChaCha8Rng,
        lo: [f64; 2],
        hi: [f64; 2],
        r: f64,
        keep: f64,
    ) -> Option<Point2<f64>> {
        (0..200).find_map(|_| {
            let q = Point2::new(
                range_f(rng, [lo[0] + 1.0 + r, hi[0] - 1.0 - r]),
                range_f(rng, [lo[1] + 1.0 + r, hi[1] - 1.0 - r]),
            );
            self.free(q, r).then(|| {
                self.0.push((q, r + keep));
                q
            })
        })
    }
}

fn wall(name: String, a: Point2<f64>, b: Point2<f64>) -> Wall {
    Wall { name, from: [a.x, a.y], to: [b.x, b.y], thickness: 0.2, height: 3.0 }
}

fn draw(rng: &mut ChaCha8Rng, p: &GeneratorParams, seed: u64, attempt: u32) -> World {
    let (sx, sy) = (range_f(rng, p.size_x_m), range_f(rng, p.size_y_m));
    let (half_w, stub) = (p.entrance_width_m * 0.5, p.stub_length_m);
    // Side k: 0 south, 1 east, 2 north, 3 west; each side holds at most one entrance.
    let n_ent = range_u(rng, p.entrances).clamp(1, 4) as usize;
    let mut sides = [0usize, 1, 2, 3];
    for i in (1..4).rev() {
        sides.swap(i, rng.random_range(0..=i));
    }
    let mut openings: [Option<f64>; 4] = [None; 4];
    for &s in &sides[..n_ent] {
        let len = if s % 2 == 0 { sx } else { sy };
        openings[s] = Some(range_f(rng, [half_w + 1.5, len - half_w - 1.5]));
    }
    let corners = [Point2::new(0.0, 0.0), Point2::new(sx, 0.0), Point2::new(sx, sy), Point2::new(0.0, sy)];
    let (mut walls, mut goals, mut reserved) = (Vec::new(), Vec::new(), Reserved(Vec::new()));
    for s in 0..4 {
        let (a, b) = (corners[s], corners[(s + 1) % 4]);
        let Some(t) = openings[s] else {
            walls.push(wall(format!("side{s}"), a, b));
            continue;
        };
        let u = (b - a).normalize();
        let out = Vector2::new(u.y, -u.x);
        let (g0, g1) = (a + u * (t - half_w), a + u * (t + half_w));
        walls.push(wall(format!("side{s}_a"), a, g0));
        walls.push(wall(format!("side{s}_b"), g1, b));
        walls.push(wall(format!("stub{s}_a"), g0, g0 + out * stub));
        walls.push(wall(format!("stub{s}_b"), g1, g1 + out * stub));
        walls.push(wall(format!("stub{s}_end"), g0 + out * stub, g1 + out * stub));
        let mid = a + u * t;
        goals.push(Goal { name: format!("entrance{s}"), position: (mid + out * (stub * 0.5)).into() });
        for k in 0..4 {
            reserved.0.push((mid - out * (k as f64), 1.6));
        }
    }
    let inner = Point2::new(range_f(rng, [2.0, sx - 2.0]), range_f(rng, [2.0, sy - 2.0]));
    goals.push(Goal { name: "inner".into(), position: inner.into() });
    reserved.0.push((inner, 1.0));
    let robot = Point2::new(range_f(rng, [1.5, sx - 1.5]), range_f(rng, [1.5, sy - 1.5]));
    reserved.0.push((robot, 1.2));
    let mut place = |rng: &mut ChaCha8Rng, r: f64, keep: f64| reserved.place(rng, [0.0, 0.0], [sx, sy], r, keep);
    let cylinders = (0..range_u(rng, p.pillars))
        .filter_map(|k| {
            place(rng, 0.3, 0.8).map(|c| CylinderItem {
                name: format!("pillar{k}"),
                category: ItemCategory::Wall,
                center: c.into(),
                radius: 0.3,
                height: 3.0,
                z_min: 0.0,
            })
        })
        .collect();
    let table_slots = (0..range_u(rng, p.table_slots))
        .filter_map(|k| {
            let yaw_deg = if rng.random_bool(0.5) { 0.0 } else { 90.0 };
            place(rng, 1.0, 0.6).map(|c| TableSlot {
                name: format!("table{k}"),
                center: c.into(),
                yaw_deg,
                size: [1.2, 0.8],
                height: 0.75,
                chairs: 4,
                chair_probability: 0.85,
            })
        })
        .collect();
    let mut tour: Vec<[f64; 2]> = (0..p.tour_points).filter_map(|_| place(rng, 0.5, 0.0).map(Into::into)).collect();
    tour.push(robot.into());
    World {
        name: format!("generated_{seed}_{attempt}"),
        bounds: Rect { min: [-stub - 0.5, -stub - 0.5], max: [sx + stub + 0.5, sy + stub + 0.5] },
        walls,
        doors: Vec::new(),
        rooms: vec![Room {
            name: "room".into(),
            rect: Some(Rect { min: [0.0, 0.0], max: [sx, sy] }),
            polygon: None,
            density_scale: 1.0,
        }],
        boxes: Vec::new(),
        cylinders,
        table_slots,
        table_probability: p.table_probability,
        goals,
        robot: RobotStart { position: robot.into(), yaw_deg: range_f(rng, [-180.0, 180.0]) },
        tour: Tour { waypoints: tour, repeat: false },
    }
}
