//! A recorded session written as MCAP and read back with the `mcap` crate's reader: every
//! channel with its schema and message count, and the numbers in the messages against the
//! session's files.
#![allow(clippy::unwrap_used)]

use base64::Engine as _;
use foresee_core::Iso3;
use foresee_export::{ChannelCount, McapOptions, TOPICS, write_session_mcap};
use foresee_io::Dataset;
use foresee_record::{RecordOptions, SessionKind, record_session};
use foresee_sim::builtin_world;
use foresee_sogm::{CentredSogm, SogmClass, SogmGeometry};
use serde_json::Value;
use std::collections::BTreeMap;

fn recorded() -> (tempfile::TempDir, Dataset, String) {
    let dir = tempfile::tempdir().unwrap();
    let ds = Dataset::create(dir.path()).unwrap();
    let mut o = RecordOptions::new("atrium", builtin_world("atrium").unwrap(), SessionKind::Crowd, 7, 0.6);
    o.warmup_s = 0.5;
    let summary = record_session(&ds, &o, &mut |_, _| {}).unwrap();
    (dir, ds, summary.session)
}

/// Messages of the file by topic: (schema name, log time, JSON).
fn read_back(path: &std::path::Path) -> BTreeMap<String, Vec<(String, u64, Value)>> {
    let bytes = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<(String, u64, Value)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "json");
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        out.entry(m.channel.topic.clone()).or_default().push((schema.name.clone(), m.log_time, v));
    }
    out
}

fn decode(v: &Value) -> Vec<u8> {
    base64::engine::general_purpose::STANDARD.decode(v["data"].as_str().unwrap()).unwrap()
}

#[test]
fn session_reads_back_with_every_channel_and_its_numbers() {
    let (dir, ds, name) = recorded();
    let s = ds.session(&name).unwrap();
    let frames = s.frames().unwrap();
    assert_eq!(frames.len(), 6);
    let mount = Iso3::translation(0.0, 0.0, 0.5767);
    // one prediction at the third frame: a blob whose dynamic probability is 0.5 at 1 s
    let g = SogmGeometry::default();
    let mut data = vec![0.0f32; g.t_steps * 3 * g.cells * g.cells];
    let at = |t: usize, row: usize, col: usize| ((t * 3 + SogmClass::Dynamic as usize) * g.cells + row) * g.cells + col;
    data[at(9, 47, 50)] = 0.5;
    data[at(39, 47, 60)] = 1.0;
    let prediction = CentredSogm { stamp: frames[2].stamp, centre_xy: [1.0, 2.0], geometry: g, data };
    let out = dir.path().join("export").join("session.mcap");
    let opts = McapOptions { every: 2, base_from_sensor: mount, span_s: None };
    let mut calls = Vec::new();
    let summary = write_session_mcap(&ds, &name, &out, &opts, &[prediction], &mut |d, t| calls.push((d, t))).unwrap();
    assert_eq!(calls, [(1, 3), (2, 3), (3, 3)]);
    assert_eq!(summary.frames, 3);
    assert!(summary.bytes > 0 && summary.bytes == std::fs::metadata(&out).unwrap().len());
    // no temporary file left beside it
    assert_eq!(std::fs::read_dir(out.parent().unwrap()).unwrap().count(), 1);

    let got = read_back(&out);
    let count = |t: &str| got.get(t).map_or(0, Vec::len) as u64;
    // the summary's counts are what the reader finds
    let expected: Vec<ChannelCount> = summary.channels.clone();
    for c in &expected {
        assert_eq!(count(&c.topic), c.messages, "{}", c.topic);
        assert!(got[&c.topic].iter().all(|(schema, _, _)| *schema == c.schema));
    }
    assert_eq!(expected.iter().map(|c| c.topic.as_str()).collect::<Vec<_>>(), TOPICS);
    // 3 frames: map → base_link each, plus base_link → lidar once; 3 clouds, 3 crowds, 1 grid
    assert_eq!([count("/tf"), count("/lidar/points"), count("/people"), count("/sogm/dynamic")], [4, 3, 3, 1]);

    // the points of the first exported frame, bytes for bytes
    let cloud = foresee_io::ply::read_cloud(&frames[0].path).unwrap();
    let (_, t, m) = &got["/lidar/points"][0];
    assert_eq!(*t, frames[0].stamp.0 as u64);
    assert_eq!(m["frame_id"], "lidar");
    let d = decode(m);
    assert_eq!(m["point_stride"], 12, "not annotated: no label field");
    assert_eq!(d.len(), 12 * cloud.len());
    let k = cloud.len() / 2;
    let f = |o: usize| f32::from_le_bytes(d[12 * k + o..12 * k + o + 4].try_into().unwrap());
    assert_eq!([f(0), f(4), f(8)], [cloud.x[k], cloud.y[k], cloud.z[k]]);
    // the exported frames are every second one
    let times: Vec<u64> = got["/lidar/points"].iter().map(|(_, t, _)| *t).collect();
    assert_eq!(times, [0, 2, 4].map(|i| frames[i].stamp.0 as u64));

    // the localization at a frame and the mount
    let trajectory = foresee_io::poses::read_poses(&s.loc_pose_path(), Some(frames[0].stamp)).unwrap();
    let base = trajectory.at(frames[2].stamp).unwrap();
    let tf: Vec<&Value> = got["/tf"].iter().map(|(_, _, v)| v).collect();
    assert_eq!(
        (tf[0]["parent_frame_id"].as_str(), tf[0]["child_frame_id"].as_str()),
        (Some("base_link"), Some("lidar"))
    );
    assert!((tf[0]["translation"]["z"].as_f64().unwrap() - 0.5767).abs() < 1e-12);
    let second = tf.iter().filter(|v| v["child_frame_id"] == "base_link").nth(1).unwrap();
    let t = base.translation.vector;
    for (axis, want) in [("x", t.x), ("y", t.y), ("z", t.z)] {
        assert!((second["translation"][axis].as_f64().unwrap() - want).abs() < 1e-9, "{axis}");
    }
    let q = base.rotation.quaternion();
    assert!((second["rotation"]["w"].as_f64().unwrap() - q.w).abs() < 1e-9);

    // the people of the first frame from sim/actors.csv
    let actors = foresee_record::actors::read_actors(&s.sim_dir().join("actors.csv")).unwrap();
    let now: Vec<_> = actors.iter().filter(|r| r.stamp == frames[0].stamp).collect();
    let (_, _, crowd) = &got["/people"][0];
    let entities = crowd["entities"].as_array().unwrap();
    assert_eq!(entities.len(), now.len());
    let first = &entities[0]["cylinders"][0];
    assert!((first["pose"]["position"]["x"].as_f64().unwrap() - now[0].state.position.x).abs() < 1e-9);
    assert!((first["size"]["z"].as_f64().unwrap() - now[0].state.height_m).abs() < 1e-9);

    // the prediction: at its stamp, on the map-frame grid around its centre, 0–255 values
    let (_, t, grid) = &got["/sogm/dynamic"][0];
    assert_eq!(*t, frames[2].stamp.0 as u64);
    assert_eq!(grid["column_count"], 95);
    let names: Vec<&str> = grid["fields"].as_array().unwrap().iter().map(|f| f["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["dynamic_1s", "dynamic_2s", "dynamic_3s", "dynamic_4s", "dynamic_max"]);
    let cells = decode(grid);
    assert_eq!(cells.len(), 95 * 95 * 5);
    let cell = |row: usize, col: usize, field: usize| cells[(row * 95 + col) * 5 + field];
    assert_eq!((cell(47, 50, 0), cell(47, 50, 4)), (128, 128));
    assert_eq!((cell(47, 60, 3), cell(47, 60, 4), cell(47, 60, 0)), (255, 255, 0));
    assert!((grid["pose"]["position"]["x"].as_f64().unwrap() - (1.0 - 0.5 * 95.0 * 0.12)).abs() < 1e-9);
}

#[test]
fn a_session_without_poses_or_frames_is_refused_by_name() {
    let (dir, ds, name) = recorded();
    let s = ds.session(&name).unwrap();
    let out = dir.path().join("x.mcap");
    let span = McapOptions { span_s: Some([50.0, 60.0]), ..McapOptions::default() };
    let e = write_session_mcap(&ds, &name, &out, &span, &[], &mut |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("no frame to export between 50 s and 60 s"), "{e}");
    std::fs::remove_file(s.loc_pose_path()).unwrap();
    std::fs::remove_file(s.gt_pose_path()).unwrap();
    let e = write_session_mcap(&ds, &name, &out, &McapOptions::default(), &[], &mut |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("no pose file") && e.to_string().contains(&name), "{e}");
    assert!(!out.exists(), "a failed export leaves no file");
}
