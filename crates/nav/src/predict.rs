//! The prediction sources of paper §VI-B and the 250 ms delay line every SOGM goes through.
//!
//! Every source makes SOGMs of 40 layers × 0.1 s on the 95 × 95 × 0.12 m window around the
//! robot ([`crate::grid::SogmWindow`]); layer j predicts `stamp + (j + 1)·0.1 s`. The
//! static channels are shared by all SOGM sources (reference §9.3, `gt_sogm.py`):
//! permanent = the world's walls, doors and pillars rasterised; movable = the current
//! frame's points labelled table, chair or still person with 0.2 < z < 1.2 m.

use crate::NavError;
use crate::config::PredictionConfig;
use crate::crowd_record::CrowdRecord;
use crate::grid::{SogmWindow, StaticRaster, copy_layer0};
use crate::observe::ObservedFrame;
use foresee_core::{SimCategory, Stamp};
use foresee_sim::ActorState;
use foresee_sogm::raster::rasterize_disk;
use foresee_sogm::{Frame, Predictor, Sogm, SogmClass};
use std::collections::VecDeque;
use std::fmt;
use std::sync::Arc;

/// What a prediction source gets at each lidar frame.
#[derive(Debug, Clone, Copy)]
pub struct PredictInput<'a> {
    /// Frame stamp, s (simulated time of the frame's first column).
    pub stamp_s: f64,
    /// The robot's (estimated) position at the stamp, world m.
    pub robot_xy: [f64; 2],
    /// The robot's (estimated) heading at the stamp, rad.
    pub robot_yaw_rad: f64,
    /// The lidar's (estimated) position at the stamp, world m (the network's grid centre).
    pub sensor_xyz: [f64; 3],
    /// The frame's points in the world frame: those between the floor band and the top of
    /// the obstacle band, or every point for sources that ask for it
    /// ([`crate::Source::needs_full_frames`]).
    pub frame: &'a ObservedFrame,
    /// The true actors at the stamp (ground-truth access for the LinSOGM baseline).
    pub actors: &'a [ActorState],
}

/// A source of SOGMs in the closed loop, called once per lidar frame: a baseline, or a
/// [`Predictor`] from lidar frames wrapped in [`DeepSogm`].
pub trait PredictionSource: Send {
    /// The method name (for reports).
    fn name(&self) -> &str;
    /// The SOGM predicted from this frame, or `None` (NoPreds, or no prediction now).
    fn predict(&mut self, input: &PredictInput<'_>) -> Option<Sogm>;
}

/// Builds the static channels shared by the SOGM sources.
#[derive(Debug, Clone)]
pub struct StaticChannels {
    cfg: PredictionConfig,
    raster: Arc<StaticRaster>,
}

impl StaticChannels {
    /// From the prediction parameters and the world's permanent raster.
    pub fn new(cfg: PredictionConfig, raster: Arc<StaticRaster>) -> StaticChannels {
        StaticChannels { cfg, raster }
    }

    /// The parameters.
    pub fn config(&self) -> &PredictionConfig {
        &self.cfg
    }

    /// A SOGM with only the static channels filled (all layers), and its window.
    pub fn sogm(&self, input: &PredictInput<'_>) -> (Sogm, SogmWindow) {
        let g = &self.cfg.geometry;
        let window = SogmWindow::around(input.robot_xy, g, self.cfg.corner_offset_m);
        let mut sogm = window.zeros(Stamp::from_secs_f64(input.stamp_s), g);
        self.raster.fill_permanent(&mut sogm, &window);
        let [z0, z1] = self.cfg.static_z_m;
        let n = window.cells;
        let movable = sogm.layer_mut(0, SogmClass::Movable);
        let f = input.frame;
        for ((p, &z), &c) in f.xy.iter().zip(&f.z).zip(&f.category) {
            let is_movable = matches!(c, SimCategory::Table | SimCategory::Chair | SimCategory::StillPerson);
            if !is_movable || f64::from(z) <= z0 || f64::from(z) >= z1 {
                continue;
            }
            if let Some((r, col)) = window.cell_of(f64::from(p[0]), f64::from(p[1])) {
                movable[r * n + col] = 1.0;
            }
        }
        copy_layer0(&mut sogm, SogmClass::Movable);
        (sogm, window)
    }
}

/// NoPreds: no SOGM (the planner uses the lidar frame's obstacle points).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoPreds;

impl PredictionSource for NoPreds {
    fn name(&self) -> &str {
        "NoPreds"
    }
    fn predict(&mut self, _input: &PredictInput<'_>) -> Option<Sogm> {
        None
    }
}

/// IgnoreDyn: the static channels only (Thomas et al. 2021).
#[derive(Debug, Clone)]
pub struct IgnoreDyn(pub StaticChannels);

impl PredictionSource for IgnoreDyn {
    fn name(&self) -> &str {
        "IgnoreDyn"
    }
    fn predict(&mut self, input: &PredictInput<'_>) -> Option<Sogm> {
        Some(self.0.sogm(input).0)
    }
}

/// LinSOGM: each actor's current velocity extrapolated linearly over the horizon, as
/// disks of `actor_radius_m`.
#[derive(Debug, Clone)]
pub struct LinSogm(pub StaticChannels);

impl PredictionSource for LinSogm {
    fn name(&self) -> &str {
        "LinSOGM"
    }
    fn predict(&mut self, input: &PredictInput<'_>) -> Option<Sogm> {
        let (mut sogm, window) = self.0.sogm(input);
        let plane = window.plane();
        let r = self.0.cfg.actor_radius_m;
        for t in 0..sogm.t_steps {
            let dt = sogm.t0_s + t as f64 * sogm.dt_s;
            let layer = sogm.layer_mut(t, SogmClass::Dynamic);
            for a in input.actors {
                let p = a.position + a.velocity * dt;
                rasterize_disk(layer, &plane, p.x, p.y, r);
            }
        }
        Some(sogm)
    }
}

/// GtSOGM: the true future of the replayed crowd, as disks of `actor_radius_m`.
#[derive(Debug, Clone)]
pub struct GtSogm {
    /// Static channels.
    pub statics: StaticChannels,
    /// The replayed crowd.
    pub record: Arc<CrowdRecord>,
}

impl PredictionSource for GtSogm {
    fn name(&self) -> &str {
        "GtSOGM"
    }
    fn predict(&mut self, input: &PredictInput<'_>) -> Option<Sogm> {
        let (mut sogm, window) = self.statics.sogm(input);
        let plane = window.plane();
        let r = self.statics.cfg.actor_radius_m;
        for t in 0..sogm.t_steps {
            let at = input.stamp_s + sogm.t0_s + t as f64 * sogm.dt_s;
            let layer = sogm.layer_mut(t, SogmClass::Dynamic);
            for i in 0..self.record.actors() {
                if let Some([x, y]) = self.record.position_at(i, at) {
                    rasterize_disk(layer, &plane, x, y, r);
                }
            }
        }
        Some(sogm)
    }
}

/// DeepSOGM: a [`Predictor`] from lidar frames (the trained network) in the closed loop.
///
/// Each frame of the run (every point, in the world frame as the localization places it)
/// goes into a buffer of the last [`Predictor::frames_needed`]; every `every`-th frame after
/// the buffer is full, the predictor runs and the dynamic channel of its sensor-centred SOGM
/// is resampled (bilinear) onto the navigation's world-aligned window. Both grids are 0.12 m
/// and axis-aligned, so this is a sub-cell shift. The static channels come from the same
/// [`StaticChannels`] as IgnoreDyn, LinSOGM and GtSOGM, so the methods differ only in how they
/// predict the people.
pub struct DeepSogm {
    predictor: Box<dyn Predictor>,
    statics: StaticChannels,
    every: usize,
    frames: VecDeque<(Stamp, [f64; 3], Vec<[f64; 3]>)>,
    seen: usize,
}

impl DeepSogm {
    /// A source running `predictor` every `every` frames (1: every frame). `producer` names
    /// where the predictor comes from (a checkpoint folder) in the error returned when its
    /// geometry is not the navigation's (`statics.config().geometry`).
    pub fn new(
        predictor: Box<dyn Predictor>,
        statics: StaticChannels,
        every: usize,
        producer: &str,
    ) -> Result<DeepSogm, NavError> {
        predictor.geometry().check_matches(&statics.config().geometry, producer, "navigation config")?;
        Ok(DeepSogm { predictor, statics, every: every.max(1), frames: VecDeque::new(), seen: 0 })
    }
}

impl fmt::Debug for DeepSogm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("DeepSogm").field("predictor", &self.predictor.name()).finish_non_exhaustive()
    }
}

impl PredictionSource for DeepSogm {
    fn name(&self) -> &str {
        self.predictor.name()
    }

    fn predict(&mut self, input: &PredictInput<'_>) -> Option<Sogm> {
        let f = input.frame;
        let stamp = Stamp::from_secs_f64(input.stamp_s);
        let pts: Vec<[f64; 3]> =
            f.xy.iter().zip(&f.z).map(|(p, &z)| [f64::from(p[0]), f64::from(p[1]), f64::from(z)]).collect();
        let needed = self.predictor.frames_needed();
        self.frames.push_front((stamp, input.sensor_xyz, pts));
        self.frames.truncate(needed);
        self.seen += 1;
        if self.frames.len() < needed || !(self.seen - 1).is_multiple_of(self.every) {
            return None;
        }
        let frames: Vec<Frame<'_>> = self
            .frames
            .iter()
            .map(|(stamp, sensor_xyz, points)| Frame { stamp: *stamp, sensor_xyz: *sensor_xyz, points })
            .collect();
        // A failed prediction (e.g. an empty frame) means none this frame; the planner's age
        // limit stops the robot if they keep failing.
        let prediction = match self.predictor.predict(&frames) {
            Ok(p) => p,
            Err(e) => {
                log::debug!("{} at {:.2} s: {e}", self.predictor.name(), input.stamp_s);
                return None;
            }
        };
        let (mut sogm, _) = self.statics.sogm(input);
        if let Err(e) = prediction.paste_into(SogmClass::Dynamic, &mut sogm) {
            log::warn!("{} at {:.2} s: {e}", self.predictor.name(), input.stamp_s);
            return None;
        }
        Some(sogm)
    }
}

/// Holds results until `delay_s` after their stamp (paper §VI-B: "we enforce the same
/// 250ms delay for the methods using SOGMs").
#[derive(Debug, Clone)]
pub struct DelayLine<T> {
    delay_s: f64,
    queue: VecDeque<(f64, T)>,
}

impl<T> DelayLine<T> {
    /// An empty line of `delay_s`.
    pub fn new(delay_s: f64) -> DelayLine<T> {
        DelayLine { delay_s, queue: VecDeque::new() }
    }

    /// Adds the result computed from data stamped `stamp_s` (stamps must not decrease).
    pub fn push(&mut self, stamp_s: f64, item: T) {
        self.queue.push_back((stamp_s, item));
    }

    /// The newest result released by `now_s` (stamp + delay ≤ now, 1 µs tolerance), with
    /// its stamp; older ones are dropped.
    pub fn latest(&mut self, now_s: f64) -> Option<(f64, &T)> {
        let released = |s: f64| s + self.delay_s <= now_s + 1e-6;
        while self.queue.len() >= 2 && released(self.queue[1].0) {
            self.queue.pop_front();
        }
        self.queue.front().filter(|(s, _)| released(*s)).map(|(s, t)| (*s, t))
    }
}
