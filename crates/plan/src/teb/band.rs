//! The band: poses and the time intervals between them, with TEB's resizing and
//! warm start (reference slam-ray-teb.md §4.5 `autoResize`, `updateAndPruneTEB`).

use crate::{Pose2, TebConfig, normalize_angle};

/// A timed elastic band: `poses[0]` is the robot, `poses[n-1]` the local goal, `dts[i]` the
/// time from pose i to pose i+1 (seconds). Both end poses are fixed in the optimisation.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    /// Poses, world frame.
    pub poses: Vec<Pose2>,
    /// Time intervals, seconds, `poses.len() - 1` of them.
    pub dts: Vec<f64>,
}

impl Band {
    /// A band along the polyline `start → points…`, resampled about every
    /// `dt_ref · max_vel_x` metres, headings along the segments (the goal heading is the last
    /// segment's), intervals at the maximal speed.
    pub fn from_polyline(start: Pose2, points: &[[f64; 2]], cfg: &TebConfig) -> Band {
        let mut line = vec![start.xy()];
        line.extend(points.iter().copied().filter(|p| p.iter().all(|v| v.is_finite())));
        let length: f64 = line.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum();
        let spacing = cfg.dt_ref_s * cfg.max_vel_x;
        let segments = ((length / spacing).ceil() as usize).clamp(cfg.min_samples - 1, cfg.max_samples - 1);
        let step = length / segments as f64;
        let mut poses: Vec<Pose2> =
            (0..=segments).map(|k| point_at(&line, k as f64 * step)).map(|p| Pose2::new(p[0], p[1], 0.0)).collect();
        poses[0].theta = start.theta;
        for i in 1..poses.len() {
            let (a, b) = (poses[i - 1], poses[i]);
            let heading = if a.distance(&b) > 1e-9 { (b.y - a.y).atan2(b.x - a.x) } else { a.theta };
            poses[i].theta = heading;
        }
        let dt = (step / cfg.max_vel_x).max(cfg.dt_ref_s * 0.1);
        Band { dts: vec![dt; poses.len() - 1], poses }
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// No poses at all (never the case for a band built by this crate).
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Time of each pose after pose 0, seconds.
    pub fn times(&self) -> Vec<f64> {
        let mut t = 0.0;
        let mut out = vec![0.0];
        for dt in &self.dts {
            t += dt;
            out.push(t);
        }
        out
    }

    /// Total duration, seconds.
    pub fn duration_s(&self) -> f64 {
        self.dts.iter().sum()
    }

    /// Every pose and interval finite, intervals positive.
    pub fn is_finite(&self) -> bool {
        self.poses.iter().all(Pose2::is_finite) && self.dts.iter().all(|d| d.is_finite() && *d > 0.0)
    }

    /// Number of optimisation variables: interior poses (3 each) and all intervals,
    /// interleaved `dt0, pose1, dt1, pose2, …, dt_{n-2}` (a banded Hessian).
    pub fn var_count(&self) -> usize {
        4 * (self.len() - 2) + 1
    }

    /// Variable `k` (see [`Band::var_count`]).
    pub fn var(&self, k: usize) -> f64 {
        match k % 4 {
            0 => self.dts[k / 4],
            1 => self.poses[k / 4 + 1].x,
            2 => self.poses[k / 4 + 1].y,
            _ => self.poses[k / 4 + 1].theta,
        }
    }

    /// Sets variable `k`.
    pub fn set_var(&mut self, k: usize, value: f64) {
        match k % 4 {
            0 => self.dts[k / 4] = value,
            1 => self.poses[k / 4 + 1].x = value,
            2 => self.poses[k / 4 + 1].y = value,
            _ => self.poses[k / 4 + 1].theta = value,
        }
    }

    /// Inserts or removes poses until every interval is within `dt_ref ± hysteresis`
    /// (at most 100 passes, as TEB does with dynamic obstacles).
    pub fn auto_resize(&mut self, cfg: &TebConfig) {
        let (hi, lo) = (cfg.dt_ref_s + cfg.dt_hysteresis_s, cfg.dt_ref_s - cfg.dt_hysteresis_s);
        for _ in 0..100 {
            let mut changed = false;
            let mut i = 0;
            while i < self.dts.len() {
                if self.dts[i] > hi && self.len() < cfg.max_samples {
                    let (a, b) = (self.poses[i], self.poses[i + 1]);
                    let mid = Pose2::new(
                        0.5 * (a.x + b.x),
                        0.5 * (a.y + b.y),
                        normalize_angle(a.theta + 0.5 * normalize_angle(b.theta - a.theta)),
                    );
                    self.poses.insert(i + 1, mid);
                    self.dts[i] *= 0.5;
                    self.dts.insert(i + 1, self.dts[i]);
                    changed = true;
                    i += 1;
                } else if self.dts[i] < lo && self.len() > cfg.min_samples {
                    if i + 1 < self.dts.len() {
                        self.dts[i] += self.dts[i + 1];
                        self.dts.remove(i + 1);
                        self.poses.remove(i + 1);
                        changed = true;
                    } else if i > 0 {
                        self.dts[i - 1] += self.dts[i];
                        self.dts.remove(i);
                        self.poses.remove(i);
                        changed = true;
                    }
                }
                i += 1;
            }
            if !changed {
                break;
            }
        }
    }

    /// Warm start from the previous cycle: drops the poses already passed (those before the
    /// pose closest to the new start), moves the ends to the new start and goal.
    pub fn warm_start(&mut self, start: Pose2, goal: Pose2, cfg: &TebConfig) {
        let search = self.len().saturating_sub(1).max(1);
        let closest = (0..search)
            .min_by(|&a, &b| self.poses[a].distance(&start).total_cmp(&self.poses[b].distance(&start)))
            .unwrap_or(0);
        self.poses.drain(..closest);
        self.dts.drain(..closest);
        self.poses[0] = start;
        if let Some(last) = self.poses.last_mut() {
            *last = goal;
        }
        while self.len() < cfg.min_samples.max(3) {
            let n = self.len();
            let (a, b) = (self.poses[n - 2], self.poses[n - 1]);
            self.poses.insert(n - 1, Pose2::new(0.5 * (a.x + b.x), 0.5 * (a.y + b.y), a.theta));
            let half = 0.5 * self.dts[n - 2];
            self.dts[n - 2] = half;
            self.dts.push(half);
        }
    }
}

/// Point at arc length `s` along a polyline (clamped to its ends).
fn point_at(line: &[[f64; 2]], s: f64) -> [f64; 2] {
    let mut left = s;
    for w in line.windows(2) {
        let len = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if left <= len && len > 0.0 {
            let a = left / len;
            return [w[0][0] + a * (w[1][0] - w[0][0]), w[0][1] + a * (w[1][1] - w[0][1])];
        }
        left -= len;
    }
    line[line.len() - 1]
}
