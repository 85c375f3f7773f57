//! Differential test: the BVH returns exactly the brute-force hits on random scenes.

#![allow(clippy::unwrap_used)]

use foresee_core::SimCategory;
use foresee_lidar::{BruteForce, Bvh, HitTarget, Ray, RayCaster, Shape, Solid};
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_shape(rng: &mut ChaCha8Rng) -> Shape {
    let c = Point3::new(rng.random_range(0.0..20.0), rng.random_range(0.0..20.0), rng.random_range(0.0..2.5));
    match rng.random_range(0..4) {
        0 => Shape::Box {
            center: c,
            half_extents: Vector3::new(
                rng.random_range(0.02..2.0),
                rng.random_range(0.02..0.5),
                rng.random_range(0.02..1.0),
            ),
            yaw_rad: rng.random_range(-4.0..4.0),
        },
        1 => {
            let z0 = rng.random_range(0.0..2.0);
            Shape::Cylinder {
                center_xy: [c.x, c.y],
                radius: rng.random_range(0.01..0.6),
                z_min: z0,
                z_max: z0 + rng.random_range(0.0..1.5),
            }
        }
        2 => Shape::Capsule {
            a: c,
            b: c + Vector3::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5), rng.random_range(-0.6..0.6)),
            radius: rng.random_range(0.01..0.2),
        },
        _ => Shape::Sphere { center: c, radius: rng.random_range(0.02..0.5) },
    }
}

/// Compares both casters; returns the number of solid hits.
fn check_scene(seed: u64, n_solids: usize, n_rays: usize) -> usize {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let solids: Vec<Solid> = (0..n_solids)
        .map(|i| Solid { shape: random_shape(&mut rng), category: SimCategory::Chair, owner: i as u32 })
        .collect();
    let bvh = Bvh::new(solids.clone());
    let brute = BruteForce::new(solids);
    let mut hits = 0;
    for _ in 0..n_rays {
        let origin =
            Point3::new(rng.random_range(-2.0..22.0), rng.random_range(-2.0..22.0), rng.random_range(0.05..3.0));
        let dir = loop {
            let d = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            // Some rays axis-aligned or horizontal, to exercise the zero-component paths.
            let d = match rng.random_range(0..8) {
                0 => Vector3::new(d.x, 0.0, 0.0),
                1 => Vector3::new(d.x, d.y, 0.0),
                2 => Vector3::new(0.0, 0.0, d.z),
                _ => d,
            };
            if d.norm() > 1e-3 {
                break d.normalize();
            }
        };
        let ray = Ray { origin, dir };
        let t_max = if rng.random_range(0..4) == 0 { rng.random_range(0.5..10.0) } else { 30.0 };
        let a = bvh.cast(&ray, t_max);
        let b = brute.cast(&ray, t_max);
        match (a, b) {
            (None, None) => {}
            (Some(a), Some(b)) => {
                assert_eq!(a.target, b.target, "seed {seed} ray {ray:?}");
                assert!((a.distance_m - b.distance_m).abs() <= 1e-9, "{a:?} vs {b:?}");
                assert_eq!(a.normal, b.normal);
                if matches!(a.target, HitTarget::Solid(_)) {
                    hits += 1;
                }
            }
            (a, b) => panic!("seed {seed}: bvh {a:?} vs brute force {b:?} for {ray:?}"),
        }
    }
    hits
}

#[test]
fn bvh_equals_brute_force_on_random_scenes() {
    for (seed, n) in [(1, 200), (2, 500), (3, 1500), (4, 3000)] {
        let hits = check_scene(seed, n, 10_000);
        assert!(hits > 1000, "too few solid hits to be meaningful: {hits}");
    }
}

#[test]
fn tiny_scenes() {
    for seed in 10..40 {
        check_scene(seed, (seed as usize % 7) + 1, 2000);
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(32))]
    #[test]
    fn bvh_equals_brute_force_prop(seed in 0u64..1_000_000, n in 1usize..300) {
        check_scene(seed, n, 300);
    }
}
