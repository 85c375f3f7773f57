//! `foresee ros node` refusals that need no ROS master: a bad remapping, a missing map, and no
//! master at the given address (the error names it). The node against a real master is tested
//! in crates/rosnode/tests/roscore.rs.
#![allow(clippy::unwrap_used)]

use foresee_core::PointCloud;
use std::process::{Command, Output};

fn foresee(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_foresee")).args(args).output().unwrap()
}

fn fails_with(out: &Output, words: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "should fail: {err}");
    for w in words {
        assert!(err.contains(w), "'{w}' not in: {err}");
    }
}

#[test]
fn ros_node_refuses_bad_arguments_and_names_an_absent_master() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("map.ply");
    let mut c = PointCloud::default();
    for i in 0..400 {
        let (x, y) = ((i % 20) as f32 * 0.1, (i / 20) as f32 * 0.1);
        c.x.push(x);
        c.y.push(y);
        c.z.push(0.0);
    }
    c.normal = Some([vec![0.0; 400], vec![0.0; 400], vec![1.0; 400]]);
    foresee_io::ply::write_cloud(&map, &c, foresee_io::ply::PlyFormat::BinaryLittleEndian).unwrap();
    let m = map.to_str().unwrap();

    fails_with(&foresee(&["ros", "node", "--map", m, "no_such_topic:=/x"]), &["no_such_topic", "/velodyne_points"]);
    fails_with(&foresee(&["ros", "node", "--map", m, "stray"]), &["'stray' is not a remapping"]);
    fails_with(&foresee(&["ros", "node", "--map", "/no/such/map.ply"]), &["/no/such/map.ply"]);
    // a port nobody listens on
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let uri = format!("http://127.0.0.1:{port}");
    fails_with(&foresee(&["ros", "node", "--map", m, "--master", &uri]), &["connecting to the master", &uri]);
}
