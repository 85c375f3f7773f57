//! Generated floor plans beyond one rectangle: a lobby with columns and a corridor of small
//! rooms (offices), the same with the corridor turning (an L) or crossed by a second
//! corridor (a T), and the rectangular hall of [`super::generate_world`].
//!
//! A plan is a set of axis-aligned zones on a 0.5 m grid: the lobby and the corridors form
//! one open space; every room is closed by walls except for one doorway onto its corridor.
//! The walls are the grid edges between zones that are not open to each other, merged into
//! straight segments, so they never overlap; a few exterior stretches at corridor ends are
//! closed doors. Furniture stands against the walls as offices have it (a desk with its
//! chair facing into the room, its back edge 0.15 m from the wall), with meeting tables in
//! the lobby. Every output passes [`World::validate`]: goals in every room, the corridor ends
//! and the lobby, all reachable from the robot's start.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::Point2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::generate::{GeneratorParams, Reserved, generate_world, range_u};
use super::spec::{CylinderItem, Goal, ItemCategory, Rect, RobotStart, Room, TableSlot, Tour, Wall, World};
use crate::error::WorldError;

/// The grid of the plans, m.
const CELL_M: f64 = 0.5;
/// Doorway width of a room, cells (1.5 m).
const DOOR_CELLS: i32 = 3;
/// Wall thickness and height, m.
const WALL: (f64, f64) = (0.2, 3.0);
/// Height of a closed door, m.
const DOOR_HEIGHT_M: f64 = 2.1;

/// The shape of a generated plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FloorKind {
    /// One rectangular hall with entrances and corridor stubs ([`super::generate_world`]).
    Hall,
    /// A lobby and a straight corridor with rooms on both sides.
    Offices,
    /// A lobby and a corridor that turns by 90° (an L), rooms along both legs.
    L,
    /// A lobby and a corridor ending on a crossing corridor (a T), rooms along both.
    T,
}

impl FloorKind {
    /// Every kind, in the order `random:<seed>` draws from.
    pub const ALL: [FloorKind; 4] = [FloorKind::Hall, FloorKind::Offices, FloorKind::L, FloorKind::T];

    /// The kind's name in a world spec (`hall`, `offices`, `l`, `t`).
    pub fn name(self) -> &'static str {
        match self {
            FloorKind::Hall => "hall",
            FloorKind::Offices => "offices",
            FloorKind::L => "l",
            FloorKind::T => "t",
        }
    }

    /// The kind `random:<seed>` makes of `seed`.
    pub fn drawn(seed: u64) -> FloorKind {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0F10_0A4D);
        FloorKind::ALL[rng.random_range(0..FloorKind::ALL.len())]
    }

    /// The kind of a name (case ignored).
    pub fn parse(name: &str) -> Option<FloorKind> {
        FloorKind::ALL.into_iter().find(|k| k.name().eq_ignore_ascii_case(name))
    }
}

/// Ranges of the generated plans (cells of 0.5 m where the name says so).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FloorParams {
    /// Lobby width along x, m. Default `[10, 16]`.
    pub lobby_x_m: [f64; 2],
    /// Lobby depth along y, m. Default `[8, 13]`.
    pub lobby_y_m: [f64; 2],
    /// Corridor width, m. Default `[2, 3]`.
    pub corridor_width_m: [f64; 2],
    /// Length of a corridor leg, m. Default `[9, 15]`.
    pub corridor_length_m: [f64; 2],
    /// Room width along its corridor, m. Default `[3, 5]`.
    pub room_width_m: [f64; 2],
    /// Room depth away from its corridor, m. Default `[3, 5]`.
    pub room_depth_m: [f64; 2],
    /// Columns in the lobby `[min, max]`. Default `[2, 6]`.
    pub columns: [u32; 2],
    /// Desks against the walls of each room `[min, max]`. Default `[1, 2]`.
    pub desks_per_room: [u32; 2],
    /// Meeting tables standing free in the lobby `[min, max]`. Default `[2, 5]`.
    pub lobby_tables: [u32; 2],
    /// Closed doors on exterior walls `[min, max]`. Default `[1, 2]`.
    pub closed_doors: [u32; 2],
    /// Table probability written into the world. Default 0.5.
    pub table_probability: f64,
}

impl Default for FloorParams {
    fn default() -> Self {
        FloorParams {
            lobby_x_m: [10.0, 16.0],
            lobby_y_m: [8.0, 13.0],
            corridor_width_m: [2.0, 3.0],
            corridor_length_m: [9.0, 15.0],
            room_width_m: [3.0, 5.0],
            room_depth_m: [3.0, 5.0],
            columns: [2, 6],
            desks_per_room: [1, 2],
            lobby_tables: [2, 5],
            closed_doors: [1, 2],
            table_probability: 0.5,
        }
    }
}

/// A generated plan of `kind`; `None` draws the kind from the seed. Retries internal draws
/// until one validates (at most 50 times).
pub fn generate_floor(seed: u64, kind: Option<FloorKind>, params: &FloorParams) -> Result<World, WorldError> {
    let kind = kind.unwrap_or_else(|| FloorKind::drawn(seed));
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_F100);
    if kind == FloorKind::Hall {
        let hall = GeneratorParams { table_probability: params.table_probability, ..GeneratorParams::default() };
        return generate_world(seed, &hall);
    }
    let mut last = WorldError::Invalid { item: "floor plan generator".into(), reason: "no attempt".into() };
    for attempt in 0..50 {
        let w = draw(&mut rng, kind, params, seed, attempt);
        match w.validate() {
            Ok(()) => return Ok(w),
            Err(e) => last = e,
        }
    }
    Err(last)
}

/// The world of a generated spec: `random:<seed>` (the kind drawn from the seed) or
/// `random:<kind>:<seed>` (`hall`, `offices`, `l`, `t`), with its name (`random-<kind>-<seed>`);
/// `None` when `spec` is not a generated one.
pub fn generated_world(spec: &str) -> Option<Result<(String, World), WorldError>> {
    let rest = spec.strip_prefix("random:")?;
    let bad = |reason: String| WorldError::Invalid { item: format!("world '{spec}'"), reason };
    let (kind, seed) = match rest.split_once(':') {
        Some((k, s)) => match FloorKind::parse(k) {
            Some(k) => (Some(k), s),
            None => {
                let kinds: Vec<&str> = FloorKind::ALL.iter().map(|k| k.name()).collect();
                return Some(Err(bad(format!("no plan kind '{k}'; known: {}", kinds.join(", ")))));
            }
        },
        None => (None, rest),
    };
    let Ok(seed) = seed.parse::<u64>() else {
        return Some(Err(bad(format!("the seed '{seed}' must be an integer (random:<seed> or random:<kind>:<seed>)"))));
    };
    let kind = kind.unwrap_or_else(|| FloorKind::drawn(seed));
    Some(
        generate_floor(seed, Some(kind), &FloorParams::default())
            .map(|w| (format!("random-{}-{seed}", kind.name()), w)),
    )
}

/// A rectangle of cells `[x0, x1) × [y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Cells {
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
}

impl Cells {
    fn rect(&self) -> Rect {
        let m = |v: i32| f64::from(v) * CELL_M;
        Rect { min: [m(self.x0), m(self.y0)], max: [m(self.x1), m(self.y1)] }
    }

    fn centre(&self) -> Point2<f64> {
        Point2::new(f64::from(self.x0 + self.x1) * 0.5 * CELL_M, f64::from(self.y0 + self.y1) * 0.5 * CELL_M)
    }
}

/// Which side of a room its corridor is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    South,
    North,
    West,
    East,
}

impl Side {
    /// The inward normal of a wall on this side of a room.
    fn inward(self) -> [f64; 2] {
        match self {
            Side::South => [0.0, 1.0],
            Side::North => [0.0, -1.0],
            Side::West => [1.0, 0.0],
            Side::East => [-1.0, 0.0],
        }
    }
}

/// A zone of the plan: its cells, whether it is a room (closed but for its doorway), and
/// for a room the side of its doorway and the doorway's first cell along that side.
#[derive(Debug, Clone)]
struct Zone {
    name: String,
    cells: Cells,
    room: Option<(Side, i32)>,
}

fn cells_of(rng: &mut ChaCha8Rng, r: [f64; 2]) -> i32 {
    let (a, b) = ((r[0] / CELL_M).round() as i32, (r[1] / CELL_M).round() as i32);
    if b > a { rng.random_range(a..=b) } else { a }
}

/// Rooms of random widths along one side of a corridor span `[s0, s1)` (cells along the
/// corridor's axis); `make` turns (start, end, door cell) into the room's zone.
fn rooms_along(
    rng: &mut ChaCha8Rng,
    p: &FloorParams,
    s0: i32,
    s1: i32,
    make: &mut dyn FnMut(i32, i32, i32) -> Zone,
) -> Vec<Zone> {
    let (mut out, mut s) = (Vec::new(), s0);
    loop {
        let w = cells_of(rng, p.room_width_m);
        if s + w > s1 {
            break;
        }
        let door = s + rng.random_range(1..=(w - DOOR_CELLS - 1).max(1));
        out.push(make(s, s + w, door));
        s += w;
    }
    out
}

/// The zones of a plan: the lobby first, then the corridors, then the rooms.
fn layout(rng: &mut ChaCha8Rng, kind: FloorKind, p: &FloorParams) -> Vec<Zone> {
    let (lw, lh) = (cells_of(rng, p.lobby_x_m), cells_of(rng, p.lobby_y_m));
    let cw = cells_of(rng, p.corridor_width_m);
    let len = cells_of(rng, p.corridor_length_m);
    let depth = cells_of(rng, p.room_depth_m);
    let yc = rng.random_range(2..=(lh - cw - 2).max(2));
    let zone = |name: String, x0, y0, x1, y1, room| Zone { name, cells: Cells { x0, y0, x1, y1 }, room };
    let mut zones = vec![zone("lobby".into(), 0, 0, lw, lh, None)];
    // the first corridor leaves the lobby eastwards
    let (c1x0, c1x1) = (lw, lw + len);
    zones.push(zone("corridor1".into(), c1x0, yc, c1x1, yc + cw, None));
    let mut rooms = Vec::new();
    let mut n = 0;
    let mut name = || {
        n += 1;
        format!("room{n}")
    };
    // rooms south of corridor 1 (every kind), north of it (offices and T)
    let d = depth;
    rooms.extend(rooms_along(rng, p, c1x0, c1x1, &mut |a, b, door| {
        zone(name(), a, yc - d, b, yc, Some((Side::North, door)))
    }));
    let (c2x0, c2x1) = (c1x1, c1x1 + cw);
    match kind {
        FloorKind::Offices => {
            let top = yc + cw;
            rooms.extend(rooms_along(rng, p, c1x0, c1x1, &mut |a, b, door| {
                zone(name(), a, top, b, top + d, Some((Side::South, door)))
            }));
        }
        FloorKind::L => {
            // the corridor turns north at its end; rooms on both sides of the second leg
            let len2 = cells_of(rng, p.corridor_length_m);
            let (y0, y1) = (yc, yc + cw + len2);
            zones.push(zone("corridor2".into(), c2x0, y0, c2x1, y1, None));
            rooms.extend(rooms_along(rng, p, yc + cw, y1, &mut |a, b, door| {
                zone(name(), c2x1, a, c2x1 + d, b, Some((Side::West, door)))
            }));
            rooms.extend(rooms_along(rng, p, yc + cw, y1, &mut |a, b, door| {
                zone(name(), c2x0 - d, a, c2x0, b, Some((Side::East, door)))
            }));
        }
        FloorKind::T => {
            // a crossing corridor at the end, rooms north of corridor 1 and east of the crossing
            let half = cells_of(rng, p.corridor_length_m) / 2 + 2;
            let (y0, y1) = (yc - d - half, yc + cw + d + half);
            zones.push(zone("corridor2".into(), c2x0, y0, c2x1, y1, None));
            let top = yc + cw;
            rooms.extend(rooms_along(rng, p, c1x0, c1x1, &mut |a, b, door| {
                zone(name(), a, top, b, top + d, Some((Side::South, door)))
            }));
            rooms.extend(rooms_along(rng, p, y0, y1, &mut |a, b, door| {
                zone(name(), c2x1, a, c2x1 + d, b, Some((Side::West, door)))
            }));
        }
        FloorKind::Hall => {}
    }
    zones.extend(rooms);
    zones
}

/// Grid edges: horizontal ones at `y` from `x` to `x + 1`, vertical ones at `x` from `y` to `y + 1`.
#[derive(Default)]
struct Edges {
    horizontal: BTreeMap<i32, BTreeSet<i32>>,
    vertical: BTreeMap<i32, BTreeSet<i32>>,
}

impl Edges {
    /// Maximal runs of consecutive edges as segments `(from, to)` in metres.
    fn segments(&self) -> Vec<([f64; 2], [f64; 2])> {
        let mut out = Vec::new();
        let runs = |set: &BTreeSet<i32>| {
            let mut runs: Vec<(i32, i32)> = Vec::new();
            for &v in set {
                match runs.last_mut() {
                    Some(r) if r.1 == v => r.1 = v + 1,
                    _ => runs.push((v, v + 1)),
                }
            }
            runs
        };
        let m = |v: i32| f64::from(v) * CELL_M;
        for (&y, xs) in &self.horizontal {
            out.extend(runs(xs).into_iter().map(|(a, b)| ([m(a), m(y)], [m(b), m(y)])));
        }
        for (&x, ys) in &self.vertical {
            out.extend(runs(ys).into_iter().map(|(a, b)| ([m(x), m(a)], [m(x), m(b)])));
        }
        out
    }
}

/// The walls, the closed doors and the exterior door stretches of the zones.
fn walls_of(rng: &mut ChaCha8Rng, zones: &[Zone], closed_doors: u32) -> (Vec<Wall>, Vec<Wall>) {
    let mut owner: BTreeMap<(i32, i32), usize> = BTreeMap::new();
    for (k, z) in zones.iter().enumerate() {
        for x in z.cells.x0..z.cells.x1 {
            for y in z.cells.y0..z.cells.y1 {
                owner.entry((x, y)).or_insert(k);
            }
        }
    }
    // the open group of a zone: 0 for the lobby and corridors, 1 + k for room k
    let group = |k: usize| if zones[k].room.is_some() { 1 + k } else { 0 };
    // a room's doorway: the edges of its door cells on its corridor side
    let doorway = |k: usize, x: i32, y: i32, side: Side| -> bool {
        let Some((door_side, d)) = zones[k].room else { return false };
        let along = if matches!(side, Side::South | Side::North) { x } else { y };
        door_side == side && (d..d + DOOR_CELLS).contains(&along)
    };
    let (mut walls, mut exterior) = (Edges::default(), Vec::new());
    for (&(x, y), &k) in &owner {
        // (neighbour, side of this cell it is on, the edge as (horizontal?, line, position))
        let around = [
            ((x, y - 1), Side::South, (true, y, x)),
            ((x, y + 1), Side::North, (true, y + 1, x)),
            ((x - 1, y), Side::West, (false, x, y)),
            ((x + 1, y), Side::East, (false, x + 1, y)),
        ];
        for (n, side, (horizontal, line, pos)) in around {
            let wall = match owner.get(&n) {
                None => {
                    if zones[k].room.is_none() {
                        exterior.push((horizontal, line, pos));
                    }
                    true
                }
                // each shared edge once, from the zone listed first
                Some(&m) if m > k => {
                    group(m) != group(k) && !doorway(k, x, y, side) && !doorway(m, n.0, n.1, opposite(side))
                }
                Some(_) => false,
            };
            if wall {
                let set = if horizontal { &mut walls.horizontal } else { &mut walls.vertical };
                set.entry(line).or_default().insert(pos);
            }
        }
    }
    // closed doors: 1 m stretches of corridor and lobby exterior walls, away from corners
    let mut doors = Edges::default();
    let mut candidates: Vec<(bool, i32, i32)> = exterior
        .iter()
        .copied()
        .filter(|&(h, line, pos)| {
            let set = if h { &walls.horizontal } else { &walls.vertical };
            set.get(&line).is_some_and(|s| (pos - 2..pos + 4).all(|p| s.contains(&p)))
        })
        .collect();
    candidates.sort_unstable();
    for _ in 0..closed_doors {
        if candidates.is_empty() {
            break;
        }
        let (h, line, pos) = candidates.swap_remove(rng.random_range(0..candidates.len()));
        let set = if h { &mut walls.horizontal } else { &mut walls.vertical };
        let Some(s) = set.get_mut(&line) else { continue };
        if !(pos - 2..pos + 4).all(|p| s.contains(&p)) {
            continue;
        }
        for p in [pos, pos + 1] {
            s.remove(&p);
            let d = if h { &mut doors.horizontal } else { &mut doors.vertical };
            d.entry(line).or_default().insert(p);
        }
    }
    let make = |prefix: &str, segs: Vec<([f64; 2], [f64; 2])>, height: f64| -> Vec<Wall> {
        segs.into_iter()
            .enumerate()
            .map(|(i, (from, to))| Wall { name: format!("{prefix}{i}"), from, to, thickness: WALL.0, height })
            .collect()
    };
    (make("wall", walls.segments(), WALL.1), make("door", doors.segments(), DOOR_HEIGHT_M))
}

fn opposite(s: Side) -> Side {
    match s {
        Side::South => Side::North,
        Side::North => Side::South,
        Side::West => Side::East,
        Side::East => Side::West,
    }
}

/// The point `inside` metres into a room from the middle of its doorway (negative: out onto
/// its corridor).
fn inside_door(z: &Zone, inside: f64) -> Option<Point2<f64>> {
    let (side, d) = z.room?;
    let mid = f64::from(d) * CELL_M + f64::from(DOOR_CELLS) * CELL_M * 0.5;
    let r = z.cells.rect();
    let [nx, ny] = side.inward();
    Some(match side {
        Side::South => Point2::new(mid, r.min[1] + ny * inside),
        Side::North => Point2::new(mid, r.max[1] + ny * inside),
        Side::West => Point2::new(r.min[0] + nx * inside, mid),
        Side::East => Point2::new(r.max[0] + nx * inside, mid),
    })
}

fn draw(rng: &mut ChaCha8Rng, kind: FloorKind, p: &FloorParams, seed: u64, attempt: u32) -> World {
    let zones = layout(rng, kind, p);
    let n_doors = range_u(rng, p.closed_doors);
    let (walls, doors) = walls_of(rng, &zones, n_doors);
    let mut reserved = Reserved(Vec::new());
    let mut goals = Vec::new();
    let lobby = &zones[0];
    let lr = lobby.cells.rect();
    let robot = Point2::new(lr.min[0] + 2.0, lobby.cells.centre().y);
    reserved.0.push((robot, 1.5));
    goals.push(Goal { name: "lobby_centre".into(), position: lobby.cells.centre().into() });
    reserved.0.push((lobby.cells.centre(), 1.2));
    // corridor ends: 1 m from each end that is not the lobby's side
    for z in zones.iter().filter(|z| z.room.is_none() && z.name.starts_with("corridor")) {
        let r = z.cells.rect();
        let c = z.cells.centre();
        let ends = if r.max[0] - r.min[0] > r.max[1] - r.min[1] {
            vec![Point2::new(r.max[0] - 1.0, c.y)]
        } else {
            vec![Point2::new(c.x, r.min[1] + 1.0), Point2::new(c.x, r.max[1] - 1.0)]
        };
        for (i, e) in ends.into_iter().enumerate() {
            goals.push(Goal { name: format!("{}_end{i}", z.name), position: e.into() });
            reserved.0.push((e, 1.0));
        }
    }
    // every doorway, on both sides, stays clear; a room's goal is 1.2 m inside its door
    for z in zones.iter().filter(|z| z.room.is_some()) {
        for (k, off) in [-1.0, 1.2].into_iter().enumerate() {
            if let Some(q) = inside_door(z, off) {
                reserved.0.push((q, 1.1));
                if k == 1 {
                    goals.push(Goal { name: format!("{}_inside", z.name), position: q.into() });
                }
            }
        }
    }
    let mut table_slots = Vec::new();
    // desks against the walls of each room (not the door's wall), chair facing inwards
    for z in zones.iter().filter(|z| z.room.is_some()) {
        let Some((door_side, _)) = z.room else { continue };
        let r = z.cells.rect();
        for k in 0..range_u(rng, p.desks_per_room) {
            let sides: Vec<Side> =
                [Side::South, Side::North, Side::West, Side::East].into_iter().filter(|&s| s != door_side).collect();
            let side = sides[rng.random_range(0..sides.len())];
            let (size, gap) = ([1.2, 0.6], 0.1 + 0.15 + 0.3);
            let [nx, ny] = side.inward();
            let (along0, along1) = match side {
                Side::South | Side::North => (r.min[0] + 0.9, r.max[0] - 0.9),
                Side::West | Side::East => (r.min[1] + 0.9, r.max[1] - 0.9),
            };
            if along1 <= along0 {
                continue;
            }
            let t = rng.random_range(along0..along1);
            let c = match side {
                Side::South => Point2::new(t, r.min[1] + gap * ny),
                Side::North => Point2::new(t, r.max[1] + gap * ny),
                Side::West => Point2::new(r.min[0] + gap * nx, t),
                Side::East => Point2::new(r.max[0] + gap * nx, t),
            };
            if !reserved.free(c, 0.7) {
                continue;
            }
            reserved.0.push((c, 0.8));
            let yaw_deg = match side {
                Side::South => 0.0,
                Side::North => 180.0,
                Side::West => -90.0,
                Side::East => 90.0,
            };
            table_slots.push(TableSlot {
                name: format!("{}_desk{k}", z.name),
                center: c.into(),
                yaw_deg,
                size,
                height: 0.75,
                chairs: 1,
                chair_probability: 0.85,
            });
        }
    }
    let mut place = |rng: &mut ChaCha8Rng, r: f64, keep: f64| reserved.place(rng, lr.min, lr.max, r, keep);
    let cylinders: Vec<CylinderItem> = (0..range_u(rng, p.columns))
        .filter_map(|k| {
            place(rng, 0.3, 0.8).map(|c| CylinderItem {
                name: format!("column{k}"),
                category: ItemCategory::Wall,
                center: c.into(),
                radius: 0.3,
                height: WALL.1,
                z_min: 0.0,
            })
        })
        .collect();
    for k in 0..range_u(rng, p.lobby_tables) {
        let yaw_deg = if rng.random_bool(0.5) { 0.0 } else { 90.0 };
        if let Some(c) = place(rng, 1.0, 0.6) {
            table_slots.push(TableSlot {
                name: format!("lobby_table{k}"),
                center: c.into(),
                yaw_deg,
                size: [1.2, 0.8],
                height: 0.75,
                chairs: 4,
                chair_probability: 0.85,
            });
        }
    }
    // the tour: lobby, then every goal in plan order (corridors, then rooms), then back
    let mut tour: Vec<[f64; 2]> = goals.iter().map(|g| g.position).collect();
    tour.push(robot.into());
    let rooms = zones
        .iter()
        .map(|z| Room {
            name: z.name.clone(),
            rect: Some(z.cells.rect()),
            polygon: None,
            density_scale: if z.room.is_some() { 0.5 } else { 1.0 },
        })
        .collect();
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for z in &zones {
        let r = z.cells.rect();
        for a in 0..2 {
            lo[a] = lo[a].min(r.min[a]);
            hi[a] = hi[a].max(r.max[a]);
        }
    }
    World {
        name: format!("{}_{seed}_{attempt}", kind.name()),
        bounds: Rect { min: [lo[0] - 1.5, lo[1] - 1.5], max: [hi[0] + 1.5, hi[1] + 1.5] },
        walls,
        doors,
        rooms,
        boxes: Vec::new(),
        cylinders,
        table_slots,
        table_probability: p.table_probability,
        goals,
        robot: RobotStart { position: robot.into(), yaw_deg: 0.0 },
        tour: Tour { waypoints: tour, repeat: false },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_parse_by_name() {
        for k in FloorKind::ALL {
            assert_eq!(FloorKind::parse(k.name()), Some(k));
            assert_eq!(FloorKind::parse(&k.name().to_uppercase()), Some(k));
        }
        assert_eq!(FloorKind::parse("maze"), None);
    }

    #[test]
    fn merged_edges_are_maximal_runs() {
        let mut e = Edges::default();
        e.horizontal.entry(2).or_default().extend([0, 1, 2, 5, 6]);
        e.vertical.entry(-1).or_default().extend([3]);
        let s = e.segments();
        assert_eq!(s, [([0.0, 1.0], [1.5, 1.0]), ([2.5, 1.0], [3.5, 1.0]), ([-0.5, 1.5], [-0.5, 2.0])]);
    }
}
