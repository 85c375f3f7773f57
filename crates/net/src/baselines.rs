//! SOGM baselines for the evaluation table (paper §VII-C):
//!
//! * *Static*: the t = 0 label held constant over the horizon;
//! * *LinSOGM*: every moving actor (`still = 0` in `sim/actors.csv`) extrapolated linearly with
//!   its current velocity, a disk of radius 0.19 m;
//! * *GtSOGM*: the simulator's true future positions of the moving actors, same disks — the
//!   ceiling of what any predictor of the actors' centres could reach.

use std::path::Path;

use foresee_core::Stamp;

use crate::data::error::{DataError, DataResult, io_err};
use crate::grid2d::Grid2d;

/// Radius of an actor's disk, metres.
pub const ACTOR_RADIUS_M: f64 = 0.19;

/// One actor at one stamp (the columns the baselines need).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActorRow {
    /// Actor id.
    pub id: u32,
    /// Position, map frame, metres.
    pub xy: [f64; 2],
    /// Velocity, m/s.
    pub v: [f64; 2],
    /// Standing still.
    pub still: bool,
}

/// `sim/actors.csv` grouped by stamp, stamps increasing.
#[derive(Clone, Debug, Default)]
pub struct ActorTrack {
    /// `(stamp, actors)` per frame stamp.
    pub rows: Vec<(Stamp, Vec<ActorRow>)>,
}

impl ActorTrack {
    /// Reads `actors.csv` (columns `stamp,id,x,y,yaw,vx,vy,speed,height,gait_phase,behaviour,still`).
    pub fn read(path: &Path) -> DataResult<Self> {
        let text = std::fs::read_to_string(path).map_err(io_err(path))?;
        let mut track = Self::default();
        for (i, line) in text.lines().enumerate().skip(1) {
            if line.trim().is_empty() {
                continue;
            }
            let bad =
                |reason: String| DataError::BadFile { path: path.into(), reason: format!("line {}: {reason}", i + 1) };
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 12 {
                return Err(bad(format!("expected 12 fields, found {}", f.len())));
            }
            let stamp: Stamp = f[0].parse().map_err(|e: foresee_core::StampError| bad(e.to_string()))?;
            let num = |k: usize| -> DataResult<f64> {
                f[k].parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(format!("field {} `{}`", k + 1, f[k])))
            };
            let row = ActorRow {
                id: f[1].parse().map_err(|_| bad(format!("id `{}`", f[1])))?,
                xy: [num(2)?, num(3)?],
                v: [num(5)?, num(6)?],
                still: f[11].trim() == "1",
            };
            match track.rows.last_mut() {
                Some((s, v)) if *s == stamp => v.push(row),
                Some((s, _)) if *s > stamp => return Err(bad("stamps must not decrease".into())),
                _ => track.rows.push((stamp, vec![row])),
            }
        }
        Ok(track)
    }

    /// The actors at `stamp`, interpolated linearly between the two nearest rows (clamped at the
    /// ends); `None` outside the recording by more than 0.05 s.
    pub fn at(&self, stamp: Stamp) -> Option<Vec<ActorRow>> {
        let first = self.rows.first()?.0;
        let last = self.rows.last()?.0;
        if stamp.seconds_since(last) > 0.05 || first.seconds_since(stamp) > 0.05 {
            return None;
        }
        let i = self.rows.partition_point(|(s, _)| *s <= stamp);
        if i == 0 {
            return Some(self.rows[0].1.clone());
        }
        if i == self.rows.len() {
            return Some(self.rows[i - 1].1.clone());
        }
        let (s0, a) = &self.rows[i - 1];
        let (s1, b) = &self.rows[i];
        let alpha = stamp.seconds_since(*s0) / s1.seconds_since(*s0);
        Some(
            a.iter()
                .map(|r| match b.iter().find(|q| q.id == r.id) {
                    Some(q) => ActorRow {
                        xy: [r.xy[0] + alpha * (q.xy[0] - r.xy[0]), r.xy[1] + alpha * (q.xy[1] - r.xy[1])],
                        still: if alpha < 0.5 { r.still } else { q.still },
                        ..*r
                    },
                    None => *r,
                })
                .collect(),
        )
    }
}

/// Rasterises disks of [`ACTOR_RADIUS_M`] at `centres` (map frame) on the grid centred on
/// `origin`: 1 in the cells whose centre lies in a disk, else 0 (`H·W`, row-major).
pub fn disks(grid: &Grid2d, origin: [f64; 2], centres: &[[f64; 2]]) -> Vec<f32> {
    let n = grid.size;
    let mut out = vec![0.0; n * n];
    let r2 = ACTOR_RADIUS_M * ACTOR_RADIUS_M;
    for row in 0..n {
        for col in 0..n {
            let c = grid.cell_centre(row, col);
            let (x, y) = (origin[0] + f64::from(c[0]), origin[1] + f64::from(c[1]));
            if centres.iter().any(|p| (p[0] - x).powi(2) + (p[1] - y).powi(2) <= r2) {
                out[row * n + col] = 1.0;
            }
        }
    }
    out
}

/// LinSOGM: `[steps, H, W]` dynamic occupancy at t = k·dt, k = 1 … steps.
pub fn lin_sogm(grid: &Grid2d, origin: [f64; 2], now: &[ActorRow], steps: usize, dt_s: f64) -> Vec<f32> {
    let moving: Vec<&ActorRow> = now.iter().filter(|a| !a.still).collect();
    (1..=steps)
        .flat_map(|k| {
            let t = k as f64 * dt_s;
            let c: Vec<[f64; 2]> = moving.iter().map(|a| [a.xy[0] + a.v[0] * t, a.xy[1] + a.v[1] * t]).collect();
            disks(grid, origin, &c)
        })
        .collect()
}

/// GtSOGM: `[steps, H, W]` from the true positions at `stamp + k·dt`; `None` when the
/// recording ends before the horizon.
pub fn gt_sogm(
    grid: &Grid2d,
    origin: [f64; 2],
    track: &ActorTrack,
    stamp: Stamp,
    steps: usize,
    dt_s: f64,
) -> Option<Vec<f32>> {
    let mut out = Vec::with_capacity(steps * grid.size * grid.size);
    for k in 1..=steps {
        let actors = track.at(stamp.offset(k as f64 * dt_s))?;
        let c: Vec<[f64; 2]> = actors.iter().filter(|a| !a.still).map(|a| a.xy).collect();
        out.extend(disks(grid, origin, &c));
    }
    Some(out)
}
