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
