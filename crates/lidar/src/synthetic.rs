//! A synthetic atrium for benchmarks and tests: a 25 × 20 m room with walls and pillars,
//! round tables with four chairs each, and pedestrians walking straight lines that bounce
//! off the walls, seen by a sensor driving a circle. Everything is a pure function of
//! the seed and the time, so it serves as a [`SceneAtTime`] oracle.

use crate::body::{BodyState, body_solids, gait_phase_rate};
use crate::geom::{Shape, Solid};
use crate::scan::SceneAtTime;
use foresee_core::{Iso3, SimCategory};
use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Room size along x and y, metres.
pub const ROOM_M: [f64; 2] = [25.0, 20.0];
const WALL_HEIGHT_M: f64 = 3.0;
const WALL_THICKNESS_M: f64 = 0.2;

/// The static solids of the atrium: 4 walls, 6 pillars, `tables` round tables (3 solids
/// each) with 4 chairs each (6 solids per chair). The room spans `[0, 25] × [0, 20]`.
pub fn atrium_statics(tables: usize, seed: u64) -> Vec<Solid> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    let [lx, ly] = ROOM_M;
    let wall = |c: [f64; 2], h: [f64; 2]| Solid {
        shape: Shape::Box {
            center: Point3::new(c[0], c[1], 0.5 * WALL_HEIGHT_M),
            half_extents: Vector3::new(h[0], h[1], 0.5 * WALL_HEIGHT_M),
            yaw_rad: 0.0,
        },
        category: SimCategory::Wall,
        owner: u32::MAX,
    };
    let t = 0.5 * WALL_THICKNESS_M;
    out.push(wall([0.5 * lx, -t], [0.5 * lx + 2.0 * t, t]));
    out.push(wall([0.5 * lx, ly + t], [0.5 * lx + 2.0 * t, t]));
    out.push(wall([-t, 0.5 * ly], [t, 0.5 * ly]));
    out.push(wall([lx + t, 0.5 * ly], [t, 0.5 * ly]));
    for i in 0..6 {
        let (x, y) = (lx * (1.0 + (i % 3) as f64) / 4.0, ly * (1.0 + (i / 3) as f64) / 3.0);
        let shape = Shape::Cylinder { center_xy: [x, y], radius: 0.3, z_min: 0.0, z_max: WALL_HEIGHT_M };
        out.push(Solid { shape, category: SimCategory::Wall, owner: u32::MAX });
    }
    let cols = ((tables as f64 * lx / ly).sqrt().ceil() as usize).max(1);
    let rows = tables.div_ceil(cols).max(1);
    for k in 0..tables {
        let owner = k as u32;
        let x = lx * ((k % cols) as f64 + 0.5) / cols as f64 + rng.random_range(-0.3..0.3);
        let y = ly * ((k / cols) as f64 + 0.5) / rows as f64 + rng.random_range(-0.3..0.3);
        let table = |shape| Solid { shape, category: SimCategory::Table, owner };
        out.push(table(Shape::Cylinder { center_xy: [x, y], radius: 0.45, z_min: 0.72, z_max: 0.75 }));
        out.push(table(Shape::Cylinder { center_xy: [x, y], radius: 0.04, z_min: 0.03, z_max: 0.72 }));
        out.push(table(Shape::Cylinder { center_xy: [x, y], radius: 0.25, z_min: 0.0, z_max: 0.03 }));
        let yaw0: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        for j in 0..4 {
            let yaw = yaw0 + j as f64 * std::f64::consts::FRAC_PI_2;
            chair(&mut out, [x + 0.65 * yaw.cos(), y + 0.65 * yaw.sin()], yaw, 1000 + 4 * owner + j);
        }
    }
    out
}

/// A chair at `xy` whose back is away from `yaw` direction's origin (facing the table).
fn chair(out: &mut Vec<Solid>, xy: [f64; 2], yaw: f64, owner: u32) {
    let (s, c) = yaw.sin_cos();
    let at = |fx: f64, fy: f64| [xy[0] + c * fx - s * fy, xy[1] + s * fx + c * fy];
    let mut push = |shape| out.push(Solid { shape, category: SimCategory::Chair, owner });
    push(Shape::Box {
        center: Point3::new(xy[0], xy[1], 0.45),
        half_extents: Vector3::new(0.22, 0.22, 0.025),
        yaw_rad: yaw,
    });
    let b = at(0.2, 0.0);
    push(Shape::Box {
        center: Point3::new(b[0], b[1], 0.7),
        half_extents: Vector3::new(0.02, 0.22, 0.22),
        yaw_rad: yaw,
    });
    for (fx, fy) in [(0.19, 0.19), (0.19, -0.19), (-0.19, 0.19), (-0.19, -0.19)] {
        let p = at(fx, fy);
        push(Shape::Cylinder { center_xy: p, radius: 0.015, z_min: 0.0, z_max: 0.425 });
    }
}

/// One pedestrian of [`Atrium`]: a straight walk bouncing off the room's walls.
#[derive(Debug, Clone, Copy)]
struct Walker {
    start: [f64; 2],
    velocity: [f64; 2],
    height_m: f64,
    phase0: f64,
}

/// Reflects `x0 + v·t` into `[lo, hi]` (a triangle wave); returns position and velocity sign.
fn bounce(x0: f64, v: f64, t: f64, lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    let u = (x0 - lo + v * t).rem_euclid(2.0 * span);
    if u <= span { (lo + u, 1.0) } else { (lo + 2.0 * span - u, -1.0) }
}

/// The atrium scene: static solids for a [`crate::Bvh`], walking people and a sensor on a
/// circle of radius 4 m around the room centre at `sensor_speed_mps` (counter-clockwise),
/// 0.577 m above the floor, facing along its motion.
#[derive(Debug, Clone)]
pub struct Atrium {
    walkers: Vec<Walker>,
    /// Speed of the sensor along its circle, m/s.
    pub sensor_speed_mps: f64,
}

impl Atrium {
    /// `people` pedestrians with speeds N(0.9, 0.2) m/s clamped to [0.3, 1.5] (the Flow
    /// Follower speeds of network-annotation-sim §9.1) and heights U(1.6, 1.9) m.
    pub fn new(people: usize, sensor_speed_mps: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let walkers = (0..people)
            .map(|_| {
                let speed = (0.9 + 0.2 * gauss(&mut rng)).clamp(0.3, 1.5);
                let dir: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                Walker {
                    start: [rng.random_range(0.5..ROOM_M[0] - 0.5), rng.random_range(0.5..ROOM_M[1] - 0.5)],
                    velocity: [speed * dir.cos(), speed * dir.sin()],
                    height_m: rng.random_range(1.6..1.9),
                    phase0: rng.random_range(0.0..std::f64::consts::TAU),
                }
            })
            .collect();
        Atrium { walkers, sensor_speed_mps }
    }

    /// The body of every pedestrian at `t_s`.
    pub fn bodies(&self, t_s: f64) -> impl Iterator<Item = BodyState> + '_ {
        self.walkers.iter().map(move |w| {
            let (x, sx) = bounce(w.start[0], w.velocity[0], t_s, 0.4, ROOM_M[0] - 0.4);
            let (y, sy) = bounce(w.start[1], w.velocity[1], t_s, 0.4, ROOM_M[1] - 0.4);
            let speed = w.velocity[0].hypot(w.velocity[1]);
            BodyState {
                position_xy: [x, y],
                heading_rad: (sy * w.velocity[1]).atan2(sx * w.velocity[0]),
                height_m: w.height_m,
                gait_phase_rad: w.phase0 + gait_phase_rate(w.height_m, speed) * t_s,
                speed_mps: speed,
            }
        })
    }
}

/// A standard normal sample (Box–Muller), enough for fixtures.
fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl SceneAtTime for Atrium {
    fn world_from_sensor(&self, t_s: f64) -> Iso3 {
        let radius = 4.0;
        let a = self.sensor_speed_mps / radius * t_s;
        let p = [0.5 * ROOM_M[0] + radius * a.cos(), 0.5 * ROOM_M[1] + radius * a.sin(), 0.539 + 0.0377];
        let yaw = a + std::f64::consts::FRAC_PI_2;
        Iso3::from_parts(Translation3::new(p[0], p[1], p[2]), UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw))
    }

    fn dynamic_solids(&self, t_s: f64, out: &mut Vec<Solid>) {
        for (i, b) in self.bodies(t_s).enumerate() {
            body_solids(&b, SimCategory::MovingPerson, i as u32, out);
        }
    }
}
