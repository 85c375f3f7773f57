//! Top views of a recorded session: walls, furniture, actors with their recent tracks,
//! the robot and the current lidar points (coloured by true category when known), as PNG
//! and animated GIF. Works on real sessions too: without `sim/` files it draws the lidar
//! points and the trajectory of `loc_pose.ply`.

use crate::actors::{ActorRecord, read_actors};
use crate::session::RecordOptions;
use crate::world_file::read_world;
use foresee_core::{Iso3, SimCategory, Stamp, Trajectory};
use foresee_io::ply::PlyReader;
use foresee_io::{FrameEntry, Session};
use foresee_lidar::{Shape, Solid};
use foresee_viz::{Canvas, Rgb, View};
use nalgebra::Point3;
use std::path::PathBuf;

/// Why a session cannot be drawn.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The session has no frames.
    #[error("{0}: no frames to draw")]
    NoFrames(PathBuf),
    /// No frame in the requested span.
    #[error("no frame between {from_s:.2} s and {to_s:.2} s (the session spans 0 – {len_s:.2} s)")]
    EmptySpan {
        /// Start, s from the first frame.
        from_s: f64,
        /// End, s from the first frame.
        to_s: f64,
        /// Session length, s.
        len_s: f64,
    },
    /// A file could not be read.
    #[error("{0}")]
    Input(String),
    /// A picture could not be written.
    #[error(transparent)]
    Viz(#[from] foresee_viz::VizError),
}

fn input<E: std::fmt::Display>(e: E) -> RenderError {
    RenderError::Input(e.to_string())
}

/// What to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Longer side of the picture, pixels.
    pub max_px: u32,
    /// Length of the actors' drawn tracks, s.
    pub track_s: f64,
    /// Draw the current lidar points.
    pub points: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions { max_px: 800, track_s: 3.0, points: true }
    }
}

/// Everything loaded once to draw any frame of a session.
#[derive(Debug)]
pub struct SessionView {
    session: Session,
    frames: Vec<FrameEntry>,
    solids: Vec<Solid>,
    actors: Vec<(Stamp, Vec<ActorRecord>)>,
    trajectory: Option<Trajectory>,
    base_from_sensor: Iso3,
    view: View,
    opts: RenderOptions,
}

fn category_color(c: SimCategory) -> Rgb {
    match c {
        SimCategory::Ground => Rgb([185, 185, 185]),
        SimCategory::Wall | SimCategory::Door => Rgb([40, 60, 200]),
        SimCategory::Table | SimCategory::Chair | SimCategory::StillPerson => Rgb([230, 150, 20]),
        SimCategory::MovingPerson => Rgb([220, 20, 60]),
    }
}

impl SessionView {
    /// Loads a session's world, actors, poses and frame list.
    pub fn load(session: &Session, opts: RenderOptions) -> Result<SessionView, RenderError> {
        let frames = session.frames().map_err(input)?;
        let Some(first) = frames.first() else { return Err(RenderError::NoFrames(session.frames_dir())) };
        let sim = session.sim_dir();
        let (bounds, solids) = if sim.join("world.json").exists() {
            let (w, solids) = read_world(&sim.join("world.json")).map_err(input)?;
            (Some((w.bounds_min, w.bounds_max)), solids)
        } else {
            (None, Vec::new())
        };
        let mut actors: Vec<(Stamp, Vec<ActorRecord>)> = Vec::new();
        if sim.join("actors.csv").exists() {
            for r in read_actors(&sim.join("actors.csv")).map_err(input)? {
                match actors.last_mut() {
                    Some((s, v)) if *s == r.stamp => v.push(r),
                    _ => actors.push((r.stamp, vec![r])),
                }
            }
        }
        let pose_file = if session.gt_pose_path().exists() { session.gt_pose_path() } else { session.loc_pose_path() };
        let trajectory = if pose_file.exists() {
            Some(foresee_io::poses::read_poses(&pose_file, Some(first.stamp)).map_err(input)?)
        } else {
            None
        };
        let base_from_sensor = match std::fs::read_to_string(sim.join("session.toml")) {
            Ok(text) => toml::from_str::<RecordOptions>(&text).map_err(input)?.lidar.base_from_sensor(),
            Err(_) => Iso3::identity(),
        };
        let ([x0, y0], [x1, y1]) = match bounds {
            Some(b) => b,
            None => {
                let t = trajectory.as_ref().map(|t| t.poses().to_vec()).unwrap_or_default();
                let xs = t.iter().map(|p| p.translation.x);
                let ys = t.iter().map(|p| p.translation.y);
                let (a, b) = (xs.clone().fold(0.0, f64::min) - 10.0, xs.fold(0.0, f64::max) + 10.0);
                let (c, d) = (ys.clone().fold(0.0, f64::min) - 10.0, ys.fold(0.0, f64::max) + 10.0);
                ([a, c], [b, d])
            }
        };
        let view = View::fit(x0, x1, y0, y1, 0.5, opts.max_px);
        Ok(SessionView { session: session.clone(), frames, solids, actors, trajectory, base_from_sensor, view, opts })
    }

    /// The frames of the session.
    pub fn frames(&self) -> &[FrameEntry] {
        &self.frames
    }

    /// Frame indices whose time since the first frame is within `[from_s, to_s]`, every `every`-th.
    pub fn span(&self, from_s: f64, to_s: f64, every: usize) -> Result<Vec<usize>, RenderError> {
        let t0 = self.frames[0].stamp;
        let len_s = self.frames.last().map_or(0.0, |f| f.stamp.seconds_since(t0));
        let idx: Vec<usize> = (0..self.frames.len())
            .filter(|&i| {
                let t = self.frames[i].stamp.seconds_since(t0);
                t >= from_s - 1e-9 && t <= to_s + 1e-9
            })
            .step_by(every.max(1))
            .collect();
        if idx.is_empty() {
            return Err(RenderError::EmptySpan { from_s, to_s, len_s });
        }
        Ok(idx)
    }

    fn draw_world(&self, c: &mut Canvas) {
        for s in &self.solids {
            let color = match s.category {
                SimCategory::Wall => Rgb::WALL,
                SimCategory::Door => Rgb([120, 100, 90]),
                _ => Rgb::FURNITURE,
            };
            match s.shape {
                Shape::Box { center, half_extents, yaw_rad } => {
                    c.rotated_rect(center.x, center.y, half_extents.x, half_extents.y, yaw_rad, color)
                }
                Shape::Cylinder { center_xy, radius, .. } => c.disk(center_xy[0], center_xy[1], radius, color),
                Shape::Sphere { center, radius } => c.disk(center.x, center.y, radius, color),
                Shape::Capsule { a, b, radius } => {
                    let w = 2.0 * radius * c.view.px_per_m;
                    c.line((a.x, a.y), (b.x, b.y), w, color)
                }
            }
        }
    }

    fn draw_actors(&self, c: &mut Canvas, stamp: Stamp) {
        let now = self.actors.partition_point(|(s, _)| *s <= stamp);
        if now == 0 {
            return;
        }
        let start = self.actors.partition_point(|(s, _)| stamp.seconds_since(*s) > self.opts.track_s);
        // Tracks: consecutive positions of the same actor id.
        for w in self.actors[start..now].windows(2) {
            for (a, b) in w[0].1.iter().zip(&w[1].1) {
                if a.state.id == b.state.id {
                    let p = (a.state.position.x, a.state.position.y);
                    c.line(p, (b.state.position.x, b.state.position.y), 1.5, Rgb([240, 150, 150]));
                }
            }
        }
        for r in &self.actors[now - 1].1 {
            let s = &r.state;
            let color = if s.still { Rgb([230, 150, 20]) } else { Rgb::PERSON };
            c.disk(s.position.x, s.position.y, 0.22, color);
            let (dy, dx) = s.heading_rad.sin_cos();
            c.line((s.position.x, s.position.y), (s.position.x + 0.35 * dx, s.position.y + 0.35 * dy), 1.5, Rgb::BLACK);
        }
    }

    fn draw_robot(&self, c: &mut Canvas, stamp: Stamp) {
        let Some(traj) = &self.trajectory else { return };
        let mut last: Option<(f64, f64)> = None;
        for (_, p) in traj.iter().filter(|(s, _)| *s <= stamp) {
            let q = (p.translation.x, p.translation.y);
            if let Some(l) = last {
                c.line(l, q, 1.5, Rgb([120, 160, 230]));
            }
            last = Some(q);
        }
        if let Some(p) = traj.at(stamp) {
            let (x, y) = (p.translation.x, p.translation.y);
            c.disk(x, y, 0.35, Rgb::ROBOT);
            let yaw = p.rotation.euler_angles().2;
            c.line((x, y), (x + 0.6 * yaw.cos(), y + 0.6 * yaw.sin()), 2.5, Rgb::WHITE);
        }
    }

    fn draw_points(&self, c: &mut Canvas, frame: &FrameEntry, reader: &mut PlyReader) -> Result<(), RenderError> {
        let Some(traj) = &self.trajectory else { return Ok(()) };
        let cloud = reader.read_cloud(&frame.path).map_err(input)?;
        let gt = self.session.gt_frame_path(frame.stamp);
        let cats =
            if gt.exists() { Some(foresee_io::labels::read_categories(reader, &gt).map_err(input)?) } else { None };
        let times = cloud.time_s.as_deref();
        let (first, last) = traj.span().unwrap_or((frame.stamp, frame.stamp));
        for i in 0..cloud.len() {
            let t = frame.stamp.offset(times.map_or(0.0, |t| f64::from(t[i])));
            let t = t.clamp(first, last);
            let Some(world_from_base) = traj.at(t) else { continue };
            let p = world_from_base
                * self.base_from_sensor
                * Point3::new(cloud.x[i] as f64, cloud.y[i] as f64, cloud.z[i] as f64);
            let color = match &cats {
                Some(cats) => {
                    if cats[i] == SimCategory::Ground {
                        continue;
                    }
                    category_color(cats[i])
                }
                None if p.z < 0.1 => continue,
                None => Rgb([60, 60, 60]),
            };
            c.point(p.x, p.y, 2, color);
        }
        Ok(())
    }

    /// Draws frame `index`.
    pub fn draw(&self, index: usize, reader: &mut PlyReader) -> Result<Canvas, RenderError> {
        let frame = &self.frames[index.min(self.frames.len() - 1)];
        let mut c = Canvas::new(self.view, Rgb::FLOOR);
        self.draw_world(&mut c);
        self.draw_actors(&mut c, frame.stamp);
        self.draw_robot(&mut c, frame.stamp);
        if self.opts.points {
            self.draw_points(&mut c, frame, reader)?;
        }
        Ok(c)
    }
}
