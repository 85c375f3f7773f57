//! One time chunk of a turn: its dynamic solids, their culling and the casting of its
//! columns.

use super::{Group, ScanError, SceneAtTime, Shared, intensity};
use crate::bvh::wide::{EMPTY, Node4, WideRay};
use crate::geom::Solid;
use crate::noise::column_gaussians;
use crate::raycast::{HitTarget, PreparedShape, Ray, RayCaster, intersect_floor};
use foresee_core::{Iso3, SimCategory};
use nalgebra::{Point3, Vector3};

/// The sensor at the firing time of one column.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ColumnPose {
    origin: [f64; 3],
    /// `world_from_sensor` rotation, row-major.
    rot: [[f64; 3]; 3],
    cos_az: f64,
    sin_az: f64,
    /// Firing time relative to the frame stamp, seconds.
    time_rel_s: f64,
}

impl ColumnPose {
    pub fn new(world_from_sensor: &Iso3, azimuth_rad: f64, time_rel_s: f64) -> Self {
        let t = world_from_sensor.translation.vector;
        let r = world_from_sensor.rotation.to_rotation_matrix();
        let m = r.matrix();
        let rot = [0, 1, 2].map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]);
        let (sin_az, cos_az) = azimuth_rad.sin_cos();
        ColumnPose { origin: [t.x, t.y, t.z], rot, cos_az, sin_az, time_rel_s }
    }

    pub fn is_finite(&self) -> bool {
        self.origin.iter().chain(self.rot.iter().flatten()).all(|v| v.is_finite())
    }

    #[inline]
    fn rotate_to_world(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rot;
        [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
    }

    #[inline]
    fn point_in_sensor(&self, p: [f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.origin[0], p[1] - self.origin[1], p[2] - self.origin[2]];
        let r = &self.rot;
        [0, 1, 2].map(|j| r[0][j] * d[0] + r[1][j] * d[1] + r[2][j] * d[2])
    }

    /// Rotation angle between two poses, radians.
    fn angle_to(&self, other: &ColumnPose) -> f64 {
        let trace: f64 =
            (0..3).flat_map(|i| (0..3).map(move |j| (i, j))).map(|(i, j)| self.rot[i][j] * other.rot[i][j]).sum();
        ((trace - 1.0) * 0.5).clamp(-1.0, 1.0).acos()
    }
}

/// The points of one chunk (struct of arrays, like the output cloud).
#[derive(Debug, Default)]
pub(crate) struct Points {
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub z: Vec<f32>,
    pub intensity: Vec<f32>,
    pub ring: Vec<u16>,
    pub time_s: Vec<f32>,
    pub category: Vec<SimCategory>,
}

impl Points {
    fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.intensity.clear();
        self.ring.clear();
        self.time_s.clear();
        self.category.clear();
    }
}

/// Scratch of one time chunk.
#[derive(Debug, Default)]
pub(crate) struct Chunk {
    columns: (u32, u32),
    pub solids: Vec<Solid>,
    prepared: Vec<PreparedShape>,
    groups: Vec<Group>,
    /// Indices of the groups that survive the wedge culling.
    pub candidates: Vec<u32>,
    /// Their boxes, four per packet (f32, conservative).
    packets: Vec<Node4>,
    pub points: Points,
    /// Standard normal samples of the current column, one per ring.
    noise: Vec<f64>,
}

impl Chunk {
    /// Samples the dynamic solids at `time_s` and groups them by owner.
    pub fn load<S: SceneAtTime + ?Sized>(&mut self, scene: &S, time_s: f64, c0: u32, c1: u32) -> Result<(), ScanError> {
        self.columns = (c0, c1);
        self.solids.clear();
        self.prepared.clear();
        self.groups.clear();
        scene.dynamic_solids(time_s, &mut self.solids);
        for (index, s) in self.solids.iter().enumerate() {
            if !s.shape.is_valid() {
                return Err(ScanError::BadSolid { index, owner: s.owner, time_s });
            }
            let b = s.shape.aabb();
            self.prepared.push(PreparedShape::new(&s.shape));
            match self.groups.last_mut() {
                Some(g) if self.solids[g.start as usize].owner == s.owner => {
                    g.end = index as u32 + 1;
                    g.bounds = g.bounds.union(&b);
                }
                _ => self.groups.push(Group { start: index as u32, end: index as u32 + 1, bounds: b }),
            }
        }
        Ok(())
    }

    /// Keeps the bodies whose bounding sphere can meet a ray of this chunk.
    fn cull<C>(&mut self, sh: &Shared<'_, C>) {
        self.candidates.clear();
        let (c0, c1) = self.columns;
        let mid = &sh.poses[((c0 + c1 - 1) / 2) as usize];
        // How far the sensor moves and turns during the chunk, relative to `mid`.
        let (mut shift, mut turn) = (0.0_f64, 0.0_f64);
        for p in &sh.poses[c0 as usize..c1 as usize] {
            let d = (0..3).map(|k| (p.origin[k] - mid.origin[k]).powi(2)).sum::<f64>().sqrt();
            shift = shift.max(d);
            turn = turn.max(p.angle_to(mid));
        }
        let cfg = sh.config;
        let az0 = cfg.column_azimuth_rad(c0);
        let az1 = cfg.column_azimuth_rad(c1 - 1);
        let wedge_mid = 0.5 * (az0 + az1);
        let wedge_half = 0.5 * (az1 - az0).abs();
        for (gi, g) in self.groups.iter().enumerate() {
            let center = g.bounds.center();
            let radius = 0.5 * (0..3).map(|k| (g.bounds.max[k] - g.bounds.min[k]).powi(2)).sum::<f64>().sqrt();
            let p = mid.point_in_sensor(center);
            let dist = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            // Pad by the sensor's motion: a translation moves the centre by `shift`, a
            // rotation by at most `dist · turn`.
            let r = radius + shift + dist * turn + 1e-6;
            if dist - r > cfg.max_range_m {
                continue;
            }
            let rho = p[0].hypot(p[1]);
            let keep = rho <= r || {
                let d = (p[1].atan2(p[0]) - wedge_mid + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                d.abs() <= wedge_half + (r / rho).asin()
            };
            if keep {
                self.candidates.push(gi as u32);
            }
        }
        self.packets.clear();
        for (k, &gi) in self.candidates.iter().enumerate() {
            if k % 4 == 0 {
                self.packets.push(Node4::empty());
            }
            if let Some(p) = self.packets.last_mut() {
                p.set(k % 4, &self.groups[gi as usize].bounds, gi);
            }
        }
    }

    /// Casts every ray of the chunk and stores the returns.
    pub fn cast<C: RayCaster>(&mut self, sh: &Shared<'_, C>) {
        self.cull(sh);
        self.points.clear();
        let cfg = sh.config;
        let (c0, c1) = self.columns;
        let statics = sh.statics.solids();
        self.noise.resize(sh.beam_cos.len(), 0.0);
        for c in c0..c1 {
            let pose = &sh.poses[c as usize];
            if cfg.range_noise_std_m > 0.0 {
                column_gaussians(sh.noise_key, c, &mut self.noise);
            }
            let origin = Point3::from(pose.origin);
            for ring in 0..sh.beam_cos.len() {
                let ds = [sh.beam_cos[ring] * pose.cos_az, sh.beam_cos[ring] * pose.sin_az, sh.beam_sin[ring]];
                let ray = Ray { origin, dir: Vector3::from(pose.rotate_to_world(ds)) };
                let Some((t, category, normal)) = self.nearest(sh.statics, statics, &ray, cfg.max_range_m) else {
                    continue;
                };
                if t < cfg.min_range_m {
                    continue;
                }
                let noisy = if cfg.range_noise_std_m > 0.0 { t + cfg.range_noise_std_m * self.noise[ring] } else { t };
                let pts = &mut self.points;
                pts.x.push((ds[0] * noisy) as f32);
                pts.y.push((ds[1] * noisy) as f32);
                pts.z.push((ds[2] * noisy) as f32);
                pts.intensity.push(intensity(category, normal.dot(&ray.dir), t));
                pts.ring.push(ring as u16);
                pts.time_s.push(pose.time_rel_s as f32);
                pts.category.push(category);
            }
        }
    }

    /// Nearest of floor, static and dynamic solids within `max_range` (ties: floor <
    /// static < dynamic priority as documented in [`crate::raycast`]).
    #[inline]
    fn nearest<C: RayCaster>(
        &self,
        caster: &C,
        statics: &[Solid],
        ray: &Ray,
        max_range: f64,
    ) -> Option<(f64, SimCategory, Vector3<f64>)> {
        let mut best: Option<(f64, SimCategory, Vector3<f64>)> = None;
        let mut limit = max_range;
        if let Some(f) = intersect_floor(ray, limit) {
            limit = f.distance_m;
            best = Some((f.distance_m, SimCategory::Ground, f.normal));
        }
        if let Some(h) = caster.cast_solids(ray, limit)
            && let HitTarget::Solid(i) = h.target
        {
            limit = h.distance_m;
            best = Some((h.distance_m, statics[i as usize].category, h.normal));
        }
        if self.packets.is_empty() {
            return best;
        }
        let wr = WideRay::new(ray);
        for packet in &self.packets {
            let t = wr.hit4(packet, (limit as f32).next_up());
            for (&tl, &child) in t.iter().zip(&packet.child) {
                if tl == f32::INFINITY || child == EMPTY {
                    continue;
                }
                let g = &self.groups[child as usize];
                let range = g.start as usize..g.end as usize;
                for (s, p) in self.solids[range.clone()].iter().zip(&self.prepared[range]) {
                    if let Some(h) = p.intersect(ray, limit)
                        && (h.distance_m < limit || best.is_none())
                    {
                        limit = h.distance_m;
                        best = Some((h.distance_m, s.category, h.normal));
                    }
                }
            }
        }
        best
    }
}
