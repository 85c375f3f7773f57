//! The world as the lidar sees it during one turn: simulator snapshots at 60 Hz,
//! interpolated at each column's firing time.

use foresee_core::{Iso3, interpolate_pose};
use foresee_lidar::{BodyState, SceneAtTime, Solid, body_solids};
use foresee_sim::ActorState;

/// The simulator state at one step.
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    /// Simulated time, s.
    pub t_s: f64,
    /// True pose of the robot base.
    pub world_from_base: Iso3,
    /// Every actor.
    pub actors: Vec<ActorState>,
}

/// Snapshots covering a lidar turn, with the sensor mount.
#[derive(Debug)]
pub struct HistoryScene<'a> {
    /// Time-ordered snapshots; the turn must lie within their span.
    pub snapshots: &'a [Snapshot],
    /// The lidar mount on the base.
    pub base_from_sensor: Iso3,
}

impl HistoryScene<'_> {
    /// Index `i` and weight `alpha` such that `t` lies between snapshots `i` and `i + 1`
    /// (clamped at the ends).
    fn bracket(&self, t_s: f64) -> (usize, f64) {
        let s = self.snapshots;
        if s.len() < 2 {
            return (0, 0.0);
        }
        let j = s.partition_point(|x| x.t_s <= t_s).clamp(1, s.len() - 1);
        let (a, b) = (&s[j - 1], &s[j]);
        let alpha = ((t_s - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0);
        (j - 1, alpha)
    }
}

impl SceneAtTime for HistoryScene<'_> {
    fn world_from_sensor(&self, t_s: f64) -> Iso3 {
        let Some(first) = self.snapshots.first() else { return self.base_from_sensor };
        let (i, alpha) = self.bracket(t_s);
        let base = match self.snapshots.get(i + 1) {
            Some(next) => interpolate_pose(&self.snapshots[i].world_from_base, &next.world_from_base, alpha),
            None => first.world_from_base,
        };
        base * self.base_from_sensor
    }

    fn dynamic_solids(&self, t_s: f64, out: &mut Vec<Solid>) {
        if self.snapshots.is_empty() {
            return;
        }
        let (i, alpha) = self.bracket(t_s);
        let a = &self.snapshots[i].actors;
        let b = self.snapshots.get(i + 1).map_or(a, |s| &s.actors);
        for (x, y) in a.iter().zip(b) {
            let s = ActorState::lerp(x, y, alpha);
            let body = BodyState {
                position_xy: [s.position.x, s.position.y],
                heading_rad: s.heading_rad,
                height_m: s.height_m,
                gait_phase_rad: s.gait_phase_rad,
                speed_mps: s.speed_mps,
            };
            body_solids(&body, s.category(), s.id, out);
        }
    }
}
