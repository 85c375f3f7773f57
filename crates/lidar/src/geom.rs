//! Solid primitives of the simulated world, shared by the world description, the
//! pedestrian bodies and the lidar's ray caster. Coordinates are in the world frame,
//! metres, z up, the floor at z = 0.

use foresee_core::SimCategory;
use nalgebra::{Point3, Vector3};

/// A solid the lidar can hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A box standing upright, rotated by `yaw_rad` about z around its centre.
    Box {
        /// Centre of the box.
        center: Point3<f64>,
        /// Half extents along the box's own x, y, z axes.
        half_extents: Vector3<f64>,
        /// Rotation about the world z axis, radians.
        yaw_rad: f64,
    },
    /// A vertical cylinder from `z_min` to `z_max`.
    Cylinder {
        /// Centre of the base disc (z ignored; use `z_min`).
        center_xy: [f64; 2],
        /// Radius, metres.
        radius: f64,
        /// Bottom height, metres.
        z_min: f64,
        /// Top height, metres.
        z_max: f64,
    },
    /// A capsule: all points within `radius` of the segment `a`–`b`.
    Capsule {
        /// One end of the axis.
        a: Point3<f64>,
        /// The other end of the axis.
        b: Point3<f64>,
        /// Radius, metres.
        radius: f64,
    },
    /// A sphere.
    Sphere {
        /// Centre.
        center: Point3<f64>,
        /// Radius, metres.
        radius: f64,
    },
}

/// A shape with what it is, and which object it belongs to (e.g. actor index), so that a
/// lidar return can be labelled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solid {
    /// The geometry.
    pub shape: Shape,
    /// Ground-truth category of the points on it.
    pub category: SimCategory,
    /// Owner id (actor index, furniture index, …); `u32::MAX` for the building.
    pub owner: u32,
}

/// An axis-aligned bounding box in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: [f64; 3],
    /// Upper corner.
    pub max: [f64; 3],
}

impl Aabb {
    /// The empty box (union identity).
    pub const EMPTY: Aabb = Aabb { min: [f64::INFINITY; 3], max: [f64::NEG_INFINITY; 3] };

    /// The smallest box holding both.
    #[inline]
    pub fn union(&self, other: &Aabb) -> Aabb {
        let mut b = *self;
        for k in 0..3 {
            b.min[k] = b.min[k].min(other.min[k]);
            b.max[k] = b.max[k].max(other.max[k]);
        }
        b
    }

    /// This box grown to hold `p`.
    #[inline]
    pub fn grow_point(&self, p: [f64; 3]) -> Aabb {
        let mut b = *self;
        for (k, v) in p.into_iter().enumerate() {
            b.min[k] = b.min[k].min(v);
            b.max[k] = b.max[k].max(v);
        }
        b
    }

    /// This box grown by `margin` metres on every side.
    pub fn padded(&self, margin: f64) -> Aabb {
        Aabb { min: self.min.map(|v| v - margin), max: self.max.map(|v| v + margin) }
    }

    /// Centre of the box.
    #[inline]
    pub fn center(&self) -> [f64; 3] {
        [0.5 * (self.min[0] + self.max[0]), 0.5 * (self.min[1] + self.max[1]), 0.5 * (self.min[2] + self.max[2])]
    }

    /// Half the surface area (the SAH cost only needs a proportional measure); 0 when empty.
    #[inline]
    pub fn half_area(&self) -> f64 {
        let d = [self.max[0] - self.min[0], self.max[1] - self.min[1], self.max[2] - self.min[2]];
        if d.iter().any(|&v| v < 0.0) { 0.0 } else { d[0] * d[1] + d[1] * d[2] + d[2] * d[0] }
    }

    /// True when no point is inside (min > max on some axis).
    pub fn is_empty(&self) -> bool {
        (0..3).any(|k| self.min[k] > self.max[k])
    }
}

/// Absolute padding added to every primitive's bounding box, metres. The boxes feed only
/// the culling of the acceleration structures; a little slack guarantees they stay
/// conservative against the rounding of the exact intersection routines.
const AABB_PAD_M: f64 = 1e-7;

impl Shape {
    /// Euclidean distance from `p` to the surface, negative inside (exact outside; inside, the
    /// distance to the nearest face or the axis's end caps).
    pub fn signed_distance(&self, p: Point3<f64>) -> f64 {
        match *self {
            Shape::Sphere { center, radius } => (p - center).norm() - radius,
            Shape::Capsule { a, b, radius } => {
                let ab = b - a;
                let len2 = ab.norm_squared();
                let s = if len2 > 0.0 { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
                (p - (a + s * ab)).norm() - radius
            }
            Shape::Cylinder { center_xy, radius, z_min, z_max } => {
                let dr = (p.x - center_xy[0]).hypot(p.y - center_xy[1]) - radius;
                let dz = (z_min - p.z).max(p.z - z_max);
                if dr > 0.0 && dz > 0.0 { dr.hypot(dz) } else { dr.max(dz) }
            }
            Shape::Box { center, half_extents, yaw_rad } => {
                let (s, c) = yaw_rad.sin_cos();
                let o = p - center;
                let local = [c * o.x + s * o.y, -s * o.x + c * o.y, o.z];
                let q: [f64; 3] = std::array::from_fn(|k| local[k].abs() - half_extents[k]);
                let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
                outside + q.iter().copied().fold(f64::NEG_INFINITY, f64::max).min(0.0)
            }
        }
    }

    /// A conservative world-frame bounding box (padded by 0.1 µm).
    pub fn aabb(&self) -> Aabb {
        let b = match *self {
            Shape::Box { center, half_extents, yaw_rad } => {
                let (s, c) = yaw_rad.sin_cos();
                let ex = c.abs() * half_extents.x + s.abs() * half_extents.y;
                let ey = s.abs() * half_extents.x + c.abs() * half_extents.y;
                Aabb {
                    min: [center.x - ex, center.y - ey, center.z - half_extents.z],
                    max: [center.x + ex, center.y + ey, center.z + half_extents.z],
                }
            }
            Shape::Cylinder { center_xy, radius, z_min, z_max } => Aabb {
                min: [center_xy[0] - radius, center_xy[1] - radius, z_min],
                max: [center_xy[0] + radius, center_xy[1] + radius, z_max],
            },
            Shape::Capsule { a, b, radius } => {
                let lo = a.inf(&b);
                let hi = a.sup(&b);
                Aabb {
                    min: [lo.x - radius, lo.y - radius, lo.z - radius],
                    max: [hi.x + radius, hi.y + radius, hi.z + radius],
                }
            }
            Shape::Sphere { center, radius } => Aabb {
                min: [center.x - radius, center.y - radius, center.z - radius],
                max: [center.x + radius, center.y + radius, center.z + radius],
            },
        };
        b.padded(AABB_PAD_M + 1e-12 * b.max.iter().chain(b.min.iter()).fold(0.0_f64, |m, v| m.max(v.abs())))
    }

    /// True when every parameter is finite and every size non-negative.
    pub fn is_valid(&self) -> bool {
        let fin = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match *self {
            Shape::Box { center, half_extents, yaw_rad } => {
                fin(center.coords.as_slice())
                    && fin(half_extents.as_slice())
                    && yaw_rad.is_finite()
                    && half_extents.iter().all(|&h| h >= 0.0)
            }
            Shape::Cylinder { center_xy, radius, z_min, z_max } => {
                fin(&center_xy) && fin(&[radius, z_min, z_max]) && radius >= 0.0 && z_min <= z_max
            }
            Shape::Capsule { a, b, radius } => {
                fin(a.coords.as_slice()) && fin(b.coords.as_slice()) && radius.is_finite() && radius >= 0.0
            }
            Shape::Sphere { center, radius } => fin(center.coords.as_slice()) && radius.is_finite() && radius >= 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yawed_box_aabb_holds_corners() {
        let s =
            Shape::Box { center: Point3::new(1.0, 2.0, 0.5), half_extents: Vector3::new(1.0, 0.2, 0.5), yaw_rad: 0.7 };
        let b = s.aabb();
        let (sn, cs) = 0.7_f64.sin_cos();
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let (lx, ly) = (sx * 1.0, sy * 0.2);
            let x = 1.0 + cs * lx - sn * ly;
            let y = 2.0 + sn * lx + cs * ly;
            assert!(x >= b.min[0] && x <= b.max[0] && y >= b.min[1] && y <= b.max[1]);
        }
        assert!(s.is_valid());
        assert!(!Shape::Sphere { center: Point3::origin(), radius: f64::NAN }.is_valid());
    }

    #[test]
    fn union_and_area() {
        let a = Aabb { min: [0.0; 3], max: [1.0; 3] };
        let b = Aabb { min: [2.0; 3], max: [3.0; 3] };
        assert_eq!(a.union(&b), Aabb { min: [0.0; 3], max: [3.0; 3] });
        assert_eq!(a.half_area(), 3.0);
        assert!(Aabb::EMPTY.is_empty());
        assert_eq!(Aabb::EMPTY.union(&a), a);
    }
}
