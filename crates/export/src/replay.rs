//! A navigation run (the trace `foresee nav experiment --traces` stores) → one MCAP file, for
//! Foxglove and Rerun with time scrubbing:
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransform` | `map → base_link`, the robot's true pose at every control cycle |
//! | `/people` | `foxglove.SceneUpdate` | the people as cylinders |
//! | `/plan/trajectory` | `foxglove.PointCloud` | the planned trajectory of the cycle, in `map` |
//! | `/risk/dynamic` | `foxglove.Grid` | the risk map the planner used: the dynamic risk's maximum over the horizon, 0–255 |
//!
//! Message times are the run's simulated time (from 0 s).

use std::path::Path;

use foresee_core::{Iso3, Stamp};
use nalgebra::Vector3;

use crate::foxglove::{self, Person};
use crate::session::{mcap_error, write_mcap};
use crate::{ExportError, McapSummary};

/// The topics of a replay, in channel order.
pub const REPLAY_TOPICS: [&str; 4] = ["/tf", "/people", "/plan/trajectory", "/risk/dynamic"];

/// A risk grid of a cycle: `cells × cells` bytes, row-major (row along +y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RiskGrid<'a> {
    /// The corner of cell (0, 0), map frame, m.
    pub origin_xy: [f64; 2],
    /// Cell size, m.
    pub cell_m: f64,
    /// Cells per side.
    pub cells: usize,
    /// Risk × 255.
    pub data: &'a [u8],
}

/// One control cycle of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayFrame<'a> {
    /// Simulated time, s.
    pub t_s: f64,
    /// The robot's pose `[x, y, yaw]`.
    pub robot: [f64; 3],
    /// People on the floor, map frame.
    pub people: &'a [[f32; 2]],
    /// The planned trajectory, map frame (empty when the robot braked).
    pub trajectory: &'a [[f32; 2]],
    /// The risk map used, if any.
    pub risk: Option<RiskGrid<'a>>,
}

/// Height of the people's cylinders, m.
const PERSON_HEIGHT_M: f64 = 1.7;

/// Writes the cycles of a run to `out` (atomically: a partial file never replaces a good one).
pub fn write_replay_mcap<'a>(
    frames: impl IntoIterator<Item = ReplayFrame<'a>>,
    out: &Path,
) -> Result<McapSummary, ExportError> {
    let frames: Vec<ReplayFrame<'a>> = frames.into_iter().collect();
    if frames.is_empty() {
        return Err(ExportError::NoFrames { session: out.display().to_string(), span: " (the trace is empty)".into() });
    }
    let cycle_s = match frames.as_slice() {
        [a, b, ..] => (b.t_s - a.t_s).max(1e-3),
        _ => 0.1,
    };
    let mcap_err = |e: mcap::McapError| mcap_error(out, e);
    let mut points = 0u64;
    let topics = [
        (REPLAY_TOPICS[0], foxglove::frame_transform_schema()),
        (REPLAY_TOPICS[1], foxglove::scene_update_schema()),
        (REPLAY_TOPICS[2], foxglove::point_cloud_schema()),
        (REPLAY_TOPICS[3], foxglove::grid_schema()),
    ];
    let (channels, bytes) = write_mcap(out, &topics, |writer, ch| {
        for f in &frames {
            let stamp = Stamp::from_secs_f64(f.t_s.max(0.0));
            let t = stamp.0 as u64;
            let [x, y, yaw] = f.robot;
            let base = Iso3::new(Vector3::new(x, y, 0.0), Vector3::new(0.0, 0.0, yaw));
            ch.write(writer, 0, t, &foxglove::frame_transform(stamp, "map", "base_link", &base)).map_err(mcap_err)?;
            let people: Vec<Person> = f
                .people
                .iter()
                .enumerate()
                .map(|(i, p)| Person {
                    id: i as u32,
                    xy: [f64::from(p[0]), f64::from(p[1])],
                    height_m: PERSON_HEIGHT_M,
                    moving: true,
                })
                .collect();
            ch.write(writer, 1, t, &foxglove::scene_update(stamp, "map", &people, cycle_s)).map_err(mcap_err)?;
            let xyz: Vec<[f32; 3]> = f.trajectory.iter().map(|p| [p[0], p[1], 0.05]).collect();
            points += xyz.len() as u64;
            ch.write(writer, 2, t, &foxglove::point_cloud(stamp, "map", &xyz, None)).map_err(mcap_err)?;
            if let Some(r) = f.risk {
                let fields = [("dynamic_max".to_string(), r.data.to_vec())];
                let m = foxglove::grid(stamp, "map", r.origin_xy, r.cells, r.cell_m, &fields);
                ch.write(writer, 3, t, &m).map_err(mcap_err)?;
            }
        }
        Ok(())
    })?;
    Ok(McapSummary { path: out.to_path_buf(), frames: frames.len(), points, channels, bytes })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_replay_reads_back_with_every_message_at_its_time() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run.mcap");
        let people = [[1.0f32, 2.0], [3.0, 4.0]];
        let traj = [[0.0f32, 0.0], [0.5, 0.1]];
        let risk = [0u8, 255, 10, 20];
        let frames = (0..3).map(|k| ReplayFrame {
            t_s: 0.1 * f64::from(k),
            robot: [f64::from(k), 0.0, 0.3],
            people: &people,
            trajectory: if k == 1 { &[] } else { &traj },
            risk: (k > 0).then_some(RiskGrid { origin_xy: [-1.0, -1.0], cell_m: 1.0, cells: 2, data: &risk }),
        });
        let s = write_replay_mcap(frames, &out).unwrap();
        assert_eq!((s.frames, s.points), (3, 4));
        let counts: Vec<(&str, u64)> = s.channels.iter().map(|c| (c.topic.as_str(), c.messages)).collect();
        assert_eq!(counts, [("/tf", 3), ("/people", 3), ("/plan/trajectory", 3), ("/risk/dynamic", 2)]);
        let bytes = std::fs::read(&out).unwrap();
        let mut seen = Vec::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            seen.push((m.channel.topic.clone(), m.log_time));
            if m.channel.topic == "/tf" {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                assert_eq!(v["child_frame_id"], "base_link");
            }
        }
        assert_eq!(seen.len(), 11);
        assert!(seen.contains(&("/risk/dynamic".to_string(), 200_000_000)));
        assert!(write_replay_mcap([], &dir.path().join("empty.mcap")).is_err());
        assert!(!dir.path().join("empty.mcap").exists());
    }
}
