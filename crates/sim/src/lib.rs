//! The foresee simulator: a building, crowds of Flow Followers and a Jackal-like robot.
//! The lidar and the geometry it sees live in `foresee-lidar`.
