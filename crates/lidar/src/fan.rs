//! Fans of rays from one origin, and the 2.5D culling of solids against a *planar* fan.
//!
//! # Geometry
//!
//! The beams of one lidar column share their origin `o` and, when the sensor is level
//! (roll = pitch = 0: the robot stands on the flat floor), their horizontal direction `u`:
//! ray `k` is `o + t · d_k` with `d_k = (h_k · u, d_k.z)`. All its points lie in the
//! vertical half-plane through `o` along `u`, where they are the line
//! `z = o.z + s · m_k` with `s = t · h_k` the horizontal distance and `m_k = d_k.z / h_k`
//! the slope (tan of the elevation).
//!
//! A solid is culled through its *prism*: a vertical extrusion of a footprint that holds
//! it (the yawed rectangle of a box, the disc of a cylinder, the bounding rectangle of
//! anything else) between `z_min` and `z_max`. The horizontal ray `o + s · u` crosses the
//! footprint for `s ∈ [s_in, s_out]`, so the prism's trace in the half-plane is the
//! rectangle `[s_in, s_out] × [z_min, z_max]`, and ray `k` can only hit the solid if its
//! line crosses that rectangle — which holds for a contiguous range of slopes, hence of
//! rings when the beams are sorted by elevation — and at `t ≥ s_in / h_k`.
//!
//! This is *only culling*: every surviving (solid, ray) pair is intersected with the
//! exact 3D routine of [`crate::raycast`], so the hits are bit-identical to those of any
//! other caster. Prisms are padded by [`PRISM_PAD_M`], which dwarfs the rounding of the
//! 2D arithmetic and the lateral deviation a fan may have and still count as planar.

use crate::geom::Shape;
use crate::raycast::{Hit, Ray};
use nalgebra::{Point3, Vector3};

/// Padding of every prism (footprint and heights), metres.
pub(crate) const PRISM_PAD_M: f64 = 1e-6;
/// Largest lateral distance (metres, at the farthest allowed `t`) between a ray of a
/// planar fan and the fan's half-plane: far below [`PRISM_PAD_M`].
pub(crate) const LATERAL_TOL_M: f64 = 1e-8;

/// Largest lateral drift per metre of `t` of a planar fan (≈ 1e-9 rad of tilt).
const MAX_LATERAL: f64 = 1e-9;

/// Rays sharing one origin, e.g. the beams of one lidar column. Buffers are reused by
/// [`Fan::set`].
#[derive(Debug, Clone, Default)]
pub struct Fan {
    origin: Point3<f64>,
    dirs: Vec<Vector3<f64>>,
    /// Unit horizontal direction `u` of the half-plane (when planar).
    plane: Option<[f64; 2]>,
    /// `h_k = d_k.xy · u`.
    along: Vec<f64>,
    /// `m_k = d_k.z / h_k`.
    slope: Vec<f64>,
    /// Largest `|d_k.xy × u|`: lateral drift per unit of `t`.
    lateral: f64,
    /// Slopes non-decreasing with `k` (ring ranges are contiguous).
    sorted: bool,
}

impl Fan {
    /// Replaces the rays by `dirs` from `origin` and classifies the fan.
    pub fn set(&mut self, origin: Point3<f64>, dirs: impl IntoIterator<Item = Vector3<f64>>) {
        self.origin = origin;
        self.dirs.clear();
        self.dirs.extend(dirs);
        self.classify();
    }

    /// The common origin.
    pub fn origin(&self) -> Point3<f64> {
        self.origin
    }

    /// The directions.
    pub fn dirs(&self) -> &[Vector3<f64>] {
        &self.dirs
    }

    /// Ray `k`.
    #[inline]
    pub fn ray(&self, k: usize) -> Ray {
        Ray { origin: self.origin, dir: self.dirs[k] }
    }

    /// Number of rays.
    pub fn len(&self) -> usize {
        self.dirs.len()
    }

    /// True when there are no rays.
    pub fn is_empty(&self) -> bool {
        self.dirs.is_empty()
    }

    /// True when every ray lies in one vertical half-plane (within 1e-9 rad; none
    /// vertical), so that the 2.5D culling applies.
    pub fn is_planar(&self) -> bool {
        self.plane.is_some()
    }

    fn classify(&mut self) {
        self.plane = None;
        self.along.clear();
        self.slope.clear();
        let (sx, sy) = self.dirs.iter().fold((0.0, 0.0), |(x, y), d| (x + d.x, y + d.y));
        let norm = sx.hypot(sy);
        if !(norm > 0.0 && norm.is_finite()) {
            return;
        }
        let u = [sx / norm, sy / norm];
        let mut lateral = 0.0_f64;
        for d in &self.dirs {
            let h = d.x * u[0] + d.y * u[1];
            // Near-vertical rays would make the slopes explode: not worth a special case.
            let steep = h * h <= 1e-12 * d.norm_squared();
            if steep || h.is_nan() {
                return;
            }
            lateral = lateral.max((d.x * u[1] - d.y * u[0]).abs());
            self.along.push(h);
            self.slope.push(d.z / h);
        }
        // A tilted sensor spreads the horizontal directions: not one half-plane.
        if lateral > MAX_LATERAL {
            return;
        }
        self.lateral = lateral;
        self.sorted = self.slope.windows(2).all(|w| w[0] <= w[1]);
        self.plane = Some(u);
    }

    /// True when the fan is planar and no ray drifts laterally by more than
    /// [`LATERAL_TOL_M`] before `t = limits[k]`.
    pub(crate) fn planar_within(&self, limits: &[f64]) -> bool {
        self.plane.is_some() && limits.iter().all(|&l| l * self.lateral <= LATERAL_TOL_M)
    }

    /// The 2D ray: origin and unit direction in the xy plane.
    #[inline]
    pub(crate) fn ray2(&self) -> ([f64; 2], [f64; 2]) {
        ([self.origin.x, self.origin.y], self.plane.unwrap_or([1.0, 0.0]))
    }

    /// `h_k` for every ray.
    #[inline]
    pub(crate) fn along(&self) -> &[f64] {
        &self.along
    }

    /// Rings `[lo, hi)` whose line can cross the half-plane rectangle
    /// `[s_in, s_out] × [z_lo, z_hi]` (already padded). `s_out` must be positive.
    #[inline]
    pub(crate) fn ring_range(&self, s_in: f64, s_out: f64, z_lo: f64, z_hi: f64) -> (usize, usize) {
        let n = self.slope.len();
        if !self.sorted {
            return (0, n);
        }
        let z0 = self.origin.z;
        // The line z0 + s·m over s ∈ [s0, s_out] reaches z_lo iff m ≥ min over the ends
        // of (z_lo − z0)/s, and gets below z_hi iff m ≤ max over the ends of (z_hi − z0)/s.
        let s0 = s_in.max(0.0);
        let m_far_lo = (z_lo - z0) / s_out;
        let m_far_hi = (z_hi - z0) / s_out;
        let (m_min, m_max) = if s0 > 0.0 {
            (m_far_lo.min((z_lo - z0) / s0), m_far_hi.max((z_hi - z0) / s0))
        } else {
            (if z0 >= z_lo { f64::NEG_INFINITY } else { m_far_lo }, if z0 <= z_hi { f64::INFINITY } else { m_far_hi })
        };
        let lo = self.slope.partition_point(|&m| m < m_min);
        let hi = self.slope.partition_point(|&m| m <= m_max);
        (lo, hi.max(lo))
    }
}

/// Scratch buffers of [`crate::RayCaster::cast_fan`] (reuse one per thread).
#[derive(Debug, Default)]
pub struct FanScratch {
    /// Traversal stack: node reference and entry distance.
    pub(crate) stack: Vec<(u32, f32)>,
    /// Per-ray working limits: `t` for rays `0..n`, then `s = t · h` for each.
    pub(crate) lim: Vec<f64>,
}

/// The footprint of a prism, padded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Footprint {
    /// A rectangle rotated by an angle with this cosine and sine.
    Rect { center: [f64; 2], half: [f64; 2], cos: f64, sin: f64 },
    /// A disc.
    Disc { center: [f64; 2], radius: f64 },
    /// An axis-aligned rectangle.
    Bounds { min: [f64; 2], max: [f64; 2] },
}

/// A vertical prism that holds one solid (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Prism {
    pub foot: Footprint,
    /// Padded `[z_min, z_max]`.
    pub z: [f64; 2],
}

impl Prism {
    /// The tightest prism of `shape` this module knows, padded by [`PRISM_PAD_M`] (plus a
    /// relative 1e-12 of the coordinates).
    pub fn of(shape: &Shape) -> Prism {
        let scale = |v: &[f64]| PRISM_PAD_M + 1e-12 * v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        match *shape {
            Shape::Box { center, half_extents, yaw_rad } => {
                let pad = scale(&[center.x, center.y, center.z, half_extents.x, half_extents.y, half_extents.z]);
                let (sin, cos) = yaw_rad.sin_cos();
                Prism {
                    foot: Footprint::Rect {
                        center: [center.x, center.y],
                        half: [half_extents.x + pad, half_extents.y + pad],
                        cos,
                        sin,
                    },
                    z: [center.z - half_extents.z - pad, center.z + half_extents.z + pad],
                }
            }
            Shape::Cylinder { center_xy, radius, z_min, z_max } => {
                let pad = scale(&[center_xy[0], center_xy[1], radius, z_min, z_max]);
                Prism {
                    foot: Footprint::Disc { center: center_xy, radius: radius + pad },
                    z: [z_min - pad, z_max + pad],
                }
            }
            Shape::Capsule { .. } | Shape::Sphere { .. } => Prism::of_bounds(&shape.aabb()),
        }
    }

    /// [`Prism::of`] given the shape's [`Shape::aabb`] (reused for the shapes whose
    /// footprint is their bounding rectangle).
    pub fn of_with_bounds(shape: &Shape, bounds: &crate::geom::Aabb) -> Prism {
        match shape {
            Shape::Capsule { .. } | Shape::Sphere { .. } => Prism::of_bounds(bounds),
            _ => Prism::of(shape),
        }
    }

    /// The prism of an axis-aligned box, padded.
    pub fn of_bounds(b: &crate::geom::Aabb) -> Prism {
        let pad = PRISM_PAD_M + 1e-12 * b.min.iter().chain(&b.max).fold(0.0_f64, |m, x| m.max(x.abs()));
        Prism {
            foot: Footprint::Bounds { min: [b.min[0] - pad, b.min[1] - pad], max: [b.max[0] + pad, b.max[1] + pad] },
            z: [b.min[2] - pad, b.max[2] + pad],
        }
    }

    /// `[s_in, s_out]` where the 2D ray `o + s · u` (`u` unit) crosses the footprint.
    #[inline]
    pub fn interval(&self, o: [f64; 2], u: [f64; 2]) -> Option<(f64, f64)> {
        match self.foot {
            Footprint::Rect { center, half, cos, sin } => {
                let (ox, oy) = (o[0] - center[0], o[1] - center[1]);
                let p = [cos * ox + sin * oy, -sin * ox + cos * oy];
                let d = [cos * u[0] + sin * u[1], -sin * u[0] + cos * u[1]];
                slabs(p, d, [-half[0], -half[1]], half)
            }
            Footprint::Disc { center, radius } => {
                let (ox, oy) = (o[0] - center[0], o[1] - center[1]);
                let b = ox * u[0] + oy * u[1];
                let c = ox * ox + oy * oy - radius * radius;
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                let sq = disc.sqrt();
                Some((-b - sq, -b + sq))
            }
            Footprint::Bounds { min, max } => slabs(o, u, min, max),
        }
    }
}

/// Interval of `p + s · d` inside the box `[lo, hi]` (2D slab test).
#[inline]
fn slabs(p: [f64; 2], d: [f64; 2], lo: [f64; 2], hi: [f64; 2]) -> Option<(f64, f64)> {
    let (mut s0, mut s1) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..2 {
        if d[k] == 0.0 {
            if p[k] < lo[k] || p[k] > hi[k] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[k];
        let (a, b) = ((lo[k] - p[k]) * inv, (hi[k] - p[k]) * inv);
        s0 = s0.max(a.min(b));
        s1 = s1.min(a.max(b));
    }
    (s0 <= s1).then_some((s0, s1))
}

/// The per-ray fallback of [`crate::RayCaster::cast_fan`].
pub(crate) fn cast_each<C: crate::RayCaster + ?Sized>(caster: &C, fan: &Fan, limits: &[f64], hits: &mut [Option<Hit>]) {
    for (k, (hit, &limit)) in hits.iter_mut().zip(limits).enumerate() {
        *hit = caster.cast_solids(&fan.ray(k), limit);
    }
}
