//! DeepSOGM in the closed loop: the trained network as a [`foresee_nav::Predictor`].
//!
//! Each lidar frame of the run (every point, in the world frame as the localization places
//! it) goes into a buffer of the last three; every `every`-th frame the three are merged
//! around the lidar's position exactly as at training time ([`online_cloud`]: 8 m crop,
//! one-hot frame features, 12 cm grid subsampling), the network predicts, and its dynamic
//! channel is resampled (bilinear) from the network's sensor-centred grid onto the
//! navigation's world-aligned window. Both grids are 0.12 m and axis-aligned, so this is a
//! sub-cell shift. The static channels (permanent from the map, movable from the frame)
//! come from the same [`StaticChannels`] as IgnoreDyn, LinSOGM and GtSOGM, so the methods
//! differ only in how they predict the people. The closed loop delays every SOGM by 250 ms.

use anyhow::{Context, Result};
use foresee_core::Stamp;
use foresee_nav::config::Ablation;
use foresee_nav::experiment::{PredictorFactory, RunContext};
use foresee_nav::grid::{SogmWindow, StaticRaster};
use foresee_nav::predict::StaticChannels;
use foresee_nav::{NavError, PredictInput, Predictor};
use foresee_net::SogmNet;
use foresee_net::calibrate::Calibration;
use foresee_net::data::DataConfig;
use foresee_net::data::example::online_cloud;
use foresee_net::fast::FastNet;
use foresee_risk::{Sogm, SogmClass};
use std::collections::VecDeque;
use std::path::Path;
use std::sync::Arc;

/// The network predictor of one run.
pub struct NetPredictor {
    net: FastNet,
    data: DataConfig,
    statics: StaticChannels,
    every: usize,
    frames: VecDeque<Vec<[f64; 3]>>,
    seen: usize,
    calibration: Option<Arc<Calibration>>,
}

impl NetPredictor {
    /// A predictor running `model` every `every` frames (1: every frame).
    pub fn new(model: SogmNet, data: DataConfig, statics: StaticChannels, every: usize) -> NetPredictor {
        NetPredictor {
            net: FastNet::new(&model),
            data,
            statics,
            every: every.max(1),
            frames: VecDeque::new(),
            seen: 0,
            calibration: None,
        }
    }

    /// Scales the network's dynamic channel by `calibration`'s per-step gains before use
    /// (`DeepSOGM_cal`).
    pub fn with_calibration(mut self, calibration: Arc<Calibration>) -> NetPredictor {
        self.calibration = Some(calibration);
        self
    }
}

/// Bilinear sample of the `n × n` plane of a sensor-centred grid (cell `(r, c)` centred at
/// `((c − h)·cell, (r − h)·cell)` from the sensor, `h = (n − 1)/2`) at offset `(dx, dy)`;
/// zero outside.
pub fn sample_centred(plane: &[f32], n: usize, cell_m: f64, dx: f64, dy: f64) -> f32 {
    let h = (n as f64 - 1.0) / 2.0;
    let (u, v) = (dx / cell_m + h, dy / cell_m + h);
    let (c0, r0) = (u.floor(), v.floor());
    let (fu, fv) = ((u - c0) as f32, (v - r0) as f32);
    let at = |r: f64, c: f64| -> f32 {
        if r < 0.0 || c < 0.0 || r >= n as f64 || c >= n as f64 { 0.0 } else { plane[r as usize * n + c as usize] }
    };
    let top = at(r0, c0) * (1.0 - fu) + at(r0, c0 + 1.0) * fu;
    let bottom = at(r0 + 1.0, c0) * (1.0 - fu) + at(r0 + 1.0, c0 + 1.0) * fu;
    top * (1.0 - fv) + bottom * fv
}

/// Writes the dynamic channel of the network's `future` (`[T, 3, n, n]` probabilities around
/// `sensor_xy`) into `sogm` (on `window`), layer by layer.
pub fn paste_dynamic(sogm: &mut Sogm, window: &SogmWindow, future: &[f32], n: usize, cell_m: f64, sensor_xy: [f64; 2]) {
    let plane = n * n;
    let m = window.cells;
    let [ox, oy] = window.origin_xy();
    let c = window.cell_m();
    let steps = sogm.t_steps.min(future.len() / (3 * plane));
    for t in 0..steps {
        let src = &future[(t * 3 + 2) * plane..(t * 3 + 3) * plane];
        let layer = sogm.layer_mut(t, SogmClass::Dynamic);
        for row in 0..m {
            let y = oy + (row as f64 + 0.5) * c - sensor_xy[1];
            for col in 0..m {
                let x = ox + (col as f64 + 0.5) * c - sensor_xy[0];
                layer[row * m + col] = sample_centred(src, n, cell_m, x, y);
            }
        }
    }
}

impl Predictor for NetPredictor {
    fn name(&self) -> &str {
        "DeepSOGM"
    }

    fn predict(&mut self, input: &PredictInput<'_>) -> Option<Sogm> {
        let f = input.frame;
        let pts: Vec<[f64; 3]> =
            f.xy.iter().zip(&f.z).map(|(p, &z)| [f64::from(p[0]), f64::from(p[1]), f64::from(z)]).collect();
        self.frames.push_front(pts);
        self.frames.truncate(self.data.merged_frames);
        self.seen += 1;
        if self.frames.len() < self.data.merged_frames || !(self.seen - 1).is_multiple_of(self.every) {
            return None;
        }
        let refs: Vec<&[[f64; 3]]> = self.frames.iter().map(Vec::as_slice).collect();
        let cloud = online_cloud(&refs, input.sensor_xyz, &self.data, self.net.config());
        // An inference error (e.g. an empty frame) means no prediction this frame; the planner's
        // age limit stops the robot if they keep failing.
        let mut p = self.net.predict_clouds(std::slice::from_ref(&cloud)).ok()?.into_iter().next()?;
        let g = &self.net.config().grid;
        if let Some(c) = &self.calibration {
            c.apply(&mut p.future, g.size_cells * g.size_cells);
        }
        let (mut sogm, window) = self.statics.sogm(input);
        paste_dynamic(
            &mut sogm,
            &window,
            &p.future,
            g.size_cells,
            f64::from(g.cell_m),
            [input.sensor_xyz[0], input.sensor_xyz[1]],
        );
        sogm.stamp = Stamp::from_secs_f64(input.stamp_s);
        Some(sogm)
    }
}

/// The digest of a training folder's weights (`model.bpk`), 16 hex digits: what outputs
/// computed from a checkpoint record, to notice when it changes.
pub fn weights_digest(checkpoint: &Path) -> Result<String> {
    let weights = checkpoint.join(format!("{}.bpk", foresee_net::train::files::MODEL));
    let bytes = std::fs::read(&weights).with_context(|| format!("reading {}", weights.display()))?;
    Ok(format!("{:016x}", foresee_nav::experiment::fnv64(&bytes)))
}

/// DeepSOGM predictors for `run_experiment_with`, and what defines them for the experiment
/// fingerprint.
pub struct DeepFactory {
    /// Builds one run's predictor (calibrated for `DeepSOGM_cal`).
    pub factory: Box<PredictorFactory>,
    /// The checkpoint's preset and digest and the prediction rate.
    pub id: String,
    /// The digest of `calibration.json`, when it was loaded.
    pub calibration_id: Option<String>,
}

/// A factory of [`NetPredictor`]s from a training folder. With a `calibration` file (written
/// by `foresee eval sogm --calibrate`), it is loaded and checked here, and used by the runs of
/// `DeepSOGM_cal`.
pub fn factory(checkpoint: &Path, every: usize, calibration: Option<&Path>) -> Result<DeepFactory> {
    let model = crate::cmd::net::load_model(checkpoint, None)?;
    let data = foresee_net::predict::data_config_of(checkpoint)?;
    let id = format!("{}:{}:every{every}", model.config.preset, weights_digest(checkpoint)?);
    let (calibration, calibration_id) = match calibration {
        Some(path) => {
            let (c, bytes) = Calibration::load_with_bytes(path, model.config.propagation.steps).with_context(|| {
                format!(
                    "DeepSOGM_cal: run `foresee eval sogm <root> --checkpoint {} --calibrate` first",
                    checkpoint.display()
                )
            })?;
            (Some(Arc::new(c)), Some(format!("{:016x}", foresee_nav::experiment::fnv64(&bytes))))
        }
        None => (None, None),
    };
    let model = Arc::new(model);
    let f = move |ctx: &RunContext<'_>| -> Result<Box<dyn Predictor>, NavError> {
        let raster = Arc::new(StaticRaster::from_world(ctx.world, ctx.config.prediction.geometry.cell_m));
        let statics = StaticChannels::new(ctx.config.prediction, raster);
        let p = NetPredictor::new((*model).clone(), data.clone(), statics, every);
        Ok(Box::new(match (&calibration, ctx.method.ablation == Ablation::Calibrated) {
            (Some(c), true) => p.with_calibration(c.clone()),
            _ => p,
        }))
    };
    Ok(DeepFactory { factory: Box::new(f), id, calibration_id })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_sample_of_a_centred_grid() {
        // 5 × 5 plane, value = column index; cell 0.1 m; centre cell (2, 2) at the sensor
        let n = 5;
        let plane: Vec<f32> = (0..n * n).map(|i| (i % n) as f32).collect();
        assert!((sample_centred(&plane, n, 0.1, 0.0, 0.0) - 2.0).abs() < 1e-6);
        assert!((sample_centred(&plane, n, 0.1, 0.05, 0.0) - 2.5).abs() < 1e-5);
        assert!((sample_centred(&plane, n, 0.1, -0.2, 0.1) - 0.0).abs() < 1e-5);
        // beyond the last column the missing neighbour counts as zero
        assert!((sample_centred(&plane, n, 0.1, 0.25, 0.0) - 2.0).abs() < 1e-5);
        assert_eq!(sample_centred(&plane, n, 0.1, 5.0, 0.0), 0.0);
    }

    /// The predictor waits for three frames, predicts every `every`-th frame after that, and
    /// its SOGMs have the navigation geometry, the frame's stamp, probabilities in the dynamic
    /// channel and the shared static channels.
    #[test]
    fn net_predictor_on_synthetic_frames() {
        use burn::prelude::Device;
        use foresee_nav::observe::ObservedFrame;
        use foresee_nav::{NavConfig, PredictInput};
        let world = foresee_sim::builtin_world("atrium").unwrap().instantiate(1).unwrap();
        let nav = NavConfig::default();
        let raster = Arc::new(StaticRaster::from_world(&world, nav.prediction.geometry.cell_m));
        let statics = StaticChannels::new(nav.prediction, raster);
        let mut cfg = foresee_net::NetConfig::tiny();
        cfg.grid.size_cells = 95;
        cfg.propagation.steps = 40;
        let model = cfg.init(&Device::flex()).unwrap();
        let mut p = NetPredictor::new(model, DataConfig::default(), statics, 2);
        let robot = [world.robot_start.x, world.robot_start.y];
        // a floor, a wall 3 m east and a walker, the same in every frame
        let mut frame = ObservedFrame::default();
        for i in 0..40 {
            for j in 0..40 {
                frame.xy.push([(robot[0] - 4.0 + 0.2 * i as f64) as f32, (robot[1] - 4.0 + 0.2 * j as f64) as f32]);
                frame.z.push(0.0);
            }
            frame.xy.push([(robot[0] + 3.0) as f32, (robot[1] - 4.0 + 0.2 * i as f64) as f32]);
            frame.z.push(0.1 * (i % 20) as f32);
            frame.xy.push([(robot[0] + 1.0) as f32, (robot[1] + 0.5) as f32]);
            frame.z.push(0.04 * i as f32);
        }
        frame.category = vec![foresee_core::SimCategory::Ground; frame.xy.len()];
        // frame k at 0.1·k s, the sensor above the robot
        let feed = |p: &mut NetPredictor, frame: &mut ObservedFrame, k: usize| {
            let stamp_s = 0.1 * k as f64;
            frame.stamp_s = stamp_s;
            let sensor_xyz = [robot[0], robot[1], 0.58];
            let input = PredictInput { stamp_s, robot_xy: robot, robot_yaw_rad: 0.0, sensor_xyz, frame, actors: &[] };
            p.predict(&input)
        };
        let got: Vec<_> = (0..7).map(|k| feed(&mut p, &mut frame, k)).collect();
        let which: Vec<bool> = got.iter().map(Option::is_some).collect();
        assert_eq!(which, [false, false, true, false, true, false, true]);
        let sogm = got[2].as_ref().unwrap();
        assert_eq!((sogm.t_steps, sogm.h, sogm.w), (40, 95, 95));
        assert!((sogm.stamp.as_secs_f64() - 0.2).abs() < 1e-9);
        sogm.validate().unwrap();
        let dynamic = sogm.layer(10, SogmClass::Dynamic);
        assert!(dynamic.iter().all(|v| (0.0..=1.0).contains(v)));
        // an untrained sigmoid is about 0.5 near the sensor
        assert!(dynamic.iter().any(|&v| v > 0.1));
        // the walls of the Atrium are in the permanent channel
        assert!(sogm.layer(0, SogmClass::Permanent).iter().any(|&v| v > 0.0));

        // the same network and frames with a calibration of gain 1 up to 1 s and 4 after:
        // the network's cells are scaled and clamped to 1 before the bilinear resampling, so
        // a resampled value is the same where the gain is 1, and between the uncalibrated one
        // and min(1, 4 × it) after; the static channels are the same
        let steps = 40;
        let thresholds: Vec<f32> = (0..steps).map(|t| if t < 10 { 0.4 } else { 0.1 }).collect();
        let cal = Calibration {
            format: foresee_net::calibrate::FORMAT,
            target: 0.4,
            times_s: (0..steps).map(|t| 0.1 * (t + 1) as f32).collect(),
            thresholds,
            beta: 1.0,
            score: vec![0.0; steps],
            precision: vec![0.0; steps],
            recall: vec![0.0; steps],
            precision_at_target: vec![0.0; steps],
            recall_at_target: vec![0.0; steps],
            min_score: 0.0,
            frames: 0,
            sessions: Vec::new(),
        };
        let raster = Arc::new(StaticRaster::from_world(&world, nav.prediction.geometry.cell_m));
        let statics = StaticChannels::new(nav.prediction, raster);
        let model = cfg.init(&Device::flex()).unwrap();
        let mut q = NetPredictor::new(model, DataConfig::default(), statics, 2).with_calibration(Arc::new(cal));
        let c = (0..3).map(|k| feed(&mut q, &mut frame, k)).last().flatten().unwrap();
        for t in [0, 9] {
            assert_eq!(c.layer(t, SogmClass::Dynamic), sogm.layer(t, SogmClass::Dynamic), "step {t}");
        }
        for t in [10, 39] {
            let (before, after) = (sogm.layer(t, SogmClass::Dynamic), c.layer(t, SogmClass::Dynamic));
            for (a, b) in before.iter().zip(after) {
                assert!(*b >= a - 1e-6 && *b <= (4.0 * a).min(1.0) + 1e-5, "step {t}: {a} → {b}");
            }
            assert!(after.iter().sum::<f32>() > 1.5 * before.iter().sum::<f32>(), "step {t}");
        }
        assert!(c.layer(10, SogmClass::Dynamic).contains(&1.0), "clamped");
        assert_eq!(c.layer(0, SogmClass::Permanent), sogm.layer(0, SogmClass::Permanent));
    }

    #[test]
    fn pasted_blob_lands_at_its_world_position() {
        use foresee_nav::config::SogmGeometry;
        let geometry = SogmGeometry::default();
        let sensor = [3.03, -1.97];
        let window = SogmWindow::around(sensor, &geometry);
        let mut sogm = window.zeros(Stamp::from_secs_f64(1.0), &geometry);
        // the network sees a person 1.2 m east of the sensor (cell col 47 + 10) at every step
        let n = 95;
        let mut future = vec![0.0f32; 40 * 3 * n * n];
        for t in 0..40 {
            future[(t * 3 + 2) * n * n + 47 * n + 57] = 1.0;
        }
        paste_dynamic(&mut sogm, &window, &future, n, 0.12, sensor);
        let layer = sogm.layer(39, SogmClass::Dynamic);
        let (best, v) = layer.iter().enumerate().fold((0, 0.0f32), |b, (i, &v)| if v > b.1 { (i, v) } else { b });
        assert!(v > 0.2);
        let [ox, oy] = window.origin_xy();
        let (row, col) = (best / window.cells, best % window.cells);
        let (x, y) = (ox + (col as f64 + 0.5) * 0.12, oy + (row as f64 + 0.5) * 0.12);
        assert!((x - (sensor[0] + 1.2)).abs() <= 0.07 && (y - sensor[1]).abs() <= 0.07, "{x} {y}");
        // the mass is conserved by the shift (bilinear weights sum to one)
        let total: f32 = layer.iter().sum();
        assert!((total - 1.0).abs() < 1e-4, "{total}");
        assert!(sogm.layer(0, SogmClass::Permanent).iter().all(|&v| v == 0.0));
    }
}
