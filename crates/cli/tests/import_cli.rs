//! `foresee import rosbag` on the python3-rosbag fixtures of crates/ros, then `foresee dataset
//! stats` on the root.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn foresee() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foresee"))
}

fn bag(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../ros/tests/data").join(name)
}

fn run(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn import_rosbag_then_dataset_stats_lists_the_session() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("data");
    let out =
        run(foresee().args(["import", "rosbag"]).arg(bag("velodyne_lz4.bag")).arg("--out").arg(&root).arg("--json"));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["session"], "2021-12-06_16-00-00");
    assert_eq!(
        (v["frames"].as_u64(), v["points"].as_u64(), v["layout"].as_str()),
        (Some(3), Some(873), Some("velodyne"))
    );
    let session = root.join("runs/2021-12-06_16-00-00");
    assert!(session.join("velodyne_frames/1638806400.200000.ply").is_file());
    assert!(session.join("loc_pose.ply").is_file());

    let out = run(foresee().args(["import", "rosbag"]).arg(bag("ouster.bag")).args(["--out"]).arg(&root).args([
        "--points-topic",
        "/os_cloud_node/points",
        "--tf",
        "odom:base_link",
        "--session",
        "ouster",
        "--quiet",
    ]));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("imported ouster into") && text.contains("2 frames (ouster layout, ring and time)"),
        "{text}"
    );

    let out = run(foresee().args(["dataset", "stats"]).arg(&root));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("2021-12-06_16-00-00") && text.contains("ouster"), "{text}");
}

#[test]
fn import_errors_name_the_topic_and_leave_no_root() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("new_root");
    let out = foresee()
        .args(["import", "rosbag"])
        .arg(bag("velodyne.bag"))
        .arg("--out")
        .arg(&root)
        .args(["--points-topic", "/points"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no topic '/points' (points) in the bag; its topics: /odom (nav_msgs/Odometry"), "{err}");
    assert!(!root.exists(), "a failed import into a new root leaves it behind");
    let out = foresee()
        .args(["import", "rosbag"])
        .arg(bag("velodyne.bag"))
        .arg("--out")
        .arg(&root)
        .args(["--tf", "odom"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("--tf odom: expected PARENT:CHILD"));
    let out = foresee()
        .args(["import", "rosbag"])
        .arg(bag("velodyne.bag"))
        .arg("--out")
        .arg(&root)
        .args(["--tf", "odom:base_link", "--odom-topic", "/odom"])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("cannot be used with"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
