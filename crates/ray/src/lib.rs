//! PointRay: occupancy probabilities on a point map from lidar frames (Thomas, Zhang,
//! Barfoot, T-RO 2022, §III-B, eq. 2; original code: reference `slam-ray-teb.md` §2).
//!
//! Each map point `x_i` carries `n_i` (seen) and `o_i` (occupied) counts ([`Occupancy`]). Per
//! frame, map voxels hit by a frame point (or 3×3×3-adjacent to one) get `n += 1, o += 1`; the
//! frame is cut into 16 time slices, each projected with its median pose into a frustum grid
//! (rows = lidar rings, columns = 0.5° of azimuth, each cell = the smallest range); the other
//! map points of the tiles those frustums cross get `n += 1` when they lie in free space
//! (cond_A and cond_B of eq. 2). Finally `p_i = o_i/n_i` when `n_i ≥ n_min`, else 0.5.
//!
//! Bugs of the original avoided (reference §7.6 and §2): one slice works (no empty
//! `aligned_origins`), points need not be sorted by time, end tiles of a ray are walked, the
//! azimuth needs no unwrapping (columns are relative to each slice's centre), the rings are
//! looked up by elevation rather than by index, and a map point is counted at most once per
//! frame (hits exclude it from the free test).
//!
//! Deterministic: the counts do not depend on the rayon thread count (every parallel step
//! either writes disjoint data or produces sets that are applied as commutative increments).

mod angles;
mod config;
mod error;
mod frustum;
mod map_index;
mod occupancy;
mod pointray;
mod rings;

pub use angles::{Spherical, fast_atan2, wrap_pi};
pub use config::{MapSearch, MarginRule, PointRayConfig};
pub use error::RayError;
pub use occupancy::Occupancy;
pub use pointray::{FrameStats, PointRay, cond_a, cond_b, interpolated_poses};
pub use rings::RingModel;
