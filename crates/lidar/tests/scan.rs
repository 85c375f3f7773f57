//! The lidar scan against analytic scenes, a brute-force reference and itself.

#![allow(clippy::unwrap_used)]

use foresee_core::{Iso3, PointCloud, SimCategory};
use foresee_lidar::synthetic::{Atrium, atrium_statics};
use foresee_lidar::*;
use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};

/// A sensor moving at constant velocity (yaw fixed) among fixed dynamic solids.
struct Linear {
    start: [f64; 3],
    velocity: [f64; 3],
    yaw: f64,
    dynamic: Vec<Solid>,
}

impl SceneAtTime for Linear {
    fn world_from_sensor(&self, t: f64) -> Iso3 {
        let p = [0, 1, 2].map(|k| self.start[k] + self.velocity[k] * t);
        Iso3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw),
        )
    }
    fn dynamic_solids(&self, _t: f64, out: &mut Vec<Solid>) {
        out.extend_from_slice(&self.dynamic);
    }
}

fn still(z: f64) -> Linear {
    Linear { start: [0.0, 0.0, z], velocity: [0.0; 3], yaw: 0.0, dynamic: vec![] }
}

fn wall_box(center: [f64; 3], half: [f64; 3], yaw: f64, category: SimCategory) -> Solid {
    Solid {
        shape: Shape::Box { center: Point3::from(center), half_extents: Vector3::from(half), yaw_rad: yaw },
        category,
        owner: 0,
    }
}

fn noiseless() -> LidarConfig {
    LidarConfig { range_noise_std_m: 0.0, ..LidarConfig::default() }
}

fn scan<C: RayCaster + Sync>(config: &LidarConfig, caster: &C, scene: &impl SceneAtTime, key: u64) -> PointCloud {
    let mut out = PointCloud::default();
    let mut scratch = ScanScratch::default();
    scan_frame(config, caster, scene, FrameRequest { start_s: 0.0, noise_key: key }, &mut out, &mut scratch).unwrap();
    out.validate().unwrap();
    out
}

/// Points of one column (returns are ordered by column then ring, times identify columns).
fn column(cloud: &PointCloud, config: &LidarConfig, c: u32) -> Vec<usize> {
    let t = config.column_time_s(c) as f32;
    (0..cloud.len()).filter(|&i| cloud.time_s.as_ref().unwrap()[i] == t).collect()
}

fn range(cloud: &PointCloud, i: usize) -> f64 {
    let p = cloud.point(i);
    (p.x as f64).hypot(p.y as f64).hypot(p.z as f64)
}

#[test]
fn wall_and_floor_ranges_per_beam() {
    let config = noiseless();
    let h = config.mount_height_m;
    let bvh = Bvh::new(vec![wall_box([5.5, 0.0, 5.0], [0.5, 50.0, 5.0], 0.0, SimCategory::Wall)]);
    let cloud = scan(&config, &bvh, &still(h), 0);
    // Column 512 looks along +x (azimuth 0).
    let idx = column(&cloud, &config, 512);
    assert_eq!(idx.len(), 32, "every beam returns (floor or wall)");
    for (k, &i) in idx.iter().enumerate() {
        let el = config.elevations_deg[k].to_radians();
        let ring = cloud.ring.as_ref().unwrap()[i] as usize;
        assert_eq!(ring, k);
        let floor_horizontal = if el < 0.0 { h / (-el).tan() } else { f64::INFINITY };
        let (expect, cat) = if floor_horizontal < 5.0 {
            (h / (-el).sin(), SimCategory::Ground)
        } else {
            (5.0 / el.cos(), SimCategory::Wall)
        };
        assert!((range(&cloud, i) - expect).abs() < 2e-5, "ring {k}: {} vs {expect}", range(&cloud, i));
        assert_eq!(cloud.category.as_ref().unwrap()[i], cat);
        assert!(cloud.point(i).y.abs() < 1e-5);
    }
}

#[test]
fn yawed_box_face_ranges() {
    let config = noiseless();
    let h = config.mount_height_m;
    // A box whose face is 3.5 m away along azimuth 45° (column 384), facing the sensor.
    let a = std::f64::consts::FRAC_PI_4;
    let c = [4.0 * a.cos(), 4.0 * a.sin(), 0.5];
    let bvh = Bvh::new(vec![wall_box(c, [0.5, 1.0, 0.5], a, SimCategory::Table)]);
    let cloud = scan(&config, &bvh, &still(h), 0);
    let idx = column(&cloud, &config, 384);
    let mut seen_box = 0;
    for &i in &idx {
        let k = cloud.ring.as_ref().unwrap()[i] as usize;
        let el = config.elevations_deg[k].to_radians();
        let z_at_face = h + 3.5 * el.tan();
        let cat = cloud.category.as_ref().unwrap()[i];
        if el < 0.0 && h / (-el).tan() < 3.5 {
            assert_eq!(cat, SimCategory::Ground);
            assert!((range(&cloud, i) - h / (-el).sin()).abs() < 2e-5);
        } else {
            assert!((0.0..=1.0).contains(&z_at_face), "ring {k} should miss");
            assert_eq!(cat, SimCategory::Table);
            assert!((range(&cloud, i) - 3.5 / el.cos()).abs() < 2e-5);
            seen_box += 1;
        }
    }
    // Beams between the floor and the top of the box all hit it; those above miss.
    let expected = config
        .elevations_deg
        .iter()
        .filter(|e| {
            let el = e.to_radians();
            let z = h + 3.5 * el.tan();
            (0.0..=1.0).contains(&z) && !(el < 0.0 && h / (-el).tan() < 3.5)
        })
        .count();
    assert_eq!(seen_box, expected);
    assert!(expected >= 8);
}

/// A closed room around the sensor: every ray returns.
fn room() -> Bvh {
    Bvh::new(vec![
        wall_box([6.0, 0.0, 5.0], [0.5, 10.0, 5.0], 0.0, SimCategory::Wall),
        wall_box([-6.0, 0.0, 5.0], [0.5, 10.0, 5.0], 0.0, SimCategory::Wall),
        wall_box([0.0, 6.0, 5.0], [10.0, 0.5, 5.0], 0.0, SimCategory::Wall),
        wall_box([0.0, -6.0, 5.0], [10.0, 0.5, 5.0], 0.0, SimCategory::Wall),
    ])
}

#[test]
fn elevations_azimuths_and_times_follow_the_config() {
    for config in [LidarConfig::sim32(), LidarConfig::hdl32e(), LidarConfig::vlp32c()] {
        let config = LidarConfig { range_noise_std_m: 0.0, ..config };
        let cloud = scan(&config, &room(), &still(config.mount_height_m), 0);
        assert_eq!(cloud.len(), 32 * 1024, "closed room: every ray returns");
        let (ring, time) = (cloud.ring.as_ref().unwrap(), cloud.time_s.as_ref().unwrap());
        for i in 0..cloud.len() {
            let p = cloud.point(i);
            let (c, k) = ((i / 32) as u32, i % 32);
            assert_eq!(ring[i] as usize, k);
            let el = (p.z as f64).atan2((p.x as f64).hypot(p.y as f64));
            assert!((el - config.elevations_deg[k].to_radians()).abs() < 1e-5, "ring {k}: {el}");
            let az = (p.y as f64).atan2(p.x as f64);
            let expect = config.column_azimuth_rad(c);
            let d = (az - expect + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            assert!(d.abs() < 1e-5, "column {c}: azimuth {az} vs {expect}");
            assert_eq!(time[i], (c as f64 / 10240.0) as f32);
        }
        assert!(time.windows(2).all(|w| w[0] <= w[1]));
        assert!(time.iter().all(|&t| (0.0..0.1).contains(&t)));
    }
    // Clockwise: the second column is at a smaller azimuth than the first (180° → 179.6°).
    let c = LidarConfig::default();
    assert!(c.column_azimuth_rad(1) < c.column_azimuth_rad(0));
}

#[test]
fn motion_distortion_matches_the_sensor_displacement() {
    // One horizontal beam; the sensor drives at 1 m/s along +x away from a wall behind
    // it at x = −5. Column 0 (azimuth 180°) fires at t = 0, the last column at
    // t = 1023/10240 s, from 0.0999 m further, 2π/1024 off the −x axis.
    let config = LidarConfig { elevations_deg: vec![0.0], ..noiseless() };
    let bvh = Bvh::new(vec![wall_box([-5.5, 0.0, 2.0], [0.5, 50.0, 2.0], 0.0, SimCategory::Wall)]);
    let scene = Linear { start: [0.0, 0.0, 0.5], velocity: [1.0, 0.0, 0.0], yaw: 0.0, dynamic: vec![] };
    let cloud = scan(&config, &bvh, &scene, 0);
    let first = column(&cloud, &config, 0)[0];
    let last = column(&cloud, &config, 1023)[0];
    let t_last = 1023.0 / 10240.0;
    let expect_last = (5.0 + t_last) / (std::f64::consts::TAU / 1024.0).cos();
    assert!((range(&cloud, first) - 5.0).abs() < 1e-5);
    assert!((range(&cloud, last) - expect_last).abs() < 1e-5);
    assert!((range(&cloud, last) - range(&cloud, first) - 0.0999).abs() < 2e-4);
}

#[test]
fn dynamic_solids_hit_with_priority_and_category() {
    let config = noiseless();
    let person = |x: f64, owner| Solid {
        shape: Shape::Cylinder { center_xy: [x, 0.0], radius: 0.25, z_min: 0.0, z_max: 1.8 },
        category: SimCategory::MovingPerson,
        owner,
    };
    let scene = Linear { dynamic: vec![person(3.0, 1), person(2.0, 2)], ..still(config.mount_height_m) };
    let cloud = scan(&config, &room(), &scene, 0);
    let idx = column(&cloud, &config, 512);
    let k = 20; // a near-horizontal beam
    let i = idx[k];
    assert_eq!(cloud.category.as_ref().unwrap()[i], SimCategory::MovingPerson);
    let el = config.elevations_deg[k].to_radians();
    assert!((range(&cloud, i) - 1.75 / el.cos()).abs() < 2e-5);
    // Behind the sensor: the wall.
    let back = column(&cloud, &config, 0)[k];
    assert_eq!(cloud.category.as_ref().unwrap()[back], SimCategory::Wall);
}

/// Brute-force reference of a whole scan: every column cast against the floor, the
/// static solids and *all* dynamic solids of its chunk, without culling.
fn reference(config: &LidarConfig, statics: &[Solid], scene: &Atrium) -> Vec<(f64, SimCategory)> {
    let brute = BruteForce::new(statics.to_vec());
    let mut out = vec![];
    for k in 0..config.dynamic_chunks {
        let (c0, c1) = config.chunk_columns(k);
        let t_dyn = 0.5 * (config.column_time_s(c0) + config.column_time_s(c1 - 1));
        let mut dynamic = vec![];
        scene.dynamic_solids(t_dyn, &mut dynamic);
        let dyn_caster = BruteForce::new(dynamic.clone());
        for c in c0..c1 {
            let pose = scene.world_from_sensor(config.column_time_s(c));
            let az = config.column_azimuth_rad(c);
            for e in &config.elevations_deg {
                let el = e.to_radians();
                let ds = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
                let ray = Ray { origin: Point3::from(pose.translation.vector), dir: pose.rotation * ds };
                let mut best = brute.cast(&ray, config.max_range_m).map(|h| match h.target {
                    HitTarget::Floor => (h.distance_m, SimCategory::Ground),
                    HitTarget::Solid(i) => (h.distance_m, statics[i as usize].category),
                });
                let limit = best.map_or(config.max_range_m, |b| b.0);
                if let Some(h) = dyn_caster.cast_solids(&ray, limit)
                    && let HitTarget::Solid(i) = h.target
                    && (best.is_none() || h.distance_m < limit)
                {
                    best = Some((h.distance_m, dynamic[i as usize].category));
                }
                if let Some(b) = best
                    && b.0 >= config.min_range_m
                {
                    out.push(b);
                }
            }
        }
    }
    out
}

#[test]
fn culled_scan_equals_brute_force_reference() {
    // Fewer columns keep the reference fast; the sensor moves and turns.
    let config = LidarConfig { columns: 256, dynamic_chunks: 16, ..noiseless() };
    let statics = atrium_statics(40, 3);
    let scene = Atrium::new(70, 1.5, 3);
    let bvh = Bvh::new(statics.clone());
    let cloud = scan(&config, &bvh, &scene, 0);
    let expect = reference(&config, &statics, &scene);
    assert_eq!(cloud.len(), expect.len());
    let cats = cloud.category.as_ref().unwrap();
    let mut people = 0;
    for (i, (r, cat)) in expect.iter().enumerate() {
        assert_eq!(cats[i], *cat, "point {i}");
        assert!((range(&cloud, i) - r).abs() < 1e-5 * r.max(1.0), "point {i}: {} vs {r}", range(&cloud, i));
        people += (*cat == SimCategory::MovingPerson) as usize;
    }
    assert!(people > 50, "the scan should see people ({people})");
}

#[test]
fn identical_for_one_and_two_threads_and_noise_is_gaussian() {
    let config = LidarConfig::default();
    let bvh = Bvh::new(atrium_statics(40, 5));
    let scene = Atrium::new(70, 1.0, 5);
    let run = |threads: usize, key: u64| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| scan(&config, &bvh, &scene, key))
    };
    let one = run(1, 9);
    let two = run(2, 9);
    assert_eq!(one, two);
    assert_ne!(one, run(2, 10), "another noise key gives other noise");
    // Noise: range differences against the noiseless scan have σ ≈ 8 mm.
    let quiet = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| scan(&LidarConfig { range_noise_std_m: 0.0, ..config.clone() }, &bvh, &scene, 9));
    assert_eq!(quiet.len(), one.len());
    let d: Vec<f64> = (0..one.len()).map(|i| range(&one, i) - range(&quiet, i)).collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
    assert!(mean.abs() < 3e-4 && (sd - 0.008).abs() < 3e-4, "mean {mean} sd {sd}");
}

#[test]
fn bad_inputs_are_reported() {
    struct NanPose;
    impl SceneAtTime for NanPose {
        fn world_from_sensor(&self, _t: f64) -> Iso3 {
            Iso3::translation(f64::NAN, 0.0, 0.5)
        }
        fn dynamic_solids(&self, _t: f64, _out: &mut Vec<Solid>) {}
    }
    let mut out = PointCloud::default();
    let mut scratch = ScanScratch::default();
    let req = FrameRequest { start_s: 0.0, noise_key: 0 };
    let err = scan_frame(&LidarConfig::default(), &room(), &NanPose, req, &mut out, &mut scratch).unwrap_err();
    assert!(matches!(err, ScanError::NonFinitePose { column: 0, .. }));
    let bad = LidarConfig { max_range_m: 0.1, ..LidarConfig::default() };
    let err = scan_frame(&bad, &room(), &still(0.5), req, &mut out, &mut scratch).unwrap_err();
    assert!(err.to_string().contains("min_range_m"));
    let nan_solid = Linear {
        dynamic: vec![Solid {
            shape: Shape::Sphere { center: Point3::new(1.0, 0.0, f64::NAN), radius: 0.1 },
            category: SimCategory::MovingPerson,
            owner: 4,
        }],
        ..still(0.5)
    };
    let err = scan_frame(&LidarConfig::default(), &room(), &nan_solid, req, &mut out, &mut scratch).unwrap_err();
    assert!(matches!(err, ScanError::BadSolid { index: 0, owner: 4, .. }));
}

#[test]
fn column_wise_scan_is_bit_identical_to_the_3d_bvh_scan() {
    let config = LidarConfig::default();
    let bvh = Bvh::new(atrium_statics(40, 11));
    let scene = Atrium::new(70, 1.2, 11);
    let fast = scan(&config, &bvh, &scene, 3);
    let slow = scan(&config, &RayByRay(&bvh), &scene, 3);
    assert!(fast.len() > 20_000);
    assert_eq!(fast, slow);
}

/// The imperfections, one at a time, against a clean scan of the same scene and key.
#[test]
fn imperfections_each_do_what_they_say_and_stay_deterministic() {
    let h = LidarConfig::default().mount_height_m;
    // a wall square to +x at 6 m, and a pillar in front of part of it (edges for mixed pixels)
    let bvh = Bvh::new(vec![
        wall_box([6.5, 0.0, 5.0], [0.5, 50.0, 5.0], 0.0, SimCategory::Wall),
        wall_box([3.0, 0.0, 1.0], [0.2, 0.5, 1.0], 0.0, SimCategory::Wall),
    ]);
    let scene = still(h);
    let clean = scan(&noiseless(), &bvh, &scene, 4);
    let with = |imp: Imperfections| scan(&LidarConfig { imperfections: imp, ..noiseless() }, &bvh, &scene, 4);
    assert_eq!(with(Imperfections::default()), clean, "no imperfection: the clean scan, byte for byte");

    // dropout: that fraction of returns lost, the others untouched
    let d = with(Imperfections { dropout: 0.1, ..Imperfections::default() });
    let lost = 1.0 - d.len() as f64 / clean.len() as f64;
    assert!((lost - 0.1).abs() < 0.01, "lost {lost}");

    // range noise ∝ range: σ of the error over the wall ≈ 0.01 × 6 m (at normal incidence)
    let r = with(Imperfections { range_noise_per_m: 0.01, ..Imperfections::default() });
    assert_eq!(r.len(), clean.len());
    let ratio: Vec<f64> = (0..r.len()).map(|i| (range(&r, i) - range(&clean, i)) / range(&clean, i)).collect();
    let sd = (ratio.iter().map(|x| x * x).sum::<f64>() / ratio.len() as f64).sqrt();
    assert!((sd - 0.01).abs() < 0.0005, "relative sd {sd}");

    // divergence spreads oblique returns (the floor far away) more than square ones
    let v = with(Imperfections { divergence_mrad: 3.0, ..Imperfections::default() });
    let err = |pick: &dyn Fn(usize) -> bool| {
        let e: Vec<f64> = (0..v.len()).filter(|&i| pick(i)).map(|i| (range(&v, i) - range(&clean, i)).abs()).collect();
        e.iter().sum::<f64>() / e.len() as f64
    };
    let cat = |i: usize| clean.category.as_ref().unwrap()[i];
    let floor_far = err(&|i| cat(i) == SimCategory::Ground && range(&clean, i) > 4.0);
    let wall_square = err(&|i| {
        let p = clean.point(i);
        cat(i) == SimCategory::Wall && p.x > 5.9 && p.y.abs() < 0.5 && p.z.abs() < 0.3
    });
    assert!(floor_far > 20.0 * wall_square.max(1e-6), "floor {floor_far} wall {wall_square}");

    // mixed pixels: returns between the pillar (≈ 2.8 m) and the wall (6 m) appear, only there
    let m = with(Imperfections { mixed_pixel: 1.0, edge_m: 0.3, ..Imperfections::default() });
    let between = |c: &PointCloud| {
        (0..c.len())
            .filter(|&i| {
                let p = c.point(i);
                p.x > 3.3 && p.x < 5.8 && p.y.abs() < 1.0 && p.z > -0.4
            })
            .count()
    };
    assert_eq!(between(&clean), 0);
    assert!(between(&m) > 10, "{} mixed pixels", between(&m));
    assert_eq!(m.len(), clean.len());

    // the preset is valid and deterministic whatever the thread count; a bad field is named
    let cfg = LidarConfig { imperfections: Imperfections::realistic(), ..LidarConfig::default() };
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| scan(&cfg, &bvh, &scene, 4))
    };
    assert_eq!(run(1), run(2));
    let bad = LidarConfig { imperfections: Imperfections { dropout: 1.5, ..Imperfections::default() }, ..cfg.clone() };
    assert!(bad.validate().unwrap_err().to_string().contains("imperfections.dropout"));
}
