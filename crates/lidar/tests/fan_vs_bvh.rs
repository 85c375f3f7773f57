//! Differential test: the column-wise (2.5D) cast of planar fans returns exactly the hits
//! of the per-ray 3D BVH traversal and of brute force, on random extruded scenes (plus a
//! few capsules and spheres) seen from random level sensor poses, including beams aimed
//! at top-face edges and corners, and on tilted fans (the per-ray fallback).

#![allow(clippy::unwrap_used)]

use foresee_core::SimCategory;
use foresee_lidar::{BruteForce, Bvh, Fan, FanScratch, Hit, RayByRay, RayCaster, Shape, Solid};
use nalgebra::{Point3, Rotation3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn extruded(rng: &mut ChaCha8Rng) -> Shape {
    let (x, y) = (rng.random_range(0.0..20.0), rng.random_range(0.0..20.0));
    let z0 = if rng.random_range(0..3) == 0 { 0.0 } else { rng.random_range(0.0..1.5) };
    let height = rng.random_range(0.01..2.0);
    match rng.random_range(0..10) {
        0..5 => Shape::Box {
            center: Point3::new(x, y, z0 + 0.5 * height),
            half_extents: Vector3::new(rng.random_range(0.02..2.0), rng.random_range(0.02..0.5), 0.5 * height),
            // Some axis-aligned boxes (zero slab directions), most yawed.
            yaw_rad: if rng.random_range(0..4) == 0 { 0.0 } else { rng.random_range(-4.0..4.0) },
        },
        5..9 => {
            Shape::Cylinder { center_xy: [x, y], radius: rng.random_range(0.01..0.6), z_min: z0, z_max: z0 + height }
        }
        _ if rng.random_range(0..2) == 0 => Shape::Sphere { center: Point3::new(x, y, z0), radius: 0.3 },
        _ => Shape::Capsule {
            a: Point3::new(x, y, z0),
            b: Point3::new(x + rng.random_range(-0.5..0.5), y, z0 + rng.random_range(0.0..0.8)),
            radius: 0.1,
        },
    }
}

/// Top-face corner or edge points of `shape` (to aim beams at), if it has any.
fn top_points(shape: &Shape) -> Vec<Point3<f64>> {
    match *shape {
        Shape::Box { center, half_extents: h, yaw_rad } => {
            let (s, c) = yaw_rad.sin_cos();
            let z = center.z + h.z;
            [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, 0.0), (0.0, -1.0)]
                .iter()
                .map(|&(a, b)| {
                    let (lx, ly) = (a * h.x, b * h.y);
                    Point3::new(center.x + c * lx - s * ly, center.y + s * lx + c * ly, z)
                })
                .collect()
        }
        Shape::Cylinder { center_xy, radius, z_max, z_min } => [0.0_f64, 1.3, 2.9]
            .iter()
            .flat_map(|&a| {
                let (x, y) = (center_xy[0] + radius * a.cos(), center_xy[1] + radius * a.sin());
                [Point3::new(x, y, z_max), Point3::new(x, y, z_min)]
            })
            .collect(),
        _ => vec![],
    }
}

fn same(a: &Option<Hit>, b: &Option<Hit>, what: &str) {
    match (a, b) {
        (None, None) => {}
        (Some(a), Some(b)) => {
            assert_eq!(a.target, b.target, "{what}");
            assert!((a.distance_m - b.distance_m).abs() <= 1e-9, "{what}: {a:?} vs {b:?}");
            assert_eq!(a.normal, b.normal, "{what}");
        }
        _ => panic!("{what}: {a:?} vs {b:?}"),
    }
}

/// Casts `fans` random fans; returns (solid hits, fans that were planar).
fn check_scene(seed: u64, n_solids: usize, fans: usize) -> (usize, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let solids: Vec<Solid> = (0..n_solids)
        .map(|i| Solid { shape: extruded(&mut rng), category: SimCategory::Table, owner: i as u32 })
        .collect();
    let bvh = Bvh::new(solids.clone());
    let brute = BruteForce::new(solids.clone());
    let (mut fan, mut scratch) = (Fan::default(), FanScratch::default());
    let (mut fast, mut slow, mut reference) = (vec![], vec![], vec![]);
    let (mut hits, mut planar) = (0, 0);
    for f in 0..fans {
        let target = &solids[rng.random_range(0..solids.len())].shape;
        let mut origin =
            Point3::new(rng.random_range(-2.0..22.0), rng.random_range(-2.0..22.0), rng.random_range(0.05..2.5));
        let tops = top_points(target);
        // Every 5th fan at the height of a top face, with a horizontal beam grazing it.
        let graze = f % 5 == 0 && !tops.is_empty();
        if graze {
            origin.z = tops[0].z.max(0.05);
        }
        // Level: a yaw only; every 8th fan tilted (roll and pitch) → per-ray fallback.
        let yaw = rng.random_range(-4.0..4.0);
        let tilt = if f % 8 == 7 { rng.random_range(0.01..0.2) } else { 0.0 };
        let rot = Rotation3::from_euler_angles(tilt, -0.5 * tilt, yaw);
        let mut elevations: Vec<f64> = (0..rng.random_range(1..40)).map(|_| rng.random_range(-1.3..1.3)).collect();
        // Beams aimed exactly at top-face corners/edges of a random solid in this azimuth.
        let mut az = rng.random_range(-4.0..4.0);
        if graze {
            elevations.push(0.0);
        }
        if let Some(p) = tops.first() {
            let (dx, dy) = (p.x - origin.x, p.y - origin.y);
            az = dy.atan2(dx) - yaw;
            for &q in &tops {
                let (qx, qy) = (q.x - origin.x, q.y - origin.y);
                if (qy.atan2(qx) - dy.atan2(dx)).abs() < 1e-12 {
                    elevations.push((q.z - origin.z).atan2(qx.hypot(qy)));
                }
            }
        }
        elevations.sort_by(f64::total_cmp);
        let dirs = elevations.iter().map(|&e| rot * Vector3::new(e.cos() * az.cos(), e.cos() * az.sin(), e.sin()));
        fan.set(origin, dirs);
        planar += fan.is_planar() as usize;
        let limits: Vec<f64> = (0..fan.len()).map(|_| if rng.random_range(0..4) == 0 { 5.0 } else { 30.0 }).collect();
        for v in [&mut fast, &mut slow, &mut reference] {
            v.clear();
            v.resize(fan.len(), None);
        }
        bvh.cast_fan(&fan, &limits, &mut fast, &mut scratch);
        RayByRay(&bvh).cast_fan(&fan, &limits, &mut slow, &mut scratch);
        brute.cast_fan(&fan, &limits, &mut reference, &mut scratch);
        for k in 0..fan.len() {
            let what = format!("seed {seed} fan {f} ray {k}: {:?} limit {}", fan.ray(k), limits[k]);
            same(&fast[k], &slow[k], &what);
            same(&fast[k], &reference[k], &what);
            hits += fast[k].is_some() as usize;
        }
    }
    (hits, planar)
}

#[test]
fn column_cast_equals_3d_bvh_on_random_extruded_scenes() {
    for (seed, n) in [(1, 50), (2, 300), (3, 1000), (4, 3000)] {
        let (hits, planar) = check_scene(seed, n, 1500);
        assert!(hits > 2000, "too few hits to be meaningful: {hits}");
        // 7 of 8 fans are level; a tilted fan is planar only with a single beam.
        assert!((1313..1400).contains(&planar), "level fans are planar, tilted ones not: {planar}");
    }
}

#[test]
fn tiny_scenes() {
    for seed in 10..40 {
        check_scene(seed, (seed as usize % 7) + 1, 300);
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(32))]
    #[test]
    fn column_cast_equals_3d_bvh_prop(seed in 0u64..1_000_000, n in 1usize..300) {
        check_scene(seed, n, 100);
    }
}
