//! Box plots like the paper's Figs. 10–12: one panel per metric, one box per method
//! (quartiles, median, whiskers at 1.5 IQR as matplotlib draws them, outliers as dots).

use crate::error::NavError;
use crate::experiment::ExperimentResults;
use crate::report::{METRICS, quantile};
use foresee_viz::font::{draw_text, draw_text_vertical, fmt_tick, text_width, tick_step};
use foresee_viz::{Canvas, Rgb, View, save_png};
use std::path::{Path, PathBuf};

const PANEL_H: i64 = 260;
const BOX_W: i64 = 96;
const LEFT: i64 = 70;
const TOP: i64 = 30;
const BOTTOM: i64 = 40;
const GAP: i64 = 30;

/// Colours of the methods, in order.
const PALETTE: [Rgb; 8] = [
    Rgb([120, 120, 120]),
    Rgb([230, 159, 0]),
    Rgb([86, 180, 233]),
    Rgb([0, 158, 115]),
    Rgb([213, 94, 0]),
    Rgb([204, 121, 167]),
    Rgb([0, 114, 178]),
    Rgb([240, 228, 66]),
];

/// Draws one panel with its top-left corner at `(x0, y0)`.
fn panel(c: &mut Canvas, x0: i64, y0: i64, title: &str, series: &[(String, Vec<f64>)]) {
    let w = BOX_W * series.len() as i64;
    let all: Vec<f64> = series.iter().flat_map(|s| s.1.iter().copied()).filter(|v| v.is_finite()).collect();
    let (mut lo, mut hi) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        (lo, hi) = (lo - 0.5, hi + 0.5);
    }
    let pad = 0.06 * (hi - lo);
    let (lo, hi) = (lo - pad, hi + pad);
    let y_of = |v: f64| y0 + PANEL_H - ((v - lo) / (hi - lo) * PANEL_H as f64).round() as i64;
    let grid = Rgb([225, 225, 225]);
    let step = tick_step(hi - lo);
    let mut t = (lo / step).ceil() * step;
    while t <= hi + 1e-12 {
        let y = y_of(t);
        c.hline_px(x0, x0 + w, y, grid);
        let label = fmt_tick(t, step);
        draw_text(c, x0 - 6 - text_width(&label, 1), y - 3, &label, 1, Rgb::BLACK);
        t += step;
    }
    for (i, (name, values)) in series.iter().enumerate() {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let cx = x0 + BOX_W * i as i64 + BOX_W / 2;
        let label_x = cx - text_width(name, 1) / 2;
        draw_text(c, label_x, y0 + PANEL_H + 8, name, 1, Rgb::BLACK);
        if v.is_empty() {
            continue;
        }
        let (q1, med, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
        let iqr = q3 - q1;
        let lo_w = v.iter().copied().find(|&x| x >= q1 - 1.5 * iqr).unwrap_or(v[0]);
        let hi_w = v.iter().rev().copied().find(|&x| x <= q3 + 1.5 * iqr).unwrap_or(v[v.len() - 1]);
        let half = BOX_W / 4;
        let color = PALETTE[i % PALETTE.len()];
        for y in y_of(q3)..=y_of(q1) {
            c.hline_px(cx - half, cx + half, y, color);
        }
        for (a, b) in [(y_of(q3), y_of(hi_w)), (y_of(q1), y_of(lo_w))] {
            c.vline_px(cx, a, b, Rgb::BLACK);
        }
        c.hline_px(cx - half / 2, cx + half / 2, y_of(hi_w), Rgb::BLACK);
        c.hline_px(cx - half / 2, cx + half / 2, y_of(lo_w), Rgb::BLACK);
        c.vline_px(cx - half, y_of(q3), y_of(q1), Rgb::BLACK);
        c.vline_px(cx + half, y_of(q3), y_of(q1), Rgb::BLACK);
        c.hline_px(cx - half, cx + half, y_of(q3), Rgb::BLACK);
        c.hline_px(cx - half, cx + half, y_of(q1), Rgb::BLACK);
        for dy in 0..2 {
            c.hline_px(cx - half, cx + half, y_of(med) + dy, Rgb::BLACK);
        }
        for &x in v.iter().filter(|&&x| x < lo_w || x > hi_w) {
            let y = y_of(x);
            for (dx, dy) in [(-1, 0), (1, 0), (0, -1), (0, 1)] {
                c.put(cx + dx, y + dy, Rgb::BLACK);
            }
        }
    }
    // Frame and title.
    c.hline_px(x0, x0 + w, y0, Rgb::BLACK);
    c.hline_px(x0, x0 + w, y0 + PANEL_H, Rgb::BLACK);
    c.vline_px(x0, y0, y0 + PANEL_H, Rgb::BLACK);
    c.vline_px(x0 + w, y0, y0 + PANEL_H, Rgb::BLACK);
    draw_text_vertical(c, x0 - LEFT + 4, y0 + PANEL_H / 2 + text_width(title, 1) / 2, title, 1, Rgb::BLACK);
}

/// A figure of the metrics `metric_indices` (into [`METRICS`]) side by side.
pub fn box_plot_figure(results: &ExperimentResults, metric_indices: &[usize], title: &str) -> Canvas {
    let series_n = results.summaries.len().max(1) as i64;
    let panel_w = BOX_W * series_n;
    let width = metric_indices.len().max(1) as i64 * (LEFT + panel_w + GAP);
    let height = TOP + PANEL_H + BOTTOM;
    let view = View { x_min: 0.0, y_min: 0.0, px_per_m: 1.0, width: width as u32, height: height as u32 };
    let mut c = Canvas::new(view, Rgb::WHITE);
    draw_text(&mut c, 8, 8, title, 2, Rgb::BLACK);
    for (j, &k) in metric_indices.iter().enumerate() {
        let series = crate::report::metric_values(results, k);
        let x0 = j as i64 * (LEFT + panel_w + GAP) + LEFT;
        panel(&mut c, x0, TOP, METRICS[k].label, &series);
    }
    c
}

/// Writes `comp.png` (T_f, %C, %R: Fig. 10) and `comp_add.png` (AAS, %S, ALS, %B:
/// Fig. 11) into `dir`; returns their paths.
pub fn write_box_plots(results: &ExperimentResults, dir: &Path) -> Result<Vec<PathBuf>, NavError> {
    let figs: [(&str, &[usize], &str); 2] =
        [("comp.png", &[0, 1, 2], "SAFETY AND EFFICIENCY"), ("comp_add.png", &[3, 4, 5, 6], "ADDITIONAL METRICS")];
    let mut paths = Vec::new();
    for (name, idx, title) in figs {
        let path = dir.join(name);
        save_png(&path, &box_plot_figure(results, idx, title))?;
        paths.push(path);
    }
    Ok(paths)
}
