//! One time chunk of a turn: its dynamic solids, their culling and the casting of its
//! columns.

use super::{Group, ScanError, SceneAtTime, Shared, intensity};
use crate::bvh::wide::{EMPTY, Node4, WideRay};
use crate::fan::{Fan, FanScratch, Prism};
use crate::geom::Solid;
use crate::noise::column_gaussians;
use crate::raycast::{Hit, HitTarget, PreparedShape, RayCaster, intersect_floor};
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

/// A real sensor's return for a clean hit at range `t` (`prev`: the same ring's previous
/// column's clean range, NaN for none; `cos_incidence` between the beam and the normal):
/// `None` when it is lost, else its range and an intensity factor (see
/// [`crate::lidar::Imperfections`]).
pub(crate) fn imperfect_return(
    imp: &crate::lidar::Imperfections,
    key: u64,
    column: u32,
    ring: u32,
    t: f64,
    prev: f64,
    cos_incidence: f64,
) -> Option<(f64, f32)> {
    use crate::noise::{ray_normal, ray_uniform};
    let cos = cos_incidence.abs().min(1.0);
    let p_drop = imp.dropout + imp.grazing_dropout * (1.0 - cos).powi(4);
    if p_drop > 0.0 && ray_uniform(key, SALT_DROP, column, ring, 0) < p_drop {
        return None;
    }
    let mut r = t;
    if imp.mixed_pixel > 0.0
        && prev.is_finite()
        && (t - prev).abs() > imp.edge_m
        && ray_uniform(key, SALT_MIXED, column, ring, 0) < imp.mixed_pixel
    {
        r = prev + ray_uniform(key, SALT_MIXED, column, ring, 1) * (t - prev);
    }
    let tan = ((1.0 - cos * cos).max(0.0).sqrt() / cos.max(1e-9)).min(10.0);
    let sigma = imp.range_noise_per_m * t + 0.5e-3 * imp.divergence_mrad * t * tan;
    if sigma > 0.0 {
        r += sigma * ray_normal(key, SALT_RANGE, column, ring, 0);
    }
    let shine = if imp.intensity_noise > 0.0 {
        (1.0 + imp.intensity_noise * ray_normal(key, SALT_INTENSITY, column, ring, 0)) as f32
    } else {
        1.0
    };
    Some((r, shine))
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
    /// Prisms of the dynamic solids (culling against planar fans).
    part_prisms: Vec<Prism>,
    /// Prisms of the candidate bodies' boxes.
    group_prisms: Vec<Prism>,
    /// The current column: sensor-frame beam directions, world-frame fan, per-ray best
    /// hit, limit and static hit.
    sensor_dirs: Vec<[f64; 3]>,
    fan: Fan,
    fan_scratch: FanScratch,
    best: Vec<Option<(f64, SimCategory, Vector3<f64>)>>,
    limits: Vec<f64>,
    static_hits: Vec<Option<Hit>>,
    /// The previous column's clean range per ring (NaN: no return), for mixed pixels.
    prev_range: Vec<f64>,
}

/// Salts of the imperfections' random streams (one per effect).
const SALT_DROP: u64 = 0x6472_6f70;
const SALT_MIXED: u64 = 0x6d69_7865;
const SALT_RANGE: u64 = 0x7261_6e67;
const SALT_INTENSITY: u64 = 0x696e_7465;

impl Chunk {
    /// Samples the dynamic solids at `time_s` and groups them by owner.
    pub fn load<S: SceneAtTime + ?Sized>(&mut self, scene: &S, time_s: f64, c0: u32, c1: u32) -> Result<(), ScanError> {
        self.columns = (c0, c1);
        self.solids.clear();
        self.prepared.clear();
        self.part_prisms.clear();
        self.groups.clear();
        scene.dynamic_solids(time_s, &mut self.solids);
        for (index, s) in self.solids.iter().enumerate() {
            if !s.shape.is_valid() {
                return Err(ScanError::BadSolid { index, owner: s.owner, time_s });
            }
            let b = s.shape.aabb();
            self.prepared.push(PreparedShape::new(&s.shape));
            self.part_prisms.push(Prism::of_with_bounds(&s.shape, &b));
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
        self.group_prisms.clear();
        self.group_prisms.extend(self.candidates.iter().map(|&gi| Prism::of_bounds(&self.groups[gi as usize].bounds)));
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
        let n = sh.beam_cos.len();
        self.noise.resize(n, 0.0);
        self.best.resize(n, None);
        self.limits.resize(n, 0.0);
        self.static_hits.resize(n, None);
        let imp = &cfg.imperfections;
        let imperfect = !imp.is_none();
        self.prev_range.clear();
        self.prev_range.resize(n, f64::NAN);
        for c in c0..c1 {
            let pose = &sh.poses[c as usize];
            if cfg.range_noise_std_m > 0.0 {
                column_gaussians(sh.noise_key, c, &mut self.noise);
            }
            self.sensor_dirs.clear();
            self.sensor_dirs
                .extend(sh.beam_cos.iter().zip(sh.beam_sin).map(|(&bc, &bs)| [bc * pose.cos_az, bc * pose.sin_az, bs]));
            self.fan.set(
                Point3::from(pose.origin),
                self.sensor_dirs.iter().map(|&d| Vector3::from(pose.rotate_to_world(d))),
            );
            self.nearest(sh.statics, statics, cfg.max_range_m);
            for ring in 0..n {
                let Some((t, category, normal)) = self.best[ring] else {
                    self.prev_range[ring] = f64::NAN;
                    continue;
                };
                if t < cfg.min_range_m {
                    self.prev_range[ring] = f64::NAN;
                    continue;
                }
                let ds = self.sensor_dirs[ring];
                let cos_incidence = normal.dot(&self.fan.dirs()[ring]);
                let mut noisy =
                    if cfg.range_noise_std_m > 0.0 { t + cfg.range_noise_std_m * self.noise[ring] } else { t };
                let mut shine = intensity(category, cos_incidence, t);
                if imperfect {
                    let prev = std::mem::replace(&mut self.prev_range[ring], t);
                    let Some((r, i)) = imperfect_return(imp, sh.noise_key, c, ring as u32, t, prev, cos_incidence)
                    else {
                        continue;
                    };
                    noisy += r - t;
                    shine = (shine * i).max(0.0);
                }
                let pts = &mut self.points;
                pts.x.push((ds[0] * noisy) as f32);
                pts.y.push((ds[1] * noisy) as f32);
                pts.z.push((ds[2] * noisy) as f32);
                pts.intensity.push(shine);
                pts.ring.push(ring as u16);
                pts.time_s.push(pose.time_rel_s as f32);
                pts.category.push(category);
            }
        }
    }

    /// Nearest of floor, static and dynamic solids within `max_range` for every ray of the
    /// current fan, into `self.best` (ties: floor < static < dynamic priority as
    /// documented in [`crate::raycast`]).
    fn nearest<C: RayCaster>(&mut self, caster: &C, statics: &[Solid], max_range: f64) {
        for k in 0..self.fan.len() {
            let ray = self.fan.ray(k);
            (self.best[k], self.limits[k]) = match intersect_floor(&ray, max_range) {
                Some(f) => (Some((f.distance_m, SimCategory::Ground, f.normal)), f.distance_m),
                None => (None, max_range),
            };
        }
        caster.cast_fan(&self.fan, &self.limits, &mut self.static_hits, &mut self.fan_scratch);
        for k in 0..self.fan.len() {
            if let Some(h) = self.static_hits[k]
                && let HitTarget::Solid(i) = h.target
            {
                self.limits[k] = h.distance_m;
                self.best[k] = Some((h.distance_m, statics[i as usize].category, h.normal));
            }
        }
        if self.packets.is_empty() {
            return;
        }
        if self.fan.planar_within(&self.limits) {
            self.dynamic_fan();
        } else {
            for k in 0..self.fan.len() {
                self.dynamic_ray(k);
            }
        }
    }

    /// The dynamic solids against a planar fan: bodies, then their parts, are culled by
    /// their prisms (see [`crate::fan`]); same tests, in the same order per ray, as
    /// [`Chunk::dynamic_ray`] minus those that cannot hit.
    fn dynamic_fan(&mut self) {
        let fan = &self.fan;
        let (o, u) = fan.ray2();
        let along = fan.along();
        let reach = self.limits.iter().zip(along).fold(0.0_f64, |m, (&l, &h)| m.max(l * h));
        for (ci, &gi) in self.candidates.iter().enumerate() {
            let gp = &self.group_prisms[ci];
            let Some((s_in, s_out)) = gp.interval(o, u) else { continue };
            if s_out <= 0.0 || s_in > reach {
                continue;
            }
            let (glo, ghi) = fan.ring_range(s_in, s_out, gp.z[0], gp.z[1]);
            if glo >= ghi {
                continue;
            }
            let g = &self.groups[gi as usize];
            for j in g.start as usize..g.end as usize {
                let p = &self.part_prisms[j];
                let Some((s_in, s_out)) = p.interval(o, u) else { continue };
                if s_out <= 0.0 || s_in > reach {
                    continue;
                }
                let (lo, hi) = fan.ring_range(s_in, s_out, p.z[0], p.z[1]);
                #[allow(clippy::needless_range_loop)] // k indexes four arrays and the fan
                for k in lo.max(glo)..hi.min(ghi) {
                    let limit = self.limits[k];
                    if s_in > limit * along[k] {
                        continue;
                    }
                    if let Some(h) = self.prepared[j].intersect(&fan.ray(k), limit)
                        && (h.distance_m < limit || self.best[k].is_none())
                    {
                        self.limits[k] = h.distance_m;
                        self.best[k] = Some((h.distance_m, self.solids[j].category, h.normal));
                    }
                }
            }
        }
    }

    /// The dynamic solids against ray `k` of the current fan, culled by the 4-wide packets
    /// of body boxes.
    fn dynamic_ray(&mut self, k: usize) {
        let ray = self.fan.ray(k);
        let mut limit = self.limits[k];
        let mut best = self.best[k];
        let wr = WideRay::new(&ray);
        for packet in &self.packets {
            let t = wr.hit4(packet, (limit as f32).next_up());
            for (&tl, &child) in t.iter().zip(&packet.child) {
                if tl == f32::INFINITY || child == EMPTY {
                    continue;
                }
                let g = &self.groups[child as usize];
                let range = g.start as usize..g.end as usize;
                for (s, p) in self.solids[range.clone()].iter().zip(&self.prepared[range]) {
                    if let Some(h) = p.intersect(&ray, limit)
                        && (h.distance_m < limit || best.is_none())
                    {
                        limit = h.distance_m;
                        best = Some((h.distance_m, s.category, h.normal));
                    }
                }
            }
        }
        self.limits[k] = limit;
        self.best[k] = best;
    }
}
