//! The CSV logs of a training run (`log.csv` per step, `val.csv` per epoch) and the picture of
//! the curves (`curves.png`, drawn with foresee-viz and its bitmap font).
//!
//! `curves.png`: top panel, the total loss (blue), the propagation loss (orange) and the 3D
//! segmentation cross-entropy (red) against the step on a log scale, between the smallest and
//! the largest value logged (the 3D loss is small beside the propagation loss, so the total
//! hides a divergence of the 3D head; on a log scale it shows); bottom panel,
//! the validation AP Total (green, a dot per validation) and the original code's variant
//! (purple) in %, from 0 to 1.1 × the best value; tick labels on both axes, a title and a
//! legend on each panel.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use foresee_viz::font::{draw_text, fmt_tick, text_width, tick_step};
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
    /// (step, total loss, propagation loss, 3D cross-entropy).
    rows: Vec<(u64, f32, f32, f32)>,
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
            rows: rows.iter().map(|r| (r[1] as u64, r[2] as f32, r[5] as f32, r[3] as f32)).collect(),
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
        self.rows.push((r.step, r.loss, r.prop, r.ce_3d));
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
        Ok(save_png(&self.dir.join(crate::train::files::CURVES), &self.figure())?)
    }

    /// The picture of the curves (see the module's documentation).
    pub fn figure(&self) -> Canvas {
        const BLUE: Rgb = Rgb([30, 90, 200]);
        const ORANGE: Rgb = Rgb([230, 140, 20]);
        const GREEN: Rgb = Rgb([0, 160, 60]);
        const PURPLE: Rgb = Rgb([140, 60, 180]);
        const RED: Rgb = Rgb([200, 40, 40]);
        let last = self.rows.iter().map(|r| r.0).chain(self.val.iter().map(|v| v.0)).max().unwrap_or(1).max(1);
        let mut c = Canvas::new(View { x_min: 0.0, y_min: 0.0, px_per_m: 1.0, width: W, height: H }, Rgb::WHITE);
        let logs: Vec<f64> =
            self.rows.iter().flat_map(|r| [r.1, r.2, r.3]).filter(|v| *v > 0.0).map(|v| f64::from(v).log10()).collect();
        let (lo, hi) = logs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let (lo, hi) = if lo.is_finite() { (lo, hi.max(lo + 1e-3)) } else { (0.0, 1.0) };
        let loss = Panel { top: 40, range: (lo, hi) };
        let aps = self.val.iter().flat_map(|v| [v.1, v.2]).filter(|v| v.is_finite());
        let ap_hi = (100.0 * aps.fold(0.0f64, f64::max) * 1.1).clamp(1.0, 100.0);
        let ap = Panel { top: 330, range: (0.0, ap_hi) };
        loss.axes(
            &mut c,
            last,
            &[("LOSS (LOG SCALE): TOTAL", BLUE), ("PROPAGATION", ORANGE), ("3D SEGMENTATION", RED)],
            |t| {
                let v = 10f64.powf(t);
                if v >= 100.0 {
                    format!("{v:.0}")
                } else if v >= 1.0 {
                    format!("{v:.2}")
                } else {
                    format!("{v:.3}")
                }
            },
        );
        ap.axes(&mut c, last, &[("VALIDATION AP TOTAL (%)", GREEN), ("ORIGINAL VARIANT", PURPLE)], |t| {
            fmt_tick(t, tick_step(ap_hi))
        });
        let log10 = |v: f32| if v > 0.0 { f64::from(v).log10() } else { lo };
        loss.series(&mut c, last, self.rows.iter().map(|r| (r.0, log10(r.1))), BLUE);
        loss.series(&mut c, last, self.rows.iter().map(|r| (r.0, log10(r.2))), ORANGE);
        loss.series(&mut c, last, self.rows.iter().map(|r| (r.0, log10(r.3))), RED);
        let pct = |v: f64| if v.is_finite() { 100.0 * v } else { 0.0 };
        ap.series(&mut c, last, self.val.iter().map(|v| (v.0, pct(v.1))), GREEN);
        ap.series(&mut c, last, self.val.iter().map(|v| (v.0, pct(v.2))), PURPLE);
        for v in &self.val {
            let (x, y) = ap.at(last, v.0, pct(v.1));
            c.disk(x, f64::from(H) - y, 3.0, GREEN);
        }
        draw_text(
            &mut c,
            LEFT + (RIGHT - LEFT) / 2 - text_width("STEP", 1) / 2,
            i64::from(H) - 14,
            "STEP",
            1,
            Rgb::BLACK,
        );
        c
    }
}

/// Size of `curves.png` and the horizontal extent of its panels, pixels.
const W: u32 = 860;
const H: u32 = 580;
const LEFT: i64 = 70;
const RIGHT: i64 = 840;
const PANEL_H: i64 = 200;

/// One panel of `curves.png`: its top row and its value range.
struct Panel {
    top: i64,
    range: (f64, f64),
}

impl Panel {
    /// Pixel (column, row) of `value` at `step`.
    fn at(&self, last: u64, step: u64, value: f64) -> (f64, f64) {
        let x = LEFT as f64 + (RIGHT - LEFT) as f64 * step as f64 / last as f64;
        let f = ((value - self.range.0) / (self.range.1 - self.range.0)).clamp(0.0, 1.0);
        (x, (self.top + PANEL_H) as f64 - PANEL_H as f64 * f)
    }

    /// Polyline of a series (`c.line` takes y upwards: rows are flipped).
    fn series(&self, c: &mut Canvas, last: u64, pts: impl Iterator<Item = (u64, f64)>, color: Rgb) {
        let pts: Vec<(f64, f64)> = pts.map(|(s, v)| self.at(last, s, v)).collect();
        for w in pts.windows(2) {
            c.line((w[0].0, f64::from(H) - w[0].1), (w[1].0, f64::from(H) - w[1].1), 2.0, color);
        }
    }

    /// Frame, grid, tick labels on both axes, and the title with the series' legend.
    /// `legend`: the title in the first series' colour, then the other series' names, each in
    /// its colour, joined by commas and a last "AND".
    fn axes(&self, c: &mut Canvas, last: u64, legend: &[(&str, Rgb)], label: impl Fn(f64) -> String) {
        let grid = Rgb([225, 225, 225]);
        let bottom = self.top + PANEL_H;
        let (lo, hi) = self.range;
        let step = tick_step(hi - lo);
        let mut t = (lo / step).ceil() * step;
        while t <= hi + 1e-9 * step {
            let row = self.at(last, 0, t).1.round() as i64;
            c.hline_px(LEFT, RIGHT, row, grid);
            let s = label(t);
            draw_text(c, LEFT - 6 - text_width(&s, 1), row - 3, &s, 1, Rgb::BLACK);
            t += step;
        }
        let xstep = tick_step(last as f64).max(1.0);
        let mut s = 0.0;
        while s <= last as f64 + 1e-9 {
            let col = self.at(last, s as u64, lo).0.round() as i64;
            c.vline_px(col, self.top, bottom, grid);
            let txt = fmt_tick(s, xstep);
            draw_text(c, col - text_width(&txt, 1) / 2, bottom + 6, &txt, 1, Rgb::BLACK);
            s += xstep;
        }
        for row in [self.top, bottom] {
            c.hline_px(LEFT, RIGHT, row, Rgb::BLACK);
        }
        for col in [LEFT, RIGHT] {
            c.vline_px(col, self.top, bottom, Rgb::BLACK);
        }
        let row = self.top - 16;
        let mut x = LEFT;
        for (i, &(name, color)) in legend.iter().enumerate() {
            if i > 0 {
                let (sep, gap) = if i + 1 == legend.len() { ("AND", 12) } else { (",", 0) };
                draw_text(c, x + gap, row, sep, 1, Rgb::BLACK);
                x += gap + text_width(sep, 1) + 12;
            }
            draw_text(c, x, row, name, 1, color);
            x += text_width(name, 1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: u64, loss: f32) -> LogRow {
        LogRow {
            epoch: 0,
            step,
            loss,
            ce_3d: 0.1,
            init: 0.1,
            prop: loss / 2.0,
            lr: 0.01,
            frames: 1,
            points: 9,
            step_s: 1.0,
        }
    }

    #[test]
    fn curves_have_labelled_axes_and_both_series() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = TrainLog::open(dir.path(), 0, 0, false).unwrap();
        for s in 0..50u64 {
            log.push(&row(s, 10.0 / (1.0 + s as f32))).unwrap();
        }
        for e in 0..5usize {
            let v = 0.04 * (e + 1) as f64;
            let val = ValRow {
                epoch: e,
                step: 10 * (e as u64 + 1) - 1,
                ap_total: v,
                ap_total_original: v * 0.9,
                ap_at: [v; 3],
                recall_p04: [v; 2],
            };
            log.push_val(&val).unwrap();
        }
        log.plot().unwrap();
        assert!(dir.path().join(crate::train::files::CURVES).exists());
        let c = log.figure();
        let count = |cols: std::ops::Range<i64>, rows: std::ops::Range<i64>, color: Rgb| {
            cols.flat_map(|x| rows.clone().map(move |y| (x, y)))
                .filter(|&(x, y)| c.get(x as u32, y as u32) == Some(color))
                .count()
        };
        // Tick labels left of both panels, a title above each, step labels below the lower one.
        let loss_rows = 40..40 + PANEL_H;
        let ap_rows = 330..330 + PANEL_H;
        assert!(count(0..LEFT - 2, loss_rows.clone(), Rgb::BLACK) > 30);
        assert!(count(0..LEFT - 2, ap_rows.clone(), Rgb::BLACK) > 30);
        assert!(count(LEFT..RIGHT, 330 + PANEL_H + 2..H as i64, Rgb::BLACK) > 30);
        // The loss falls from the top of its panel to the bottom: blue near both edges.
        let blue = Rgb([30, 90, 200]);
        assert!(count(LEFT..LEFT + 20, 38..60, blue) > 0);
        assert!(count(RIGHT - 40..RIGHT + 2, 40 + PANEL_H - 30..42 + PANEL_H, blue) > 0);
        // The 3D loss (0.1, the smallest value logged) runs along the bottom of the loss panel,
        // across the whole run, and its name is in the title.
        let red = Rgb([200, 40, 40]);
        assert!(count(LEFT + 200..RIGHT - 200, 40 + PANEL_H - 4..42 + PANEL_H, red) > 100);
        assert!(count(LEFT..RIGHT, 20..36, red) > 10);
        // The best AP (20 %) sits at 1/1.1 of the AP panel's height.
        let green = Rgb([0, 160, 60]);
        let top_green = ap_rows.clone().find(|&y| count(LEFT..RIGHT + 4, y..y + 1, green) > 0).unwrap();
        let expected = 330 + PANEL_H - (PANEL_H as f64 / 1.1).round() as i64;
        assert!((top_green - expected).abs() <= 4, "{top_green} vs {expected}");
    }
}
