//! Geometry and the lidar of the foresee simulator: solid primitives, ray casting with an
//! acceleration structure, articulated pedestrian bodies and the spinning-lidar model.

pub mod geom;
