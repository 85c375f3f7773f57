//! Recording small sessions end to end.
#![allow(clippy::unwrap_used)]

use foresee_io::Dataset;
use foresee_io::stats::{LabelSource, dataset_stats};
use foresee_record::{RecordOptions, SessionKind, record_session};
use foresee_sim::builtin_world;
use std::path::Path;

fn options(kind: SessionKind, seed: u64, duration_s: f64) -> RecordOptions {
    let mut o = RecordOptions::new("atrium", builtin_world("atrium").unwrap(), kind, seed, duration_s);
    o.warmup_s = 0.5;
    o
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn crowd_session_layout_and_stats() {
    let dir = tempfile::tempdir().unwrap();
    let ds = Dataset::create(dir.path()).unwrap();
    let opts = options(SessionKind::Crowd, 7, 0.5);
    let mut calls = 0;
    let summary = record_session(&ds, &opts, &mut |_, _| calls += 1).unwrap();
    assert_eq!(summary.frames, 5);
    assert_eq!(calls, 5);
    assert!(summary.actors > 50, "Flow2 density in the atrium gives ~70 actors, got {}", summary.actors);
    let s = ds.session(&summary.session).unwrap();
    let frames = s.frames().unwrap();
    assert_eq!(frames.len(), 5);
    let stamps: Vec<f64> = frames.iter().map(|f| f.stamp.as_secs_f64()).collect();
    for w in stamps.windows(2) {
        assert!((w[1] - w[0] - 0.1).abs() < 1e-6);
    }
    let cloud = foresee_io::ply::read_cloud(&frames[0].path).unwrap();
    assert!(cloud.len() > 20_000, "a 32 × 1024 scan indoors returns most rays, got {}", cloud.len());
    assert!(cloud.ring.is_some() && cloud.time_s.is_some() && cloud.intensity.is_some());
    assert!(cloud.category.is_none(), "raw frames carry no ground truth, as real ones");
    let t = cloud.time_s.as_ref().unwrap();
    assert!(t.iter().all(|&t| (0.0..0.1).contains(&t)));
    let mut r = foresee_io::ply::PlyReader::new();
    let cats = foresee_io::labels::read_categories(&mut r, &s.gt_frame_path(frames[0].stamp)).unwrap();
    assert_eq!(cats.len(), cloud.len());
    let gt = foresee_io::poses::read_poses(&s.gt_pose_path(), None).unwrap();
    let loc = foresee_io::poses::read_poses(&s.loc_pose_path(), None).unwrap();
    assert_eq!(gt.len(), 5);
    assert_eq!(loc.stamps(), gt.stamps());
    // the odometry starts at the true pose, then drifts
    let (g0, o0) = (gt.poses()[0], loc.poses()[0]);
    assert!((g0.to_homogeneous() - o0.to_homogeneous()).norm() < 1e-9);
    let actors = foresee_record::actors::read_actors(&s.sim_dir().join("actors.csv")).unwrap();
    assert_eq!(actors.len(), 5 * summary.actors);
    let (world, solids) = foresee_record::world_file::read_world(&s.sim_dir().join("world.json")).unwrap();
    assert_eq!(world.name, "atrium");
    assert!(!solids.is_empty());

    let stats = dataset_stats(&ds).unwrap();
    assert_eq!(stats.len(), 1);
    assert_eq!(stats[0].labels, LabelSource::GroundTruth);
    assert_eq!(stats[0].frames, 5);
    assert!(stats[0].dyn_points_pct().unwrap() > 0.0, "people walk in front of the robot");

    // A second call skips the finished session.
    let again = record_session(&ds, &opts, &mut |_, _| {}).unwrap();
    assert!(!again.recorded);
    // the same name with other parameters is refused, naming the first that differs
    let mut longer = opts.clone();
    longer.duration_s += 1.0;
    let err = record_session(&ds, &longer, &mut |_, _| {}).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, foresee_record::RecordError::Mismatch { .. }), "{msg}");
    assert!(msg.contains("duration_s") && msg.contains("session.toml"), "{msg}");
}

#[test]
fn same_seed_same_bytes_for_any_thread_count() {
    let record = |threads: usize| {
        let dir = tempfile::tempdir().unwrap();
        let ds = Dataset::create(dir.path()).unwrap();
        let opts = options(SessionKind::Crowd, 3, 0.3);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| record_session(&ds, &opts, &mut |_, _| {}).unwrap());
        (files(dir.path()), dir)
    };
    let (a, _da) = record(1);
    let (b, _db) = record(2);
    assert_eq!(a.len(), b.len());
    for ((na, ba), (nb, bb)) in a.iter().zip(&b) {
        assert_eq!(na, nb);
        assert!(ba == bb, "{na} differs between 1 and 2 threads");
    }
}

#[test]
fn mapping_session_has_no_people_and_bad_options_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let ds = Dataset::create(dir.path()).unwrap();
    let summary = record_session(&ds, &options(SessionKind::Mapping, 1, 0.2), &mut |_, _| {}).unwrap();
    assert_eq!(summary.actors, 0);
    let mut bad = options(SessionKind::Crowd, 1, -3.0);
    let err = record_session(&ds, &bad, &mut |_, _| {}).unwrap_err().to_string();
    assert!(err.contains("duration"), "{err}");
    bad.duration_s = 1.0;
    bad.density_per_m2 = Some(f64::NAN);
    let err = record_session(&ds, &bad, &mut |_, _| {}).unwrap_err().to_string();
    assert!(err.contains("density"), "{err}");
}

#[test]
fn a_plan_records_in_order_with_its_adjustment_then_skips() {
    use foresee_record::{PlanEvent, PlannedSession, record_plan};
    let dir = tempfile::tempdir().unwrap();
    let ds = Dataset::create(dir.path()).unwrap();
    let world = builtin_world("hall").unwrap();
    let plan = [
        PlannedSession { kind: SessionKind::Mapping, seed: 3, duration_s: 0.2 },
        PlannedSession { kind: SessionKind::Crowd, seed: 4, duration_s: 0.3 },
    ];
    let adjust = |o: &mut RecordOptions| {
        o.warmup_s = 0.0;
        if o.kind == SessionKind::Crowd {
            o.density_per_m2 = Some(0.05);
        }
    };
    let mut log = Vec::new();
    let first = record_plan(&ds, "hall", &world, &plan, &adjust, &mut |e| {
        log.push(match e {
            PlanEvent::Start { name, .. } => format!("start {name}"),
            PlanEvent::Frames { done, total } => format!("{done}/{total}"),
            PlanEvent::Done { summary, .. } => format!("done {}", summary.recorded),
        })
    })
    .unwrap();
    assert_eq!(first.len(), 2);
    let names: Vec<&str> = first.iter().map(|s| s.session.as_str()).collect();
    assert_eq!(
        log,
        [
            format!("start {}", names[0]),
            "1/2".into(),
            "2/2".into(),
            "done true".into(),
            format!("start {}", names[1]),
            "1/3".into(),
            "2/3".into(),
            "3/3".into(),
            "done true".into()
        ]
    );
    // the adjustment reached the crowd session: its recorded options say so
    let toml = std::fs::read_to_string(ds.session(names[1]).unwrap().sim_dir().join("session.toml")).unwrap();
    assert!(toml.contains("density_per_m2 = 0.05"), "{toml}");
    // a second run skips both
    let again = record_plan(&ds, "hall", &world, &plan, &adjust, &mut |_| {}).unwrap();
    assert!(again.iter().all(|s| !s.recorded));
    assert_eq!(again.iter().map(|s| s.session.as_str()).collect::<Vec<_>>(), names);
}
