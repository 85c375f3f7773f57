//! Morphology for the annotation pipeline (Thomas, Zhang, Barfoot, T-RO 2022):
//! - [`points`]: erosion, dilation, opening and closing of a positive point set by a negative
//!   one with a ball of radius r (paper §III-C), in any dimension (3D, 2D + time);
//! - [`raster`]: binary morphology with disks on a 2D grid, used to remove pepper noise from
//!   the SOGM points (reference `network-annotation-sim.md` §5.1 step 4).
//!
//! Both return masks, never copies of the points, and are deterministic for any thread count.

mod ball;
mod error;
pub mod points;
pub mod raster;

pub use ball::BallIndex;
pub use error::MorphoError;
pub use points::{Selection, closing, closing_masked, dilation, erosion, opening, opening_masked, within};
pub use raster::Raster;
