//! Articulated pedestrian bodies: a person in a gait pose, as a handful of solids.
//!
//! The body has 10 solids, in this order: left thigh, left shin, right thigh, right shin
//! (capsules), torso (upright yawed box, pelvis to neck), left upper arm, left forearm,
//! right upper arm, right forearm (capsules), head (sphere). Segment lengths are fixed
//! fractions of the height `H`, rounded from Winter's anthropometric table (Winter,
//! *Biomechanics and Motor Control of Human Movement*, 4th ed., Fig. 4.1): hip 0.53 H,
//! thigh 0.245 H, shoulder 0.818 H, upper arm 0.186 H, head centre 0.935 H.
//!
//! Gait (one cycle = one stride = two steps, phase φ in radians): the left hip flexes by
//! `A_hip · sin φ` and the right one by `−A_hip · sin φ`; each knee flexes during its
//! leg's swing (peak early swing, `A_knee · max(0, cos(φ + π/4))²`); each arm swings
//! against its own-side leg. Amplitudes grow linearly with speed up to 1.3 m/s (20° hip,
//! 60° knee, 18° arm at 1.3 m/s) and saturate at 1.2× that. The pelvis height is set so
//! that the lowest foot touches the floor, which gives the vertical bob of walking for
//! free (the top of the head dips by at most 5 % of H at full stride). The upper body sways sideways by `0.008 H · sin φ` (also when standing).

use crate::geom::{Shape, Solid};
use foresee_core::SimCategory;
use nalgebra::{Point3, Vector3};
use std::f64::consts::{FRAC_PI_4, TAU};

/// Number of solids [`body_solids`] appends.
pub const BODY_SOLIDS: usize = 10;

/// Speed at which the gait amplitudes reach their reference values, m/s.
const REFERENCE_SPEED_MPS: f64 = 1.3;
/// Sway frequency when standing (the phase keeps turning this fast), Hz.
const SWAY_HZ: f64 = 0.2;

/// The state of one pedestrian.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Position of the body's vertical axis on the floor (world frame), metres.
    pub position_xy: [f64; 2],
    /// Facing direction, radians from world +x towards +y.
    pub heading_rad: f64,
    /// Standing height, metres (1.6–1.9 for adults).
    pub height_m: f64,
    /// Gait phase, radians (see [`advance_gait_phase`]).
    pub gait_phase_rad: f64,
    /// Walking speed, m/s (0 for a standing person: straight legs, slight sway).
    pub speed_mps: f64,
}

/// A vertical cylinder from the floor that holds the whole body (for culling).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundingCylinder {
    /// Axis position, world frame, metres.
    pub center_xy: [f64; 2],
    /// Radius, metres.
    pub radius_m: f64,
    /// Top height, metres (the bottom is the floor).
    pub z_max_m: f64,
}

/// Stride length (one full gait cycle, two steps), metres:
/// `H · (0.25 + 0.42 · v)` with `v` clamped to [0, 2.5] m/s.
///
/// A linear fit to typical adult walking (stride ≈ 0.63 H at 0.9 m/s and ≈ 0.80 H at
/// 1.3 m/s, i.e. ≈ 1.1 m and 1.4 m for a 1.75 m adult, cadence ≈ 1.6–1.9 steps/s); the
/// constant term keeps the step rate finite as the speed goes to zero.
pub fn stride_length_m(height_m: f64, speed_mps: f64) -> f64 {
    height_m * (0.25 + 0.42 * speed_mps.clamp(0.0, 2.5))
}

/// Gait phase rate, rad/s: `2π · v / stride_length`, but at least `2π · 0.2 Hz` so that a
/// standing person keeps swaying slowly.
pub fn gait_phase_rate(height_m: f64, speed_mps: f64) -> f64 {
    let walking = TAU * speed_mps.max(0.0) / stride_length_m(height_m, speed_mps);
    walking.max(TAU * SWAY_HZ)
}

/// The phase after `dt_s` seconds at `speed_mps`, wrapped to [0, 2π).
pub fn advance_gait_phase(phase_rad: f64, height_m: f64, speed_mps: f64, dt_s: f64) -> f64 {
    (phase_rad + gait_phase_rate(height_m, speed_mps) * dt_s).rem_euclid(TAU)
}

/// Joint angles of one leg and arm in the sagittal plane, radians (forward positive).
struct Limb {
    hip: f64,
    knee: f64,
    shoulder: f64,
    elbow: f64,
}

fn limb(phase: f64, g: f64) -> Limb {
    let hip = 20f64.to_radians() * g * phase.sin();
    let knee = 60f64.to_radians() * g * (phase + FRAC_PI_4).cos().max(0.0).powi(2);
    Limb { hip, knee, shoulder: -18f64.to_radians() * g * phase.sin(), elbow: (12.0 + 10.0 * g).to_radians() }
}

/// Offset of a segment hanging at `angle` from the downward vertical, forward positive.
fn hang(len: f64, angle: f64) -> Vector3<f64> {
    Vector3::new(len * angle.sin(), 0.0, -len * angle.cos())
}

/// Appends the body's [`BODY_SOLIDS`] solids (all with `category` and `owner`) to `out`
/// and returns its bounding cylinder.
pub fn body_solids(body: &BodyState, category: SimCategory, owner: u32, out: &mut Vec<Solid>) -> BoundingCylinder {
    let h = body.height_m;
    let g = (body.speed_mps.max(0.0) / REFERENCE_SPEED_MPS).min(1.2);
    let (thigh, shin, r_thigh, r_shin) = (0.245 * h, 0.257 * h, 0.040 * h, 0.028 * h);
    let (upper, fore, r_upper, r_fore) = (0.186 * h, 0.20 * h, 0.024 * h, 0.020 * h);
    let legs = [limb(body.gait_phase_rad, g), limb(body.gait_phase_rad + std::f64::consts::PI, g)];
    // Knee and ankle relative to the hip joint, then the pelvis height that puts the
    // lowest foot (shin capsule bottom) on the floor.
    let knees = legs.each_ref().map(|l| hang(thigh, l.hip));
    let ankles = [0, 1].map(|i| knees[i] + hang(shin, legs[i].hip - legs[i].knee));
    let lowest = (0..2).map(|i| knees[i].z.min(ankles[i].z)).fold(f64::INFINITY, f64::min);
    let z_hip = r_shin - lowest;
    let sway = 0.008 * h * body.gait_phase_rad.sin();
    let (s, c) = body.heading_rad.sin_cos();
    let [px, py] = body.position_xy;
    let to_world = |v: Vector3<f64>| Point3::new(px + c * v.x - s * v.y, py + s * v.x + c * v.y, v.z);
    let start = out.len();
    let mut push = |shape: Shape| out.push(Solid { shape, category, owner });
    for (i, side) in [1.0, -1.0].into_iter().enumerate() {
        let hip = Vector3::new(0.0, side * 0.055 * h, z_hip);
        let knee = hip + knees[i];
        push(Shape::Capsule { a: to_world(hip), b: to_world(knee), radius: r_thigh });
        push(Shape::Capsule { a: to_world(knee), b: to_world(hip + ankles[i]), radius: r_shin });
    }
    let (torso_lo, torso_hi) = (z_hip - 0.02 * h, z_hip + 0.33 * h);
    push(Shape::Box {
        center: to_world(Vector3::new(0.0, sway, 0.5 * (torso_lo + torso_hi))),
        half_extents: Vector3::new(0.06 * h, 0.10 * h, 0.5 * (torso_hi - torso_lo)),
        yaw_rad: body.heading_rad,
    });
    for (i, side) in [1.0, -1.0].into_iter().enumerate() {
        let shoulder = Vector3::new(0.0, sway + side * 0.127 * h, z_hip + 0.275 * h);
        let elbow = shoulder + hang(upper, legs[i].shoulder);
        let hand = elbow + hang(fore, legs[i].shoulder + legs[i].elbow);
        push(Shape::Capsule { a: to_world(shoulder), b: to_world(elbow), radius: r_upper });
        push(Shape::Capsule { a: to_world(elbow), b: to_world(hand), radius: r_fore });
    }
    push(Shape::Sphere { center: to_world(Vector3::new(0.0, sway, z_hip + 0.405 * h)), radius: 0.065 * h });
    bounding_cylinder(body.position_xy, &out[start..])
}

/// The vertical cylinder around `center_xy` holding every solid's bounding box.
pub fn bounding_cylinder(center_xy: [f64; 2], solids: &[Solid]) -> BoundingCylinder {
    let mut r2 = 0.0_f64;
    let mut z_max = 0.0_f64;
    for s in solids {
        let b = s.shape.aabb();
        for x in [b.min[0], b.max[0]] {
            for y in [b.min[1], b.max[1]] {
                r2 = r2.max((x - center_xy[0]).powi(2) + (y - center_xy[1]).powi(2));
            }
        }
        z_max = z_max.max(b.max[2]);
    }
    BoundingCylinder { center_xy, radius_m: r2.sqrt(), z_max_m: z_max }
}

#[cfg(test)]
mod tests;
