//! Synthetic scenes for the PointRay tests and benchmark: axis-aligned boxes (walls, floor,
//! moving boxes) scanned by an ideal spinning lidar (`foresee_slam::synthetic`'s caster), and
//! maps sampled on box surfaces.
#![allow(dead_code)]

use foresee_core::{Iso3, PointCloud};
use foresee_slam::synthetic;
use nalgebra::{Translation3, UnitQuaternion};
use rand::SeedableRng;

/// An axis-aligned box moving at constant velocity: `min + v·t .. max + v·t`.
#[derive(Debug, Clone, Copy)]
pub struct Cuboid {
    pub min: [f64; 3],
    pub max: [f64; 3],
    pub velocity: [f64; 3],
}

impl Cuboid {
    pub fn fixed(min: [f64; 3], max: [f64; 3]) -> Cuboid {
        Cuboid { min, max, velocity: [0.0; 3] }
    }
}

/// An ideal spinning lidar (no noise, column 0 looking along +x): the workspace's ray–box
/// caster, `foresee_slam::synthetic`, over boxes with no room around them.
#[derive(Debug, Clone)]
pub struct Lidar {
    pub inner: synthetic::Lidar,
    pub rotation_hz: f64,
}

impl Lidar {
    /// Rings at `elevations_deg` (ascending), `columns` firings a turn, 10 Hz, 60 m.
    pub fn with_rings(elevations_deg: &[f64], columns: usize) -> Lidar {
        let inner = synthetic::Lidar {
            max_range_m: 60.0,
            azimuth_offset_rad: 0.0,
            ..synthetic::Lidar::from_degrees(elevations_deg, columns)
        };
        Lidar { rotation_hz: 1.0 / inner.period_s, inner }
    }

    /// 16 rings from -15° to +15°.
    pub fn vlp16(columns: usize) -> Lidar {
        let e: Vec<f64> = (0..16).map(|k| -15.0 + 2.0 * k as f64).collect();
        Lidar::with_rings(&e, columns)
    }

    /// 32 unevenly spaced rings from -25° to +15° (VLP-32C-like: dense near the horizon).
    pub fn vlp32(columns: usize) -> Lidar {
        let mut e: Vec<f64> = (0..32)
            .map(|k| {
                let u = k as f64 / 31.0 * 2.0 - 1.0; // -1..1
                let s = u * u.abs().sqrt();
                if s < 0.0 { 25.0 * s } else { 15.0 * s }
            })
            .collect();
        e.sort_by(f64::total_cmp);
        Lidar::with_rings(&e, columns)
    }

    /// Scans the boxes during one turn starting at `t_start_s` (scene time) with the sensor pose
    /// `world_from_sensor(scene time)`. Points are in the sensor frame at their firing time;
    /// `time_s` is relative to `t_start_s`.
    pub fn scan(&self, boxes: &[Cuboid], t_start_s: f64, world_from_sensor: &dyn Fn(f64) -> Iso3) -> PointCloud {
        let far = 1e4;
        let scene = synthetic::Scene {
            room: synthetic::Aabb { min: [-far; 3], max: [far; 3] },
            boxes: Vec::new(),
            moving: boxes
                .iter()
                .map(|b| synthetic::MovingBox {
                    start: synthetic::Aabb { min: b.min, max: b.max },
                    velocity: b.velocity,
                })
                .collect(),
        };
        // no range noise: the generator never draws from it
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        self.inner.scan(&scene, t_start_s, world_from_sensor, &mut rng)
    }
}

/// A pose at height `z` with yaw `yaw` and position (x, y).
pub fn pose_xy_yaw(x: f64, y: f64, z: f64, yaw: f64) -> Iso3 {
    Iso3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(0.0, 0.0, yaw))
}

/// Samples the surface of a (static) box at spacing `dl`, with outward normals. Appends to
/// `pts`/`nrm` and returns the index range of the new points. `skip_bottom` leaves out z = min.
pub fn sample_box(
    b: &Cuboid,
    dl: f64,
    skip_bottom: bool,
    pts: &mut Vec<[f32; 3]>,
    nrm: &mut Vec<[f32; 3]>,
) -> std::ops::Range<usize> {
    let start = pts.len();
    let (lo, hi) = (b.min, b.max);
    for axis in 0..3 {
        for side in 0..2 {
            if skip_bottom && axis == 2 && side == 0 {
                continue;
            }
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let nu = ((hi[u] - lo[u]) / dl).ceil().max(1.0) as usize;
            let nv = ((hi[v] - lo[v]) / dl).ceil().max(1.0) as usize;
            for i in 0..=nu {
                for j in 0..=nv {
                    let mut p = [0.0f64; 3];
                    p[axis] = if side == 0 { lo[axis] } else { hi[axis] };
                    p[u] = (lo[u] + i as f64 * dl).min(hi[u]);
                    p[v] = (lo[v] + j as f64 * dl).min(hi[v]);
                    let mut n = [0.0f32; 3];
                    n[axis] = if side == 0 { -1.0 } else { 1.0 };
                    pts.push(p.map(|x| x as f32));
                    nrm.push(n);
                }
            }
        }
    }
    start..pts.len()
}

/// Samples the rectangle `[x0, x1] × [y0, y1]` at height `z` with spacing `dl`, normal +z.
pub fn sample_floor(x: [f64; 2], y: [f64; 2], z: f64, dl: f64, pts: &mut Vec<[f32; 3]>, nrm: &mut Vec<[f32; 3]>) {
    let nx = ((x[1] - x[0]) / dl) as usize;
    let ny = ((y[1] - y[0]) / dl) as usize;
    for i in 0..=nx {
        for j in 0..=ny {
            pts.push([(x[0] + i as f64 * dl) as f32, (y[0] + j as f64 * dl) as f32, z as f32]);
            nrm.push([0.0, 0.0, 1.0]);
        }
    }
}

/// The moving-box scene: floor, a wall at x = 6 m, a 0.6 × 0.6 × 1.2 m box crossing at x ≈ 3 m
/// with +1 m/s along y (at y ∈ [-2.6, -2.0] at t = 0), and the sensor 0.7 m high driving at
/// 0.2 m/s along x while turning at 0.3 rad/s.
pub struct MovingBoxScene {
    pub boxes: Vec<Cuboid>,
    pub lidar: Lidar,
    pub map_pts: Vec<[f32; 3]>,
    pub map_nrm: Vec<[f32; 3]>,
    /// Map indices of the wall's front face (x = 6.0).
    pub wall_front: Vec<usize>,
    /// Map indices of the box's old positions (t = 0 and t = 1 s), z > 0.15 m.
    pub old_box: Vec<usize>,
}

pub fn sensor_pose(t: f64) -> Iso3 {
    pose_xy_yaw(0.2 * t, 0.0, 0.7, 0.3 * t)
}

impl MovingBoxScene {
    pub fn new(lidar: Lidar) -> MovingBoxScene {
        let floor = Cuboid::fixed([-8.0, -8.0, -0.2], [8.0, 8.0, 0.0]);
        let wall = Cuboid::fixed([6.0, -4.0, 0.0], [6.2, 4.0, 2.5]);
        let moving = Cuboid { min: [2.7, -2.6, 0.0], max: [3.3, -2.0, 1.2], velocity: [0.0, 1.0, 0.0] };
        let (mut map_pts, mut map_nrm) = (Vec::new(), Vec::new());
        sample_floor([-1.0, 6.0], [-4.0, 4.0], 0.0, 0.06, &mut map_pts, &mut map_nrm);
        let w = sample_box(&wall, 0.03, true, &mut map_pts, &mut map_nrm);
        let wall_front = w.filter(|&i| map_pts[i][0] == 6.0 && map_nrm[i][0] == -1.0).collect();
        let mut old_box = Vec::new();
        for t in [0.0, 1.0] {
            let b = Cuboid::fixed([2.7, -2.6 + t, 0.0], [3.3, -2.0 + t, 1.2]);
            let r = sample_box(&b, 0.03, true, &mut map_pts, &mut map_nrm);
            old_box.extend(r.filter(|&i| map_pts[i][2] > 0.15));
        }
        MovingBoxScene { boxes: vec![floor, wall, moving], lidar, map_pts, map_nrm, wall_front, old_box }
    }

    /// Frame `k` (0-based) of the sequence starting at t = 2 s, 10 Hz.
    pub fn frame(&self, k: usize) -> (PointCloud, f64) {
        self.frame_with(k, &sensor_pose)
    }

    /// Frame `k` with another sensor trajectory.
    pub fn frame_with(&self, k: usize, world_from_sensor: &dyn Fn(f64) -> Iso3) -> (PointCloud, f64) {
        let t0 = 2.0 + k as f64 / self.lidar.rotation_hz;
        (self.lidar.scan(&self.boxes, t0, world_from_sensor), t0)
    }
}
