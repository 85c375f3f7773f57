use super::*;

fn body(phase: f64, speed: f64, height: f64) -> (Vec<Solid>, BoundingCylinder) {
    let b = BodyState {
        position_xy: [2.0, -1.0],
        heading_rad: 0.3,
        height_m: height,
        gait_phase_rad: phase,
        speed_mps: speed,
    };
    let mut out = vec![];
    let cyl = body_solids(&b, SimCategory::MovingPerson, 7, &mut out);
    (out, cyl)
}

fn z_range(solids: &[Solid]) -> (f64, f64) {
    solids.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
        let b = s.shape.aabb();
        (lo.min(b.min[2]), hi.max(b.max[2]))
    })
}

/// Forward coordinate (along the heading) of a shin's lower end.
fn foot_forward(solids: &[Solid], shin: usize, heading: f64) -> f64 {
    match solids[shin].shape {
        Shape::Capsule { b, .. } => (b.x - 2.0) * heading.cos() + (b.y + 1.0) * heading.sin(),
        _ => panic!("shin is a capsule"),
    }
}

#[test]
fn height_within_bounds_and_feet_on_floor() {
    for height in [1.6, 1.75, 1.9] {
        for speed in [0.0, 0.5, 0.9, 1.3, 2.0] {
            for k in 0..16 {
                let (solids, cyl) = body(k as f64 * TAU / 16.0, speed, height);
                assert_eq!(solids.len(), BODY_SOLIDS);
                assert!(
                    solids
                        .iter()
                        .all(|s| s.owner == 7 && s.category == SimCategory::MovingPerson && s.shape.is_valid())
                );
                let (lo, hi) = z_range(&solids);
                assert!(lo.abs() < 0.02, "feet at {lo} (h {height}, v {speed})");
                assert!(hi <= height + 0.01 && hi >= 0.95 * height, "top at {hi} (h {height}, v {speed})");
                assert!(cyl.radius_m > 0.2 && cyl.radius_m < 0.8 && (cyl.z_max_m - hi).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn standing_is_straight_and_full_height() {
    let (solids, _) = body(1.0, 0.0, 1.8);
    let (lo, hi) = z_range(&solids);
    assert!(lo.abs() < 1e-6 && (hi - 1.8).abs() < 1e-6);
    for shin in [1, 3] {
        assert!(foot_forward(&solids, shin, 0.3).abs() < 1e-9);
    }
}

#[test]
fn legs_alternate_and_move_between_frames() {
    let h = 1.75;
    let a = body(0.5 * std::f64::consts::PI, 1.2, h).0;
    let b = body(1.5 * std::f64::consts::PI, 1.2, h).0;
    let (la, ra) = (foot_forward(&a, 1, 0.3), foot_forward(&a, 3, 0.3));
    let (lb, rb) = (foot_forward(&b, 1, 0.3), foot_forward(&b, 3, 0.3));
    assert!(la > 0.1 && ra < -0.1, "{la} {ra}");
    assert!(lb < -0.1 && rb > 0.1, "{lb} {rb}");
    // Three lidar frames 0.1 s apart: the feet move by centimetres between frames.
    let mut phase = 0.0;
    let mut feet = vec![];
    for _ in 0..3 {
        feet.push(foot_forward(&body(phase, 1.2, h).0, 1, 0.3));
        phase = advance_gait_phase(phase, h, 1.2, 0.1);
    }
    assert!((feet[1] - feet[0]).abs() > 0.03 && (feet[2] - feet[1]).abs() > 0.03, "{feet:?}");
}

#[test]
fn phase_rate_matches_stride() {
    let (h, v) = (1.75, 1.3);
    let stride = stride_length_m(h, v);
    assert!((stride - 1.75 * (0.25 + 0.42 * 1.3)).abs() < 1e-12);
    assert!(stride > 1.2 && stride < 1.6);
    // One cycle per stride length travelled.
    assert!((gait_phase_rate(h, v) * stride / v - TAU).abs() < 1e-12);
    assert!((gait_phase_rate(h, 0.0) - TAU * 0.2).abs() < 1e-12);
    let p = advance_gait_phase(6.0, h, v, 1.0);
    assert!((0.0..TAU).contains(&p));
}
