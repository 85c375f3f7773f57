//! Compact traces of runs and their top-view GIFs: robot, actors, the SRM's dynamic risk
//! (maximum over time) as a heat map, and the chosen trajectory.

use crate::error::NavError;
use foresee_risk::RiskMap;
use foresee_sim::WorldInstance;
use foresee_sim::geom2::Footprint;
use foresee_viz::{Canvas, Rgb, View, save_gif};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The SRM's dynamic layers reduced to their maximum over time and downsampled (max-pool).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RiskThumb {
    /// World x, y of the corner, m.
    pub origin_xy: [f32; 2],
    /// Cell size, m.
    pub cell_m: f32,
    /// Cells per side.
    pub n: u16,
    /// Risk × 255, row-major (row along +y).
    pub data: Vec<u8>,
}

impl RiskThumb {
    /// Max over the dynamic layers of `map`, pooled by `factor` × `factor` cells.
    pub fn from_map(map: &RiskMap, factor: usize) -> RiskThumb {
        let f = factor.max(1);
        let n = map.h.max(map.w).div_ceil(f);
        let mut data = vec![0u8; n * n];
        let layers = map.dynamic_layers();
        for l in 1..=layers {
            let layer = map.layer(l);
            for r in 0..map.h {
                for c in 0..map.w {
                    let v = (layer[r * map.w + c].clamp(0.0, 1.0) * 255.0) as u8;
                    let k = (r / f) * n + c / f;
                    data[k] = data[k].max(v);
                }
            }
        }
        RiskThumb {
            origin_xy: [map.origin_xy[0] as f32, map.origin_xy[1] as f32],
            cell_m: (map.cell_m * f as f64) as f32,
            n: n as u16,
            data,
        }
    }
}

/// One control cycle of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceFrame {
    /// Time, s.
    pub t_s: f64,
    /// True robot pose `[x, y, yaw]`.
    pub robot: [f32; 3],
    /// Actor positions.
    pub actors: Vec<[f32; 2]>,
    /// The chosen trajectory (empty when stopped safely).
    pub trajectory: Vec<[f32; 2]>,
    /// The risk map used this cycle, if any.
    pub risk: Option<RiskThumb>,
    /// Stamp of that risk map (its lidar frame), s: `t_s − risk_stamp_s` is the delay.
    pub risk_stamp_s: Option<f64>,
    /// Index of the tour waypoint being driven to.
    pub leg: usize,
    /// The command sent, `[v m/s, ω rad/s]`.
    pub command: [f32; 2],
    /// True when the planner failed (safe stop).
    pub failed: bool,
}

/// A run's trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunTrace {
    /// World name.
    pub world: String,
    /// Run seed (furniture and crowd).
    pub seed: u64,
    /// Method name.
    pub method: String,
    /// The tour waypoints.
    pub goals: Vec<[f64; 2]>,
    /// One frame per control cycle.
    pub frames: Vec<TraceFrame>,
}

/// How a trace is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplayOptions {
    /// Every `stride`-th control cycle becomes a GIF frame. Default 5 (2 frames per
    /// simulated second).
    pub stride: usize,
    /// Longer side of the picture, px. Default 480.
    pub max_px: u32,
    /// Delay per GIF frame, hundredths of a second. Default 10 (5× real time with stride 5).
    pub delay_cs: u16,
    /// Actor disk radius, m. Default 0.25.
    pub actor_radius_m: f64,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions { stride: 5, max_px: 480, delay_cs: 10, actor_radius_m: 0.25 }
    }
}

/// Draws the static obstacles of `world` on `canvas`.
fn draw_world(canvas: &mut Canvas, world: &WorldInstance) {
    for o in world.obstacles.items() {
        let color = match o.category {
            foresee_core::SimCategory::Wall | foresee_core::SimCategory::Door => Rgb::WALL,
            _ => Rgb::FURNITURE,
        };
        match o.footprint {
            Footprint::Rect { center, half, yaw_rad } => {
                canvas.rotated_rect(center.x, center.y, half.x, half.y, yaw_rad, color)
            }
            Footprint::Disc { center, radius } => canvas.disk(center.x, center.y, radius, color),
        }
    }
}

/// Renders one trace frame over a pre-drawn background.
fn draw_frame(background: &Canvas, f: &TraceFrame, trace: &RunTrace, opts: &ReplayOptions) -> Canvas {
    let mut c = background.clone();
    if let Some(th) = &f.risk {
        let n = th.n as usize;
        for r in 0..n {
            for col in 0..n {
                let v = th.data[r * n + col];
                if v < 8 {
                    continue;
                }
                let x0 = f64::from(th.origin_xy[0]) + col as f64 * f64::from(th.cell_m);
                let y0 = f64::from(th.origin_xy[1]) + r as f64 * f64::from(th.cell_m);
                let (a, b) = (c.view.to_px(x0, y0 + f64::from(th.cell_m)), c.view.to_px(x0 + f64::from(th.cell_m), y0));
                let heat = Rgb([255, 220, 0]).lerp(Rgb([230, 0, 0]), f32::from(v) / 255.0);
                for py in a.1.floor() as i64..b.1.ceil() as i64 {
                    for px in a.0.floor() as i64..b.0.ceil() as i64 {
                        c.blend(px, py, heat, 0.25 + 0.5 * f32::from(v) / 255.0);
                    }
                }
            }
        }
    }
    for g in &trace.goals {
        c.point(g[0], g[1], 5, Rgb::GREEN);
    }
    for w in f.trajectory.windows(2) {
        let (a, b) = ((f64::from(w[0][0]), f64::from(w[0][1])), (f64::from(w[1][0]), f64::from(w[1][1])));
        c.line(a, b, 2.0, Rgb([0, 170, 230]));
    }
    for a in &f.actors {
        c.disk(f64::from(a[0]), f64::from(a[1]), opts.actor_radius_m, Rgb::PERSON);
    }
    let [x, y, yaw] = f.robot.map(f64::from);
    c.disk(x, y, 0.35, Rgb::ROBOT);
    c.line((x, y), (x + 0.5 * yaw.cos(), y + 0.5 * yaw.sin()), 2.0, Rgb::WHITE);
    c
}

/// Writes the trace as an animated top-view GIF.
pub fn render_trace_gif(
    trace: &RunTrace,
    world: &WorldInstance,
    path: &Path,
    opts: &ReplayOptions,
) -> Result<(), NavError> {
    let view =
        View::fit(world.bounds_min.x, world.bounds_max.x, world.bounds_min.y, world.bounds_max.y, 0.5, opts.max_px);
    let mut background = Canvas::new(view, Rgb::FLOOR);
    draw_world(&mut background, world);
    let frames: Vec<Canvas> =
        trace.frames.iter().step_by(opts.stride.max(1)).map(|f| draw_frame(&background, f, trace, opts)).collect();
    if frames.is_empty() {
        return Err(NavError::Config { field: "trace", reason: "no frame to render".into() });
    }
    save_gif(path, &frames, opts.delay_cs)?;
    Ok(())
}
