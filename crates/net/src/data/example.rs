//! One training example (ref §3.5): frames f, f−1, f−2 merged in the map frame, kept within
//! 8 m of the sensor, centred, grid-subsampled at 12 cm, augmented; and its SOGM labels
//! built from the 2D+t points of the frames around it, augmented alike (ref §5.2).

use foresee_io::ply::PlyReader;
use nalgebra::Point3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::error::{DataError, DataResult};
use super::session::SessionData;
use super::sogm_gt::{SogmGtConfig, SogmPoint, label_times, sogm_ground_truth};
use crate::config::NetConfig;
use crate::grid2d::Grid2d;
use crate::subsample::{Cloud, grid_subsample};

/// Data augmentation (ref §3.5.8, `common.py`). `Default` = reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AugmentConfig {
    /// Random rotation about z, θ ~ U(0, 2π). Default true.
    pub rotate: bool,
    /// Isotropic scale ~ U(`scale_min`, `scale_max`). Default 0.99.
    pub scale_min: f32,
    /// Default 1.01.
    pub scale_max: f32,
    /// Mirror x with probability 0.5 (`augment_symmetries = [True, False, False]`). Default true.
    pub mirror_x: bool,
    /// Gaussian noise on the 3D points, metres. Default 0.001.
    pub noise_std_m: f32,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        Self { rotate: true, scale_min: 0.99, scale_max: 1.01, mirror_x: true, noise_std_m: 0.001 }
    }
}

/// How examples are made from a dataset. `Default` = reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DataConfig {
    /// Frames merged into one input, the newest first (ref §3.5.1: f, f−1, f−2); must equal
    /// `backbone.in_features`. Default 3.
    pub merged_frames: usize,
    /// Points farther than this from the sensor are dropped, metres (ref §3.5.3). Default 8.
    pub radius_m: f64,
    /// Random drop above this many subsampled points (ref §3.5.7 `max_in_p`); 0 = no limit.
    /// Default 0.
    pub max_points: usize,
    /// A frame is "dynamic" (favoured by the sampler) when its 2D+t points hold more than this
    /// many dynamic points inside the SOGM grid square (ref §4.3). Default 10.
    pub min_dynamic_points: usize,
    /// Also require the reference's 1×31 opening and i−2 … i+15 persistence of the dynamic
    /// flag (ref §4.3 step 2–3); needs long sessions. Default true.
    pub reference_dynamic_selection: bool,
    /// Augmentation of training examples (never applied to validation or evaluation).
    pub augment: AugmentConfig,
    /// The label tensor (ref §5.2).
    pub sogm: SogmGtConfig,
}

impl Default for DataConfig {
    fn default() -> Self {
        Self {
            merged_frames: 3,
            radius_m: 8.0,
            max_points: 0,
            min_dynamic_points: 10,
            reference_dynamic_selection: true,
            augment: AugmentConfig::default(),
            sogm: SogmGtConfig::default(),
        }
    }
}

/// A network input with its labels.
#[derive(Clone, Debug)]
pub struct Example {
    /// `session/stamp`, for messages.
    pub name: String,
    /// Level-0 cloud, sensor-centred and augmented, with one-hot frame features and labels.
    pub cloud: Cloud,
    /// Label tensor `[n_past + 1 + steps, 3, H, W]` (see [`label_times`]); empty when the
    /// example was built without labels.
    pub sogm: Vec<f32>,
    /// The sensor position in the map frame (the grid centre), metres.
    pub centre: [f64; 3],
    /// The 2D similarity applied to the map frame after centring: `p' = (R(θ)·p) ∘ scale`.
    pub rotation_rad: f32,
    /// Per-axis scale (x negative when mirrored).
    pub scale: [f32; 3],
}

impl DataConfig {
    /// Checks the options against the network they feed.
    pub fn validate(&self, net: &NetConfig) -> DataResult<()> {
        if self.merged_frames != net.backbone.in_features || self.merged_frames == 0 {
            return Err(DataError::Option {
                field: "data.merged_frames",
                reason: format!(
                    "{} but the network reads {} frame features",
                    self.merged_frames, net.backbone.in_features
                ),
            });
        }
        if !(self.radius_m.is_finite() && self.radius_m > 0.0) {
            return Err(DataError::Option { field: "data.radius_m", reason: "must be finite and > 0".into() });
        }
        let a = &self.augment;
        if !(a.scale_min > 0.0 && a.scale_min <= a.scale_max && a.noise_std_m >= 0.0) {
            return Err(DataError::Option {
                field: "data.augment",
                reason: "need 0 < scale_min ≤ scale_max, noise ≥ 0".into(),
            });
        }
        Ok(())
    }

    /// The label time stamps for `net` (past frames, now, the future steps).
    pub fn times(&self, net: &NetConfig) -> Vec<f32> {
        label_times(self.merged_frames - 1, net.propagation.steps, net.propagation.dt_s)
    }

    /// The label horizon, seconds.
    pub fn horizon_s(net: &NetConfig) -> f64 {
        f64::from(net.propagation.dt_s) * net.propagation.steps as f64
    }
}

/// The frames whose 2D+t points make the labels of frame `f`: from f−3 until a frame at
/// least the horizon after f (ref §5.2.1). `None` when the session ends first.
pub fn label_frames(sd: &SessionData, f: usize, horizon_s: f64) -> Option<std::ops::Range<usize>> {
    let t0 = sd.stamp(f);
    let last = (f..sd.frames.len()).find(|&j| sd.stamp(j).seconds_since(t0) >= horizon_s - 1e-6)?;
    Some(f.saturating_sub(3)..last + 1)
}

/// Builds the example of frame `f`. `rng` drives the augmentation (none when `None`);
/// `with_labels` reads the point labels and builds the SOGM labels.
pub fn build_example(
    sd: &SessionData,
    f: usize,
    cfg: &DataConfig,
    net: &NetConfig,
    rng: Option<&mut ChaCha8Rng>,
    with_labels: bool,
    reader: &mut PlyReader,
) -> DataResult<Example> {
    let m = cfg.merged_frames;
    if f + 1 < m {
        return Err(sd.frame_error(f, format!("needs {} earlier frames", m - 1)));
    }
    let label_range = if with_labels {
        let h = DataConfig::horizon_s(net);
        Some(label_frames(sd, f, h).ok_or_else(|| {
            sd.frame_error(f, format!("not enough following frames for a {h:.1} s label (session ends first)"))
        })?)
    } else {
        None
    };
    let centre = sd.world_from_sensor(sd.stamp(f)).translation.vector;
    let r2 = cfg.radius_m * cfg.radius_m;
    let mut raw = Cloud { dim: m, ..Default::default() };
    for k in 0..m {
        let frame = sd.load_frame(reader, f - k, with_labels)?;
        for (i, p) in frame.points.iter().enumerate() {
            let d = p - Point3::from(centre);
            if d.norm_squared() >= r2 {
                continue;
            }
            raw.push_one_hot([d.x as f32, d.y as f32, d.z as f32], k);
            if with_labels {
                raw.labels.push(frame.labels[i]);
            }
        }
    }
    if raw.points.is_empty() {
        return Err(sd.frame_error(f, format!("no point within {} m of the sensor", cfg.radius_m)));
    }
    let mut cloud = grid_subsample(&raw, net.backbone.first_subsampling_dl_m);
    let mut local = ChaCha8Rng::seed_from_u64(0);
    let augment = rng.is_some();
    let rng = rng.unwrap_or(&mut local);
    if cfg.max_points > 0 && cloud.points.len() > cfg.max_points {
        drop_points(&mut cloud, cfg.max_points, rng);
    }
    let (theta, scale) = if augment { draw_augmentation(&cfg.augment, rng) } else { (0.0, [1.0; 3]) };
    let (c, s) = (theta.cos(), theta.sin());
    let tf = |x: f32, y: f32| [(c * x - s * y) * scale[0], (s * x + c * y) * scale[1]];
    let noise = Normal::new(0.0f32, cfg.augment.noise_std_m.max(0.0)).ok();
    for p in &mut cloud.points {
        let [x, y] = tf(p[0], p[1]);
        *p = [x, y, p[2] * scale[2]];
        if let (true, Some(n)) = (augment && cfg.augment.noise_std_m > 0.0, &noise) {
            for v in p.iter_mut() {
                *v += n.sample(rng);
            }
        }
    }
    let mut sogm = Vec::new();
    if let Some(range) = label_range {
        let base = sd.stamp(f).as_secs_f64();
        let mut pts = Vec::new();
        for j in range {
            for q in sd.load_collisions(j)? {
                let [x, y] = tf((q.xy[0] - centre.x) as f32, (q.xy[1] - centre.y) as f32);
                pts.push(SogmPoint { xy: [x, y], t_s: (q.t_s - base) as f32, label: q.label });
            }
        }
        sogm = sogm_ground_truth(&pts, &cfg.times(net), &Grid2d::from_config(&net.grid), &cfg.sogm);
    }
    Ok(Example {
        name: format!("{}/{}", sd.name(), sd.stamp(f)),
        cloud,
        sogm,
        centre: [centre.x, centre.y, centre.z],
        rotation_rad: theta,
        scale,
    })
}

fn draw_augmentation(a: &AugmentConfig, rng: &mut ChaCha8Rng) -> (f32, [f32; 3]) {
    let theta = if a.rotate { rng.random::<f32>() * std::f32::consts::TAU } else { 0.0 };
    let s = a.scale_min + rng.random::<f32>() * (a.scale_max - a.scale_min);
    let mirror = a.mirror_x && rng.random::<bool>();
    (theta, [if mirror { -s } else { s }, s, s])
}

/// Keeps `keep` points drawn at random (order preserved).
fn drop_points(cloud: &mut Cloud, keep: usize, rng: &mut ChaCha8Rng) {
    let n = cloud.points.len();
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..keep {
        let j = i + (rng.random::<u64>() % (n - i) as u64) as usize;
        idx.swap(i, j);
    }
    let mut chosen = idx[..keep].to_vec();
    chosen.sort_unstable();
    let d = cloud.dim;
    cloud.points = chosen.iter().map(|&i| cloud.points[i]).collect();
    cloud.features = chosen.iter().flat_map(|&i| cloud.features[i * d..(i + 1) * d].to_vec()).collect();
    if !cloud.labels.is_empty() {
        cloud.labels = chosen.iter().map(|&i| cloud.labels[i]).collect();
    }
}

/// The online input (ref §3.5 "Online", with the training's 0.12 m re-subsampling): the
/// newest-first `frames`, already aligned in the map frame, cropped to `radius_m` around
/// `centre`, one-hot frame features, centred and grid-subsampled. No labels, no augmentation.
pub fn online_cloud(frames: &[&[[f64; 3]]], centre: [f64; 3], cfg: &DataConfig, net: &NetConfig) -> Cloud {
    let m = frames.len();
    let r2 = cfg.radius_m * cfg.radius_m;
    let mut raw = Cloud { dim: m, ..Default::default() };
    for (k, frame) in frames.iter().enumerate() {
        for p in frame.iter() {
            let d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r2 {
                raw.push_one_hot([d[0] as f32, d[1] as f32, d[2] as f32], k);
            }
        }
    }
    grid_subsample(&raw, net.backbone.first_subsampling_dl_m)
}
