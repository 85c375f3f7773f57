//! `dataset_stats` on a small dataset built here, checked against hand-counted numbers.
#![allow(clippy::unwrap_used)]

use foresee_core::{Label, PointCloud, SimCategory, Stamp};
use foresee_io::labels::{write_categories, write_labels};
use foresee_io::ply::{PlyFormat, write_cloud};
use foresee_io::stats::{FileCheck, LabelSource, SessionStats, Split, check_files, dataset_stats, session_ply_files};
use foresee_io::{Dataset, Session};
use nalgebra::Point3;

fn frame(n: usize) -> PointCloud {
    let pts: Vec<Point3<f32>> = (0..n).map(|i| Point3::new(i as f32, 1.0, 0.5)).collect();
    PointCloud::from_points(&pts)
}

fn write_session(s: &Session, sizes: &[usize], t0: f64) -> Vec<Stamp> {
    sizes
        .iter()
        .enumerate()
        .map(|(i, &n)| {
            let stamp = Stamp::from_secs_f64(t0 + 0.1 * i as f64);
            write_cloud(&s.frame_path(stamp), &frame(n), PlyFormat::BinaryLittleEndian).unwrap();
            stamp
        })
        .collect()
}

#[test]
fn stats_match_hand_counts() {
    let dir = tempfile::tempdir().unwrap();
    let ds = Dataset::create(dir.path()).unwrap();
    std::fs::write(ds.splits_path(), "val = [\"2022-01-18_10-38-28\"]\n").unwrap();

    // Session A: automatic labels, dynamic points 1 + 0 + 2 of 5 + 3 + 4.
    let a = ds.session_unchecked("2021-12-10_12-53-37");
    let stamps = write_session(&a, &[5, 3, 4], 1000.0);
    use Label::{Dynamic, Ground, Movable, Permanent, Uncertain};
    let labels = [
        vec![Ground, Dynamic, Permanent, Movable, Uncertain],
        vec![Ground, Ground, Permanent],
        vec![Dynamic, Dynamic, Ground, Permanent],
    ];
    for (s, l) in stamps.iter().zip(&labels) {
        write_labels(&a.annotated_frame_path(*s), l).unwrap();
    }

    // Session B: simulator ground truth, 2 moving-person points of 6, in 1 of 2 frames.
    let b = ds.session_unchecked("2022-01-18_10-38-28");
    let stamps = write_session(&b, &[4, 2], 2000.0);
    use SimCategory as C;
    write_categories(&b.gt_frame_path(stamps[0]), &[C::Ground, C::MovingPerson, C::MovingPerson, C::Wall]).unwrap();
    write_categories(&b.gt_frame_path(stamps[1]), &[C::StillPerson, C::Chair]).unwrap();

    let stats = dataset_stats(&ds).unwrap();
    assert_eq!(stats.len(), 2);
    let sa = &stats[0];
    assert_eq!(sa.frames, 3);
    assert_eq!(sa.points, 12);
    assert!((sa.duration_s - 0.2).abs() < 1e-6);
    assert_eq!(sa.labels, LabelSource::Annotated);
    assert_eq!(sa.split, Some(Split::Train));
    assert_eq!(sa.date.as_deref(), Some("2021-12-10 12:53:37"));
    assert!((sa.dyn_frames_pct().unwrap() - 200.0 / 3.0).abs() < 1e-9);
    assert!((sa.dyn_points_pct().unwrap() - 25.0).abs() < 1e-9);
    let sb = &stats[1];
    assert_eq!(sb.labels, LabelSource::GroundTruth);
    assert_eq!(sb.split, Some(Split::Val));
    assert!((sb.dyn_frames_pct().unwrap() - 50.0).abs() < 1e-9);
    assert!((sb.dyn_points_pct().unwrap() - 100.0 / 3.0).abs() < 1e-9);
    let total = SessionStats::total(&stats);
    assert_eq!((total.frames, total.points, total.dynamic_points), (5, 18, 5));
    assert!((total.dyn_frames_pct().unwrap() - 60.0).abs() < 1e-9);
}

#[test]
fn label_count_mismatch_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let ds = Dataset::create(dir.path()).unwrap();
    let a = ds.session_unchecked("s");
    let stamps = write_session(&a, &[3], 5.0);
    write_labels(&a.annotated_frame_path(stamps[0]), &[Label::Ground]).unwrap();
    let err = dataset_stats(&ds).unwrap_err().to_string();
    assert!(err.contains("1 labels for a frame of 3 points"), "{err}");
    assert!(err.contains("annotated_frames"), "{err}");
}

#[test]
fn session_without_labels_has_no_dyn_columns() {
    let dir = tempfile::tempdir().unwrap();
    let ds = Dataset::create(dir.path()).unwrap();
    let a = ds.session_unchecked("plain");
    write_session(&a, &[2, 2], 5.0);
    let stats = dataset_stats(&ds).unwrap();
    assert_eq!(stats[0].labels, LabelSource::None);
    assert_eq!(stats[0].dyn_frames_pct(), None);
    assert_eq!(stats[0].date, None);
}

#[test]
fn a_truncated_frame_fails_the_stats_and_both_checks_name_it() {
    let dir = tempfile::tempdir().unwrap();
    let ds = Dataset::create(dir.path()).unwrap();
    let a = ds.session_unchecked("a");
    let stamps = write_session(&a, &[4, 4, 4], 5.0);
    write_labels(&a.annotated_frame_path(stamps[0]), &[Label::Ground; 4]).unwrap();
    // uncommitted work is not part of the session
    std::fs::create_dir_all(ds.root().join("runs/a/.tmp")).unwrap();
    std::fs::write(ds.root().join("runs/a/.tmp/x.ply"), b"junk").unwrap();
    let files = session_ply_files(&ds).unwrap();
    assert_eq!(files.len(), 4, "{files:?}");
    assert!(check_files(&files, FileCheck::Full, &mut |_| {}).is_empty());
    dataset_stats(&ds).unwrap();

    let frame = &a.frame_path(stamps[1]);
    let bytes = std::fs::read(frame).unwrap();
    std::fs::write(frame, &bytes[..bytes.len() - 7]).unwrap();
    let ascii = a.frame_path(stamps[2]);
    std::fs::write(&ascii, "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n1\nnope\n").unwrap();
    let err = dataset_stats(&ds).unwrap_err().to_string();
    assert!(err.contains(&*frame.to_string_lossy()) && err.contains("truncated"), "{err}");
    let mut calls = 0;
    let size = check_files(&files, FileCheck::Size, &mut |_| calls += 1);
    assert_eq!(calls, 4);
    assert_eq!(size.iter().map(|b| b.path.clone()).collect::<Vec<_>>(), vec![frame.clone()]);
    let full = check_files(&files, FileCheck::Full, &mut |_| {});
    let paths: Vec<_> = full.iter().map(|b| b.path.clone()).collect();
    assert_eq!(paths, vec![frame.clone(), ascii.clone()]);
    assert!(full[1].to_string().contains("'nope'"), "{}", full[1]);
}
