//! One local-planning cycle: local goal and via points from the global path, candidate
//! bands in distinct homotopy classes (warm-started), parallel optimisation, selection with
//! hysteresis, feasibility check and a clamped velocity command.

use foresee_core::Stamp;
use foresee_risk::{RiskMap, risk_peaks};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::homotopy::{candidate_paths, same_class, winding_signature};
use crate::teb::{Band, RiskContext, TebConfig, TebProblem, optimize_band};
use crate::{Costmap, HomotopyConfig, PlanError, Pose2, VelocityCommand, normalize_angle};

/// Parameters of the local planner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Band optimisation.
    pub teb: TebConfig,
    /// Homotopy classes.
    pub homotopy: HomotopyConfig,
    /// Cycle-level parameters.
    pub cycle: CycleConfig,
}

/// Cycle-level parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CycleConfig {
    /// Length of global path followed, m. Default 3.5 (`max_global_plan_lookahead_dist`).
    pub lookahead_m: f64,
    /// Spacing of the via points taken from the global path, m. Default 0.5.
    pub via_point_spacing_m: f64,
    /// Risk maps older than this trigger a safe stop, s. Default 1.0 (the paper's
    /// prediction delay is 0.23–0.32 s).
    pub max_prediction_age_s: f64,
    /// Pose whose displacement gives the command. Default 2 (`control_look_ahead_poses`).
    pub control_look_ahead_poses: usize,
    /// Poses checked against the costmap. Default 2 (`feasibility_check_no_poses`).
    pub feasibility_check_poses: usize,
    /// Control period used to clamp the command's change to the acceleration limits, s.
    /// Default 0.1.
    pub control_period_s: f64,
    /// A warm-started band is dropped if the local goal moved farther than this, m. Default 1.0.
    pub goal_reinit_m: f64,
    /// A warm-started band is dropped (and the class re-seeded from the global path) if its
    /// length exceeds this factor times the straight start–goal distance plus
    /// `detour_slack_m`. Without it a band that has folded into loops around point
    /// obstacles is warm-started for ever (TEB's `delete_detours_backwards` plays this
    /// role). Default 2.0.
    pub max_detour_factor: f64,
    /// Slack of the detour test, m. Default 1.0.
    pub detour_slack_m: f64,
}

impl Default for CycleConfig {
    fn default() -> Self {
        CycleConfig {
            lookahead_m: 3.5,
            via_point_spacing_m: 0.5,
            max_prediction_age_s: 1.0,
            control_look_ahead_poses: 2,
            feasibility_check_poses: 2,
            control_period_s: 0.1,
            goal_reinit_m: 1.0,
            max_detour_factor: 2.0,
            detour_slack_m: 1.0,
        }
    }
}

/// Inputs of one cycle.
#[derive(Clone, Copy, Debug)]
pub struct PlanInput<'a> {
    /// Current time.
    pub now: Stamp,
    /// Robot pose, world frame.
    pub robot: Pose2,
    /// Measured robot velocity.
    pub velocity: VelocityCommand,
    /// Global path (world waypoints, e.g. from [`crate::astar`]).
    pub global_path: &'a [[f64; 2]],
    /// Spatiotemporal risk map (DeepSOGM navigation), if any.
    pub risk: Option<&'a RiskMap>,
    /// Point obstacles with a distance cost (NoPreds: the current lidar frame).
    pub obstacles: &'a [[f64; 2]],
    /// Costmap for the start and feasibility checks, if any.
    pub costmap: Option<&'a Costmap>,
}

/// A pose of the planned trajectory with its time from now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedPose {
    /// Pose, world frame.
    pub pose: Pose2,
    /// Seconds from now.
    pub t_s: f64,
}

/// One candidate band of the cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CandidateSummary {
    /// Stable id of the band (kept across cycles while warm-started).
    pub id: u64,
    /// Final cost, `None` if its optimisation diverged.
    pub cost: Option<f64>,
    /// Collision-free over the feasibility horizon.
    pub feasible: bool,
}

/// Result of one cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanOutput {
    /// Velocity command for the first segment, within the limits.
    pub command: VelocityCommand,
    /// The selected band.
    pub trajectory: Vec<TimedPose>,
    /// Its cost (Σ χ²).
    pub cost: f64,
    /// Its id.
    pub selected_id: u64,
    /// Every candidate of the cycle.
    pub candidates: Vec<CandidateSummary>,
}

/// The local planner and the state it keeps between cycles (the bands, for warm starts).
#[derive(Clone, Debug)]
pub struct LocalPlanner {
    config: PlannerConfig,
    bands: Vec<(u64, Band)>,
    selected: Option<u64>,
    next_id: u64,
}

impl LocalPlanner {
    /// A planner with `config` (validated).
    pub fn new(config: PlannerConfig) -> Result<Self, PlanError> {
        config.teb.validate().map_err(|what| PlanError::InvalidInput { what })?;
        Ok(LocalPlanner { config, bands: Vec::new(), selected: None, next_id: 0 })
    }

    /// The configuration.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// Forgets the warm-start state.
    pub fn reset(&mut self) {
        self.bands.clear();
        self.selected = None;
    }

    /// A braking command from `velocity`, decelerating at the limits (for any error).
    pub fn safe_stop(&self, velocity: VelocityCommand) -> VelocityCommand {
        let (t, c) = (self.config.cycle.control_period_s, &self.config.teb);
        let toward_zero = |v: f64, a: f64| if v.is_finite() { v - v.signum() * v.abs().min(a * t) } else { 0.0 };
        let stop = VelocityCommand {
            v_mps: toward_zero(velocity.v_mps, c.acc_lim_x),
            omega_radps: toward_zero(velocity.omega_radps, c.acc_lim_theta),
        };
        saturate(stop, c)
    }

    /// One planning cycle.
    pub fn plan(&mut self, input: &PlanInput<'_>) -> Result<PlanOutput, PlanError> {
        let risk = self.check_input(input)?;
        let (goal, via) = local_goal(input.robot, input.global_path, &self.config.cycle);
        let seeds = match risk {
            Some(r) if self.config.teb.weight_dynamic_risk > 0.0 => risk_peaks(r.map, &self.config.homotopy.peaks),
            _ => Vec::new(),
        };
        self.update_candidates(input.robot, goal, &via, &seeds);
        let cfg = &self.config;
        let problem = TebProblem {
            config: &cfg.teb,
            start_velocity: input.velocity,
            via_points: &via,
            obstacles: input.obstacles,
            risk,
        };
        let costs: Vec<Option<f64>> =
            self.bands.par_iter_mut().map(|(_, band)| optimize_band(band, &problem)).collect();
        let summaries: Vec<CandidateSummary> = self
            .bands
            .iter()
            .zip(&costs)
            .map(|((id, band), &cost)| CandidateSummary { id: *id, cost, feasible: self.feasible(band, input.costmap) })
            .collect();
        let chosen = self.select(&summaries)?;
        self.selected = Some(summaries[chosen].id);
        let band = &self.bands[chosen].1;
        let times = band.times();
        let trajectory = band.poses.iter().zip(times).map(|(&pose, t_s)| TimedPose { pose, t_s }).collect();
        let command = self.command(band, input.velocity);
        let cost = costs[chosen].unwrap_or(f64::INFINITY);
        let selected_id = summaries[chosen].id;
        self.drop_diverged(&costs);
        Ok(PlanOutput { command, trajectory, cost, selected_id, candidates: summaries })
    }

    /// Validates the inputs and returns the risk context.
    fn check_input<'a>(&self, input: &PlanInput<'a>) -> Result<Option<RiskContext<'a>>, PlanError> {
        let finite_velocity = input.velocity.v_mps.is_finite() && input.velocity.omega_radps.is_finite();
        if !input.robot.is_finite() || !finite_velocity {
            return Err(PlanError::InvalidInput { what: "robot pose or velocity is not finite".into() });
        }
        if input.global_path.is_empty() {
            return Err(PlanError::NoPath);
        }
        if input.global_path.iter().chain(input.obstacles).any(|p| !(p[0].is_finite() && p[1].is_finite())) {
            return Err(PlanError::InvalidInput { what: "non-finite global path point or obstacle".into() });
        }
        if let Some(map) = input.costmap
            && !map.is_free_at(input.robot.x, input.robot.y)
        {
            return Err(PlanError::StartInCollision { x: input.robot.x, y: input.robot.y });
        }
        let Some(map) = input.risk else { return Ok(None) };
        let age_s = input.now.seconds_since(map.stamp);
        let limit_s = self.config.cycle.max_prediction_age_s;
        if age_s.is_nan() || age_s > limit_s {
            return Err(PlanError::StalePredictions { age_s, limit_s });
        }
        Ok(Some(RiskContext { map, age_s: age_s.max(0.0) }))
    }

    /// Warm-starts the kept bands, adds new candidates of new classes, caps the count.
    fn update_candidates(&mut self, robot: Pose2, goal: Pose2, via: &[[f64; 2]], seeds: &[[f64; 2]]) {
        let cfg = &self.config;
        let mut kept: Vec<(u64, Band)> = Vec::new();
        let mut old = std::mem::take(&mut self.bands);
        // The selected band first, so that it survives deduplication.
        old.sort_by_key(|(id, _)| Some(*id) != self.selected);
        let mut signatures: Vec<Vec<f64>> = Vec::new();
        for (id, mut band) in old {
            let Some(last) = band.poses.last() else { continue };
            if last.distance(&goal) > cfg.cycle.goal_reinit_m {
                continue;
            }
            band.warm_start(robot, goal, &cfg.teb);
            if is_detour(&band, &cfg.cycle) {
                continue;
            }
            let sig = winding_signature(&polyline(&band), seeds);
            if kept.len() < cfg.homotopy.max_classes && !signatures.iter().any(|s| same_class(s, &sig)) {
                signatures.push(sig);
                kept.push((id, band));
            }
        }
        for path in candidate_paths(robot.xy(), goal.xy(), via, seeds, &cfg.homotopy) {
            if kept.len() >= cfg.homotopy.max_classes {
                break;
            }
            let mut band = Band::from_polyline(robot, &path, &cfg.teb);
            if let Some(last) = band.poses.last_mut() {
                *last = goal;
            }
            let sig = winding_signature(&polyline(&band), seeds);
            if !signatures.iter().any(|s| same_class(s, &sig)) {
                signatures.push(sig);
                kept.push((self.next_id, band));
                self.next_id += 1;
            }
        }
        self.bands = kept;
    }

    /// The first poses are free in the costmap (no costmap: always feasible).
    fn feasible(&self, band: &Band, costmap: Option<&Costmap>) -> bool {
        let Some(map) = costmap else { return band.is_finite() };
        let k = self.config.cycle.feasibility_check_poses.min(band.len() - 1);
        band.is_finite() && band.poses[1..=k].iter().all(|p| map.is_free_at(p.x, p.y))
    }

    /// Lowest cost among the feasible, finite candidates, keeping the current one unless the
    /// best is cheaper by the hysteresis factor.
    fn select(&self, summaries: &[CandidateSummary]) -> Result<usize, PlanError> {
        let valid = |s: &CandidateSummary| s.cost.is_some() && s.feasible;
        let best = summaries
            .iter()
            .enumerate()
            .filter(|(_, s)| valid(s))
            .min_by(|a, b| a.1.cost.unwrap_or(f64::INFINITY).total_cmp(&b.1.cost.unwrap_or(f64::INFINITY)))
            .map(|(i, _)| i);
        let Some(best) = best else {
            let candidates = summaries.len();
            return Err(if summaries.iter().all(|s| s.cost.is_none()) {
                PlanError::OptimizerDiverged { candidates }
            } else {
                PlanError::Infeasible { candidates }
            });
        };
        let current = summaries.iter().position(|s| Some(s.id) == self.selected && valid(s));
        if let Some(cur) = current {
            let (cb, cc) = (summaries[best].cost.unwrap_or(0.0), summaries[cur].cost.unwrap_or(0.0));
            if cb >= self.config.homotopy.selection_cost_hysteresis * cc {
                return Ok(cur);
            }
        }
        Ok(best)
    }

    /// Velocity from pose 0 to pose `control_look_ahead_poses`, clamped to the velocity
    /// limits and to the accelerations reachable in one control period.
    fn command(&self, band: &Band, current: VelocityCommand) -> VelocityCommand {
        let c = &self.config.teb;
        let k = self.config.cycle.control_look_ahead_poses.clamp(1, band.len() - 1);
        let dt: f64 = band.dts[..k].iter().sum();
        let (a, b) = (band.poses[0], band.poses[k]);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let forward = dx * a.theta.cos() + dy * a.theta.sin();
        let raw = VelocityCommand {
            v_mps: dx.hypot(dy).copysign(forward) / dt,
            omega_radps: normalize_angle(b.theta - a.theta) / dt,
        };
        let t = self.config.cycle.control_period_s;
        let limit =
            |v: f64, cur: f64, acc: f64| if cur.is_finite() { v.clamp(cur - acc * t, cur + acc * t) } else { v };
        let reachable = VelocityCommand {
            v_mps: limit(raw.v_mps, current.v_mps, c.acc_lim_x),
            omega_radps: limit(raw.omega_radps, current.omega_radps, c.acc_lim_theta),
        };
        saturate(reachable, c)
    }

    /// Diverged bands are not warm-started again.
    fn drop_diverged(&mut self, costs: &[Option<f64>]) {
        let mut i = 0;
        self.bands.retain(|_| {
            let keep = costs[i].is_some();
            i += 1;
            keep
        });
    }
}

/// Clamps to the velocity limits; NaN becomes 0.
fn saturate(cmd: VelocityCommand, c: &TebConfig) -> VelocityCommand {
    let fix = |v: f64, lo: f64, hi: f64| if v.is_finite() { v.clamp(lo, hi) } else { 0.0 };
    VelocityCommand {
        v_mps: fix(cmd.v_mps, -c.max_vel_x_backwards, c.max_vel_x),
        omega_radps: fix(cmd.omega_radps, -c.max_vel_theta, c.max_vel_theta),
    }
}

/// The band is much longer than the straight line from its start to its goal.
fn is_detour(band: &Band, cfg: &CycleConfig) -> bool {
    let (Some(first), Some(last)) = (band.poses.first(), band.poses.last()) else { return false };
    let length: f64 = band.poses.windows(2).map(|w| w[0].distance(&w[1])).sum();
    length > cfg.max_detour_factor * first.distance(last) + cfg.detour_slack_m
}

fn polyline(band: &Band) -> Vec<[f64; 2]> {
    band.poses.iter().map(Pose2::xy).collect()
}

/// The local goal `lookahead_m` along the global path from the waypoint closest to the
/// robot, and the via points every `via_point_spacing_m` up to it (the goal included last).
fn local_goal(robot: Pose2, path: &[[f64; 2]], cfg: &CycleConfig) -> (Pose2, Vec<[f64; 2]>) {
    let d = |p: &[f64; 2]| (p[0] - robot.x).hypot(p[1] - robot.y);
    let first = (0..path.len()).min_by(|&a, &b| d(&path[a]).total_cmp(&d(&path[b]))).unwrap_or(0);
    let mut via = Vec::new();
    let (mut travelled, mut since_via) = (0.0, 0.0);
    let mut prev = robot.xy();
    let mut heading = robot.theta;
    for p in &path[first..] {
        let step = (p[0] - prev[0]).hypot(p[1] - prev[1]);
        if step < 1e-9 {
            continue;
        }
        heading = (p[1] - prev[1]).atan2(p[0] - prev[0]);
        if travelled + step > cfg.lookahead_m {
            let a = (cfg.lookahead_m - travelled) / step;
            prev = [prev[0] + a * (p[0] - prev[0]), prev[1] + a * (p[1] - prev[1])];
            break;
        }
        travelled += step;
        since_via += step;
        prev = *p;
        if since_via >= cfg.via_point_spacing_m {
            via.push(*p);
            since_via = 0.0;
        }
    }
    if via.last() != Some(&prev) {
        via.push(prev);
    }
    (Pose2::new(prev[0], prev[1], heading), via)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn looping_bands_count_as_detours() {
        let cfg = CycleConfig::default();
        let straight = Band::from_polyline(Pose2::default(), &[[3.0, 0.0]], &TebConfig::default());
        assert!(!is_detour(&straight, &cfg));
        // Around a person 1 m aside: a homotopy detour, kept.
        let around = Band::from_polyline(Pose2::default(), &[[1.5, 1.0], [3.0, 0.0]], &TebConfig::default());
        assert!(!is_detour(&around, &cfg));
        // A loop of 2 m radius on the way: dropped.
        let mut lp: Vec<[f64; 2]> = (0..=24)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 24.0;
                [1.0 + 2.0 * a.sin(), 2.0 - 2.0 * a.cos()]
            })
            .collect();
        lp.push([3.0, 0.0]);
        let looping = Band::from_polyline(Pose2::default(), &lp, &TebConfig::default());
        assert!(is_detour(&looping, &cfg));
    }
}
