//! `foresee slam` and `foresee register` end to end on a tiny recorded session.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn foresee() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foresee"))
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

/// Records a 2 s Atrium crowd session; returns (root, session name).
fn record(dir: &Path) -> (PathBuf, String) {
    let root = dir.join("data");
    let out = run(foresee()
        .args([
            "sim",
            "record",
            "--world",
            "atrium",
            "--seed",
            "3",
            "--duration",
            "2",
            "--density",
            "0.05",
            "--kind",
            "crowd",
            "--quiet",
            "--json",
            "--out",
        ])
        .arg(&root));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    (root, v["session"].as_str().unwrap().to_string())
}

fn frames(root: &Path, session: &str) -> Vec<PathBuf> {
    let mut f: Vec<PathBuf> = std::fs::read_dir(root.join("runs").join(session).join("velodyne_frames"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    f.sort();
    f
}

#[test]
fn slam_map_localize_and_register() {
    let dir = tempfile::tempdir().unwrap();
    let (root, session) = record(dir.path());

    // SLAM: three files, and an ATE that a broken pipeline (wrong mount, no registration,
    // frames mixed up) would not reach
    let out_dir = dir.path().join("slam");
    let out = run(foresee().arg("slam").arg(&root).arg(&session).arg("--out").arg(&out_dir).arg("--json"));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for f in ["traj_slam.ply", "traj_slam.tum", "map_update_0001.ply"] {
        assert!(out_dir.join(f).is_file(), "missing {f}");
    }
    assert_eq!(v["frames"], 20);
    let ate = v["ate"]["rmse_m"].as_f64().unwrap();
    assert!(ate < 0.05, "SLAM ATE {ate} m");
    assert!(v["ate"]["rot_rmse_deg"].as_f64().unwrap() < 0.5, "{v}");
    let tum = std::fs::read_to_string(out_dir.join("traj_slam.tum")).unwrap();
    assert_eq!(tum.lines().filter(|l| !l.starts_with('#')).count(), 20);
    assert!(!tum.contains("NaN"));

    // localization on the SLAM map
    let loc_dir = dir.path().join("loc");
    let out = run(foresee()
        .arg("slam")
        .arg(&root)
        .arg(&session)
        .arg("--map")
        .arg(out_dir.join("map_update_0001.ply"))
        .arg("--out")
        .arg(&loc_dir)
        .arg("--json"));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["mode"], "localize");
    assert!(v["ate"]["rmse_m"].as_f64().unwrap() < 0.05, "{v}");

    // register: a frame on a rigidly moved copy of itself (no ring/time: k-NN normals)
    let f = frames(&root, &session);
    let cloud = foresee_io::ply::read_cloud(&f[5]).unwrap();
    let (yaw, t) = (3.0f64.to_radians(), [0.4f64, -0.25, 0.05]);
    let (c, s) = (yaw.cos(), yaw.sin());
    let mut moved = foresee_core::PointCloud::with_capacity(cloud.len());
    for i in 0..cloud.len() {
        let (x, y, z) = (f64::from(cloud.x[i]), f64::from(cloud.y[i]), f64::from(cloud.z[i]));
        moved.x.push((c * x - s * y + t[0]) as f32);
        moved.y.push((s * x + c * y + t[1]) as f32);
        moved.z.push((z + t[2]) as f32);
    }
    let target = dir.path().join("moved.ply");
    foresee_io::ply::write_cloud(&target, &moved, foresee_io::ply::PlyFormat::BinaryLittleEndian).unwrap();
    let out = run(foresee().arg("register").arg(&f[5]).arg(&target).arg("--json"));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let m: Vec<Vec<f64>> = serde_json::from_value(v["transform"].clone()).unwrap();
    for (k, want) in t.iter().enumerate() {
        assert!((m[k][3] - want).abs() < 0.01, "translation {k}: {m:?}");
    }
    let got_yaw = m[1][0].atan2(m[0][0]);
    assert!((got_yaw - yaw).abs() < 0.2f64.to_radians(), "yaw {got_yaw}");
    assert!(m[2][2] > (0.2f64.to_radians()).cos(), "tilt {m:?}");
    assert!(v["fitness"].as_f64().unwrap() > 0.9, "{v}");
    assert!(v["rmse"].as_f64().unwrap() < 0.05, "{v}");

    // register two consecutive frames (ring/time: polar normals), plain-text output
    let out = run(foresee().arg("register").arg(&f[6]).arg(&f[5]));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("fitness"), "{text}");
}

#[test]
fn bad_inputs_fail_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nosuch.ply");
    let empty = dir.path().join("empty.ply");
    foresee_io::ply::write_cloud(
        &empty,
        &foresee_core::PointCloud::default(),
        foresee_io::ply::PlyFormat::BinaryLittleEndian,
    )
    .unwrap();
    for (a, b, named) in [(&missing, &empty, &missing), (&empty, &empty, &empty)] {
        let out = foresee().arg("register").arg(a).arg(b).output().unwrap();
        assert_eq!(out.status.code(), Some(1));
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains(named.file_name().unwrap().to_str().unwrap()), "{err}");
    }
    // a session without frames, and a map without normals
    let root = dir.path().join("data");
    std::fs::create_dir_all(root.join("runs/s1/velodyne_frames")).unwrap();
    let out = foresee().arg("slam").arg(&root).arg("s1").output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("no frames") && err.contains("velodyne_frames"), "{err}");
    let c = foresee_core::PointCloud { x: vec![0.0; 200], y: vec![1.0; 200], z: vec![2.0; 200], ..Default::default() };
    foresee_io::ply::write_cloud(
        &root.join("runs/s1/velodyne_frames/1000.000000.ply"),
        &c,
        foresee_io::ply::PlyFormat::BinaryLittleEndian,
    )
    .unwrap();
    let map = dir.path().join("map.ply");
    foresee_io::ply::write_cloud(&map, &c, foresee_io::ply::PlyFormat::BinaryLittleEndian).unwrap();
    let out =
        foresee().arg("slam").arg(&root).arg("s1").arg("--map").arg(&map).arg("--init").arg("0,0,0").output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("map.ply") && err.contains("normals"), "{err}");
    // a frame with all points at one spot: too few valid points, naming the frame
    let out = foresee().arg("slam").arg(&root).arg("s1").output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("1000.000000.ply"), "{err}");
}
