//! Planar poses and velocity commands.

/// A planar pose in the world (map) frame: position in metres, heading in radians.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Pose2 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading, radians in (-π, π].
    pub theta: f64,
}

impl Pose2 {
    /// A pose from its components.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose2 { x, y, theta }
    }

    /// Position as an array.
    pub fn xy(&self) -> [f64; 2] {
        [self.x, self.y]
    }

    /// All components finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }

    /// Distance between the positions.
    pub fn distance(&self, other: &Pose2) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
}

/// A differential-drive velocity command (or measured velocity), body frame.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct VelocityCommand {
    /// Forward speed, m/s (negative = backwards).
    pub v_mps: f64,
    /// Yaw rate, rad/s (positive = counter-clockwise).
    pub omega_radps: f64,
}

impl VelocityCommand {
    /// Zero velocity.
    pub const STOP: VelocityCommand = VelocityCommand { v_mps: 0.0, omega_radps: 0.0 };
}

/// Angle wrapped into (-π, π].
pub fn normalize_angle(a: f64) -> f64 {
    if (-std::f64::consts::PI..=std::f64::consts::PI).contains(&a) && a != -std::f64::consts::PI {
        return a;
    }
    let two_pi = std::f64::consts::TAU;
    let r = (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
    if r <= -std::f64::consts::PI { r + two_pi } else { r }
}
