//! `run_slam` and `record_sessions` on a tiny recorded session, with what they report.
#![allow(clippy::unwrap_used)]

use foresee_pipeline::slam_run::{SlamMode, SlamRun, run_slam};
use foresee_pipeline::stages::record_sessions;
use foresee_pipeline::{PipelineError, Recorder, Silent};
use foresee_record::{PlannedSession, SessionKind};

#[test]
fn a_recorded_session_is_mapped_localized_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("data");
    let dataset = foresee_io::Dataset::create(&root).unwrap();
    let world = foresee_sim::builtin_world("atrium").unwrap();
    let plan = [PlannedSession { kind: SessionKind::Mapping, seed: 3, duration_s: 2.0 }];
    let obs = Recorder::default();
    let recorded = record_sessions(&dataset, "atrium", &world, &plan, &|_| {}, "", &obs).unwrap();
    assert_eq!(recorded.len(), 1);
    let session = recorded[0].session.clone();
    let lines = obs.lines();
    assert!(lines.iter().any(|l| l.contains(&session) && l.contains("(recorded)")), "{lines:?}");
    // a second time, the session exists and is skipped
    let obs = Recorder::default();
    record_sessions(&dataset, "atrium", &world, &plan, &|_| {}, "", &obs).unwrap();
    assert!(obs.lines().iter().any(|l| l.contains("exists, skipped")), "{:?}", obs.lines());

    // SLAM from an empty map: every frame reported, outputs written, accurate against the truth
    let obs = Recorder::default();
    let slam_out = dir.path().join("slam");
    let run = SlamRun { out: Some(slam_out.clone()), ..SlamRun::new(&root, &session) };
    let s = run_slam(&run, &obs).unwrap();
    assert_eq!(s.mode, SlamMode::Slam);
    assert!(s.frames >= 15, "{} frames", s.frames);
    let tasks = obs.tasks.lock().unwrap().clone();
    assert_eq!(tasks, [("slam".to_string(), "slam".to_string(), s.frames as u64, s.frames as u64)]);
    let (ate, _, _) = s.metrics.as_ref().unwrap();
    assert!(ate.rmse_m < 0.05, "ATE {} m", ate.rmse_m);
    let map = s.outputs.2.clone().unwrap();
    assert!(s.outputs.0.exists() && s.outputs.1.exists() && map.exists());
    assert_eq!(s.json()["frames"], s.frames);
    assert!(s.summary_line().starts_with(&format!("slam: {} frames", s.frames)), "{}", s.summary_line());

    // localization on that map, from the first odometry pose
    let run = SlamRun { map: Some(map.clone()), out: Some(dir.path().join("loc")), ..SlamRun::new(&root, &session) };
    let l = run_slam(&run, &Silent).unwrap();
    assert_eq!(l.mode, SlamMode::Localize);
    assert!(l.metrics.as_ref().unwrap().0.rmse_m < 0.05);

    // refusals name what is missing
    let run = SlamRun { mode: Some(SlamMode::Localize), ..SlamRun::new(&root, &session) };
    let e = run_slam(&run, &Silent).unwrap_err();
    assert!(matches!(e, PipelineError::Refused(_)) && e.to_string().contains("--map"), "{e}");
    let e = run_slam(&SlamRun::new(&root, "no_such_session"), &Silent).unwrap_err();
    assert!(e.to_string().contains("no_such_session"), "{e}");
}
