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

/// The whole trip through the outside tool: a simulated session written as a bag by Debian's
/// python3-rosbag (`scripts/make_bag_fixture.py --from-session`, lz4 chunks) imports to the
/// same frame files, byte for byte, under the same name. `.ci/run` installs python3-rosbag;
/// where `/usr/bin/python3` cannot import it, the test says so and checks nothing.
#[test]
fn a_recorded_session_round_trips_through_python3_rosbag() {
    let python = Path::new("/usr/bin/python3");
    let has_rosbag = python.exists()
        && Command::new(python)
            .args(["-c", "import rosbag, rospy, sensor_msgs, nav_msgs"])
            .output()
            .is_ok_and(|o| o.status.success());
    if !has_rosbag {
        println!("/usr/bin/python3 has no rosbag (apt-get install python3-rosbag …): skipped");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (sim, imported) = (dir.path().join("sim"), dir.path().join("imported"));
    let name = "2022-07-07_07-07-07";
    run(foresee()
        .args(["sim", "record", "--world", "atrium", "--kind", "crowd", "--duration", "0.5", "--quiet", "--name", name])
        .arg("--out")
        .arg(&sim));
    let bag = dir.path().join("s.bag");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/make_bag_fixture.py");
    run(Command::new(python).arg(&script).arg("--from-session").arg(&sim).arg(name).arg(&bag));
    run(foresee().args(["import", "rosbag"]).arg(&bag).arg("--out").arg(&imported).arg("--quiet"));
    let frames = |root: &Path| -> Vec<(String, Vec<u8>)> {
        let dir = root.join("runs").join(name).join("velodyne_frames");
        let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| {
                let p = e.unwrap().path();
                (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap())
            })
            .collect();
        v.sort();
        v
    };
    let (a, b) = (frames(&sim), frames(&imported));
    assert_eq!(a.len(), 5);
    assert_eq!(a.iter().map(|f| &f.0).collect::<Vec<_>>(), b.iter().map(|f| &f.0).collect::<Vec<_>>());
    for ((n, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{n} differs after the round trip");
    }
}
