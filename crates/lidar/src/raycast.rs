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

use crate::fan::{Fan, FanScratch, cast_each};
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

    /// The solids, indexed as in the hits.
    fn solids(&self) -> &[Solid];

    /// For every ray `k` of `fan`, the nearest solid with `0 < t <= limits[k]` (ties to the
    /// lower index) into `hits[k]`: the same hits as [`RayCaster::cast_solids`] per ray.
    /// Casters may share work between the rays (the [`Bvh`](crate::Bvh) casts a planar
    /// fan column-wise, see [`crate::fan`]); the default casts each ray.
    fn cast_fan(&self, fan: &Fan, limits: &[f64], hits: &mut [Option<Hit>], scratch: &mut FanScratch) {
        let _ = scratch;
        cast_each(self, fan, limits, hits);
    }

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
    PreparedShape::new(shape).intersect(ray, t_max)
}

/// A [`Shape`] with the per-shape constants of its intersection routine precomputed
/// (the yaw's sine and cosine, the capsule's unit axis). Every caster intersects these,
/// so all give bit-identical distances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PreparedShape {
    /// Upright yawed box.
    Box {
        /// Centre.
        center: Point3<f64>,
        /// Half extents in the box frame.
        half: [f64; 3],
        /// cos(yaw).
        cos: f64,
        /// sin(yaw).
        sin: f64,
    },
    /// Vertical cylinder.
    Cylinder {
        /// Axis position.
        center_xy: [f64; 2],
        /// Radius.
        radius: f64,
        /// Bottom.
        z_min: f64,
        /// Top.
        z_max: f64,
    },
    /// Capsule of non-zero length.
    Capsule {
        /// First end of the axis.
        a: Point3<f64>,
        /// Unit axis from `a` to the other end.
        axis: Vector3<f64>,
        /// Axis length.
        len: f64,
        /// Radius.
        radius: f64,
    },
    /// Sphere (also a zero-length capsule).
    Sphere {
        /// Centre.
        center: Point3<f64>,
        /// Radius.
        radius: f64,
    },
}

impl PreparedShape {
    /// Precomputes the constants of `shape`.
    pub fn new(shape: &Shape) -> Self {
        match *shape {
            Shape::Box { center, half_extents, yaw_rad } => {
                let (sin, cos) = yaw_rad.sin_cos();
                PreparedShape::Box { center, half: [half_extents.x, half_extents.y, half_extents.z], cos, sin }
            }
            Shape::Cylinder { center_xy, radius, z_min, z_max } => {
                PreparedShape::Cylinder { center_xy, radius, z_min, z_max }
            }
            Shape::Capsule { a, b, radius } => {
                let len = (b - a).norm();
                if len == 0.0 {
                    PreparedShape::Sphere { center: a, radius }
                } else {
                    PreparedShape::Capsule { a, axis: (b - a) / len, len, radius }
                }
            }
            Shape::Sphere { center, radius } => PreparedShape::Sphere { center, radius },
        }
    }

    /// The entry point of `ray`, if `0 < t <= t_max`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, t_max: f64) -> Option<SurfaceHit> {
        let hit = match *self {
            PreparedShape::Box { center, half, cos, sin } => intersect_box(ray, center, half, cos, sin),
            PreparedShape::Cylinder { center_xy, radius, z_min, z_max } => {
                intersect_cylinder(ray, center_xy, radius, z_min, z_max)
            }
            PreparedShape::Capsule { a, axis, len, radius } => intersect_capsule(ray, a, axis, len, radius),
            PreparedShape::Sphere { center, radius } => intersect_sphere(ray, center, radius),
        }?;
        (hit.distance_m > 0.0 && hit.distance_m <= t_max).then_some(hit)
    }
}

/// Upright box rotated by `yaw` about z: slab test in the box frame.
#[inline]
fn intersect_box(ray: &Ray, center: Point3<f64>, h: [f64; 3], c: f64, s: f64) -> Option<SurfaceHit> {
    let o = ray.origin - center;
    // Rotate by −yaw into the box frame.
    let p = [c * o.x + s * o.y, -s * o.x + c * o.y, o.z];
    let d = [c * ray.dir.x + s * ray.dir.y, -s * ray.dir.x + c * ray.dir.y, ray.dir.z];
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
#[inline]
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
#[inline]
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
#[inline]
fn intersect_capsule(ray: &Ray, a: Point3<f64>, u: Vector3<f64>, len: f64, r: f64) -> Option<SurfaceHit> {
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
        if du > 0.0 { a } else { a + len * u }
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
        if s < 0.0 { a } else { a + len * u }
    };
    intersect_sphere(ray, end, r)
}

/// The reference caster: tests every solid.
#[derive(Debug, Clone, Default)]
pub struct BruteForce {
    solids: Vec<Solid>,
    prepared: Vec<PreparedShape>,
}

impl BruteForce {
    /// A caster over these solids.
    pub fn new(solids: Vec<Solid>) -> Self {
        let prepared = solids.iter().map(|s| PreparedShape::new(&s.shape)).collect();
        BruteForce { solids, prepared }
    }
}

impl RayCaster for BruteForce {
    fn cast_solids(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        cast_prepared(&self.prepared, ray, t_max)
    }

    fn solids(&self) -> &[Solid] {
        &self.solids
    }
}

/// A caster seen only through its per-ray method: [`RayCaster::cast_fan`] casts each ray
/// with `cast_solids` (e.g. to compare the column-wise BVH with its 3D traversal).
#[derive(Debug, Clone, Copy)]
pub struct RayByRay<'a, C>(pub &'a C);

impl<C: RayCaster> RayCaster for RayByRay<'_, C> {
    fn cast_solids(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        self.0.cast_solids(ray, t_max)
    }

    fn solids(&self) -> &[Solid] {
        self.0.solids()
    }
}

/// Brute-force nearest hit over prepared shapes (indices are slice positions).
pub fn cast_prepared(shapes: &[PreparedShape], ray: &Ray, t_max: f64) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    let mut limit = t_max;
    for (i, s) in shapes.iter().enumerate() {
        if let Some(h) = s.intersect(ray, limit)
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
