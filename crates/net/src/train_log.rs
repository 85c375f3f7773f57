//! The CSV logs of a training run (`log.csv` per step, `val.csv` per epoch) and the picture of
//! the curves (`curves.png`, drawn with foresee-viz: no fonts; the axes' ranges are in the CSV).
//!
//! `curves.png`: top panel, log10 of the total loss (blue) and of the propagation loss
//! (orange) against the step, between the smallest and the largest value logged; bottom
//! panel, the validation AP Total (green) and the original code's variant (purple) in [0, 1]
//! against the step; grid lines every tenth of the range.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use foresee_viz::{Canvas, Rgb, View, save_png};

use crate::data::DataResult;
use crate::data::error::io_err;

/// One step.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRow {
    /// Epoch.
    pub epoch: usize,
    /// Global step (0-based).
    pub step: u64,
    /// Total loss.
    pub loss: f32,
    /// 3D cross-entropy.
    pub ce_3d: f32,
    /// Init + merged BCE.
    pub init: f32,
    /// Propagation loss.
    pub prop: f32,
    /// Learning rate.
    pub lr: f64,
    /// Frames in the batch.
    pub frames: usize,
    /// Level-0 points in the batch.
    pub points: usize,
    /// Wall time of the step (waiting for data included), seconds.
    pub step_s: f64,
}

const HEADER: &str = "epoch,step,loss,ce_3d,init,prop,lr,frames,points,step_s";
const VAL_HEADER: &str = "epoch,step,ap_total,ap_total_original,ap_1s,ap_2s,ap_3s,recall_p04_1s,recall_p04_2s";

/// One end-of-epoch validation: the dynamic channel's APs and its recall at p > 0.4, the
/// risk threshold of the planner's inflation (ref §7.1; NaN where a step has no positive).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValRow {
    /// Epoch.
    pub epoch: usize,
    /// Global step after the epoch.
    pub step: u64,
    /// AP Total (standard).
    pub ap_total: f64,
    /// AP Total, the original code's variant.
    pub ap_total_original: f64,
    /// AP at 1, 2 and 3 s.
    pub ap_at: [f64; 3],
    /// Recall at p > 0.4 at 1 and 2 s.
    pub recall_p04: [f64; 2],
}

/// The open logs.
#[derive(Debug)]
pub struct TrainLog {
    dir: PathBuf,
    rows: Vec<(u64, f32, f32)>,
    val: Vec<(u64, f64, f64)>,
}

/// Keeps the header and the rows whose `key` column (0-based) is below `limit`.
fn truncate(path: &Path, header: &str, key: usize, limit: f64) -> DataResult<Vec<Vec<f64>>> {
    let text = if path.exists() { std::fs::read_to_string(path).map_err(io_err(path))? } else { String::new() };
    let mut kept = format!("{header}\n");
    let mut rows = Vec::new();
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        if v.get(key).is_some_and(|&k| k < limit) {
            kept += line;
            kept.push('\n');
            rows.push(v);
        }
    }
    std::fs::write(path, kept).map_err(io_err(path))?;
    Ok(rows)
}

impl TrainLog {
    /// Opens the logs in `dir`; when resuming, drops the rows written after the checkpoint
    /// (steps ≥ `step`, epochs ≥ `epoch`) so the curves continue exactly; else starts afresh.
    pub fn open(dir: &Path, step: u64, epoch: usize, resume: bool) -> DataResult<Self> {
        let (s, e) = if resume { (step as f64, epoch as f64) } else { (-1.0, -1.0) };
        let rows = truncate(&dir.join(crate::train::files::LOG), HEADER, 1, s)?;
        let val = truncate(&dir.join(crate::train::files::VAL_LOG), VAL_HEADER, 0, e)?;
        Ok(Self {
            dir: dir.into(),
            rows: rows.iter().map(|r| (r[1] as u64, r[2] as f32, r[5] as f32)).collect(),
            val: val.iter().map(|r| (r[1] as u64, r[2], r[3])).collect(),
        })
    }

    fn append(&self, name: &str, line: String) -> DataResult<()> {
        let path = self.dir.join(name);
        let mut f = std::fs::OpenOptions::new().append(true).open(&path).map_err(io_err(&path))?;
        writeln!(f, "{line}").map_err(io_err(&path))
    }

    /// Appends a step.
    pub fn push(&mut self, r: &LogRow) -> DataResult<()> {
        self.rows.push((r.step, r.loss, r.prop));
        self.append(
            crate::train::files::LOG,
            format!(
                "{},{},{},{},{},{},{},{},{},{:.4}",
                r.epoch, r.step, r.loss, r.ce_3d, r.init, r.prop, r.lr, r.frames, r.points, r.step_s
            ),
        )
    }

    /// Appends a validation result.
    pub fn push_val(&mut self, v: &ValRow) -> DataResult<()> {
        self.val.push((v.step, v.ap_total, v.ap_total_original));
        let [a1, a2, a3] = v.ap_at;
        let [r1, r2] = v.recall_p04;
        let line = format!("{},{},{},{},{a1},{a2},{a3},{r1},{r2}", v.epoch, v.step, v.ap_total, v.ap_total_original);
        self.append(crate::train::files::VAL_LOG, line)
    }

    /// Draws `curves.png`.
    pub fn plot(&self) -> DataResult<()> {
        if self.rows.is_empty() {
            return Ok(());
        }
        let last = self.rows.iter().map(|r| r.0).max().unwrap_or(1).max(1) as f64;
        let view = View { x_min: 0.0, y_min: 0.0, px_per_m: 1.0, width: 800, height: 500 };
        let mut c = Canvas::new(view, Rgb::WHITE);
        let (top, bottom) = ((270.0, 490.0), (10.0, 230.0));
        for panel in [top, bottom] {
            for k in 0..=10 {
                let y = panel.0 + (panel.1 - panel.0) * k as f64 / 10.0;
                c.line((10.0, y), (790.0, y), 1.0, Rgb([225, 225, 225]));
                let x = 10.0 + 780.0 * k as f64 / 10.0;
                c.line((x, panel.0), (x, panel.1), 1.0, Rgb([225, 225, 225]));
            }
        }
        let logs: Vec<f64> =
            self.rows.iter().flat_map(|r| [r.1, r.2]).filter(|v| *v > 0.0).map(|v| f64::from(v).log10()).collect();
        let (lo, hi) = logs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let span = (hi - lo).max(1e-6);
        let px = |step: u64| 10.0 + 780.0 * step as f64 / last;
        let mut series = |pts: Vec<(f64, f64)>, panel: (f64, f64), color: Rgb| {
            for w in pts.windows(2) {
                let y = |v: f64| panel.0 + (panel.1 - panel.0) * v;
                c.line((w[0].0, y(w[0].1)), (w[1].0, y(w[1].1)), 2.0, color);
            }
        };
        let norm = |v: f32| if v > 0.0 { (f64::from(v).log10() - lo) / span } else { 0.0 };
        series(self.rows.iter().map(|r| (px(r.0), norm(r.1))).collect(), top, Rgb([30, 90, 200]));
        series(self.rows.iter().map(|r| (px(r.0), norm(r.2))).collect(), top, Rgb([230, 140, 20]));
        let ok = |v: f64| if v.is_finite() { v } else { 0.0 };
        series(self.val.iter().map(|v| (px(v.0), ok(v.1))).collect(), bottom, Rgb([0, 160, 60]));
        series(self.val.iter().map(|v| (px(v.0), ok(v.2))).collect(), bottom, Rgb([140, 60, 180]));
        for v in &self.val {
            c.disk(px(v.0), bottom.0 + (bottom.1 - bottom.0) * ok(v.1), 3.0, Rgb([0, 160, 60]));
        }
        Ok(save_png(&self.dir.join(crate::train::files::CURVES), &c)?)
    }
}
