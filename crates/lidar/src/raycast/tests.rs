use super::*;
use foresee_core::SimCategory;

fn ray(o: [f64; 3], d: [f64; 3]) -> Ray {
    Ray { origin: Point3::from(o), dir: Vector3::from(d).normalize() }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn box_front_face_and_yaw() {
    let s = Shape::Box { center: Point3::new(5.0, 0.0, 1.0), half_extents: Vector3::new(0.5, 2.0, 1.0), yaw_rad: 0.0 };
    let h = intersect_shape(&s, &ray([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 100.0).unwrap();
    assert!(close(h.distance_m, 4.5));
    assert_eq!(h.normal, Vector3::new(-1.0, 0.0, 0.0));
    // Inside: no hit (front faces only). Beyond t_max: no hit.
    assert!(intersect_shape(&s, &ray([5.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 100.0).is_none());
    assert!(intersect_shape(&s, &ray([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 4.0).is_none());
    // Rotated by 90°: the long side now faces x.
    let r = Shape::Box {
        center: Point3::new(5.0, 0.0, 1.0),
        half_extents: Vector3::new(0.5, 2.0, 1.0),
        yaw_rad: 0.5 * std::f64::consts::PI,
    };
    let h = intersect_shape(&r, &ray([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 100.0).unwrap();
    assert!((h.distance_m - 3.0).abs() < 1e-12);
    assert!((h.normal - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
    // From above onto the top face.
    let h = intersect_shape(&s, &ray([5.0, 0.0, 3.0], [0.0, 0.0, -1.0]), 100.0).unwrap();
    assert!(close(h.distance_m, 1.0));
    assert_eq!(h.normal, Vector3::z());
}

#[test]
fn cylinder_side_and_caps() {
    let s = Shape::Cylinder { center_xy: [3.0, 0.0], radius: 0.5, z_min: 0.0, z_max: 0.7 };
    let h = intersect_shape(&s, &ray([0.0, 0.0, 0.5], [1.0, 0.0, 0.0]), 100.0).unwrap();
    assert!(close(h.distance_m, 2.5));
    assert!((h.normal - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
    // Above the top: miss sideways, hit the cap from above.
    assert!(intersect_shape(&s, &ray([0.0, 0.0, 0.8], [1.0, 0.0, 0.0]), 100.0).is_none());
    let h = intersect_shape(&s, &ray([3.2, 0.0, 2.0], [0.0, 0.0, -1.0]), 100.0).unwrap();
    assert!(close(h.distance_m, 1.3));
    assert_eq!(h.normal, Vector3::z());
    // Slanted onto the cap.
    let h = intersect_shape(&s, &ray([2.0, 0.0, 1.7], [1.0, 0.0, -1.0]), 100.0).unwrap();
    assert!((h.distance_m - 2.0_f64.sqrt()).abs() < 1e-12);
    assert_eq!(h.normal, Vector3::z());
}

#[test]
fn sphere_and_capsule() {
    let s = Shape::Sphere { center: Point3::new(0.0, 4.0, 1.0), radius: 1.0 };
    let h = intersect_shape(&s, &ray([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]), 100.0).unwrap();
    assert!(close(h.distance_m, 3.0));
    assert!((h.normal - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
    let c = Shape::Capsule { a: Point3::new(2.0, -1.0, 1.0), b: Point3::new(2.0, 1.0, 1.0), radius: 0.25 };
    // Across the body.
    let h = intersect_shape(&c, &ray([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 100.0).unwrap();
    assert!(close(h.distance_m, 1.75));
    // Along the axis: enters through the cap at a.
    let h = intersect_shape(&c, &ray([2.0, -3.0, 1.0], [0.0, 1.0, 0.0]), 100.0).unwrap();
    assert!(close(h.distance_m, 1.75));
    assert!((h.normal - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
    // Past the end, onto the cap sphere at b.
    let h = intersect_shape(&c, &ray([0.0, 1.1, 1.0], [1.0, 0.0, 0.0]), 100.0).unwrap();
    let expect = 2.0 - (0.25_f64 * 0.25 - 0.01).sqrt();
    assert!((h.distance_m - expect).abs() < 1e-12);
    assert!(intersect_shape(&c, &ray([0.0, 1.3, 1.0], [1.0, 0.0, 0.0]), 100.0).is_none());
    // From inside: nothing.
    assert!(intersect_shape(&c, &ray([2.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 100.0).is_none());
}

#[test]
fn floor_only_from_above() {
    let h = intersect_floor(&ray([0.0, 0.0, 1.0], [1.0, 0.0, -1.0]), 100.0).unwrap();
    assert!((h.distance_m - 2.0_f64.sqrt()).abs() < 1e-12);
    assert!(intersect_floor(&ray([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 100.0).is_none());
    assert!(intersect_floor(&ray([0.0, 0.0, 1.0], [0.0, 0.0, -1.0]), 0.5).is_none());
}

/// Distance from `p` to the surface of `shape` (signed: < 0 inside).
fn signed_distance(shape: &Shape, p: Point3<f64>) -> f64 {
    shape.signed_distance(p)
}

/// Hits lie on the surface, points before them are outside, the normal points back.
#[test]
fn hits_are_on_surfaces_and_first() {
    let mut state = 0x1234_5678_u64;
    let mut uni = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut hits = 0;
    for i in 0..4000 {
        let c = Point3::new(uni() * 2.0 - 1.0, uni() * 2.0 - 1.0, uni() * 2.0);
        let shape = match i % 4 {
            0 => Shape::Box {
                center: c,
                half_extents: Vector3::new(0.1 + uni(), 0.1 + uni(), 0.1 + uni()),
                yaw_rad: uni() * 7.0,
            },
            1 => Shape::Cylinder { center_xy: [c.x, c.y], radius: 0.1 + uni(), z_min: c.z - uni(), z_max: c.z + uni() },
            2 => Shape::Capsule {
                a: c,
                b: c + Vector3::new(uni() - 0.5, uni() - 0.5, uni() - 0.5) * 2.0,
                radius: 0.05 + 0.5 * uni(),
            },
            _ => Shape::Sphere { center: c, radius: 0.1 + uni() },
        };
        let o = [uni() * 10.0 - 5.0, uni() * 10.0 - 5.0, uni() * 6.0 - 2.0];
        let target = c + Vector3::new(uni() - 0.5, uni() - 0.5, uni() - 0.5);
        let r = Ray { origin: Point3::from(o), dir: (target - Point3::from(o)).normalize() };
        if signed_distance(&shape, r.origin) <= 1e-9 {
            continue;
        }
        if let Some(h) = intersect_shape(&shape, &r, 100.0) {
            hits += 1;
            let p = r.origin + h.distance_m * r.dir;
            assert!(signed_distance(&shape, p).abs() < 1e-9, "{shape:?} {r:?} {h:?}");
            assert!((h.normal.norm() - 1.0).abs() < 1e-9);
            assert!(h.normal.dot(&r.dir) <= 1e-9);
            for k in 1..20 {
                let q = r.origin + (h.distance_m * k as f64 / 20.0) * r.dir;
                assert!(signed_distance(&shape, q) > -1e-9);
            }
        } else {
            for k in 0..200 {
                let q = r.origin + (k as f64 * 0.05) * r.dir;
                assert!(signed_distance(&shape, q) > -1e-6, "missed {shape:?} {r:?}");
            }
        }
    }
    assert!(hits > 2000, "{hits}");
}

#[test]
fn brute_force_ties_and_floor() {
    let wall = |y: f64| Solid {
        shape: Shape::Box { center: Point3::new(5.0, y, 1.0), half_extents: Vector3::new(0.5, 1.0, 1.0), yaw_rad: 0.0 },
        category: SimCategory::Wall,
        owner: 0,
    };
    let caster = BruteForce::new(vec![wall(0.5), wall(-0.5)]);
    let h = caster.cast(&ray([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 30.0).unwrap();
    assert_eq!(h.target, HitTarget::Solid(0));
    let h = caster.cast(&ray([0.0, 0.0, 1.0], [0.0, 1.0, -1.0]), 30.0).unwrap();
    assert_eq!(h.target, HitTarget::Floor);
    assert!(caster.cast(&ray([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]), 30.0).is_none());
}
