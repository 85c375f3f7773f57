//! Configuration of one closed-loop run and the navigation methods. `Default` is the
//! paper's simulation protocol (§VI-A; reference network-annotation-sim.md §6, §9.3).

use foresee_lidar::LidarConfig;
use foresee_plan::{PlannerConfig, TebConfig};
use foresee_risk::SrmConfig;
use foresee_sim::SimConfig;
use foresee_sogm::{Sogm, SogmClass, SogmGeometry};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// How predictions enter the planner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PredictionConfig {
    /// Geometry of the SOGMs every prediction source produces (95 cells of 0.12 m, 40
    /// layers of 0.1 s). A network whose checkpoint has another cell size, time step or
    /// layer count is refused when its runs start.
    pub geometry: SogmGeometry,
    /// Distance from the robot to the SOGM window's corner along x and y, m. Default 5.657
    /// (`radius_2D / √2` with radius 8 m, reference §4.1 of slam-ray-teb.md: the robot
    /// sits 0.043 m off the centre of the 11.4 m square). The corner is snapped down to
    /// the world's 0.12 m lattice so that rasters stay aligned from frame to frame.
    pub corner_offset_m: f64,
    /// Delay between a lidar frame's stamp and the moment its SOGM reaches the planner, s.
    /// Default 0.25 (paper §VI-B "we enforce the same 250ms delay"; reference §6.8 `simu_delay`).
    pub delay_s: f64,
    /// Radius of the actor disks of LinSOGM / GtSOGM, m. Default 0.19 (`gt_sogm.py`, reference §9.3).
    pub actor_radius_m: f64,
    /// Height band of the points that make the movable channel, m. Default `[0.2, 1.2]`
    /// (reference §9.3: "0.2 < z < 1.2").
    pub static_z_m: [f64; 2],
}

impl Default for PredictionConfig {
    fn default() -> Self {
        PredictionConfig {
            geometry: SogmGeometry::default(),
            corner_offset_m: 8.0 / 2f64.sqrt(),
            delay_s: 0.25,
            actor_radius_m: 0.19,
            static_z_m: [0.2, 1.2],
        }
    }
}

/// The NoPreds obstacle points taken from the current lidar frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObstaclePointsConfig {
    /// Height band of obstacle points, m. Default `[0.1, 1.8]` (anything the Jackal or a
    /// person's body can hit; no labels are used).
    pub z_m: [f64; 2],
    /// Points are kept within this distance of the robot, m. Default 4.0 (the TEB local
    /// costmap window; the band looks 3.5 m ahead).
    pub radius_m: f64,
    /// Points are thinned to one per cell of this size, m. Default 0.1 (the local costmap
    /// resolution of the original `move_base` setup).
    pub cell_m: f64,
}

impl Default for ObstaclePointsConfig {
    fn default() -> Self {
        ObstaclePointsConfig { z_m: [0.1, 1.8], radius_m: 4.0, cell_m: 0.1 }
    }
}

/// Everything of one closed-loop run except the method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavConfig {
    /// Simulator (60 Hz, Flow2 crowd). `drive_tour` is ignored: the navigation drives.
    pub sim: SimConfig,
    /// Lidar (32 beams × 1024 columns at 10 Hz, reference §9.2).
    pub lidar: LidarConfig,
    /// Prediction sources.
    pub prediction: PredictionConfig,
    /// NoPreds obstacle points.
    pub obstacle_points: ObstaclePointsConfig,
    /// Local planner for the SOGM methods (TEB with risk edges, `teb_params_sogm.yaml`).
    pub planner: PlannerConfig,
    /// The band parameters of the NoPreds baseline (TEB with the lidar frame's point
    /// obstacles, no risk edges; [`TebConfig::no_preds`]). Its cycle and homotopy
    /// parameters are those of `planner`.
    pub no_preds_teb: TebConfig,
    /// SOGM → SRM conversion (paper §V-A). The ablation methods change `power` or
    /// `time_diffusion`.
    pub srm: SrmConfig,
    /// Control period, s. Default 0.1 (10 Hz, one cycle per lidar frame).
    pub control_period_s: f64,
    /// Offset of the control cycles after the frame boundaries, s. Default 0.05, so that
    /// the SOGM of frame k − 2 is exactly `delay_s` = 0.25 s old at cycle k.
    pub control_phase_s: f64,
    /// The final goal is reached within this distance, m. Default 0.3.
    pub goal_tolerance_m: f64,
    /// Intermediate tour waypoints are passed within this distance, m. Default 1.0
    /// (the original's `xy_goal_tol` for every goal; a tighter value makes the TEB loop
    /// around waypoints surrounded by people).
    pub waypoint_tolerance_m: f64,
    /// Timeout = this × the free-path time (path length / max speed), s. Default 3.
    pub timeout_factor: f64,
    /// Lower bound of the timeout, s. Default 60.
    pub timeout_min_s: f64,
    /// Global costmap resolution, m. Default 0.1.
    pub costmap_resolution_m: f64,
    /// Inflation of the static obstacles for the global A*, m. Default 0.5 (robot
    /// radius 0.35 + 0.15 clearance).
    pub global_inflation_m: f64,
    /// Inflation of the costmap the planner checks its first poses against, m.
    /// Default 0.3 (below the robot radius: the cells are 0.1 m).
    pub feasibility_inflation_m: f64,
    /// The global path is re-planned when the robot is farther than this from it, m.
    /// Default 1.5.
    pub replan_distance_m: f64,
}

impl Default for NavConfig {
    fn default() -> Self {
        let mut planner = PlannerConfig::default();
        // The cycle starts from the delayed SRM: 0.25 s plus one control period at most.
        planner.cycle.max_prediction_age_s = 1.0;
        NavConfig {
            sim: SimConfig { drive_tour: false, ..SimConfig::paper() },
            lidar: LidarConfig::default(),
            prediction: PredictionConfig::default(),
            obstacle_points: ObstaclePointsConfig::default(),
            planner,
            no_preds_teb: TebConfig::no_preds(),
            srm: SrmConfig::paper(),
            control_period_s: 0.1,
            control_phase_s: 0.05,
            goal_tolerance_m: 0.3,
            waypoint_tolerance_m: 1.0,
            timeout_factor: 3.0,
            timeout_min_s: 60.0,
            costmap_resolution_m: 0.1,
            global_inflation_m: 0.5,
            feasibility_inflation_m: 0.3,
            replan_distance_m: 1.5,
        }
    }
}

/// Where a method's SOGM comes from (paper §VI-B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Source {
    /// No SOGM: the TEB uses the current lidar frame's obstacle points.
    NoPreds,
    /// Static channels only (the dynamic obstacles are ignored).
    IgnoreDyn,
    /// Actors' current velocities extrapolated linearly (replayed world).
    LinSogm,
    /// The simulator's true future (replayed world).
    GtSogm,
    /// The network's predictions (plugged in by the caller).
    DeepSogm,
}

impl Source {
    /// The paper's name.
    pub fn name(self) -> &'static str {
        match self {
            Source::NoPreds => "NoPreds",
            Source::IgnoreDyn => "IgnoreDyn",
            Source::LinSogm => "LinSOGM",
            Source::GtSogm => "GtSOGM",
            Source::DeepSogm => "DeepSOGM",
        }
    }

    /// The actors are replayed from a record and do not react to the robot (LinSOGM and
    /// GtSOGM, reference §9.3).
    pub fn replays_actors(self) -> bool {
        matches!(self, Source::LinSogm | Source::GtSogm)
    }

    /// The source reads whole lidar frames (the network sees the floor too), not only the
    /// points of the obstacle height band.
    pub fn needs_full_frames(self) -> bool {
        matches!(self, Source::DeepSogm)
    }
}

/// SRM ablations of paper §VI-C (Fig. 12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Ablation {
    /// The paper's SRM.
    None,
    /// Kernels with p = 1 ("SOGM_p1").
    P1,
    /// No diffusion in time ("SOGM_no_t").
    NoTimeDiffusion,
    /// A diagnostic, not in the paper: the dynamic channel is kept only up to this horizon,
    /// in tenths of a second, and zeroed after it (`GtSOGM_h10`: the true future, 1 s of it).
    /// It shows how much of a method's result comes from how far ahead it sees.
    Horizon(u8),
    /// Not in the paper, DeepSOGM only: each step of the network's dynamic channel is scaled
    /// by the gain of the checkpoint's `calibration.json` (`foresee eval sogm --calibrate`),
    /// so that the SRM's risk threshold falls at the step's F_β-optimal threshold
    /// (`DeepSOGM_cal`).
    Calibrated,
}

/// A navigation method: a prediction source and an SRM ablation. Written as the paper's
/// name with an optional suffix: `NoPreds`, `LinSOGM`, `GtSOGM_p1`, `DeepSOGM_no_t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Method {
    /// The SOGM source.
    pub source: Source,
    /// The SRM variant.
    pub ablation: Ablation,
}

impl Method {
    /// A method without ablation.
    pub const fn plain(source: Source) -> Method {
        Method { source, ablation: Ablation::None }
    }

    /// The paper's five methods (Figs. 10–11).
    pub fn paper_comparison() -> Vec<Method> {
        [Source::NoPreds, Source::IgnoreDyn, Source::LinSogm, Source::DeepSogm, Source::GtSogm]
            .into_iter()
            .map(Method::plain)
            .collect()
    }

    /// The SRM configuration of this method.
    pub fn srm_config(&self, base: &SrmConfig) -> SrmConfig {
        let mut c = base.clone();
        match self.ablation {
            Ablation::None => {}
            Ablation::P1 => c.power = 1.0,
            Ablation::NoTimeDiffusion => c.time_diffusion = false,
            Ablation::Horizon(_) | Ablation::Calibrated => {}
        }
        c
    }

    /// Applies the method's horizon (if any) to a SOGM: the dynamic channel of every layer
    /// later than the horizon is set to 0; the static channels are kept.
    pub fn truncate(&self, sogm: &mut Sogm) {
        let Ablation::Horizon(tenths) = self.ablation else { return };
        let horizon_s = f64::from(tenths) / 10.0;
        for t in 0..sogm.t_steps {
            if sogm.t0_s + t as f64 * sogm.dt_s > horizon_s + 1e-6 {
                sogm.layer_mut(t, SogmClass::Dynamic).fill(0.0);
            }
        }
    }

    /// The planner configuration of this method: NoPreds uses `no_preds` (the regular TEB
    /// obstacle weights and no risk edges, `teb_params_normal.yaml`), the others `base`
    /// (the SOGM weights).
    pub fn planner_config(&self, base: &PlannerConfig, no_preds: &TebConfig) -> PlannerConfig {
        let mut c = base.clone();
        if self.source == Source::NoPreds {
            c.teb = no_preds.clone();
        }
        c
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.source.name())?;
        match self.ablation {
            Ablation::None => Ok(()),
            Ablation::P1 => f.write_str("_p1"),
            Ablation::NoTimeDiffusion => f.write_str("_no_t"),
            Ablation::Horizon(tenths) => write!(f, "_h{tenths}"),
            Ablation::Calibrated => f.write_str("_cal"),
        }
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Method, String> {
        let (base, ablation) = if let Some(b) = s.strip_suffix("_p1") {
            (b, Ablation::P1)
        } else if let Some(b) = s.strip_suffix("_no_t") {
            (b, Ablation::NoTimeDiffusion)
        } else if let Some(b) = s.strip_suffix("_cal") {
            (b, Ablation::Calibrated)
        } else if let Some((b, h)) =
            s.rsplit_once("_h").filter(|(_, h)| !h.is_empty() && h.bytes().all(|c| c.is_ascii_digit()))
        {
            let tenths =
                h.parse::<u8>().map_err(|_| format!("'{s}': the horizon _hN is in tenths of a second, N ≤ 255"))?;
            (b, Ablation::Horizon(tenths))
        } else {
            (s, Ablation::None)
        };
        let source = [Source::NoPreds, Source::IgnoreDyn, Source::LinSogm, Source::GtSogm, Source::DeepSogm]
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(base))
            .ok_or_else(|| {
                format!("unknown method '{s}': expected NoPreds, IgnoreDyn, LinSOGM, GtSOGM or DeepSOGM, optionally with _p1, _no_t, _hN (horizon N/10 s) or, for DeepSOGM, _cal")
            })?;
        if source == Source::NoPreds && ablation != Ablation::None {
            return Err(format!("'{s}': NoPreds has no SRM to ablate"));
        }
        if ablation == Ablation::Calibrated && source != Source::DeepSogm {
            return Err(format!("'{s}': _cal calibrates the network's thresholds; only DeepSOGM_cal exists"));
        }
        Ok(Method { source, ablation })
    }
}

impl TryFrom<String> for Method {
    type Error = String;
    fn try_from(s: String) -> Result<Method, String> {
        s.parse()
    }
}

impl From<Method> for String {
    fn from(m: Method) -> String {
        m.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_names_round_trip() {
        for s in [
            "NoPreds",
            "IgnoreDyn",
            "LinSOGM",
            "GtSOGM",
            "DeepSOGM",
            "GtSOGM_p1",
            "DeepSOGM_no_t",
            "LinSOGM_h15",
            "DeepSOGM_cal",
        ] {
            let m: Method = s.parse().unwrap();
            assert_eq!(m.to_string(), s);
            let j = serde_json::to_string(&m).unwrap();
            assert_eq!(serde_json::from_str::<Method>(&j).unwrap(), m);
        }
        assert!("NoPreds_p1".parse::<Method>().is_err());
        assert!("NoPreds_h10".parse::<Method>().is_err());
        assert!("GtSOGM_cal".parse::<Method>().unwrap_err().contains("only DeepSOGM_cal"));
        assert_eq!("deepsogm_cal".parse::<Method>().unwrap().ablation, Ablation::Calibrated);
        assert!("GtSOGM_h999".parse::<Method>().unwrap_err().contains("tenths"));
        let m: Method = "gtsogm_h10".parse().unwrap();
        assert_eq!(
            (m.source, m.ablation, m.to_string().as_str()),
            (Source::GtSogm, Ablation::Horizon(10), "GtSOGM_h10")
        );
        assert_eq!(m.srm_config(&SrmConfig::paper()), SrmConfig::paper());
        assert!("Foo".parse::<Method>().is_err());
        let m: Method = "gtsogm_p1".parse().unwrap();
        assert_eq!(m.srm_config(&SrmConfig::paper()).power, 1.0);
    }

    #[test]
    fn horizon_zeroes_only_later_dynamic_layers() {
        // network layout: layer t is at (t + 1)·0.1 s
        let mut sogm = Sogm::zeros(
            foresee_core::Stamp::from_secs_f64(0.0),
            &SogmGeometry { cells: 2, cell_m: 0.12, t_steps: 40, dt_s: 0.1 },
            [0.0, 0.0],
        );
        sogm.data.fill(0.5);
        let before = sogm.clone();
        Method::plain(Source::GtSogm).truncate(&mut sogm);
        assert_eq!(sogm, before, "no horizon: unchanged");
        let m: Method = "GtSOGM_h10".parse().unwrap();
        m.truncate(&mut sogm);
        for t in 0..40 {
            let dynamic = sogm.layer(t, SogmClass::Dynamic).iter().sum::<f32>();
            assert_eq!(dynamic, if t < 10 { 2.0 } else { 0.0 }, "layer {t} at {:.1} s", 0.1 * (t + 1) as f64);
            assert_eq!(sogm.layer(t, SogmClass::Permanent), before.layer(t, SogmClass::Permanent));
            assert_eq!(sogm.layer(t, SogmClass::Movable), before.layer(t, SogmClass::Movable));
        }
    }

    #[test]
    fn config_round_trips_and_rejects_unknown_fields() {
        let c = NavConfig::default();
        let j = serde_json::to_string(&c).unwrap();
        let back: NavConfig = serde_json::from_str(&j).unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), j);
        assert!(serde_json::from_str::<NavConfig>(r#"{"nope": 1}"#).is_err());
    }
}
