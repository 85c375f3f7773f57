//! Bags written by Debian's python3-rosbag (`scripts/make_bag_fixture.py`) imported as
//! sessions; the expected values repeat the script's formulas.
#![allow(clippy::unwrap_used)]

use foresee_core::{Iso3, PointCloud, Stamp};
use foresee_io::Dataset;
use foresee_ros::{ImportError, ImportOptions, Layout, OdometrySource, import_rosbag};
use std::path::{Path, PathBuf};

const T0_NS: i64 = 1_638_806_400_100_000_000;
const OUSTER_T0_NS: i64 = 1_638_806_500_000_000_400;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn import(root: &Path, bag: &str, opts: &ImportOptions) -> Result<foresee_ros::ImportSummary, ImportError> {
    let dataset = Dataset::create(root).unwrap();
    import_rosbag(&dataset, &data(bag), opts, &mut |_, _| {})
}

fn frames(root: &Path, session: &str) -> Vec<(Stamp, PointCloud)> {
    let s = Dataset::open(root).unwrap().session(session).unwrap();
    s.frames().unwrap().into_iter().map(|f| (f.stamp, foresee_io::ply::read_cloud(&f.path).unwrap())).collect()
}

fn poses(root: &Path, session: &str) -> Vec<(Stamp, Iso3)> {
    let s = Dataset::open(root).unwrap().session(session).unwrap();
    let t = foresee_io::poses::read_poses(&s.loc_pose_path(), None).unwrap();
    t.iter().map(|(s, p)| (s, *p)).collect()
}

fn yaw(p: &Iso3) -> f64 {
    p.rotation.euler_angles().2
}

/// The Velodyne fixture's point (r, c) of frame k: x y z intensity ring time, or None (NaN).
fn velodyne_point(k: usize, r: usize, c: usize) -> Option<([f32; 4], u16, f32)> {
    if (r * 20 + c) % 11 == 5 {
        return None;
    }
    let p = [1.0 + 0.25 * c as f32, -2.0 + 0.5 * r as f32, 0.5 + 0.0625 * k as f32, (r * c) as f32];
    Some((p, r as u16, c as f32 / 1024.0))
}

/// The fixture's odometry (x, y, yaw) at s seconds after T0, sampled every 30 ms from -40 ms
/// and interpolated linearly (eq. 1 about a fixed axis).
fn velodyne_odometry(s_ns: i64) -> (f64, f64, f64) {
    let f = |s: f64| (0.5 * s, 0.2 * s + 0.3 * s * s, 0.3 * s);
    let j = (s_ns + 40_000_000).div_euclid(30_000_000);
    let a_ns = -40_000_000 + 30_000_000 * j;
    let alpha = (s_ns - a_ns) as f64 / 30e6;
    let (a, b) = (f(a_ns as f64 * 1e-9), f((a_ns + 30_000_000) as f64 * 1e-9));
    (a.0 + alpha * (b.0 - a.0), a.1 + alpha * (b.1 - a.1), a.2 + alpha * (b.2 - a.2))
}

#[test]
fn velodyne_bag_frames_rings_times_and_interpolated_odometry() {
    let dir = tempfile::tempdir().unwrap();
    let s = import(dir.path(), "velodyne.bag", &ImportOptions::default()).unwrap();
    assert_eq!(s.session, "2021-12-06_16-00-00");
    assert_eq!((s.frames, s.layout, s.ring, s.time), (3, Layout::Velodyne, true, true));
    // 29 of the 320 points of each frame are NaN
    assert_eq!((s.points, s.skipped_points), (3 * 291, 3 * 29));
    assert_eq!(s.odometry_samples, 13);
    assert_eq!((s.first_stamp.as_str(), s.last_stamp.as_str()), ("1638806400.100000", "1638806400.300000"));

    let frames = frames(dir.path(), &s.session);
    assert_eq!(frames.len(), 3);
    for (k, (stamp, cloud)) in frames.iter().enumerate() {
        assert_eq!(*stamp, Stamp(T0_NS + 100_000_000 * k as i64));
        let expected: Vec<_> = (0..16).flat_map(|r| (0..20).filter_map(move |c| velodyne_point(k, r, c))).collect();
        assert_eq!(cloud.len(), expected.len());
        let ring = cloud.ring.as_ref().unwrap();
        let time = cloud.time_s.as_ref().unwrap();
        let intensity = cloud.intensity.as_ref().unwrap();
        for (i, (p, r, t)) in expected.iter().enumerate() {
            assert_eq!([cloud.x[i], cloud.y[i], cloud.z[i], intensity[i]], *p, "frame {k} point {i}");
            assert_eq!((ring[i], time[i]), (*r, *t), "frame {k} point {i}");
        }
    }
    // chosen points: the first (r 0, c 0), the one after the first NaN (r 0, c 6), the last
    let (_, f1) = &frames[1];
    assert_eq!((f1.x[0], f1.y[0], f1.z[0]), (1.0, -2.0, 0.5625));
    assert_eq!((f1.x[5], f1.ring.as_ref().unwrap()[5], f1.time_s.as_ref().unwrap()[5]), (2.5, 0, 6.0 / 1024.0));
    let last = f1.len() - 1;
    assert_eq!((f1.x[last], f1.y[last], f1.ring.as_ref().unwrap()[last]), (5.75, 5.5, 15));

    let poses = poses(dir.path(), &s.session);
    assert_eq!(poses.len(), 3);
    for (k, (stamp, pose)) in poses.iter().enumerate() {
        assert!((stamp.0 - frames[k].0.0).abs() < 1000, "pose {k} at {stamp}");
        let (x, y, th) = velodyne_odometry(100_000_000 * k as i64);
        let t = pose.translation.vector;
        assert!((t.x - x).abs() < 1e-9 && (t.y - y).abs() < 1e-9 && t.z.abs() < 1e-12, "pose {k}: {t:?} vs {x} {y}");
        assert!((yaw(pose) - th).abs() < 1e-9, "pose {k}: yaw {} vs {th}", yaw(pose));
    }
    // frame 0 lies between samples (alpha 1/3), frame 2 on one
    assert!((poses[0].1.translation.x - velodyne_odometry(-10_000_000).0).abs() > 1e-3);
}

#[test]
fn lz4_and_bz2_chunks_give_the_same_session() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for bag in ["velodyne.bag", "velodyne_lz4.bag", "velodyne_bz2.bag"] {
        let root = dir.path().join(bag);
        let s = import(&root, bag, &ImportOptions::default()).unwrap();
        let session = Dataset::open(&root).unwrap().session(&s.session).unwrap();
        let mut bytes: Vec<Vec<u8>> =
            session.frames().unwrap().iter().map(|f| std::fs::read(&f.path).unwrap()).collect();
        bytes.push(std::fs::read(session.loc_pose_path()).unwrap());
        files.push(bytes);
    }
    assert_eq!(files[0].len(), 4);
    assert_eq!(files[0], files[1]);
    assert_eq!(files[0], files[2]);
}

#[test]
fn ouster_bag_with_tf_odometry() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ImportOptions {
        points_topic: "/os_cloud_node/points".into(),
        odometry: OdometrySource::Tf { parent: "odom".into(), child: "base_link".into() },
        session: Some("ouster".into()),
    };
    let s = import(dir.path(), "ouster.bag", &opts).unwrap();
    assert_eq!(
        (s.session.as_str(), s.frames, s.layout, s.points, s.skipped_points),
        ("ouster", 2, Layout::Ouster, 256, 0)
    );
    assert_eq!(s.odometry_samples, 6);
    let frames = frames(dir.path(), "ouster");
    // the header stamps are 400 ns past the microsecond: the file names round, the times keep it
    let offset_s = 400.0 * 1e-9;
    for (k, (stamp, cloud)) in frames.iter().enumerate() {
        assert_eq!(*stamp, Stamp(OUSTER_T0_NS - 400 + 100_000_000 * k as i64));
        assert_eq!(stamp.to_string(), if k == 0 { "1638806500.000000" } else { "1638806500.100000" });
        assert_eq!(cloud.len(), 128);
        for r in 0..8 {
            for c in 0..16 {
                let i = r * 16 + c;
                let p = [-3.0 + 0.125 * c as f32, 1.0 + 0.25 * r as f32, -0.5 + 0.5 * k as f32];
                assert_eq!([cloud.x[i], cloud.y[i], cloud.z[i]], p, "frame {k} point {i}");
                assert_eq!(cloud.intensity.as_ref().unwrap()[i], (c + r) as f32);
                assert_eq!(cloud.ring.as_ref().unwrap()[i], r as u16);
                let t = (f64::from(c as u32 * 3_125_000) * 1e-9 + offset_s) as f32;
                assert_eq!(cloud.time_s.as_ref().unwrap()[i], t, "frame {k} point {i}");
            }
        }
    }
    // tf samples every 50 ms: x = 1 + 2 s, y = -s, yaw = -s / 2, s after the first frame
    let poses = poses(dir.path(), "ouster");
    for (k, (_, pose)) in poses.iter().enumerate() {
        let s = 0.1 * k as f64;
        let t = pose.translation.vector;
        assert!((t.x - (1.0 + 2.0 * s)).abs() < 1e-9 && (t.y + s).abs() < 1e-9, "pose {k}: {t:?}");
        assert!((yaw(pose) + 0.5 * s).abs() < 1e-9);
    }
}

fn error(bag: &str, opts: &ImportOptions) -> (ImportError, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let e = import(dir.path(), bag, opts).unwrap_err();
    // nothing is left behind, not even the unfinished session
    let left: Vec<_> = std::fs::read_dir(dir.path().join("runs")).unwrap().collect();
    assert!(left.is_empty(), "{bag}: {left:?} left after: {e}");
    (e, dir)
}

fn topic(points: &str, odom: &str) -> ImportOptions {
    ImportOptions { points_topic: points.into(), odometry: OdometrySource::Topic(odom.into()), session: None }
}

#[test]
fn missing_files_and_other_formats() {
    let (e, _d) = error("absent.bag", &ImportOptions::default());
    assert!(e.to_string().contains("absent.bag: no such bag file"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes, want) in [
        ("old.bag", &b"#ROSBAG V1.2\n0123456789"[..], "ROS bag format 1.2; only format 2.0"),
        ("text.bag", b"ply\nformat ascii 1.0\n", "not a ROS bag"),
    ] {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let ds = Dataset::create(dir.path().join("root")).unwrap();
        let e = import_rosbag(&ds, &p, &ImportOptions::default(), &mut |_, _| {}).unwrap_err();
        assert!(e.to_string().contains(want), "{e}");
    }
}

#[test]
fn absent_topics_list_the_bags_topics() {
    let (e, _d) = error("velodyne.bag", &topic("/points", "/odom"));
    assert!(matches!(&e, ImportError::TopicAbsent { topic, .. } if topic == "/points"), "{e}");
    let text = e.to_string();
    assert!(
        text.ends_with(
            "no topic '/points' (points) in the bag; its topics: /odom (nav_msgs/Odometry, 13 messages), \
             /velodyne_points (sensor_msgs/PointCloud2, 3 messages)"
        ),
        "{text}"
    );
    let (e, _d) = error("velodyne.bag", &topic("/velodyne_points", "/wheel_odom"));
    assert!(e.to_string().contains("no topic '/wheel_odom' (odometry)"), "{e}");
    let tf = ImportOptions {
        odometry: OdometrySource::Tf { parent: "odom".into(), child: "base_link".into() },
        ..ImportOptions::default()
    };
    let (e, _d) = error("velodyne.bag", &tf);
    assert!(e.to_string().contains("no topic '/tf' (tf)"), "{e}");
}

#[test]
fn messages_of_another_type_are_refused() {
    let (e, _d) = error("bad.bag", &ImportOptions::default());
    assert!(matches!(&e, ImportError::WrongType { found, .. } if found == "std_msgs/String"), "{e}");
    assert!(
        e.to_string()
            .contains("topic '/velodyne_points' carries std_msgs/String (1 message), expected sensor_msgs/PointCloud2"),
        "{e}"
    );
    let (e, _d) = error("bad.bag", &topic("/cloud_ok", "/velodyne_points"));
    assert!(e.to_string().contains("expected nav_msgs/Odometry"), "{e}");
}

#[test]
fn clouds_without_x_y_z_float32_are_refused_naming_the_field() {
    let (e, _d) = error("bad.bag", &topic("/cloud_z64", "/odom"));
    assert!(matches!(&e, ImportError::Layout { index: 0, stamp: Stamp(T0_NS), .. }), "{e}");
    assert!(
        e.to_string()
            .contains("topic '/cloud_z64' message 0 (stamp 1638806400.100000): field 'z' is float64, expected float32"),
        "{e}"
    );
    let (e, _d) = error("bad.bag", &topic("/cloud_noz", "/odom"));
    assert!(
        e.to_string().contains(
            "topic '/cloud_noz' message 0 (stamp 1638806400.100000): no field 'z' (the cloud's fields: x:float32, \
             y:float32, intensity:float32)"
        ),
        "{e}"
    );
}

#[test]
fn frames_outside_the_odometry_are_named() {
    let (e, _d) = error("bad.bag", &topic("/cloud_ok", "/odom"));
    assert!(matches!(&e, ImportError::NoOdometry { stamp: Stamp(T0_NS), .. }), "{e}");
    assert!(
        e.to_string().contains(
            "no odometry covers frame 1638806400.100000: topic '/odom' covers 1638806400.150000 to 1638806400.240000 (4 samples)"
        ),
        "{e}"
    );
    let tf = ImportOptions {
        points_topic: "/os_cloud_node/points".into(),
        odometry: OdometrySource::Tf { parent: "map".into(), child: "base_link".into() },
        session: None,
    };
    let (e, _d) = error("ouster.bag", &tf);
    assert!(
        e.to_string().contains(
            "tf map → base_link has no sample (transforms in the bag: base_link → os_sensor, odom → base_link)"
        ),
        "{e}"
    );
}

#[test]
fn unknown_chunk_compression_is_named() {
    let (e, _d) = error("unknown_compression.bag", &ImportOptions::default());
    assert!(
        matches!(&e, ImportError::Bag(foresee_ros::BagError::UnknownCompression { compression, .. }) if compression == "zstd")
    );
    assert!(e.to_string().contains("has compression 'zstd' (known: none, bz2, lz4)"), "{e}");
}

#[test]
fn an_existing_session_is_not_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ImportOptions { session: Some("run1".into()), ..ImportOptions::default() };
    import(dir.path(), "velodyne.bag", &opts).unwrap();
    let e = import(dir.path(), "velodyne.bag", &opts).unwrap_err();
    assert!(matches!(e, ImportError::SessionExists { .. }), "{e}");
    assert_eq!(Dataset::open(dir.path()).unwrap().sessions().unwrap(), ["run1"]);
    let stats = foresee_io::stats::dataset_stats(&Dataset::open(dir.path()).unwrap()).unwrap();
    assert_eq!((stats[0].frames, stats[0].points), (3, 873));
}
