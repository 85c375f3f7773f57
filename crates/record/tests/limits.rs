//! A recording that would not fit is refused before anything is written, with its size.
#![allow(clippy::unwrap_used)]

use foresee_io::Dataset;
use foresee_record::{MAX_DURATION_S, RecordError, RecordOptions, SessionKind, record_session};
use foresee_sim::builtin_world;

fn options(duration_s: f64) -> RecordOptions {
    let mut o = RecordOptions::new("hall", builtin_world("hall").unwrap(), SessionKind::Mapping, 3, duration_s);
    o.warmup_s = 0.0;
    o
}

#[test]
fn a_recording_over_the_limit_is_refused_with_its_estimate_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let ds = Dataset::create(dir.path()).unwrap();
    let opts = options(1e12);
    let e = record_session(&ds, &opts, &mut |_, _| {}).unwrap_err();
    assert!(matches!(&e, RecordError::TooLong { max_s, .. } if *max_s == MAX_DURATION_S), "{e}");
    let msg = e.to_string();
    // 10^13 frames of 32 × 1024 points × 28 bytes: about 9 × 10^18 bytes
    assert!(msg.contains("duration 1000000000000 s") && msg.contains("86400 s"), "{msg}");
    assert!(msg.contains("10000000000000 frames") && msg.contains("PB"), "{msg}");
    assert!(msg.contains("32768 points per frame × 28 bytes") && msg.contains("shorter sessions"), "{msg}");
    assert!(opts.validate().is_err());
    assert_eq!(std::fs::read_dir(ds.root().join("runs")).unwrap().count(), 0);
    options(MAX_DURATION_S).validate().unwrap();
}

#[test]
fn the_estimate_bounds_what_a_short_recording_writes() {
    let dir = tempfile::tempdir().unwrap();
    let ds = Dataset::create(dir.path()).unwrap();
    let opts = options(0.2);
    let est = opts.estimated_bytes();
    assert_eq!(est.frames, 2);
    let summary = record_session(&ds, &opts, &mut |_, _| {}).unwrap();
    let s = ds.session(&summary.session).unwrap();
    let mut written = 0;
    for f in s.frames().unwrap() {
        written += std::fs::metadata(&f.path).unwrap().len();
        written += std::fs::metadata(s.gt_frame_path(f.stamp)).unwrap().len();
    }
    assert!(written <= est.bytes, "{written} bytes written, {} estimated", est.bytes);
    assert!(written * 2 > est.bytes, "indoors most beams return: {written} of {} bytes", est.bytes);
}

#[test]
fn a_recording_larger_than_the_free_space_is_refused_naming_both() {
    let dir = tempfile::tempdir().unwrap();
    let huge = foresee_record::DiskEstimate {
        frames: 1_000_000,
        points_per_frame: 1_000_000,
        bytes_per_point: 1_000_000,
        bytes: u64::MAX,
    };
    let err = foresee_record::check_space(dir.path(), huge).unwrap_err();
    assert!(matches!(err, foresee_record::RecordError::NoSpace { .. }), "{err}");
    let text = err.to_string();
    assert!(
        text.contains(&*dir.path().to_string_lossy()) && text.contains("free") && text.contains("--duration"),
        "{text}"
    );
    let small = foresee_record::DiskEstimate { bytes: 1, ..huge };
    foresee_record::check_space(dir.path(), small).unwrap();
}
