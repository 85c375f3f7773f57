//! `predict`: SOGMs and 3D labels for the frames of a session, as `.npy` arrays and pictures
//! in the paper's style (Fig. 6): the dynamic predictions of all time steps coloured from red
//! (now) to yellow (the horizon), the label's dynamic contour in green.
//!
//! Files per frame `<stamp>` in the output folder:
//! * `sogm/<stamp>.npy`: f32 `[T + 1, 3, H, W]` probabilities, index 0 = the current
//!   occupancy (init head), index k = t = k·dt; channels permanent, movable, dynamic; rows = y,
//!   columns = x of the sensor-centred, map-aligned grid (cell centre `(i − (H−1)/2)·dl`);
//! * `labels/<stamp>.npy`: u8 `[N]` predicted labels 1..=4 of the level-0 input points;
//! * `points/<stamp>.npy`: f32 `[N, 3]` those points, metres, sensor-centred, map-aligned;
//! * `png/<stamp>.png`; and `sogm.gif` over all frames written.

use std::path::{Path, PathBuf};

use foresee_core::Stamp;
use foresee_io::ply::PlyReader;
use foresee_viz::color::time_color;
use foresee_viz::{Canvas, Rgb, View, save_gif, save_png};

use crate::data::error::io_err;
use crate::data::{DataConfig, DataError, DataResult, SessionData, build_example, label_frames};
use crate::fast::FastNet;
use crate::grid2d::Grid2d;
use crate::infer::Prediction;
use crate::model::SogmNet;
use crate::npy::write_npy;
use crate::subsample::Cloud;

/// Options of [`predict_session`].
#[derive(Clone, Debug)]
pub struct PredictOptions {
    /// Only this frame (all frames with enough earlier ones when `None`).
    pub frame: Option<Stamp>,
    /// Only the frames within this span, seconds from the session's first frame (with
    /// `frame = None`).
    pub span_s: Option<[f64; 2]>,
    /// Output folder.
    pub out: PathBuf,
    /// Pixels per grid cell in the pictures.
    pub px_per_cell: u32,
    /// GIF frame delay, centiseconds.
    pub gif_delay_cs: u16,
}

/// What was written.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PredictSummary {
    /// Frames predicted.
    pub frames: usize,
    /// Of those, frames with a label contour.
    pub with_labels: usize,
    /// The GIF, when written.
    pub gif: Option<PathBuf>,
}

/// Predicts the frames of `sd` with `model` (inference mode). `tick(done, total)` reports.
pub fn predict_session(
    model: &SogmNet,
    sd: &SessionData,
    data: &DataConfig,
    opts: &PredictOptions,
    tick: &mut dyn FnMut(usize, usize),
) -> DataResult<PredictSummary> {
    let net = &model.config;
    let first = data.merged_frames - 1;
    let frames: Vec<usize> = match opts.frame {
        None => {
            let t0 = sd.frames.first().map(|e| e.stamp);
            (first..sd.frames.len())
                .filter(|&f| match (opts.span_s, t0) {
                    (Some([a, b]), Some(t0)) => (a..=b).contains(&sd.frames[f].stamp.seconds_since(t0)),
                    _ => true,
                })
                .collect()
        }
        Some(s) => {
            let f = sd.frames.iter().position(|e| e.stamp == s).ok_or_else(|| DataError::Frame {
                session: sd.name().into(),
                stamp: s.to_string(),
                reason: "no such frame".into(),
            })?;
            if f < first {
                return Err(sd.frame_error(f, format!("needs {first} earlier frames")));
            }
            vec![f]
        }
    };
    for d in ["sogm", "labels", "points", "png"] {
        let p = opts.out.join(d);
        std::fs::create_dir_all(&p).map_err(io_err(&p))?;
    }
    let annotated = sd.require_annotations().is_ok();
    let horizon = DataConfig::horizon_s(net);
    let grid = Grid2d::from_config(&net.grid);
    let fast = FastNet::new(model);
    let mut reader = PlyReader::new();
    let mut summary = PredictSummary::default();
    let mut pictures = Vec::new();
    for (done, &f) in frames.iter().enumerate() {
        let with_labels = annotated && label_frames(sd, f, horizon).is_some();
        let ex = build_example(sd, f, data, net, None, with_labels, &mut reader)?;
        let p = fast.predict_clouds(std::slice::from_ref(&ex.cloud))?.remove(0);
        let stem = sd.stamp(f).to_string();
        let (t, g) = (net.propagation.steps, grid.size);
        let mut sogm = p.now.clone();
        sogm.extend_from_slice(&p.future);
        let w = |dir: &str, path: PathBuf, r: std::io::Result<()>| {
            r.map_err(|cause| DataError::Io { path: opts.out.join(dir).join(path), cause })
        };
        w(
            "sogm",
            format!("{stem}.npy").into(),
            write_npy(&opts.out.join("sogm").join(format!("{stem}.npy")), &sogm, &[t + 1, 3, g, g]),
        )?;
        let n = ex.cloud.points.len();
        w(
            "labels",
            format!("{stem}.npy").into(),
            write_npy(&opts.out.join("labels").join(format!("{stem}.npy")), &p.labels_3d, &[n]),
        )?;
        let pts: Vec<f32> = ex.cloud.points.iter().flatten().copied().collect();
        w(
            "points",
            format!("{stem}.npy").into(),
            write_npy(&opts.out.join("points").join(format!("{stem}.npy")), &pts, &[n, 3]),
        )?;
        let label_dyn = with_labels.then(|| {
            let plane = g * g;
            let n_past = data.merged_frames - 1;
            (0..plane)
                .map(|c| (n_past + 1..n_past + 1 + t).any(|k| ex.sogm[(k * 3 + 2) * plane + c] > 0.01))
                .collect::<Vec<bool>>()
        });
        let canvas = sogm_picture(&grid, &ex.cloud, &p, label_dyn.as_deref(), opts.px_per_cell);
        save_png(&opts.out.join("png").join(format!("{stem}.png")), &canvas)?;
        pictures.push(canvas);
        summary.frames += 1;
        summary.with_labels += usize::from(with_labels);
        tick(done + 1, frames.len());
    }
    if pictures.len() > 1 {
        let gif = opts.out.join("sogm.gif");
        save_gif(&gif, &pictures, opts.gif_delay_cs)?;
        summary.gif = Some(gif);
    }
    Ok(summary)
}

/// Fills cell (row, col) with `c` at opacity `alpha`.
fn fill_cell(canvas: &mut Canvas, grid: &Grid2d, row: usize, col: usize, c: Rgb, alpha: f32) {
    let [x, y] = grid.cell_centre(row, col);
    let h = f64::from(grid.cell_m) / 2.0;
    let (u0, v0) = canvas.view.to_px(f64::from(x) - h, f64::from(y) + h);
    let (u1, v1) = canvas.view.to_px(f64::from(x) + h, f64::from(y) - h);
    for v in v0.round() as i64..v1.round() as i64 {
        for u in u0.round() as i64..u1.round() as i64 {
            canvas.blend(u, v, c, alpha);
        }
    }
}

/// The paper-style picture of one prediction: the newest frame's points in grey, the
/// predicted permanent occupancy in dark grey, the dynamic probabilities of every step from
/// the horizon (yellow) to now (red) on top, and the label's dynamic cells outlined in green.
pub fn sogm_picture(
    grid: &Grid2d,
    cloud: &Cloud,
    p: &Prediction,
    label_dyn: Option<&[bool]>,
    px_per_cell: u32,
) -> Canvas {
    let n = grid.size;
    let half = f64::from(grid.cell_m) * n as f64 / 2.0;
    let px_per_m = f64::from(px_per_cell) / f64::from(grid.cell_m);
    let side = (px_per_cell as usize * n) as u32;
    let view = View { x_min: -half, y_min: -half, px_per_m, width: side, height: side };
    let mut canvas = Canvas::new(view, Rgb::WHITE);
    let plane = n * n;
    for c in 0..plane {
        if p.now[c] > 0.5 {
            fill_cell(&mut canvas, grid, c / n, c % n, Rgb::WALL, 0.6 * p.now[c]);
        }
    }
    for (i, q) in cloud.points.iter().enumerate() {
        if cloud.features.get(i * cloud.dim).copied().unwrap_or(1.0) > 0.5 {
            canvas.point(f64::from(q[0]), f64::from(q[1]), 1, Rgb([170, 170, 170]));
        }
    }
    let steps = p.future.len() / (3 * plane);
    for k in (0..steps).rev() {
        let color = time_color(k as f32 / (steps.max(2) - 1) as f32);
        for c in 0..plane {
            let v = p.future[(k * 3 + 2) * plane + c];
            if v > 0.1 {
                fill_cell(&mut canvas, grid, c / n, c % n, color, v.min(1.0));
            }
        }
    }
    if let Some(mask) = label_dyn {
        let h = f64::from(grid.cell_m) / 2.0;
        for row in 0..n {
            for col in 0..n {
                if !mask[row * n + col] {
                    continue;
                }
                let [x, y] = grid.cell_centre(row, col);
                let (x, y) = (f64::from(x), f64::from(y));
                let out = |r: i64, c: i64| {
                    r < 0 || c < 0 || r >= n as i64 || c >= n as i64 || !mask[r as usize * n + c as usize]
                };
                let (r, c) = (row as i64, col as i64);
                let edges = [
                    (out(r, c - 1), (x - h, y - h), (x - h, y + h)),
                    (out(r, c + 1), (x + h, y - h), (x + h, y + h)),
                    (out(r - 1, c), (x - h, y - h), (x + h, y - h)),
                    (out(r + 1, c), (x - h, y + h), (x + h, y + h)),
                ];
                for (is_edge, a, b) in edges {
                    if is_edge {
                        canvas.line(a, b, 1.5, Rgb::GREEN);
                    }
                }
            }
        }
    }
    canvas
}

/// The data config saved with a training run in `dir` (`train_config.toml`), else defaults.
pub fn data_config_of(dir: &Path) -> DataResult<DataConfig> {
    let path = dir.join(crate::train::files::CONFIG);
    if !path.exists() {
        return Ok(DataConfig::default());
    }
    let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
    Ok(crate::train_config::TrainConfig::from_toml(&text, &path)?.data)
}
