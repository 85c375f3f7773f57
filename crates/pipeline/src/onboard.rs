//! The onboard system, one lidar frame at a time, as a robot runs it (paper Fig. 2, right):
//! PointMap localization on a prior map, the network on the last three aligned frames, and
//! the SOGM → SRM conversion, with each stage timed. `foresee ros node` wraps it in ROS
//! topics; tests call it in-process to compare with what the node publishes.
//!
//! What it computes for each frame ([`OnboardFrame`]):
//! - the sensor and base poses in the map frame, and `map ← odom` when odometry is given;
//! - the subsampled, de-skewed frame in the map frame (what the network sees), each point
//!   labelled: ground (within `ground_band_m` of z = 0, PointMap's ground plane), permanent
//!   (within `map_match_m` of the prior map), otherwise the likeliest of the predicted
//!   movable / dynamic channels at the point's cell at the first layer (uncertain when both
//!   are below 0.1, or no prediction yet);
//! - once three frames are in: the SOGM on the window centred on the sensor (all three
//!   classes, exactly the network's cells), its risk map, and the risk map's dynamic layers
//!   as `u8` voxels ([`VoxLayers`], the original's `/plan_costmap_3D` grid).

use crate::error::{Result, Within};
use crate::refuse;
use foresee_core::{Iso3, Label, PointCloud, Stamp};
use foresee_net::inference::{Engine, NetPredictor, data_config_of, load_trained};
use foresee_risk::{RiskMap, SrmComputer, SrmConfig};
use foresee_slam::{PointMap, PointMapConfig};
use foresee_sogm::{Frame, Predictor, SOGM_CLASSES, Sogm, SogmClass, SogmGeometry};
use rand::SeedableRng;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::Instant;

/// What the onboard system runs with.
#[derive(Debug, Clone)]
pub struct OnboardOptions {
    /// The prior map (PLY with normals, e.g. `map_update_*.ply` of `foresee slam`).
    pub map: PathBuf,
    /// A training folder (`model.bpk` + `config.json`).
    pub checkpoint: PathBuf,
    /// The base's pose in the map frame at the first frame.
    pub init_map_from_base: Iso3,
    /// The lidar in the base frame.
    pub base_from_sensor: Iso3,
    /// PointMap's parameters (default: `localize`).
    pub slam: PointMapConfig,
    /// The SRM (default: the original code's).
    pub srm: SrmConfig,
    /// A frame point within this distance of the prior map is permanent, m.
    pub map_match_m: f32,
    /// A frame point below this height is ground, m.
    pub ground_band_m: f32,
    /// Seed of the ICP sampling.
    pub seed: u64,
}

impl OnboardOptions {
    /// The defaults for a map and a checkpoint, starting at `init_map_from_base`.
    pub fn new(map: PathBuf, checkpoint: PathBuf, init_map_from_base: Iso3, base_from_sensor: Iso3) -> Self {
        OnboardOptions {
            map,
            checkpoint,
            init_map_from_base,
            base_from_sensor,
            slam: PointMapConfig::localize(),
            srm: SrmConfig::original(),
            map_match_m: 0.15,
            ground_band_m: 0.15,
            seed: 0,
        }
    }
}

/// The dynamic layers of a risk map as bytes: cell `(row, col)` of layer `t` is
/// `data[col + width·(row + height·t)]`, `min(255·risk, 255)` truncated (the original's
/// storage). `origin` is the corner of cell (0, 0) in x, y (m) and, in z, the time of layer 0
/// after the prediction's stamp (s).
#[derive(Debug, Clone, PartialEq)]
pub struct VoxLayers {
    /// Rows (y).
    pub height: usize,
    /// Columns (x).
    pub width: usize,
    /// Time layers.
    pub depth: usize,
    /// Cell size, m.
    pub dl_m: f64,
    /// Time between layers, s.
    pub dt_s: f64,
    /// Corner x, y (m) and time of the first layer (s).
    pub origin: [f64; 3],
    /// Risk bytes.
    pub data: Vec<u8>,
}

impl VoxLayers {
    /// The dynamic layers of `risk`.
    pub fn of(risk: &RiskMap) -> VoxLayers {
        let depth = risk.dynamic_layers();
        let data = (1..=depth).flat_map(|l| risk.layer(l).iter().map(|&v| risk_byte(v))).collect();
        VoxLayers {
            height: risk.h,
            width: risk.w,
            depth,
            dl_m: risk.cell_m,
            dt_s: risk.dt_s,
            origin: [risk.origin_xy[0], risk.origin_xy[1], risk.dyn_t0_s],
            data,
        }
    }
}

/// `min(255·v, 255)` as a byte (negative and NaN values give 0).
pub fn risk_byte(v: f32) -> u8 {
    (255.0 * v).clamp(0.0, 255.0) as u8
}

/// A prediction of one frame.
#[derive(Debug, Clone)]
pub struct OnboardPrediction {
    /// The network's SOGM on the window centred on the sensor.
    pub sogm: Sogm,
    /// Its risk map.
    pub risk: RiskMap,
    /// The risk map's dynamic layers as bytes.
    pub voxels: VoxLayers,
}

/// Wall times of the stages of one frame, s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OnboardTimings {
    /// PointMap localization.
    pub localize_s: f64,
    /// The network.
    pub predict_s: f64,
    /// SOGM → SRM.
    pub srm_s: f64,
}

/// What one frame gives.
#[derive(Debug, Clone)]
pub struct OnboardFrame {
    /// The frame's stamp.
    pub stamp: Stamp,
    /// The lidar in the map frame at the stamp.
    pub map_from_sensor: Iso3,
    /// The base in the map frame at the stamp.
    pub map_from_base: Iso3,
    /// `map ← odom` (from the odometry given with the frame).
    pub map_from_odom: Option<Iso3>,
    /// The subsampled, de-skewed frame in the map frame.
    pub points: PointCloud,
    /// A label for each of `points`.
    pub labels: Vec<Label>,
    /// Did the registration converge.
    pub converged: bool,
    /// The prediction, from the third frame on.
    pub prediction: Option<OnboardPrediction>,
    /// Stage times.
    pub timings: OnboardTimings,
}

/// The onboard system's state between frames.
pub struct Onboard {
    options: OnboardOptions,
    pointmap: PointMap,
    predictor: NetPredictor,
    srm: SrmComputer,
    frames: VecDeque<(Stamp, [f64; 3], Vec<[f64; 3]>)>,
    rng: rand_chacha::ChaCha8Rng,
}

impl std::fmt::Debug for Onboard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Onboard").field("map", &self.options.map).field("checkpoint", &self.options.checkpoint).finish()
    }
}

impl Onboard {
    /// Loads the map and the network.
    pub fn new(options: OnboardOptions) -> Result<Onboard> {
        let prior = crate::slam_run::load_map(&options.map, &options.slam)?;
        let model = load_trained(&options.checkpoint)
            .within_with(|| format!("no usable checkpoint in {}", options.checkpoint.display()))?;
        let data = data_config_of(&options.checkpoint)?;
        let predictor = NetPredictor::new(model, data, Engine::Host);
        let srm = SrmComputer::new(options.srm.clone()).within("the SRM parameters")?;
        let init = options.init_map_from_base * options.base_from_sensor;
        let pointmap = PointMap::new_localization(options.slam.clone(), prior, init, false)?;
        let rng = rand_chacha::ChaCha8Rng::seed_from_u64(options.seed);
        Ok(Onboard { options, pointmap, predictor, srm, frames: VecDeque::new(), rng })
    }

    /// The geometry of the predictions.
    pub fn geometry(&self) -> SogmGeometry {
        self.predictor.geometry()
    }

    /// How many frames a prediction needs.
    pub fn frames_needed(&self) -> usize {
        self.predictor.frames_needed()
    }

    /// Processes one frame: `cloud` in the lidar frame, `odom_from_base` the odometry at its
    /// stamp when the robot has one (the initial guess of the registration).
    pub fn process(&mut self, stamp: Stamp, cloud: &PointCloud, odom_from_base: Option<Iso3>) -> Result<OnboardFrame> {
        if cloud.is_empty() {
            refuse!("frame {}: no point", stamp.file_stem());
        }
        let base_from_sensor = self.options.base_from_sensor;
        let odom_sensor = odom_from_base.map(|o| o * base_from_sensor);
        let t0 = Instant::now();
        let r = self
            .pointmap
            .localize(cloud, stamp, odom_sensor, &mut self.rng)
            .within_with(|| format!("localizing frame {}", stamp.file_stem()))?;
        let localize_s = t0.elapsed().as_secs_f64();
        let map_from_sensor = r.world_from_sensor;
        let map_from_base = map_from_sensor * base_from_sensor.inverse();
        let map_from_odom = odom_from_base.map(|o| map_from_base * o.inverse());
        let points = r.aligned;

        let sensor = map_from_sensor.translation.vector;
        let xyz: Vec<[f64; 3]> = (0..points.len())
            .map(|i| [f64::from(points.x[i]), f64::from(points.y[i]), f64::from(points.z[i])])
            .collect();
        self.frames.push_front((stamp, [sensor.x, sensor.y, sensor.z], xyz));
        self.frames.truncate(self.predictor.frames_needed());

        let mut timings = OnboardTimings { localize_s, ..OnboardTimings::default() };
        let prediction =
            if self.frames.len() == self.predictor.frames_needed() { Some(self.predict(&mut timings)?) } else { None };
        let labels = self.labels(&points, prediction.as_ref().map(|p| &p.sogm));
        Ok(OnboardFrame {
            stamp,
            map_from_sensor,
            map_from_base,
            map_from_odom,
            points,
            labels,
            converged: r.icp.converged(),
            prediction,
            timings,
        })
    }

    fn predict(&mut self, timings: &mut OnboardTimings) -> Result<OnboardPrediction> {
        let t0 = Instant::now();
        let frames: Vec<Frame<'_>> = self
            .frames
            .iter()
            .map(|(stamp, sensor_xyz, points)| Frame { stamp: *stamp, sensor_xyz: *sensor_xyz, points })
            .collect();
        let centred = self.predictor.predict(&frames).within("the network")?;
        timings.predict_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let g = centred.geometry;
        let half = g.side_m() / 2.0;
        let origin = [centred.centre_xy[0] - half, centred.centre_xy[1] - half];
        let mut sogm = Sogm::zeros(centred.stamp, &g, origin);
        for class in [SogmClass::Permanent, SogmClass::Movable, SogmClass::Dynamic] {
            centred.paste_into(class, &mut sogm).within("the prediction's window")?;
        }
        debug_assert_eq!(sogm.data.len(), g.t_steps * SOGM_CLASSES * g.cells * g.cells);
        let risk = self.srm.compute(&sogm).within("the SRM")?;
        timings.srm_s = t1.elapsed().as_secs_f64();
        let voxels = VoxLayers::of(&risk);
        Ok(OnboardPrediction { sogm, risk, voxels })
    }

    fn labels(&self, points: &PointCloud, sogm: Option<&Sogm>) -> Vec<Label> {
        let d2 = self.options.map_match_m * self.options.map_match_m;
        (0..points.len())
            .map(|i| {
                let p = [points.x[i], points.y[i], points.z[i]];
                if p[2] < self.options.ground_band_m {
                    return Label::Ground;
                }
                if self.pointmap.map().nearest(p, d2).is_some() {
                    return Label::Permanent;
                }
                let Some(s) = sogm else { return Label::Uncertain };
                let (col, row) = (
                    ((f64::from(p[0]) - s.origin_xy[0]) / s.cell_m).floor(),
                    ((f64::from(p[1]) - s.origin_xy[1]) / s.cell_m).floor(),
                );
                if col < 0.0 || row < 0.0 || col >= s.w as f64 || row >= s.h as f64 {
                    return Label::Uncertain;
                }
                let (row, col) = (row as usize, col as usize);
                let movable = s.layer(0, SogmClass::Movable)[row * s.w + col];
                let dynamic = s.layer(0, SogmClass::Dynamic)[row * s.w + col];
                if movable.max(dynamic) < 0.1 {
                    Label::Uncertain
                } else if dynamic > movable {
                    Label::Dynamic
                } else {
                    Label::Movable
                }
            })
            .collect()
    }
}
