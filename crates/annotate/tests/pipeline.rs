//! End to end on a tiny simulated building: record a mapping session and a short crowd
//! session, build the map, annotate, measure against the ground truth; bad inputs fail with
//! clear errors while the good session is still annotated; a finished session is skipped.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use foresee_annotate::{
    AnnotateConfig, AnnotateError, AnnotateOptions, LoadedMap, MapBuildConfig, MapBuildOptions, SessionOutcome,
    annotate_session, annotate_sessions, build_map, evaluate_session, evaluate_session_with,
};
use foresee_core::{Iso3, Label, PointCloud, Stamp, Trajectory};
use foresee_io::Dataset;
use foresee_io::ply::PlyFormat;
use foresee_record::{RecordOptions, SessionKind, record_session};

fn record(dataset: &Dataset, kind: SessionKind, seed: u64, furniture: u64, duration_s: f64) -> String {
    let world = foresee_sim::builtin_world("atrium").unwrap();
    let mut opts = RecordOptions::new("atrium", world, kind, seed, duration_s);
    opts.furniture_seed = furniture;
    record_session(dataset, &opts, &mut |_, _| {}).unwrap().session
}

#[test]
fn tiny_building_end_to_end_and_bad_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let dataset = Dataset::create(dir.path()).unwrap();
    let mapping = record(&dataset, SessionKind::Mapping, 1, 1, 10.0);
    let crowd = record(&dataset, SessionKind::Crowd, 2, 2, 3.0);

    // Missing map: a clear error before anything is built.
    let cfg = AnnotateConfig::default();
    let err = LoadedMap::load(&dataset, None, &cfg).unwrap_err();
    assert!(matches!(err, AnnotateError::NoMap { .. }), "{err}");
    assert!(err.to_string().contains("foresee map build"), "{err}");

    let mcfg = MapBuildConfig { ray_every_frames: 2, ..MapBuildConfig::default() };
    let opts = MapBuildOptions {
        mapping: mapping.clone(),
        refine: Vec::new(),
        map_name: None,
        use_gt_poses: false,
        poses: None,
        force: false,
        seed: 0,
    };
    let built = build_map(&dataset, &mcfg, &opts, &|_| {}).unwrap();
    assert!(!built.skipped && built.path.exists());
    assert!(built.ground_points > 10_000 && built.permanent_points > 10_000, "{built:?}");
    assert!(build_map(&dataset, &mcfg, &opts, &|_| {}).unwrap().skipped, "resumable: the map exists");

    // The same map from that build's SLAM trajectory, without a second SLAM run.
    let traj = dataset.map_dir(&built.map).join("traj_slam.ply");
    let from = |poses: std::path::PathBuf| MapBuildOptions {
        map_name: Some("from_poses".into()),
        poses: Some(poses),
        force: true,
        ..opts.clone()
    };
    let again = build_map(&dataset, &mcfg, &from(traj), &|_| {}).unwrap();
    assert_eq!(again.stage_s[0].0, "poses", "{again:?}");
    let close = |a: usize, b: usize| (a as f64 - b as f64).abs() <= 0.1 * b as f64;
    assert!(close(again.ground_points, built.ground_points), "{again:?} vs {built:?}");
    assert!(close(again.permanent_points, built.permanent_points), "{again:?} vs {built:?}");
    let missing = dir.path().join("no_such_traj.ply");
    let err = build_map(&dataset, &mcfg, &from(missing.clone()), &|_| {}).unwrap_err();
    assert!(matches!(err, AnnotateError::Poses { ref path, .. } if *path == missing), "{err}");
    // a failed rebuild (a refinement session that does not exist) changes nothing: the map
    // that was there stays, byte for byte, and no staging folder is left
    let kept = dataset.map_dir("from_poses");
    let before = std::fs::read(kept.join("map_update_0000.ply")).unwrap();
    let traj = dataset.map_dir(&built.map).join("traj_slam.ply");
    let failing = MapBuildOptions { refine: vec!["nope".into()], ..from(traj) };
    assert!(build_map(&dataset, &mcfg, &failing, &|_| {}).is_err());
    assert_eq!(std::fs::read(kept.join("map_update_0000.ply")).unwrap(), before);
    assert!(!kept.join("map_update_0001.ply").exists());
    let hidden: Vec<_> = std::fs::read_dir(dir.path().join("slam_offline"))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");
    // a map name is a plain folder name: nothing is written outside the dataset root
    for bad in ["../../x", "a/b", ".hidden", ""] {
        let opts = MapBuildOptions { map_name: Some(bad.into()), ..opts.clone() };
        let err = build_map(&dataset, &mcfg, &opts, &|_| {}).unwrap_err();
        assert!(matches!(err, AnnotateError::MapName { .. }), "{bad}: {err}");
    }
    assert!(!dir.path().parent().unwrap().join("x").exists());
    // two maps now: annotating needs a choice, and says so
    let err = LoadedMap::load(&dataset, None, &cfg).unwrap_err();
    assert!(matches!(err, AnnotateError::SeveralMaps { .. }) && err.to_string().contains("--map"), "{err}");

    // Bad sessions beside the good one.
    let runs = dir.path().join("runs");
    std::fs::create_dir_all(runs.join("no_frames/velodyne_frames")).unwrap();
    let frames = dataset.session(&crowd).unwrap().frames().unwrap();
    // Frames without ring/time.
    let bare_dir = runs.join("bare_frames/velodyne_frames");
    std::fs::create_dir_all(&bare_dir).unwrap();
    for f in frames.iter().take(3) {
        let c = foresee_io::ply::read_cloud(&f.path).unwrap();
        let bare = PointCloud { x: c.x, y: c.y, z: c.z, ..PointCloud::default() };
        foresee_io::ply::write_cloud(&bare_dir.join(f.path.file_name().unwrap()), &bare, PlyFormat::BinaryLittleEndian)
            .unwrap();
    }
    // Poses that do not match the frames (an hour later).
    let shifted = runs.join("shifted_poses/velodyne_frames");
    std::fs::create_dir_all(&shifted).unwrap();
    for f in frames.iter().take(3) {
        std::fs::copy(&f.path, shifted.join(f.path.file_name().unwrap())).unwrap();
    }
    let stamps: Vec<Stamp> = (0..10).map(|k| frames[0].stamp.offset(3600.0 + k as f64 * 0.1)).collect();
    let traj = Trajectory::new(stamps, vec![Iso3::identity(); 10]).unwrap();
    foresee_io::poses::write_poses(&runs.join("shifted_poses/loc_pose.ply"), &traj).unwrap();

    let map = LoadedMap::load(&dataset, Some(&built.map), &cfg).unwrap();
    let sessions: Vec<String> =
        [crowd.as_str(), "no_frames", "bare_frames", "shifted_poses", "absent"].iter().map(|s| s.to_string()).collect();
    let reports = annotate_sessions(&dataset, &sessions, &map, &cfg, &AnnotateOptions::default(), &|_| {});
    let reason = |name: &str| match &reports.iter().find(|r| r.session == name).unwrap().outcome {
        SessionOutcome::Failed(why) => why.clone(),
        other => panic!("{name}: expected a failure, got {other:?}"),
    };
    assert!(reason("no_frames").contains("no frames"), "{}", reason("no_frames"));
    assert!(reason("bare_frames").contains("time"), "{}", reason("bare_frames"));
    assert!(reason("shifted_poses").contains("poses span"), "{}", reason("shifted_poses"));
    assert!(reason("absent").contains("no session named"), "{}", reason("absent"));
    assert!(!dir.path().join("annotated_frames/no_frames").exists());
    let good = &reports[0];
    assert_eq!(good.outcome, SessionOutcome::Annotated, "{good:?}");
    assert_eq!(good.frames, frames.len());
    assert!(good.fitness > 0.6, "{good:?}");

    // Outputs: one label file per frame, same length as the raw frame; SOGM points; trajectory.
    let s = dataset.session(&crowd).unwrap();
    let mut reader = foresee_io::ply::PlyReader::new();
    let labels = foresee_io::labels::read_labels(&mut reader, &s.annotated_frame_path(frames[5].stamp)).unwrap();
    assert_eq!(labels.len(), foresee_io::ply::read_cloud(&frames[5].path).unwrap().len());
    assert!(labels.contains(&Label::Dynamic));
    assert!(s.collisions_path(frames[5].stamp).exists());
    assert!(s.annotation_dir().join("correct_traj.ply").exists());
    assert!(s.annotation_dir().join("correct_traj.tum").exists());
    assert!(s.annotation_dir().join("buffer.ply").exists());
    assert!(!dir.path().join("annotated_frames").join(format!("{crowd}.partial")).exists());

    // Against the ground truth: values a broken pipeline would fail.
    let e = evaluate_session(&dataset, &crowd).unwrap();
    let iou = |l: Label| e.confusion.class(l).iou.unwrap_or(0.0);
    eprintln!("{:?} uncertain {:.3} sogm {:?}", e.confusion.classes(), e.confusion.uncertain_fraction(), e.sogm);
    assert!(iou(Label::Ground) >= 0.9, "ground IoU {}", iou(Label::Ground));
    assert!(iou(Label::Permanent) >= 0.8, "permanent IoU {}", iou(Label::Permanent));
    assert!(iou(Label::Dynamic) >= 0.5, "dynamic IoU {}", iou(Label::Dynamic));
    assert!(e.confusion.uncertain_fraction() <= 0.2, "uncertain {}", e.confusion.uncertain_fraction());
    let sogm = e.sogm.unwrap();
    assert!(sogm.coverage().unwrap_or(0.0) >= 0.5, "{sogm:?}");
    assert!(sogm.false_area_per_frame_m2() < 0.5, "{sogm:?}");

    // What the pipeline can know: the movable truth points that stood on furniture of every
    // map session are left out of `knowable`, and only they.
    let movable = |c: &foresee_annotate::Confusion| c.counts[Label::Movable.as_u8() as usize].iter().sum::<u64>();
    assert!(movable(&e.confusion) > 0, "the crowd session sees furniture");
    assert_eq!((e.knowable, e.never_absent_movable), (e.confusion, 0), "without a test, nothing is left out");
    let all = evaluate_session_with(&dataset, &crowd, Some(&|_| true)).unwrap();
    assert_eq!(all.confusion, e.confusion);
    assert_eq!((movable(&all.knowable), all.never_absent_movable), (0, movable(&e.confusion)));
    assert_eq!(all.knowable.total(), e.confusion.total() - movable(&e.confusion));
    let world = |s: &str| dataset.session(s).unwrap().sim_dir().join("world.json");
    let t = foresee_record::world_file::MovablePresence::TOLERANCE_M;
    let presence = foresee_record::world_file::MovablePresence::read(&[world(&mapping)], t).unwrap();
    let same = foresee_record::world_file::MovablePresence::read(&[world(&crowd)], t).unwrap();
    let under_map = evaluate_session_with(&dataset, &crowd, Some(&|p| presence.in_every_world(p))).unwrap();
    let under_own = evaluate_session_with(&dataset, &crowd, Some(&|p| same.in_every_world(p))).unwrap();
    eprintln!(
        "never absent: {} of {} (own furniture: {})",
        under_map.never_absent_movable,
        movable(&e.confusion),
        under_own.never_absent_movable
    );
    assert_eq!(movable(&under_map.knowable) + under_map.never_absent_movable, movable(&e.confusion));
    // the crowd session's own tables hold its table points (chairs and still people aside)
    assert!(under_own.never_absent_movable > under_map.never_absent_movable, "furniture was drawn again");

    // Resumable: a finished session is skipped.
    let again = annotate_session(&dataset, &crowd, &map, &cfg, &AnnotateOptions::default(), &|_| {}).unwrap();
    assert_eq!(again.outcome, SessionOutcome::Skipped);
    assert_eq!(again.frames, good.frames);
}

#[test]
fn map_of_another_building_fails_alignment() {
    // A session localized on a map that is not its building: the alignment check rejects it.
    let dir = tempfile::tempdir().unwrap();
    let dataset = Dataset::create(dir.path()).unwrap();
    let crowd = record(&dataset, SessionKind::Crowd, 5, 5, 1.0);
    // A fake "map": a corridor of walls that matches nothing of the atrium.
    let mut c = PointCloud::default();
    let (mut nx, mut ny, mut nz, mut labels) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for i in 0..400 {
        for k in 0..60 {
            for (y, n) in [(-30.0f32, 1.0f32), (30.0, -1.0)] {
                c.x.push(-40.0 + i as f32 * 0.2);
                c.y.push(y);
                c.z.push(k as f32 * 0.05);
                nx.push(0.0);
                ny.push(n);
                nz.push(0.0);
                labels.push(Label::Permanent);
            }
        }
    }
    c.normal = Some([nx, ny, nz]);
    c.label = Some(labels);
    let path = dataset.map_update_path("elsewhere", 0);
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    foresee_io::ply::write_cloud(&path, &c, PlyFormat::BinaryLittleEndian).unwrap();
    let cfg = AnnotateConfig::default();
    let map = LoadedMap::load(&dataset, Some("elsewhere"), &cfg).unwrap();
    let err = annotate_session(&dataset, &crowd, &map, &cfg, &AnnotateOptions::default(), &|_| {}).unwrap_err();
    assert!(err.to_string().contains("alignment on the map failed"), "{err}");
}
