//! Exact ray intersection with every [`Shape`] and the floor, and the brute-force caster
//! used as the reference for the accelerated one ([`crate::Bvh`]).
//!
//! Conventions shared by every routine here:
//! - a ray is `origin + t · dir`; with a unit `dir`, `t` is the range in metres;
//! - only *front faces* count: a hit is where the ray enters a solid at some `t > 0`.
//!   Every shape is convex, so a ray starting inside a solid does not see that solid
//!   (the lidar never starts inside anything; this keeps each routine one branch short);
//! - a hit is accepted when `0 < t <= t_max` (inclusive, so that casters can apply the
//!   tie rule below themselves);
//! - ties (two solids at bit-identical distance) go to the lower solid index, so every
//!   caster returns the same hit;
//! - the normal is the outward unit normal at the hit point (`normal · dir <= 0`).

use crate::geom::{Shape, Solid};
use nalgebra::{Point3, Vector3};

/// A ray in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: Point3<f64>,
    /// Direction; unit length so that distances are metres.
    pub dir: Vector3<f64>,
}

/// Where a ray meets one surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceHit {
    /// Ray parameter of the hit (metres for a unit direction).
    pub distance_m: f64,
    /// Outward unit normal at the hit point.
    pub normal: Vector3<f64>,
}

/// What a ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HitTarget {
    /// The implicit floor plane z = 0 (category Ground).
    Floor,
    /// The solid with this index in the caster's solid list.
    Solid(u32),
}

/// The nearest hit of a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit (metres for a unit direction).
    pub distance_m: f64,
    /// What was hit.
    pub target: HitTarget,
    /// Outward unit normal at the hit point.
    pub normal: Vector3<f64>,
}

/// Something that finds the nearest solid along a ray.
pub trait RayCaster {
    /// The nearest solid hit with `0 < t <= t_max`, ties to the lower index; the floor is
    /// not considered.
    fn cast_solids(&self, ray: &Ray, t_max: f64) -> Option<Hit>;

    /// The nearest hit among the floor and the solids (a solid exactly as far as the floor
    /// wins, as it stands on it).
    fn cast(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        let floor = intersect_floor(ray, t_max);
        let limit = floor.map_or(t_max, |f| f.distance_m);
        match self.cast_solids(ray, limit) {
            Some(h) => Some(h),
            None => floor.map(|f| Hit { distance_m: f.distance_m, target: HitTarget::Floor, normal: f.normal }),
        }
    }
}

/// True when candidate `(t, index)` beats the current best (nearer, or as near with a
/// lower index).
#[inline]
pub(crate) fn better(t: f64, index: u32, best: &Option<Hit>) -> bool {
    match best {
        None => true,
        Some(b) => t < b.distance_m || (t == b.distance_m && matches!(b.target, HitTarget::Solid(j) if index < j)),
    }
}

/// The floor plane z = 0, seen from above.
#[inline]
pub fn intersect_floor(ray: &Ray, t_max: f64) -> Option<SurfaceHit> {
    if ray.dir.z < 0.0 && ray.origin.z > 0.0 {
        let t = -ray.origin.z / ray.dir.z;
        if t <= t_max {
            return Some(SurfaceHit { distance_m: t, normal: Vector3::z() });
        }
    }
    None
}

/// The entry point of `ray` into `shape`, if `0 < t <= t_max`.
#[inline]
pub fn intersect_shape(shape: &Shape, ray: &Ray, t_max: f64) -> Option<SurfaceHit> {
    let hit = match *shape {
        Shape::Box { center, half_extents, yaw_rad } => intersect_box(ray, center, half_extents, yaw_rad),
        Shape::Cylinder { center_xy, radius, z_min, z_max } => intersect_cylinder(ray, center_xy, radius, z_min, z_max),
        Shape::Capsule { a, b, radius } => intersect_capsule(ray, a, b, radius),
        Shape::Sphere { center, radius } => intersect_sphere(ray, center, radius),
    }?;
    (hit.distance_m > 0.0 && hit.distance_m <= t_max).then_some(hit)
}

/// Upright box rotated by `yaw` about z: slab test in the box frame.
fn intersect_box(ray: &Ray, center: Point3<f64>, half: Vector3<f64>, yaw: f64) -> Option<SurfaceHit> {
    let (s, c) = yaw.sin_cos();
    let o = ray.origin - center;
    // Rotate by −yaw into the box frame.
    let p = [c * o.x + s * o.y, -s * o.x + c * o.y, o.z];
    let d = [c * ray.dir.x + s * ray.dir.y, -s * ray.dir.x + c * ray.dir.y, ray.dir.z];
    let h = [half.x, half.y, half.z];
    let mut t_near = f64::NEG_INFINITY;
    let mut t_far = f64::INFINITY;
    let mut axis = 0;
    for k in 0..3 {
        if d[k] == 0.0 {
            if p[k].abs() > h[k] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[k];
        let (mut t0, mut t1) = ((-h[k] - p[k]) * inv, (h[k] - p[k]) * inv);
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        if t0 > t_near {
            t_near = t0;
            axis = k;
        }
        t_far = t_far.min(t1);
    }
    if t_near > t_far || t_near <= 0.0 {
        return None;
    }
    let sign = if d[axis] > 0.0 { -1.0 } else { 1.0 };
    let normal = match axis {
        0 => Vector3::new(c * sign, s * sign, 0.0),
        1 => Vector3::new(-s * sign, c * sign, 0.0),
        _ => Vector3::new(0.0, 0.0, sign),
    };
    Some(SurfaceHit { distance_m: t_near, normal })
}

/// Vertical finite cylinder with flat caps: circle interval ∩ height slab.
fn intersect_cylinder(ray: &Ray, cxy: [f64; 2], r: f64, z_min: f64, z_max: f64) -> Option<SurfaceHit> {
    let (ox, oy) = (ray.origin.x - cxy[0], ray.origin.y - cxy[1]);
    let (dx, dy, dz) = (ray.dir.x, ray.dir.y, ray.dir.z);
    // Interval of the infinite cylinder.
    let a = dx * dx + dy * dy;
    let (t_c0, t_c1) = if a == 0.0 {
        if ox * ox + oy * oy > r * r {
            return None;
        }
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        let b = ox * dx + oy * dy;
        let cc = ox * ox + oy * oy - r * r;
        let disc = b * b - a * cc;
        if disc < 0.0 {
            return None;
        }
        let sq = disc.sqrt();
        ((-b - sq) / a, (-b + sq) / a)
    };
    // Interval of the height slab.
    let (t_z0, t_z1) = if dz == 0.0 {
        if ray.origin.z < z_min || ray.origin.z > z_max {
            return None;
        }
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        let (t0, t1) = ((z_min - ray.origin.z) / dz, (z_max - ray.origin.z) / dz);
        if t0 < t1 { (t0, t1) } else { (t1, t0) }
    };
    let t_in = t_c0.max(t_z0);
    let t_out = t_c1.min(t_z1);
    if t_in > t_out || t_in <= 0.0 {
        return None;
    }
    let normal = if t_c0 >= t_z0 {
        Vector3::new((ox + t_in * dx) / r, (oy + t_in * dy) / r, 0.0)
    } else {
        Vector3::new(0.0, 0.0, if dz > 0.0 { -1.0 } else { 1.0 })
    };
    Some(SurfaceHit { distance_m: t_in, normal })
}

/// Sphere: entry root of the quadratic.
fn intersect_sphere(ray: &Ray, center: Point3<f64>, r: f64) -> Option<SurfaceHit> {
    let oc = ray.origin - center;
    let a = ray.dir.norm_squared();
    let b = oc.dot(&ray.dir);
    let c = oc.norm_squared() - r * r;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    if t <= 0.0 {
        return None;
    }
    let normal = (oc + t * ray.dir) / r;
    Some(SurfaceHit { distance_m: t, normal })
}

/// Capsule = points within `r` of segment `a`–`b`. Convexity makes the entry point either
/// the entry into the infinite cylinder around the axis (when it projects inside the
/// segment) or the entry into the end sphere on the side it projects to.
fn intersect_capsule(ray: &Ray, a: Point3<f64>, b: Point3<f64>, r: f64) -> Option<SurfaceHit> {
    let axis = b - a;
    let len = axis.norm();
    if len == 0.0 {
        return intersect_sphere(ray, a, r);
    }
    let u = axis / len;
    let oa = ray.origin - a;
    let du = ray.dir.dot(&u);
    let ou = oa.dot(&u);
    let v = ray.dir - du * u; // direction across the axis
    let w = oa - ou * u; // origin offset across the axis
    let vv = v.norm_squared();
    let end = if vv <= 1e-18 * ray.dir.norm_squared() {
        // Parallel to the axis: miss unless within the radius, then enter through the cap
        // the ray comes from.
        if w.norm_squared() > r * r {
            return None;
        }
        if du > 0.0 { a } else { b }
    } else {
        let bq = v.dot(&w);
        let cq = w.norm_squared() - r * r;
        let disc = bq * bq - vv * cq;
        if disc < 0.0 {
            return None;
        }
        let t = (-bq - disc.sqrt()) / vv;
        let s = ou + t * du;
        if (0.0..=len).contains(&s) {
            if t <= 0.0 {
                return None;
            }
            let normal = (w + t * v) / r;
            return Some(SurfaceHit { distance_m: t, normal });
        }
        if s < 0.0 { a } else { b }
    };
    intersect_sphere(ray, end, r)
}

/// The reference caster: tests every solid.
#[derive(Debug, Clone, Default)]
pub struct BruteForce {
    /// The solids, indexed as in the hits.
    pub solids: Vec<Solid>,
}

impl BruteForce {
    /// A caster over these solids.
    pub fn new(solids: Vec<Solid>) -> Self {
        BruteForce { solids }
    }
}

impl RayCaster for BruteForce {
    fn cast_solids(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        cast_slice(&self.solids, ray, t_max)
    }
}

/// Brute-force nearest hit over a slice (indices are slice positions).
pub fn cast_slice(solids: &[Solid], ray: &Ray, t_max: f64) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    let mut limit = t_max;
    for (i, s) in solids.iter().enumerate() {
        if let Some(h) = intersect_shape(&s.shape, ray, limit)
            && better(h.distance_m, i as u32, &best)
        {
            limit = h.distance_m;
            best = Some(Hit { distance_m: h.distance_m, target: HitTarget::Solid(i as u32), normal: h.normal });
        }
    }
    best
}

#[cfg(test)]
mod tests;
