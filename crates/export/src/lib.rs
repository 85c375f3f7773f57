//! Exports of recorded sessions for outside viewers.
//!
//! [`write_session_mcap`] writes one session as an MCAP file with Foxglove's well-known schemas
//! ([`foxglove`]), JSON-encoded, so that it opens in Foxglove and in Rerun with time scrubbing:
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransform` | `map → base_link` at every exported frame (the session's localization), `base_link → lidar` once |
//! | `/lidar/points` | `foxglove.PointCloud` | every exported frame in the `lidar` frame, with its automatic `label` when the session is annotated |
//! | `/people` | `foxglove.SceneUpdate` | the simulator's people as cylinders (simulated sessions) |
//! | `/sogm/dynamic` | `foxglove.Grid` | the predicted dynamic occupancy at 1, 2, 3 and 4 s and its maximum over the horizon, 0–255 (when predictions are given) |
//!
//! [`write_replay_mcap`] writes a navigation run (robot, people, planned trajectory, risk map).
//!
//! Message times are the frames' stamps. The file is written next to its destination and
//! renamed into place when complete.

pub mod foxglove;
mod replay;
mod session;

pub use replay::{REPLAY_TOPICS, ReplayFrame, RiskGrid, write_replay_mcap};
pub use session::{ChannelCount, ExportError, McapOptions, McapSummary, TOPICS, write_session_mcap};
