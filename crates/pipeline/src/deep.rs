//! DeepSOGM in the closed loop: the experiment's factory of [`foresee_nav::DeepSogm`] sources,
//! each running the trained network ([`foresee_net::inference::NetPredictor`], a
//! [`foresee_sogm::Predictor`]) on the host inference engine. The network's geometry is
//! compared with the navigation's before any run ([`DeepFactory::check`]) and again by
//! [`foresee_nav::DeepSogm::new`]. The closed loop delays every SOGM by 250 ms.

use crate::error::{Result, Within};
use foresee_nav::config::Ablation;
use foresee_nav::experiment::{RunContext, SourceFactory};
use foresee_nav::grid::StaticRaster;
use foresee_nav::predict::StaticChannels;
use foresee_nav::{DeepSogm, NavError, PredictionSource};
use foresee_net::evaluation::Calibration;
use foresee_net::inference::{Engine, NetPredictor, load_trained};
use foresee_sogm::SogmGeometry;
use std::path::Path;
use std::sync::Arc;

/// The digest of a training folder's weights (`model.bpk`), 16 hex digits: what outputs
/// computed from a checkpoint record, to notice when it changes.
pub fn weights_digest(checkpoint: &Path) -> Result<String> {
    let weights = checkpoint.join(format!("{}.bpk", foresee_net::training::files::MODEL));
    let bytes = std::fs::read(&weights).within_with(|| format!("reading {}", weights.display()))?;
    Ok(format!("{:016x}", foresee_nav::experiment::fnv64(&bytes)))
}

/// DeepSOGM predictors for `run_experiment_with`, and what defines them for the experiment
/// fingerprint.
pub struct DeepFactory {
    /// Builds one run's source (calibrated for `DeepSOGM_cal`).
    pub factory: Box<SourceFactory>,
    /// The checkpoint's preset and digest and the prediction rate.
    pub id: String,
    /// The digest of `calibration.json`, when it was loaded.
    pub calibration_id: Option<String>,
    /// The geometry of the network's SOGMs.
    pub geometry: SogmGeometry,
    /// The checkpoint folder, as errors name it.
    pub producer: String,
}

impl std::fmt::Debug for DeepFactory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DeepFactory").field("id", &self.id).field("producer", &self.producer).finish_non_exhaustive()
    }
}

impl DeepFactory {
    /// Refuses a network whose SOGMs have another cell size, time step or layer count than
    /// the navigation's `geometry`.
    pub fn check(&self, geometry: &SogmGeometry) -> Result<(), foresee_sogm::SogmError> {
        self.geometry.check_matches(geometry, &self.producer, "navigation config")
    }
}

/// A factory of [`NetPredictor`]s from a training folder. With a `calibration` file (written
/// by `foresee eval sogm --calibrate`), it is loaded and checked here, and used by the runs of
/// `DeepSOGM_cal`.
pub fn factory(checkpoint: &Path, every: usize, calibration: Option<&Path>) -> Result<DeepFactory> {
    let model = load_trained(checkpoint).within_with(|| format!("no usable checkpoint in {}", checkpoint.display()))?;
    let data = foresee_net::inference::data_config_of(checkpoint)?;
    let id = format!("{}:{}:every{every}", model.config.preset, weights_digest(checkpoint)?);
    let (calibration, calibration_id) = match calibration {
        Some(path) => {
            let (c, bytes) = Calibration::load_with_bytes(path, model.config.propagation.steps).within_with(|| {
                format!(
                    "DeepSOGM_cal: run `foresee eval sogm <root> --checkpoint {} --calibrate` first",
                    checkpoint.display()
                )
            })?;
            (Some(Arc::new(c)), Some(format!("{:016x}", foresee_nav::experiment::fnv64(&bytes))))
        }
        None => (None, None),
    };
    let geometry = model.config.geometry();
    let producer = format!("checkpoint {}", checkpoint.display());
    let model = Arc::new(model);
    let name = producer.clone();
    let f = move |ctx: &RunContext<'_>| -> Result<Box<dyn PredictionSource>, NavError> {
        let raster = Arc::new(StaticRaster::from_world(ctx.world, ctx.config.prediction.geometry.cell_m));
        let statics = StaticChannels::new(ctx.config.prediction, raster);
        let p = NetPredictor::new((*model).clone(), data.clone(), Engine::Host);
        let p = match (&calibration, ctx.method.ablation == Ablation::Calibrated) {
            (Some(c), true) => p.with_calibration(c.clone()),
            _ => p,
        };
        Ok(Box::new(DeepSogm::new(Box::new(p), statics, every, &name)?))
    };
    Ok(DeepFactory { factory: Box::new(f), id, calibration_id, geometry, producer })
}

#[cfg(test)]
mod tests {
    use super::*;
    use foresee_core::Stamp;
    use foresee_nav::observe::ObservedFrame;
    use foresee_nav::{NavConfig, PredictInput};
    use foresee_net::data::DataConfig;
    use foresee_net::evaluation::Calibration;
    use foresee_sogm::{Sogm, SogmClass, SogmError};

    fn source(cfg: &foresee_net::NetConfig, calibration: Option<Calibration>) -> Result<DeepSogm, NavError> {
        use burn::prelude::Device;
        let world = foresee_sim::builtin_world("atrium").unwrap().instantiate(1).unwrap();
        let nav = NavConfig::default();
        let raster = Arc::new(StaticRaster::from_world(&world, nav.prediction.geometry.cell_m));
        let statics = StaticChannels::new(nav.prediction, raster);
        let model = cfg.init(&Device::flex()).unwrap();
        let mut p = NetPredictor::new(model, DataConfig::default(), Engine::Host);
        if let Some(c) = calibration {
            p = p.with_calibration(Arc::new(c));
        }
        DeepSogm::new(Box::new(p), statics, 2, "checkpoint test")
    }

    fn tiny_95() -> foresee_net::NetConfig {
        let mut cfg = foresee_net::NetConfig::tiny();
        cfg.grid.size_cells = 95;
        cfg.propagation.steps = 40;
        cfg
    }

    /// A network whose SOGMs have other time layers than the navigation is refused with a
    /// typed error naming the field and both sides.
    #[test]
    fn a_network_of_another_geometry_is_refused() {
        let mut cfg = tiny_95();
        cfg.propagation.steps = 20;
        match source(&cfg, None) {
            Err(NavError::Geometry(SogmError::Mismatch { field, produced, expected, producer, .. })) => {
                assert_eq!((field, produced, expected, producer.as_str()), ("t_steps", 20.0, 40.0, "checkpoint test"));
            }
            other => panic!("expected a geometry mismatch, got {other:?}"),
        }
        let mut cfg = tiny_95();
        cfg.propagation.dt_s = 0.2;
        assert!(matches!(source(&cfg, None), Err(NavError::Geometry(SogmError::Mismatch { field: "dt_s", .. }))));
        source(&tiny_95(), None).unwrap();
    }

    /// The source waits for three frames, predicts every `every`-th frame after that, and
    /// its SOGMs have the navigation geometry, the frame's stamp, probabilities in the dynamic
    /// channel and the shared static channels.
    #[test]
    fn deep_sogm_on_synthetic_frames() {
        let world = foresee_sim::builtin_world("atrium").unwrap().instantiate(1).unwrap();
        let cfg = tiny_95();
        let mut p = source(&cfg, None).unwrap();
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
        let feed = |p: &mut DeepSogm, frame: &mut ObservedFrame, k: usize| -> Option<Sogm> {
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
        assert_eq!(sogm.stamp, Stamp::from_secs_f64(0.2));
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
            format: foresee_net::evaluation::CALIBRATION_FORMAT,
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
        let mut q = source(&cfg, Some(cal)).unwrap();
        assert_eq!(q.name(), "DeepSOGM_cal");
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
}
