//! The trained network as a [`foresee_sogm::Predictor`]: the last frames merged around the
//! lidar exactly as at training time ([`online_cloud`]: 8 m crop, one-hot frame features,
//! grid subsampling), the network's SOGM on the sensor-centred grid, optionally scaled by a
//! [`Calibration`] (`DeepSOGM_cal`). Runs on the host inference engine ([`FastNet`]) or on
//! burn's forward pass ([`crate::infer`]); both give the same probabilities to rounding.

use std::path::Path;
use std::sync::Arc;

use burn::module::Module;
use burn::prelude::Device;
use foresee_sogm::{CentredSogm, Frame, PredictError, Predictor, SogmGeometry};

use crate::calibrate::Calibration;
use crate::checkpoint::{load_checkpoint, read_meta};
use crate::data::DataConfig;
use crate::data::error::DataResult;
use crate::data::example::online_cloud;
use crate::fast::FastNet;
use crate::infer::Prediction;
use crate::train::files;
use crate::{NetConfig, Result, SogmNet};

/// Which forward pass a [`NetPredictor`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// The host inference engine (the default: about 1.6 times faster than burn's on a CPU).
    Host,
    /// burn's forward pass (the reference).
    Burn,
}

enum Forward {
    Host(Box<FastNet>),
    Burn(Box<SogmNet>),
}

/// The network predictor.
pub struct NetPredictor {
    forward: Forward,
    config: NetConfig,
    data: DataConfig,
    calibration: Option<Arc<Calibration>>,
}

impl std::fmt::Debug for NetPredictor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NetPredictor")
            .field("preset", &self.config.preset)
            .field("calibrated", &self.calibration.is_some())
            .finish_non_exhaustive()
    }
}

/// The weights of a training folder (`model.bpk` / `model.json`, checked against their digest),
/// with the configuration the checkpoint names.
pub fn load_trained(dir: &Path) -> Result<SogmNet> {
    let stem = dir.join(files::MODEL);
    let meta = read_meta(&stem)?;
    let model = meta.config.init(&Device::flex())?;
    Ok(load_checkpoint(model, &stem)?.valid())
}

impl NetPredictor {
    /// A predictor of `model`, merging frames as `data` says.
    pub fn new(model: SogmNet, data: DataConfig, engine: Engine) -> NetPredictor {
        let config = model.config.clone();
        let forward = match engine {
            Engine::Host => Forward::Host(Box::new(FastNet::new(&model))),
            Engine::Burn => Forward::Burn(Box::new(model)),
        };
        NetPredictor { forward, config, data, calibration: None }
    }

    /// The predictor of a training folder: its weights and the data configuration it was
    /// trained with.
    pub fn load(dir: &Path, engine: Engine) -> DataResult<NetPredictor> {
        let model = load_trained(dir)?;
        let data = crate::predict::data_config_of(dir)?;
        Ok(NetPredictor::new(model, data, engine))
    }

    /// Scales the dynamic channel by `calibration`'s per-step gains (`DeepSOGM_cal`).
    pub fn with_calibration(mut self, calibration: Arc<Calibration>) -> NetPredictor {
        self.calibration = Some(calibration);
        self
    }

    /// The network's configuration.
    pub fn config(&self) -> &NetConfig {
        &self.config
    }
}

impl Predictor for NetPredictor {
    fn name(&self) -> &str {
        if self.calibration.is_some() { "DeepSOGM_cal" } else { "DeepSOGM" }
    }

    fn geometry(&self) -> SogmGeometry {
        self.config.geometry()
    }

    fn frames_needed(&self) -> usize {
        self.data.merged_frames
    }

    fn predict(&mut self, frames: &[Frame<'_>]) -> std::result::Result<CentredSogm, PredictError> {
        let needed = self.frames_needed();
        if frames.len() < needed {
            return Err(PredictError::TooFewFrames { needed, got: frames.len() });
        }
        let newest = &frames[0];
        let refs: Vec<&[[f64; 3]]> = frames[..needed].iter().map(|f| f.points).collect();
        let cloud = online_cloud(&refs, newest.sensor_xyz, &self.data, &self.config);
        let clouds = std::slice::from_ref(&cloud);
        let out = match &self.forward {
            Forward::Host(net) => net.predict_clouds(clouds),
            Forward::Burn(model) => crate::infer::predict_clouds(model, clouds),
        };
        let Prediction { mut future, .. } = out
            .map_err(|e| PredictError::Model(Box::new(e)))?
            .into_iter()
            .next()
            .ok_or_else(|| PredictError::Model("the network returned no prediction".into()))?;
        let geometry = self.geometry();
        if let Some(c) = &self.calibration {
            c.apply(&mut future, geometry.cells * geometry.cells);
        }
        let centre_xy = [newest.sensor_xyz[0], newest.sensor_xyz[1]];
        Ok(CentredSogm { stamp: newest.stamp, centre_xy, geometry, data: future })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foresee_core::Stamp;

    /// A floor and a wall around the sensor at `(2, −1)`, slightly different in each frame.
    fn frame_points(k: usize) -> Vec<[f64; 3]> {
        let mut pts = Vec::new();
        for i in 0..30 {
            for j in 0..30 {
                pts.push([2.0 - 3.0 + 0.2 * i as f64, -1.0 - 3.0 + 0.2 * j as f64, 0.0]);
            }
            pts.push([2.0 + 1.5, -1.0 - 3.0 + 0.2 * i as f64, 0.05 * (i % 20) as f64]);
            pts.push([2.0 + 0.5 + 0.05 * k as f64, -1.0, 0.04 * i as f64]);
        }
        pts
    }

    /// The host engine and burn's forward give the same SOGM to rounding; the prediction
    /// carries the network's geometry, the newest frame's stamp and the sensor as its centre.
    #[test]
    fn host_and_burn_predictors_agree() {
        let cfg = NetConfig::tiny();
        let model = cfg.init(&Device::flex()).unwrap();
        let points: Vec<Vec<[f64; 3]>> = (0..3).map(frame_points).collect();
        let frames: Vec<Frame<'_>> = (0..3)
            .map(|k| Frame {
                stamp: Stamp::from_secs_f64(1.0 - 0.1 * k as f64),
                sensor_xyz: [2.0, -1.0, 0.6],
                points: &points[k],
            })
            .collect();
        let mut host = NetPredictor::new(model.clone(), DataConfig::default(), Engine::Host);
        let mut burn = NetPredictor::new(model, DataConfig::default(), Engine::Burn);
        assert_eq!(host.frames_needed(), 3);
        assert!(matches!(host.predict(&frames[..2]), Err(PredictError::TooFewFrames { needed: 3, got: 2 })));
        let (h, b) = (host.predict(&frames).unwrap(), burn.predict(&frames).unwrap());
        h.validate().unwrap();
        assert_eq!(h.geometry, cfg.geometry());
        assert_eq!((h.geometry.cells, h.geometry.t_steps), (16, 4));
        assert_eq!(h.stamp, Stamp::from_secs_f64(1.0));
        assert_eq!(h.centre_xy, [2.0, -1.0]);
        assert_eq!(h.data.len(), b.data.len());
        let worst = h.data.iter().zip(&b.data).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "host and burn differ by {worst}");
        assert!(h.data.iter().all(|v| (0.0..=1.0).contains(v)));
    }
}
