//! Recorded crowds for the replayed worlds of LinSOGM and GtSOGM (reference §9.3: those
//! methods are "re-run on saved worlds, whose actors are replayed from `vehicles.txt` and
//! do not react").
//!
//! The record of a seed is made by simulating the same world instance and crowd seed
//! with the robot driven along the same tour by the simulator's scripted tour controller
//! (so the actors have met a robot on that path, as in the original's saved worlds), and
//! sampling every actor at a fixed period. It is deterministic, so it is recomputed where
//! needed rather than stored.

use foresee_sim::{ActorState, SimConfig, SimError, Simulation, WorldInstance};
use std::sync::Arc;

/// Every actor sampled every `dt_s` from t = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct CrowdRecord {
    /// Sampling period, s.
    pub dt_s: f64,
    /// `frames[k]` = the actors at `k·dt_s`, in crowd order.
    pub frames: Vec<Vec<ActorState>>,
}

impl CrowdRecord {
    /// Simulates `duration_s` of the crowd of `seed` in `world` (robot on the scripted
    /// tour), sampled every `sample_steps` simulator steps.
    pub fn simulate(
        world: Arc<WorldInstance>,
        sim: SimConfig,
        seed: u64,
        duration_s: f64,
        sample_steps: usize,
    ) -> Result<CrowdRecord, SimError> {
        let cfg = SimConfig { drive_tour: true, ..sim };
        let mut sim = Simulation::from_instance(world, cfg, seed)?;
        let sample_steps = sample_steps.max(1);
        let dt_s = sim.dt_s() * sample_steps as f64;
        let n = (duration_s / dt_s).ceil() as usize + 1;
        let mut frames = Vec::with_capacity(n);
        frames.push(sim.actor_states().to_vec());
        for _ in 1..n {
            for _ in 0..sample_steps {
                sim.step();
            }
            frames.push(sim.actor_states().to_vec());
        }
        Ok(CrowdRecord { dt_s, frames })
    }

    /// The recorded span, s.
    pub fn duration_s(&self) -> f64 {
        self.frames.len().saturating_sub(1) as f64 * self.dt_s
    }

    /// Number of actors.
    pub fn actors(&self) -> usize {
        self.frames.first().map_or(0, Vec::len)
    }

    /// The actors at `t_s`, interpolated between samples (clamped to the recorded span).
    pub fn states_at(&self, t_s: f64, out: &mut Vec<ActorState>) {
        out.clear();
        let Some(last) = self.frames.len().checked_sub(1) else { return };
        let u = (t_s / self.dt_s).clamp(0.0, last as f64);
        let i = (u.floor() as usize).min(last);
        let alpha = u - i as f64;
        if i == last || alpha <= 0.0 {
            out.extend_from_slice(&self.frames[i]);
            return;
        }
        let (a, b) = (&self.frames[i], &self.frames[i + 1]);
        out.extend(a.iter().zip(b).map(|(x, y)| ActorState::lerp(x, y, alpha)));
    }

    /// The position of actor `index` at `t_s` (interpolated, clamped), if it exists.
    pub fn position_at(&self, index: usize, t_s: f64) -> Option<[f64; 2]> {
        let last = self.frames.len().checked_sub(1)?;
        let u = (t_s / self.dt_s).clamp(0.0, last as f64);
        let i = (u.floor() as usize).min(last);
        let a = self.frames[i].get(index)?.position;
        let b = self.frames.get(i + 1).and_then(|f| f.get(index)).map_or(a, |s| s.position);
        let alpha = u - i as f64;
        Some([a.x + (b.x - a.x) * alpha, a.y + (b.y - a.y) * alpha])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foresee_sim::Behaviour;
    use nalgebra::{Point2, Vector2};

    fn actor(x: f64) -> ActorState {
        ActorState {
            id: 0,
            position: Point2::new(x, 0.0),
            velocity: Vector2::new(1.0, 0.0),
            heading_rad: 0.0,
            speed_mps: 1.0,
            height_m: 1.7,
            gait_phase_rad: 0.0,
            behaviour: Behaviour::FlowFollower,
            goal: 0,
            still: false,
        }
    }

    #[test]
    fn interpolates_and_clamps() {
        let rec = CrowdRecord { dt_s: 0.1, frames: (0..11).map(|k| vec![actor(k as f64 * 0.1)]).collect() };
        let mut out = Vec::new();
        rec.states_at(0.55, &mut out);
        assert!((out[0].position.x - 0.55).abs() < 1e-12);
        rec.states_at(7.0, &mut out);
        assert!((out[0].position.x - 1.0).abs() < 1e-12);
        assert!((rec.position_at(0, 0.25).unwrap()[0] - 0.25).abs() < 1e-12);
        assert_eq!(rec.position_at(3, 0.25), None);
        assert!((rec.duration_s() - 1.0).abs() < 1e-12);
    }
}
