//! The data pipeline: sessions on disk → training examples (ref §3.5, §5.2).
//!
//! * [`session`]: a session's frames, trajectory, motion-rectified frames, labels, 2D+t points;
//! * [`index`]: the usable frames of a root and the dynamic class (ref §4.3);
//! * [`example`]: merging, cropping, subsampling, augmentation (ref §3.5);
//! * [`sogm_gt`]: the SOGM label tensor (ref §5.2);
//! * [`ideal`]: annotations from the simulator's ground truth (tests, oracle experiments).

pub mod error;
pub mod example;
pub mod ideal;
pub mod index;
pub mod session;
pub mod sogm_gt;

pub use error::{DataError, DataResult};
pub use example::{AugmentConfig, DataConfig, Example, build_example, label_frames};
pub use index::{IndexedFrame, RootIndex, annotated_sessions};
pub use session::{MapFrame, MapSogmPoint, SessionData};
pub use sogm_gt::{SogmGtConfig, SogmPoint, label_times, sogm_ground_truth};
