//! The foresee simulator: a building, crowds of Flow Followers, a Jackal-like robot and a
//! spinning 32-beam lidar whose columns fire at their own times (real motion distortion),
//! with per-point ground-truth categories.

pub mod geom;
