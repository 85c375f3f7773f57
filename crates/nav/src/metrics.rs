//! Navigation metrics: the simulation metrics of paper §VI-A (reference §7.2,
//! `show_simu_run.py plot_collision_dist`) and the real-robot encounter metrics of paper
//! Table V (reference §7.3, `journal_plots.inspect_sogm_sessions`), as functions over
//! plain data.

use serde::{Deserialize, Serialize};

/// The distance reported when there is no actor, m (finite, so that JSON keeps it).
pub const NO_ACTOR_M: f64 = 1e6;

/// One pose sample of a run (10 Hz, at the lidar frame stamps).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavSample {
    /// Time, s.
    pub t_s: f64,
    /// True robot position, world m.
    pub xy: [f64; 2],
    /// True robot heading, rad.
    pub yaw_rad: f64,
    /// Distance from the robot's centre to the centre of the nearest actor, m (2D; no
    /// radius subtracted: paper §VI-A "from the center of the robot to the center of the
    /// closest dynamic actor"). Infinite without actors.
    pub nearest_actor_m: f64,
}

/// Thresholds of the simulation metrics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavThresholds {
    /// d_c, m. Default 0.4 (paper §VI-A).
    pub collision_m: f64,
    /// d_r, m. Default 1.0 (paper §VI-A).
    pub risk_m: f64,
    /// Speeds below this count as stopped, m/s. Default 0.1.
    pub stopped_mps: f64,
    /// Linear speeds below this count as backwards, m/s. Default −0.1.
    pub backwards_mps: f64,
}

impl Default for NavThresholds {
    fn default() -> Self {
        NavThresholds { collision_m: 0.4, risk_m: 1.0, stopped_mps: 0.1, backwards_mps: -0.1 }
    }
}

/// The simulation metrics of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavMetrics {
    /// The final goal was reached before the timeout.
    pub reached_goal: bool,
    /// T_f: time to reach the final goal (the timeout for a failed run), s.
    pub time_to_finish_s: f64,
    /// %C: share of samples with d < d_c, percent.
    pub collision_pct: f64,
    /// %R: share of samples with d_c ≤ d < d_r, percent. The reference code counts
    /// `0.4 < d < 1.0` (disjoint from %C); the paper's text reads "smaller than 1.0 m",
    /// which is %C + %R.
    pub risk_pct: f64,
    /// AAS: mean of ‖Δxy/Δt‖ between consecutive samples, m/s.
    pub aas_mps: f64,
    /// %S: share of intervals with absolute speed < 0.1 m/s, percent.
    pub stopped_pct: f64,
    /// ALS: mean of the velocity projected on the heading (the pose x axis at the start of
    /// each interval), m/s; negative when reversing.
    pub als_mps: f64,
    /// %B: share of intervals with linear speed < −0.1 m/s, percent.
    pub backwards_pct: f64,
    /// Smallest robot–actor centre distance of the run, m ([`NO_ACTOR_M`] without actors).
    pub min_actor_distance_m: f64,
}

/// The simulation metrics of `samples` (time-ordered). `finish_s`: the time the final goal
/// was reached, `None` for a failure (then T_f is the last sample's time).
pub fn navigation_metrics(samples: &[NavSample], finish_s: Option<f64>, th: &NavThresholds) -> NavMetrics {
    let n = samples.len().max(1) as f64;
    let count = |f: &dyn Fn(&NavSample) -> bool| samples.iter().filter(|s| f(s)).count() as f64;
    let collision = count(&|s| s.nearest_actor_m < th.collision_m);
    let risk = count(&|s| s.nearest_actor_m >= th.collision_m && s.nearest_actor_m < th.risk_m);
    let (mut abs_sum, mut lin_sum, mut stopped, mut back, mut intervals) = (0.0, 0.0, 0.0, 0.0, 0.0f64);
    for w in samples.windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        if dt <= 0.0 {
            continue;
        }
        let (dx, dy) = (w[1].xy[0] - w[0].xy[0], w[1].xy[1] - w[0].xy[1]);
        let speed = dx.hypot(dy) / dt;
        let linear = (dx * w[0].yaw_rad.cos() + dy * w[0].yaw_rad.sin()) / dt;
        abs_sum += speed;
        lin_sum += linear;
        stopped += f64::from(u8::from(speed < th.stopped_mps));
        back += f64::from(u8::from(linear < th.backwards_mps));
        intervals += 1.0;
    }
    let m = intervals.max(1.0);
    NavMetrics {
        reached_goal: finish_s.is_some(),
        time_to_finish_s: finish_s.unwrap_or_else(|| samples.last().map_or(0.0, |s| s.t_s)),
        collision_pct: 100.0 * collision / n,
        risk_pct: 100.0 * risk / n,
        aas_mps: abs_sum / m,
        stopped_pct: 100.0 * stopped / m,
        als_mps: lin_sum / m,
        backwards_pct: 100.0 * back / m,
        min_actor_distance_m: samples.iter().map(|s| s.nearest_actor_m).fold(NO_ACTOR_M, f64::min),
    }
}

/// Thresholds of the encounter metrics (reference §7.3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncounterConfig {
    /// High-risk ("collision") distance, m. Default 0.6 (`collision_d`).
    pub high_risk_m: f64,
    /// Low-risk ("risky") distance; encounters are runs of frames below it, m. Default 1.5.
    pub low_risk_m: f64,
    /// Distances are capped here, m. Default 2.0.
    pub cap_m: f64,
    /// Frame period, s (durations = frames × period). Default 0.1.
    pub frame_period_s: f64,
}

impl Default for EncounterConfig {
    fn default() -> Self {
        EncounterConfig { high_risk_m: 0.6, low_risk_m: 1.5, cap_m: 2.0, frame_period_s: 0.1 }
    }
}

/// The encounter metrics of a sequence (paper Table V).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EncounterMetrics {
    /// Frames in the sequence.
    pub frames: usize,
    /// Frames from the first encounter's first frame to the last encounter's last frame.
    pub span_frames: usize,
    /// The span as a duration (the reference's "finish time"), s.
    pub span_s: f64,
    /// Share of the span's frames with d < low_risk_m, percent.
    pub low_risk_pct: f64,
    /// Share of the span's frames with d < high_risk_m, percent.
    pub high_risk_pct: f64,
    /// Number of encounters (maximal runs of frames with d < low_risk_m).
    pub encounters: usize,
    /// Mean over the encounters of their minimum distance, m (NaN without encounters).
    pub mean_min_distance_m: f64,
    /// Mean encounter duration (frames × period), s (NaN without encounters).
    pub mean_duration_s: f64,
}

/// Distance from `robot_xy` to the nearest of `points`, m (infinite without points).
pub fn nearest_distance(robot_xy: [f64; 2], points: &[[f64; 2]]) -> f64 {
    points.iter().map(|p| (p[0] - robot_xy[0]).hypot(p[1] - robot_xy[1])).fold(f64::INFINITY, f64::min)
}

/// Per-frame nearest distances from the robot positions to each frame's dynamic points.
pub fn encounter_distances(robot_xy: &[[f64; 2]], dynamic_points: &[Vec<[f64; 2]>]) -> Vec<f64> {
    robot_xy.iter().zip(dynamic_points).map(|(r, pts)| nearest_distance(*r, pts)).collect()
}

/// The encounter metrics of per-frame nearest-dynamic-point distances (e.g. from
/// [`nearest_distance`] on each frame's dynamic points, robot pose of the frame).
pub fn encounter_metrics(distances_m: &[f64], cfg: &EncounterConfig) -> EncounterMetrics {
    let d: Vec<f64> = distances_m.iter().map(|&x| if x.is_nan() { cfg.cap_m } else { x.min(cfg.cap_m) }).collect();
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut start = None;
    for (i, &x) in d.iter().enumerate() {
        match (x < cfg.low_risk_m, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                runs.push((s, i));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        runs.push((s, d.len()));
    }
    let (first, last) = match (runs.first(), runs.last()) {
        (Some(a), Some(b)) => (a.0, b.1),
        _ => (0, 0),
    };
    let span = &d[first..last];
    let share = |lim: f64| {
        if span.is_empty() { 0.0 } else { 100.0 * span.iter().filter(|&&x| x < lim).count() as f64 / span.len() as f64 }
    };
    let k = runs.len() as f64;
    let mean = |f: &dyn Fn(&(usize, usize)) -> f64| {
        if runs.is_empty() { f64::NAN } else { runs.iter().map(f).sum::<f64>() / k }
    };
    EncounterMetrics {
        frames: d.len(),
        span_frames: span.len(),
        span_s: span.len() as f64 * cfg.frame_period_s,
        low_risk_pct: share(cfg.low_risk_m),
        high_risk_pct: share(cfg.high_risk_m),
        encounters: runs.len(),
        mean_min_distance_m: mean(&|&(a, b)| d[a..b].iter().copied().fold(f64::INFINITY, f64::min)),
        mean_duration_s: mean(&|&(a, b)| (b - a) as f64 * cfg.frame_period_s),
    }
}
