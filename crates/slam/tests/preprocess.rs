//! Normals, rings and weights on synthetic scans.
#![allow(clippy::unwrap_used)]

mod common;
use common::*;
use foresee_slam::preprocess::NormalSource;
use foresee_slam::synthetic::Lidar;
use foresee_slam::{PreprocessConfig, Preprocessor, SlamError};
use nalgebra::Vector3;

/// World-frame normal of the room surface a world point lies on (floor, ceiling, outer walls).
fn room_normal(p: &nalgebra::Point3<f64>) -> Option<(Vector3<f64>, f64)> {
    let faces = [
        (p.z, Vector3::z()),
        (3.0 - p.z, -Vector3::z()),
        (p.x + 12.0, Vector3::x()),
        (12.0 - p.x, -Vector3::x()),
        (p.y + 8.0, Vector3::y()),
        (8.0 - p.y, -Vector3::y()),
    ];
    let mut d: Vec<(f64, Vector3<f64>)> = faces.to_vec();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    // distance to the nearest obstacle box counts as "another surface"
    let boxes = foresee_slam::synthetic::Scene::indoor().boxes;
    let to_box = boxes
        .iter()
        .map(|b| (0..3).map(|k| (b.min[k] - p[k]).max(p[k] - b.max[k]).max(0.0).powi(2)).sum::<f64>().sqrt())
        .fold(f64::INFINITY, f64::min);
    (d[0].0.abs() < 1e-3).then_some((d[0].1, d[1].0.min(to_box)))
}

fn check_normals(
    cloud: &foresee_core::PointCloud,
    cfg: &PreprocessConfig,
    world_from_sensor: &foresee_core::Iso3,
) -> (f64, f64, usize) {
    let prep = Preprocessor::default().prepare(cloud, 0, cfg, &mut rng(1)).unwrap();
    let (mut planar_dot, mut corner_score, mut n_planar, mut n_corner) = (0.0, 0.0, 0usize, 0usize);
    let mut planar_score = 0.0;
    for (k, p) in prep.points.iter().enumerate() {
        let pw = world_from_sensor * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let n = prep.normals[k];
        let nw = world_from_sensor.rotation * Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64);
        // oriented toward the sensor
        assert!(n[0] * p[0] + n[1] * p[1] + n[2] * p[2] <= 1e-4);
        let Some((truth, second)) = room_normal(&pw) else { continue };
        if second > 0.5 {
            // depth discontinuities (a wall just behind an obstacle's silhouette) mix surfaces
            // in the reference's polar neighbourhoods too; they get low scores, so the check is
            // on the fraction of good normals
            planar_dot += f64::from(u8::from(nw.dot(&truth) > 0.99));
            planar_score += prep.scores[k] as f64;
            n_planar += 1;
        } else if second < 0.05 {
            corner_score += prep.scores[k] as f64;
            n_corner += 1;
        }
    }
    assert!(n_planar > 300 && n_corner > 5, "{n_planar} {n_corner}");
    println!(
        "planar fraction n·truth > 0.99:  {:.5}, mean score planar {:.3} corner {:.3}",
        planar_dot / n_planar as f64,
        planar_score / n_planar as f64,
        corner_score / n_corner as f64
    );
    assert!(corner_score / (n_corner as f64) < planar_score / n_planar as f64, "corners must score lower");
    (planar_dot / n_planar as f64, corner_score / n_corner as f64, prep.len())
}

#[test]
fn polar_normals_on_planes_and_corners() {
    let lidar = Lidar::hdl32(1024);
    let w = yaw_pose(7.5, 5.0, 0.4);
    let cloud = static_scan(&lidar, w, 3);
    let (dot, _, n) = check_normals(&cloud, &PreprocessConfig::default(), &w);
    assert!(dot > 0.96, "fraction of good normals {dot}");
    assert!(n > 1000);
}

#[test]
fn ring_detection_and_knn_fallback() {
    let lidar = Lidar::hdl32(1024);
    let w = yaw_pose(7.5, 5.0, 0.4);
    let mut cloud = static_scan(&lidar, w, 3);
    cloud.ring = None;
    let cfg = PreprocessConfig::default();
    let prep = Preprocessor::default().prepare(&cloud, 0, &cfg, &mut rng(1)).unwrap();
    assert_eq!(prep.normal_source, Some(NormalSource::Polar { rings: 32, detected: true }));
    let (dot, _, _) = check_normals(&cloud, &cfg, &w);
    assert!(dot > 0.96);
    cloud.time_s = None;
    let prep = Preprocessor::default().prepare(&cloud, 0, &cfg, &mut rng(1)).unwrap();
    assert_eq!(prep.normal_source, Some(NormalSource::Knn));
    let (dot, _, _) = check_normals(&cloud, &cfg, &w);
    assert!(dot > 0.95, "knn normals {dot}");
}

#[test]
fn ground_plane_and_weights() {
    let lidar = Lidar::hdl32(1024);
    let w = pose(0.0, -5.5, 0.7, 0.02, -0.01, 0.0);
    let cloud = static_scan(&lidar, w, 3);
    let prep = Preprocessor::default().prepare(&cloud, 0, &PreprocessConfig::default(), &mut rng(2)).unwrap();
    let g = prep.ground.unwrap();
    let up = w.rotation.inverse() * Vector3::z();
    assert!((g.normal[0] as f64 - up.x).abs() < 2e-3 && (g.normal[2] as f64 - up.z).abs() < 2e-3, "{g:?}");
    assert!((g.d - 0.7).abs() < 5e-3, "sensor height {}", g.d);
    // ground points carry the largest weights (ref §1.2.9), capped at 10
    let max_w = prep.weights.iter().cloned().fold(0.0f32, f32::max);
    assert!(max_w <= 10.0 && max_w > 9.0);
    assert!(prep.weights.iter().all(|&x| x > 0.0));
}

#[test]
fn empty_and_nan_frames_are_typed_errors() {
    let mut cloud = foresee_core::PointCloud::from_points(&[nalgebra::Point3::new(f32::NAN, 0.0, 0.0); 500]);
    let err = Preprocessor::default().prepare(&cloud, 4, &PreprocessConfig::default(), &mut rng(1)).unwrap_err();
    assert!(matches!(err, SlamError::TooFewPoints { frame_index: 4, valid: 0, total: 500, .. }));
    cloud = foresee_core::PointCloud::default();
    assert!(Preprocessor::default().prepare(&cloud, 0, &PreprocessConfig::default(), &mut rng(1)).is_err());
    cloud = foresee_core::PointCloud::from_points(&[nalgebra::Point3::new(1.0, 0.0, 0.0); 500]);
    cloud.ring = Some(vec![0; 3]);
    assert!(matches!(
        Preprocessor::default().prepare(&cloud, 0, &PreprocessConfig::default(), &mut rng(1)),
        Err(SlamError::InvalidCloud { .. })
    ));
}
