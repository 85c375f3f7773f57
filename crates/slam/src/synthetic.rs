//! Synthetic indoor scenes and spinning-lidar scans for tests and benchmarks: the workspace's
//! one minimal ray–box caster (axis-aligned boxes, some moving at constant velocity, inside a
//! room), used by SLAM's tests and benchmarks and, through a thin adapter, by PointRay's
//! (`crates/ray/tests/support/scene.rs`). The simulator's lidar (`foresee-lidar`: solids,
//! BVH, articulated people) replaces it for recorded sessions.

use foresee_core::{Iso3, PointCloud};
use nalgebra::{Point3, Vector3};
use rand::{Rng, RngExt};

/// An axis-aligned box, `min < max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner, m.
    pub min: [f64; 3],
    /// Upper corner, m.
    pub max: [f64; 3],
}

impl Aabb {
    /// Slab test: (entry, exit) distances along the ray, if it meets the box.
    fn slabs(&self, o: &Point3<f64>, inv_d: &Vector3<f64>) -> Option<(f64, f64)> {
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        for k in 0..3 {
            let a = (self.min[k] - o[k]) * inv_d[k];
            let b = (self.max[k] - o[k]) * inv_d[k];
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            t0 = t0.max(lo);
            t1 = t1.min(hi);
        }
        (t1 >= t0.max(0.0)).then_some((t0, t1))
    }
}

/// A box moving at constant velocity: `start` shifted by `velocity·t` at scene time `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingBox {
    /// The box at t = 0.
    pub start: Aabb,
    /// Velocity, m/s.
    pub velocity: [f64; 3],
}

impl MovingBox {
    /// The box at scene time `t_s`.
    pub fn at(&self, t_s: f64) -> Aabb {
        let (a, v) = (self.start, self.velocity);
        Aabb { min: [0, 1, 2].map(|k| a.min[k] + v[k] * t_s), max: [0, 1, 2].map(|k| a.max[k] + v[k] * t_s) }
    }
}

/// A room (seen from inside) with solid boxes in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The room; rays end on its inside faces. Its floor should be at z = 0. A room larger than
    /// the lidar's range leaves only the boxes visible.
    pub room: Aabb,
    /// Obstacles; rays end on their outside faces.
    pub boxes: Vec<Aabb>,
    /// Moving obstacles.
    pub moving: Vec<MovingBox>,
}

impl Scene {
    /// A 24 × 16 × 3 m hall with a central 10 × 6 m block (robots loop around it), pillars,
    /// tables and cabinets of various sizes (enough structure for all 6 DoF).
    pub fn indoor() -> Self {
        let b = |min: [f64; 3], max: [f64; 3]| Aabb { min, max };
        Scene {
            room: b([-12.0, -8.0, 0.0], [12.0, 8.0, 3.0]),
            boxes: vec![
                b([-5.0, -3.0, 0.0], [5.0, 3.0, 3.0]),
                b([-10.5, -7.0, 0.0], [-10.0, -6.5, 3.0]),
                b([9.0, 6.0, 0.0], [9.6, 6.6, 3.0]),
                b([8.0, -7.5, 0.0], [11.5, -6.8, 1.9]),
                b([-11.5, 4.0, 0.0], [-10.8, 7.0, 1.2]),
                b([-2.0, 6.4, 0.7], [1.0, 7.4, 0.78]),
                b([-1.9, 6.5, 0.0], [-1.8, 6.6, 0.7]),
                b([0.8, 7.2, 0.0], [0.9, 7.3, 0.7]),
                b([8.5, 1.0, 0.0], [9.2, 1.7, 0.9]),
                b([-9.5, -1.5, 0.0], [-8.8, -0.4, 1.5]),
                b([2.0, -7.2, 0.0], [3.1, -6.4, 0.5]),
                b([-3.0, -7.6, 1.0], [-1.0, -7.2, 2.2]),
            ],
            moving: Vec::new(),
        }
    }

    /// Distance to the first surface along a unit ray, or `None` (the moving boxes at t = 0).
    pub fn cast(&self, o: &Point3<f64>, d: &Vector3<f64>, max_range: f64) -> Option<f64> {
        self.cast_at(0.0, o, d, max_range)
    }

    /// Distance to the first surface along a unit ray at scene time `t_s`, or `None`.
    pub fn cast_at(&self, t_s: f64, o: &Point3<f64>, d: &Vector3<f64>, max_range: f64) -> Option<f64> {
        let inv = Vector3::new(1.0 / d.x, 1.0 / d.y, 1.0 / d.z);
        let mut best = self.room.slabs(o, &inv).map(|(_, t1)| t1).unwrap_or(f64::INFINITY);
        let moving = self.moving.iter().map(|m| m.at(t_s));
        for b in self.boxes.iter().copied().chain(moving) {
            if let Some((t0, _)) = b.slabs(o, &inv)
                && t0 > 1e-6
                && t0 < best
            {
                best = t0;
            }
        }
        (best.is_finite() && best <= max_range).then_some(best)
    }
}

/// A spinning multi-beam lidar.
#[derive(Debug, Clone, PartialEq)]
pub struct Lidar {
    /// Beam elevations, rad, ascending (ring 0 = lowest).
    pub elevations: Vec<f64>,
    /// Firings per revolution.
    pub columns: usize,
    /// Revolution period, s.
    pub period_s: f64,
    /// Maximum range, m.
    pub max_range_m: f64,
    /// Gaussian range noise σ, m.
    pub range_noise_m: f64,
    /// Azimuth of column 0, rad (−π: the first column looks backwards).
    pub azimuth_offset_rad: f64,
}

impl Lidar {
    /// HDL-32E-like: 32 beams from −30.67° to +10.67°, 10 Hz.
    pub fn hdl32(columns: usize) -> Self {
        Lidar::uniform(32, -30.67, 10.67, columns)
    }

    /// `rings` beams evenly spread between two elevations (degrees), 10 Hz, 40 m range.
    pub fn uniform(rings: usize, lo_deg: f64, hi_deg: f64, columns: usize) -> Self {
        let elevations = (0..rings)
            .map(|i| (lo_deg + (hi_deg - lo_deg) * i as f64 / (rings.max(2) - 1) as f64).to_radians())
            .collect();
        Lidar {
            elevations,
            columns,
            period_s: 0.1,
            max_range_m: 40.0,
            range_noise_m: 0.0,
            azimuth_offset_rad: -std::f64::consts::PI,
        }
    }

    /// Beams at the given elevations (degrees, ascending), 10 Hz, 40 m range, no noise.
    pub fn from_degrees(elevations_deg: &[f64], columns: usize) -> Self {
        Lidar {
            elevations: elevations_deg.iter().map(|e| e.to_radians()).collect(),
            ..Lidar::uniform(2, 0.0, 1.0, columns)
        }
    }

    /// One revolution starting at `t_start_s` (the frame stamp): firing column `c` happens at
    /// `t_start_s + c/columns · period`. `world_from_sensor(t)` gives the sensor pose at time `t`.
    /// Points are in the sensor frame at their firing time (so a moving sensor gives a
    /// distorted scan), with `ring` and `time_s` (relative to `t_start_s`).
    pub fn scan<R: Rng + ?Sized>(
        &self,
        scene: &Scene,
        t_start_s: f64,
        world_from_sensor: impl Fn(f64) -> Iso3,
        rng: &mut R,
    ) -> PointCloud {
        let n = self.columns * self.elevations.len();
        let mut c = PointCloud::with_capacity(n);
        let mut ring = Vec::with_capacity(n);
        let mut time = Vec::with_capacity(n);
        for col in 0..self.columns {
            let dt = col as f64 / self.columns as f64 * self.period_s;
            let pose = world_from_sensor(t_start_s + dt);
            let az = 2.0 * std::f64::consts::PI * col as f64 / self.columns as f64 + self.azimuth_offset_rad;
            for (r, &el) in self.elevations.iter().enumerate() {
                let d_s = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
                let d_w = pose.rotation * d_s;
                let o = Point3::from(pose.translation.vector);
                let Some(mut range) = scene.cast_at(t_start_s + dt, &o, &d_w, self.max_range_m) else {
                    continue;
                };
                if self.range_noise_m > 0.0 {
                    // Box–Muller
                    let (u1, u2): (f64, f64) = (rng.random::<f64>().max(1e-12), rng.random());
                    range += self.range_noise_m * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
                }
                let p = d_s * range;
                c.x.push(p.x as f32);
                c.y.push(p.y as f32);
                c.z.push(p.z as f32);
                ring.push(r as u16);
                time.push(dt as f32);
            }
        }
        c.ring = Some(ring);
        c.time_s = Some(time);
        c
    }
}

/// A loop around the central block of [`Scene::indoor`]: a rounded rectangle at 2.5 m from the
/// block, sensor 0.7 m above the floor, heading along the path, at `speed_mps`.
/// Returns `world_from_sensor` at time `t` and the loop period.
pub fn loop_trajectory(speed_mps: f64) -> (impl Fn(f64) -> Iso3 + Clone, f64) {
    // rectangle x ∈ [−7.5, 7.5], y ∈ [−5.5, 5.5] with corner radius 1.5
    let (hx, hy, rc) = (7.5, 5.5, 1.5);
    let straight_x = 2.0 * (hx - rc);
    let straight_y = 2.0 * (hy - rc);
    let arc = std::f64::consts::FRAC_PI_2 * rc;
    let perimeter = 2.0 * (straight_x + straight_y) + 4.0 * arc;
    let f = move |t: f64| {
        let mut s = (t * speed_mps).rem_euclid(perimeter);
        // segments: bottom (+x), arc, right (+y), arc, top (−x), arc, left (−y), arc
        let segs = [straight_x, arc, straight_y, arc, straight_x, arc, straight_y, arc];
        let starts = [
            (-hx + rc, -hy, 0.0),
            (hx - rc, -hy, 0.0),
            (hx, -hy + rc, std::f64::consts::FRAC_PI_2),
            (hx, hy - rc, std::f64::consts::FRAC_PI_2),
            (hx - rc, hy, std::f64::consts::PI),
            (-hx + rc, hy, std::f64::consts::PI),
            (-hx, hy - rc, -std::f64::consts::FRAC_PI_2),
            (-hx, -hy + rc, -std::f64::consts::FRAC_PI_2),
        ];
        let mut k = 0;
        while k < 7 && s > segs[k] {
            s -= segs[k];
            k += 1;
        }
        let (x0, y0, yaw0) = starts[k];
        let (x, y, yaw) = if k % 2 == 0 {
            (x0 + s * yaw0.cos(), y0 + s * yaw0.sin(), yaw0)
        } else {
            // arc turning left by s/rc around the centre on the left of the heading
            let a = s / rc;
            let (cx, cy) = (x0 - rc * yaw0.sin(), y0 + rc * yaw0.cos());
            let yaw = yaw0 + a;
            (cx + rc * yaw.sin(), cy - rc * yaw.cos(), yaw)
        };
        Iso3::new(Vector3::new(x, y, 0.7), Vector3::new(0.0, 0.0, yaw))
    };
    (f, perimeter / speed_mps)
}
