//! From a lidar turn to what the navigation sees: the points in the world frame (placed
//! with the localization's pose), and the NoPreds obstacle points.

use crate::config::ObstaclePointsConfig;
use foresee_core::{Iso3, PointCloud, SimCategory};
use nalgebra::Point3;

/// Where the robot is, as the navigation believes. Pluggable: ground truth now, PointMap
/// localization later.
pub trait Localization: Send {
    /// The estimated `world_from_base` at `t_s`, given the simulator's true pose then and
    /// the frame just scanned (sensor frame; `None` between frames).
    fn world_from_base(&mut self, t_s: f64, truth: &Iso3, frame: Option<&PointCloud>) -> Iso3;
}

/// The simulator's true pose (the paper's simulation uses point_slam on a preloaded map;
/// ground truth isolates the planner's behaviour).
#[derive(Debug, Clone, Copy, Default)]
pub struct GroundTruthLocalization;

impl Localization for GroundTruthLocalization {
    fn world_from_base(&mut self, _t_s: f64, truth: &Iso3, _frame: Option<&PointCloud>) -> Iso3 {
        *truth
    }
}

/// The points of one lidar turn above the floor, in the world frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObservedFrame {
    /// Frame stamp (time of column 0), s.
    pub stamp_s: f64,
    /// World x, y of each point, m.
    pub xy: Vec<[f32; 2]>,
    /// World z of each point, m.
    pub z: Vec<f32>,
    /// Ground-truth category of each point (the simulator's labels, as `gt_sogm.py` uses).
    pub category: Vec<SimCategory>,
}

impl ObservedFrame {
    /// Fills the frame from a scan (`cloud` in the sensor frame at each point's firing
    /// time `stamp + time_s`). `true_world_from_sensor(t)` de-skews with the true motion;
    /// `estimate_from_truth` (estimated · true⁻¹ base pose at the stamp) then places the
    /// frame where the localization believes it is. Only points with z in `z_band` are kept.
    pub fn fill(
        &mut self,
        stamp_s: f64,
        cloud: &PointCloud,
        true_world_from_sensor: impl Fn(f64) -> Iso3,
        estimate_from_truth: &Iso3,
        z_band: [f64; 2],
    ) {
        self.stamp_s = stamp_s;
        self.xy.clear();
        self.z.clear();
        self.category.clear();
        let times = cloud.time_s.as_deref();
        let cats = cloud.category.as_deref();
        let mut last_t = f32::NAN;
        let mut pose = Iso3::identity();
        for i in 0..cloud.len() {
            let t = times.map_or(0.0, |t| t[i]);
            if t != last_t {
                pose = estimate_from_truth * true_world_from_sensor(stamp_s + f64::from(t));
                last_t = t;
            }
            let p = pose * Point3::new(f64::from(cloud.x[i]), f64::from(cloud.y[i]), f64::from(cloud.z[i]));
            if p.z < z_band[0] || p.z > z_band[1] {
                continue;
            }
            self.xy.push([p.x as f32, p.y as f32]);
            self.z.push(p.z as f32);
            self.category.push(cats.map_or(SimCategory::Wall, |c| c[i]));
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.xy.len()
    }

    /// True without points.
    pub fn is_empty(&self) -> bool {
        self.xy.is_empty()
    }
}

/// NoPreds obstacles: the frame's points in the height band and radius, one per cell
/// (the first in firing order), sorted by cell for determinism.
pub fn obstacle_points(frame: &ObservedFrame, robot_xy: [f64; 2], cfg: &ObstaclePointsConfig, out: &mut Vec<[f64; 2]>) {
    out.clear();
    let mut cells: Vec<(i64, i64, usize)> = Vec::new();
    let r2 = cfg.radius_m * cfg.radius_m;
    for (i, (p, &z)) in frame.xy.iter().zip(&frame.z).enumerate() {
        let (x, y, z) = (f64::from(p[0]), f64::from(p[1]), f64::from(z));
        if z < cfg.z_m[0] || z > cfg.z_m[1] {
            continue;
        }
        if (x - robot_xy[0]).powi(2) + (y - robot_xy[1]).powi(2) > r2 {
            continue;
        }
        cells.push(((x / cfg.cell_m).floor() as i64, (y / cfg.cell_m).floor() as i64, i));
    }
    cells.sort_unstable();
    cells.dedup_by_key(|c| (c.0, c.1));
    out.extend(cells.iter().map(|&(_, _, i)| [f64::from(frame.xy[i][0]), f64::from(frame.xy[i][1])]));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obstacle_points_are_thinned_and_filtered() {
        let frame = ObservedFrame {
            stamp_s: 0.0,
            xy: vec![[1.0, 0.0], [1.02, 0.01], [2.0, 0.0], [9.0, 0.0], [1.5, 0.0]],
            z: vec![0.5, 0.5, 0.5, 0.5, 2.5],
            category: vec![SimCategory::Wall; 5],
        };
        let mut out = Vec::new();
        obstacle_points(&frame, [0.0, 0.0], &ObstaclePointsConfig::default(), &mut out);
        assert_eq!(out.len(), 2, "{out:?}");
    }
}
