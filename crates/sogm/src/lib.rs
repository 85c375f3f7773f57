//! The Spatiotemporal Occupancy Grid Map (paper §IV-B) and what every crate that makes or
//! uses one shares:
//!
//! * [`SogmGeometry`]: cells, cell size, time layers and their spacing, in f64 metres and
//!   seconds: the one definition that the network's checkpoint, the navigation config and
//!   the tensors are compared against;
//! * [`Sogm`]: the per-class occupancy tensor on a world-aligned grid (what the risk map and
//!   the planner read);
//! * [`CentredSogm`]: a prediction on the grid centred on the sensor (the network's output),
//!   and its bilinear resampling onto a world-aligned [`Sogm`];
//! * [`raster`]: the one disk rasteriser of the LinSOGM and GtSOGM baselines, in the
//!   evaluation and in the closed loop;
//! * [`metrics`]: precision–recall counts and average precision of the dynamic channel;
//! * [`Predictor`]: what a source of predictions from lidar frames implements (the trained
//!   network in `foresee-net`), and what the navigation and a robot node consume.
//!
//! Pure computation, no I/O.

mod centred;
mod error;
mod geometry;
pub mod metrics;
mod predictor;
pub mod raster;
mod tensor;

pub use centred::{CentredSogm, sample_centred};
pub use error::SogmError;
pub use geometry::SogmGeometry;
pub use predictor::{Frame, PredictError, Predictor};
pub use raster::Plane;
pub use tensor::{SOGM_CLASSES, Sogm, SogmClass};
