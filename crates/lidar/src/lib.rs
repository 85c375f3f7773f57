//! Geometry and the lidar of the foresee simulator: solid primitives, ray casting with an
//! acceleration structure, articulated pedestrian bodies and the spinning-lidar model.

pub mod bvh;
pub mod geom;
pub mod raycast;

pub use bvh::Bvh;
pub use geom::{Aabb, Shape, Solid};
pub use raycast::{BruteForce, Hit, HitTarget, Ray, RayCaster, SurfaceHit, intersect_floor, intersect_shape};
