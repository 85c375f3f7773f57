//! `foresee ros node` against a real ROS master (Debian's `roscore`, started here on a free
//! port of 127.0.0.1) and a rospy listener (`tests/listen.py`): a recorded session's frames are
//! published as a lidar driver and tf would publish them, and what rospy receives must equal,
//! byte for byte and cell for cell, what the onboard system computes in-process from the same
//! messages. Skipped, saying so, where `roscore` or `/usr/bin/python3`'s rospy is missing
//! (`.ci/run` installs them).
#![allow(clippy::unwrap_used)]

use foresee_core::{Iso3, Stamp};
use foresee_pipeline::onboard::{Onboard, OnboardOptions};
use foresee_pipeline::slam_run::{SlamRun, run_slam};
use foresee_pipeline::{Silent, stages::record_sessions};
use foresee_record::{PlannedSession, SessionKind};
use foresee_ros::defs::full_text;
use foresee_ros::encode;
use foresee_ros::msg::{Header, decode_tf_message};
use foresee_rosnode::node::{cloud_of, visu_grids_of, vox_grid_of};
use foresee_rosnode::{Frames, NodeOptions, Topics};
use roslibrust::ros1::NodeHandle;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

mod common;

const FRAMES: usize = 5;
/// Frames then sent back to back, faster than the node processes them.
const BURST: usize = 4;

/// A recorded session's frames, its odometry, its map (`foresee slam`) and the lidar mount.
struct Session {
    frames: Vec<(Stamp, foresee_core::PointCloud)>,
    odometry: foresee_core::Trajectory,
    map: PathBuf,
    base_from_sensor: Iso3,
}

fn session(dir: &Path) -> Session {
    let root = dir.join("data");
    let dataset = foresee_io::Dataset::create(&root).unwrap();
    let world = foresee_sim::builtin_world("atrium").unwrap();
    let plan = [PlannedSession { kind: SessionKind::Crowd, seed: 5, duration_s: 2.0 }];
    let recorded = record_sessions(&dataset, "atrium", &world, &plan, &|_| {}, "", &Silent).unwrap();
    let name = recorded[0].session.clone();
    let run = SlamRun { out: Some(dir.join("slam")), ..SlamRun::new(&root, &name) };
    let mount = run.mount_height_m;
    let s = run_slam(&run, &Silent).unwrap();
    let map = s.outputs.2.clone().unwrap();
    let sess = foresee_io::Dataset::open(&root).unwrap().session(&name).unwrap();
    let frames = sess
        .frames()
        .unwrap()
        .into_iter()
        .take(FRAMES + BURST)
        .map(|f| (f.stamp, foresee_io::ply::read_cloud(&f.path).unwrap()))
        .collect();
    let odometry = foresee_io::poses::read_poses(&sess.loc_pose_path(), None).unwrap();
    Session { frames, odometry, map, base_from_sensor: Iso3::translation(0.0, 0.0, mount) }
}

/// The messages a driver and tf publish for frame `k`: (tf payload, cloud payload).
fn messages(s: &Session, k: usize) -> (Vec<u8>, Vec<u8>) {
    let (stamp, cloud) = &s.frames[k];
    let h = |frame: &str| Header { seq: k as u32, stamp: *stamp, frame_id: frame.into() };
    let odom = s.odometry.at(*stamp).unwrap();
    let tf = encode::tf_message(&[(h("odom"), "base_link", odom)]);
    let n = cloud.len();
    let pts = (0..n).map(|i| {
        let intensity = cloud.intensity.as_ref().map_or(0.0, |v| v[i]);
        let ring = cloud.ring.as_ref().map_or(0, |v| v[i]);
        let time = cloud.time_s.as_ref().map_or(0.0, |v| v[i]);
        ([cloud.x[i], cloud.y[i], cloud.z[i], intensity], ring, time)
    });
    (tf, encode::velodyne_cloud(&h("velodyne"), pts))
}

fn framed(p: &[u8]) -> Vec<u8> {
    let mut v = (p.len() as u32).to_le_bytes().to_vec();
    v.extend_from_slice(p);
    v
}

#[test]
fn rospy_receives_what_the_onboard_system_computes() {
    if !common::have_roscore() {
        eprintln!("skipped: no roscore on the PATH (Debian's ros-core)");
        return;
    }
    if !common::have("/usr/bin/python3", &["-c", "import rospy, nav_msgs.msg"]) {
        eprintln!("skipped: /usr/bin/python3 has no rospy / nav_msgs");
        return;
    }
    let Some(checkpoint) = foresee_pipeline::demo::shipped_weights() else {
        panic!("the shipped weights (models/cpu) are part of the repository");
    };
    common::log_to_stderr(log::LevelFilter::Debug);
    let dir = tempfile::tempdir().unwrap();
    let s = session(dir.path());
    let init = s.odometry.at(s.frames[0].0).unwrap();
    let onboard = OnboardOptions::new(s.map.clone(), checkpoint, init, s.base_from_sensor);

    let home = dir.path().join("ros_home");
    let (_core, uri) = common::roscore(&home);

    let listened = dir.path().join("listened");
    std::fs::create_dir_all(&listened).unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let summary = rt.block_on(async {
        assert!(foresee_rosnode::wait_for_master(&uri, Duration::from_secs(30)).await, "roscore did not answer");
        let options = NodeOptions {
            master_uri: uri.clone(),
            name: "/foresee".into(),
            topics: Topics::default(),
            frames: Frames::default(),
            odom_topic: false,
            onboard: onboard.clone(),
            deadline_s: 10.0,
            max_frames: None,
        };
        let (stop_node, node_stopped) = tokio::sync::oneshot::channel::<()>();
        let node = tokio::spawn(foresee_rosnode::run(options, async {
            let _ = node_stopped.await;
        }));

        // the driver and tf, as a robot would publish them
        let nh = NodeHandle::new(&uri, "/test_driver").await.unwrap();
        let def = |t: &str| full_text(t).unwrap();
        let points = nh
            .advertise_any("/velodyne_points", "sensor_msgs/PointCloud2", &def("sensor_msgs/PointCloud2"), 4, false)
            .await
            .unwrap();
        let tf = nh.advertise_any("/tf", "tf2_msgs/TFMessage", &def("tf2_msgs/TFMessage"), 50, false).await.unwrap();
        let t0 = Instant::now();
        while !(points.has_connected_clients() && tf.has_connected_clients()) {
            assert!(t0.elapsed() < Duration::from_secs(60), "the node did not subscribe");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        // the rospy listener, once the node advertises
        let mut listener = Command::new("/usr/bin/python3");
        listener.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/listen.py")).arg(&listened);
        common::ros_env(&mut listener, &uri, &home);
        let listener = common::Stop(listener.spawn().unwrap());
        assert!(
            common::wait_for(&listened.join("ready"), Duration::from_secs(60)),
            "the rospy listener did not connect"
        );
        // rospy counts a connection before its handshake ends; what the node sends before that
        // is lost (as for any late subscriber)
        tokio::time::sleep(Duration::from_millis(1500)).await;

        for k in 0..FRAMES {
            let (tf_msg, cloud_msg) = messages(&s, k);
            tf.publish(framed(&tf_msg)).await.unwrap();
            tokio::time::sleep(Duration::from_millis(100)).await;
            points.publish(framed(&cloud_msg)).await.unwrap();
            let got = listened.join(format!("sub_{k}.bin"));
            if !common::wait_for(&got, Duration::from_secs(120)) {
                let errors = std::fs::read_to_string(listened.join("errors.txt")).unwrap_or_default();
                let files: Vec<_> = std::fs::read_dir(&listened).unwrap().map(|e| e.unwrap().file_name()).collect();
                panic!("no /sub_points for frame {k}; the listener has {files:?}, its errors: {errors}");
            }
        }
        // the last grids may still be on their way
        assert!(common::wait_for(&listened.join(format!("static_{}.json", FRAMES - 1)), Duration::from_secs(30)));
        // a burst: a frame that arrives while one is processed waits, a newer one replaces it,
        // and the newest is always processed
        for k in FRAMES..FRAMES + BURST {
            let (tf_msg, cloud_msg) = messages(&s, k);
            tf.publish(framed(&tf_msg)).await.unwrap();
            points.publish(framed(&cloud_msg)).await.unwrap();
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        let last = FRAMES + BURST - 1;
        assert!(
            common::wait_for(&listened.join(format!("sub_{last}.bin")), Duration::from_secs(120)),
            "the newest frame"
        );
        tokio::time::sleep(Duration::from_millis(500)).await;
        let _ = stop_node.send(());
        let summary = tokio::time::timeout(Duration::from_secs(60), node).await.unwrap().unwrap().unwrap();
        drop(listener);
        summary
    });
    assert_eq!(summary.failed, 0, "{summary:?}");
    assert_eq!(
        summary.frames + summary.dropped,
        FRAMES + BURST,
        "every frame processed or counted dropped: {summary:?}"
    );
    assert!(summary.dropped >= 1 && summary.frames >= FRAMES + 2, "{summary:?}");

    // the same messages, in-process
    let mut ob = Onboard::new(onboard).unwrap();
    let mut compared = 0;
    for k in 0..FRAMES {
        let (tf_msg, cloud_msg) = messages(&s, k);
        let odom = decode_tf_message(&tf_msg).unwrap()[0].transform.to_iso().unwrap();
        let (h, cloud, _) = cloud_of(&cloud_msg).unwrap();
        let stamp = h.stamp;
        let frame = ob.process(stamp, &cloud, Some(odom)).unwrap();
        let header = Header { seq: k as u32, stamp, frame_id: "map".into() };
        let sub = std::fs::read(listened.join(format!("sub_{k}.bin"))).unwrap();
        let sub_msg = foresee_ros::msg::decode_point_cloud2(&sub).unwrap();
        assert_eq!(sub_msg.width as usize, frame.points.len(), "frame {k}");
        let Some(expected) = vox_grid_of(&frame, header.clone()) else {
            assert!(k < 2, "frame {k}: no prediction");
            assert!(!listened.join(format!("vox_{k}.bin")).exists());
            continue;
        };
        let got = std::fs::read(listened.join(format!("vox_{k}.bin"))).unwrap();
        let got = encode::decode_vox_grid(&got).unwrap();
        assert_eq!((got.width, got.height, got.depth), (expected.width, expected.height, expected.depth));
        assert_eq!((got.origin, got.dl, got.dt), (expected.origin, expected.dl, expected.dt));
        let differ = got.data.iter().zip(&expected.data).filter(|(a, b)| a != b).count();
        assert_eq!(differ, 0, "frame {k}: {differ} of {} cells differ", got.data.len());
        assert_eq!(got, expected, "frame {k}");
        assert!(expected.data.iter().any(|&b| b > 0), "frame {k}: an all-zero risk proves nothing");
        let conn: serde_json::Value =
            serde_json::from_slice(&std::fs::read(listened.join(format!("vox_{k}.json"))).unwrap()).unwrap();
        assert_eq!(conn["type"], "vox_msgs/VoxGrid");
        assert_eq!(conn["md5sum"], "1d25ba0a8468b05233fc2cee91e19528");
        let (stat, _) = visu_grids_of(&frame, &header).unwrap();
        let st: serde_json::Value =
            serde_json::from_slice(&std::fs::read(listened.join(format!("static_{k}.json"))).unwrap()).unwrap();
        let data: Vec<i8> = st["data"].as_array().unwrap().iter().map(|v| v.as_i64().unwrap() as i8).collect();
        assert_eq!((st["width"].as_u64().unwrap() as u32, st["frame_id"].as_str().unwrap()), (stat.width, "map"));
        assert_eq!(data, stat.data, "frame {k}: /static_visu as rospy read it");
        compared += 1;
    }
    assert_eq!(compared, FRAMES - 2);
}
