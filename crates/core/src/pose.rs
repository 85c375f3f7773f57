//! Pose interpolation (paper eq. 1) and time-indexed trajectories.

use crate::{Iso3, Stamp};
use nalgebra::{Translation3, UnitQuaternion};

/// Interpolates between two poses: linear in translation, slerp in rotation (paper eq. 1).
///
/// `alpha = 0` gives `a`, `alpha = 1` gives `b`; values outside `[0, 1]` extrapolate the
/// translation linearly and the rotation along the same geodesic.
pub fn interpolate_pose(a: &Iso3, b: &Iso3, alpha: f64) -> Iso3 {
    let t = a.translation.vector.lerp(&b.translation.vector, alpha);
    // Geodesic interpolation through the relative rotation b·a⁻¹ (the short way round);
    // identical to slerp on [0, 1] and well defined for extrapolation.
    let rel = a.rotation.rotation_to(&b.rotation);
    let q_final = UnitQuaternion::from_scaled_axis(rel.scaled_axis() * alpha) * a.rotation;
    Iso3::from_parts(Translation3::from(t), q_final)
}

/// Why a trajectory cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// Stamps and poses have different lengths.
    #[error("trajectory has {stamps} stamps but {poses} poses")]
    Length {
        /// Number of stamps.
        stamps: usize,
        /// Number of poses.
        poses: usize,
    },
    /// Stamps must increase strictly.
    #[error("trajectory stamps are not strictly increasing at index {index}")]
    NotIncreasing {
        /// First offending index.
        index: usize,
    },
    /// A pose has a NaN or infinite component.
    #[error("trajectory pose {index} is not finite")]
    NonFinite {
        /// Offending index.
        index: usize,
    },
}

/// A time-ordered sequence of poses `world_from_body` with interpolation between samples.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    stamps: Vec<Stamp>,
    world_from_body: Vec<Iso3>,
}

/// `pose` with its rotation renormalized to a unit quaternion. Products of unit quaternions
/// drift off the unit norm in floating point; a drifted one no longer inverts by its
/// conjugate, which the pose algebra assumes.
pub fn renormalized(pose: &Iso3) -> Iso3 {
    Iso3::from_parts(pose.translation, UnitQuaternion::new_normalize(pose.rotation.into_inner()))
}

/// The rigid transform in the plane (x, y and yaw; no z, roll or pitch) that best maps the
/// first pose of each pair onto the second: the mean yaw difference (on the circle), then the
/// mean translation. Identity for no pair. Two frames of one floor (a SLAM map's and the
/// simulator's) differ by such a transform.
pub fn align_2d(pairs: &[(Iso3, Iso3)]) -> Iso3 {
    if pairs.is_empty() {
        return Iso3::identity();
    }
    let yaw = |p: &Iso3| p.rotation.euler_angles().2;
    let (s, c) = pairs.iter().fold((0.0, 0.0), |(s, c), (from, to)| {
        let d = yaw(to) - yaw(from);
        (s + d.sin(), c + d.cos())
    });
    let r = UnitQuaternion::from_euler_angles(0.0, 0.0, f64::atan2(s, c));
    let mut t = nalgebra::Vector3::zeros();
    for (from, to) in pairs {
        t += to.translation.vector - r * from.translation.vector;
    }
    t /= pairs.len() as f64;
    Iso3::from_parts(Translation3::new(t.x, t.y, 0.0), r)
}

/// True when every component of the pose is finite.
pub fn pose_is_finite(pose: &Iso3) -> bool {
    pose.translation.vector.iter().all(|v| v.is_finite()) && pose.rotation.coords.iter().all(|v| v.is_finite())
}

impl Trajectory {
    /// Builds a trajectory, checking lengths, order and finiteness.
    pub fn new(stamps: Vec<Stamp>, world_from_body: Vec<Iso3>) -> Result<Self, TrajectoryError> {
        if stamps.len() != world_from_body.len() {
            return Err(TrajectoryError::Length { stamps: stamps.len(), poses: world_from_body.len() });
        }
        if let Some(index) = stamps.windows(2).position(|w| w[1] <= w[0]) {
            return Err(TrajectoryError::NotIncreasing { index: index + 1 });
        }
        if let Some(index) = world_from_body.iter().position(|p| !pose_is_finite(p)) {
            return Err(TrajectoryError::NonFinite { index });
        }
        Ok(Trajectory { stamps, world_from_body })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.stamps.len()
    }

    /// True when there is no sample.
    pub fn is_empty(&self) -> bool {
        self.stamps.is_empty()
    }

    /// The sample stamps.
    pub fn stamps(&self) -> &[Stamp] {
        &self.stamps
    }

    /// The sample poses.
    pub fn poses(&self) -> &[Iso3] {
        &self.world_from_body
    }

    /// Iterates over `(stamp, world_from_body)`.
    pub fn iter(&self) -> impl Iterator<Item = (Stamp, &Iso3)> {
        self.stamps.iter().copied().zip(self.world_from_body.iter())
    }

    /// Appends a sample; its stamp must be later than the last one.
    pub fn push(&mut self, stamp: Stamp, world_from_body: Iso3) -> Result<(), TrajectoryError> {
        if self.stamps.last().is_some_and(|last| stamp <= *last) {
            return Err(TrajectoryError::NotIncreasing { index: self.stamps.len() });
        }
        if !pose_is_finite(&world_from_body) {
            return Err(TrajectoryError::NonFinite { index: self.stamps.len() });
        }
        self.stamps.push(stamp);
        self.world_from_body.push(world_from_body);
        Ok(())
    }

    /// The first and last stamps.
    pub fn span(&self) -> Option<(Stamp, Stamp)> {
        Some((*self.stamps.first()?, *self.stamps.last()?))
    }

    /// The pose at `stamp`, interpolated by eq. 1 between the two surrounding samples.
    /// Returns `None` outside the covered span (no extrapolation) or when empty.
    pub fn at(&self, stamp: Stamp) -> Option<Iso3> {
        let (first, last) = self.span()?;
        if stamp < first || stamp > last {
            return None;
        }
        let i = self.stamps.partition_point(|s| *s <= stamp);
        if i == self.stamps.len() {
            return self.world_from_body.last().copied();
        }
        let (s0, s1) = (self.stamps[i - 1], self.stamps[i]);
        let alpha = stamp.seconds_since(s0) / s1.seconds_since(s0);
        Some(interpolate_pose(&self.world_from_body[i - 1], &self.world_from_body[i], alpha))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Vector3};
    use std::f64::consts::PI;

    #[test]
    fn alignment_2d_recovers_a_shift_and_a_turn() {
        let to = Iso3::new(Vector3::new(1.0, -2.0, 0.0), Vector3::new(0.0, 0.0, 0.3));
        let pairs: Vec<(Iso3, Iso3)> = (0..10)
            .map(|k| {
                let e = Iso3::new(Vector3::new(k as f64, 0.5 * k as f64, 0.0), Vector3::new(0.0, 0.0, 0.1 * k as f64));
                (e, to * e)
            })
            .collect();
        let got = align_2d(&pairs);
        assert!((got.translation.vector - to.translation.vector).norm() < 1e-9);
        assert!(got.rotation.angle_to(&to.rotation) < 1e-9);
        assert_eq!(align_2d(&[]), Iso3::identity());
    }

    fn pose(x: f64, y: f64, yaw: f64) -> Iso3 {
        Iso3::new(Vector3::new(x, y, 0.0), Vector3::new(0.0, 0.0, yaw))
    }

    #[test]
    fn interpolation_known_values() {
        let a = pose(0.0, 0.0, 0.0);
        let b = pose(2.0, 4.0, PI / 2.0);
        let m = interpolate_pose(&a, &b, 0.5);
        assert!((m.translation.vector - Vector3::new(1.0, 2.0, 0.0)).norm() < 1e-12);
        assert!((m.rotation.euler_angles().2 - PI / 4.0).abs() < 1e-12);
        let q = interpolate_pose(&a, &b, 0.25);
        assert!((q.rotation.euler_angles().2 - PI / 8.0).abs() < 1e-12);
        // Endpoints are exact.
        assert!((interpolate_pose(&a, &b, 0.0).to_homogeneous() - a.to_homogeneous()).norm() < 1e-12);
        assert!((interpolate_pose(&a, &b, 1.0).to_homogeneous() - b.to_homogeneous()).norm() < 1e-12);
    }

    #[test]
    fn interpolation_takes_the_short_way() {
        let a = pose(0.0, 0.0, 170f64.to_radians());
        let b = pose(0.0, 0.0, -170f64.to_radians());
        let m = interpolate_pose(&a, &b, 0.5);
        assert!((m.rotation.angle() - PI).abs() < 1e-9, "midpoint should be yaw 180°");
    }

    #[test]
    fn interpolation_matches_nalgebra_slerp() {
        let a = Iso3::new(Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.3, -0.2, 1.0));
        let b = Iso3::new(Vector3::new(-1.0, 0.0, 0.2), Vector3::new(-0.1, 0.4, 2.0));
        for alpha in [0.1, 0.37, 0.5, 0.9] {
            let ours = interpolate_pose(&a, &b, alpha);
            let theirs = a.rotation.slerp(&b.rotation, alpha);
            assert!(ours.rotation.angle_to(&theirs) < 1e-9);
        }
    }

    #[test]
    fn trajectory_lookup() {
        let stamps = vec![Stamp(0), Stamp(1_000_000_000), Stamp(2_000_000_000)];
        let poses = vec![pose(0.0, 0.0, 0.0), pose(1.0, 0.0, 0.0), pose(1.0, 1.0, PI / 2.0)];
        let traj = Trajectory::new(stamps, poses).unwrap();
        let p = traj.at(Stamp(1_500_000_000)).unwrap();
        assert!((p * Point3::origin() - Point3::new(1.0, 0.5, 0.0)).norm() < 1e-12);
        assert!(traj.at(Stamp(-1)).is_none());
        assert!(traj.at(Stamp(2_000_000_001)).is_none());
        assert!(traj.at(Stamp(2_000_000_000)).is_some());
    }

    #[test]
    fn trajectory_validation() {
        let p = pose(0.0, 0.0, 0.0);
        assert!(matches!(Trajectory::new(vec![Stamp(0)], vec![]), Err(TrajectoryError::Length { .. })));
        assert!(matches!(
            Trajectory::new(vec![Stamp(1), Stamp(1)], vec![p, p]),
            Err(TrajectoryError::NotIncreasing { index: 1 })
        ));
        let nan = pose(f64::NAN, 0.0, 0.0);
        assert!(matches!(Trajectory::new(vec![Stamp(1)], vec![nan]), Err(TrajectoryError::NonFinite { index: 0 })));
    }
}
