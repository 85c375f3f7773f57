//! The cost terms ("edges") of the band, as weighted residuals `r = √Ω · e` so that
//! `rᵀr` is TEB's χ² (reference slam-ray-teb.md §4.3, §4.5).

use super::band::Band;
use super::optimize::TebProblem;
use super::penalty::{bound_from_below, bound_symmetric, bound_to_interval, fast_sigmoid};
use crate::normalize_angle;

/// One cost term of the band.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Edge {
    /// Velocity limits on segment i (poses i, i+1, interval i).
    Velocity(usize),
    /// Acceleration limits on segments i and i+1.
    Acceleration(usize),
    /// Acceleration from the measured start velocity to segment 0.
    StartAcceleration,
    /// Non-holonomic and forward-drive constraints on segment i.
    Kinematics(usize),
    /// Time optimality of interval i.
    TimeOptimal(usize),
    /// Length of segment i.
    ShortestPath(usize),
    /// Pull of pose i towards a via point.
    ViaPoint(usize, [f64; 2]),
    /// Distance of pose i to a point obstacle.
    Obstacle(usize, [f64; 2]),
    /// Static risk at pose i (paper Fig. 9).
    StaticRisk(usize),
    /// Dynamic risk at pose i at time `t_s` after the risk map's stamp (paper Fig. 9).
    DynamicRisk(usize, f64),
}

/// The free variables an edge depends on (see [`Band::var_count`]), appended to `out`.
pub(crate) fn edge_vars(edge: &Edge, n: usize, out: &mut Vec<usize>) {
    out.clear();
    let pose = |i: usize, out: &mut Vec<usize>, comps: usize| {
        if i > 0 && i + 1 < n {
            out.extend((0..comps).map(|c| 4 * i - 3 + c));
        }
    };
    match *edge {
        Edge::Velocity(i) | Edge::Kinematics(i) => {
            pose(i, out, 3);
            out.push(4 * i);
            pose(i + 1, out, 3);
            if matches!(edge, Edge::Kinematics(_)) {
                out.retain(|&k| k % 4 != 0);
            }
        }
        Edge::Acceleration(i) => {
            pose(i, out, 3);
            out.push(4 * i);
            pose(i + 1, out, 3);
            out.push(4 * (i + 1));
            pose(i + 2, out, 3);
        }
        Edge::StartAcceleration => {
            out.push(0);
            pose(1, out, 3);
        }
        Edge::TimeOptimal(i) => out.push(4 * i),
        Edge::ShortestPath(i) => {
            pose(i, out, 2);
            pose(i + 1, out, 2);
        }
        Edge::ViaPoint(i, _) | Edge::Obstacle(i, _) | Edge::StaticRisk(i) | Edge::DynamicRisk(i, _) => pose(i, out, 2),
    }
}

/// Signed velocity and yaw rate on segment i (TEB's `EdgeVelocity`).
fn segment_velocity(band: &Band, i: usize) -> (f64, f64) {
    let (a, b, dt) = (band.poses[i], band.poses[i + 1], band.dts[i]);
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let v = dx.hypot(dy) / dt * fast_sigmoid(100.0 * (dx * a.theta.cos() + dy * a.theta.sin()));
    (v, normalize_angle(b.theta - a.theta) / dt)
}

/// The weighted residual of an edge (1 or 2 rows) at the band's current values.
pub(crate) fn residual(edge: &Edge, band: &Band, p: &TebProblem<'_>) -> ([f64; 2], usize) {
    let c = p.config;
    let eps = c.penalty_epsilon;
    match *edge {
        Edge::Velocity(i) => {
            let (v, w) = segment_velocity(band, i);
            let ev = bound_to_interval(v, -c.max_vel_x_backwards, c.max_vel_x, eps);
            let ew = bound_symmetric(w, c.max_vel_theta, eps);
            ([c.weight_max_vel_x.sqrt() * ev, c.weight_max_vel_theta.sqrt() * ew], 2)
        }
        Edge::Acceleration(i) => {
            let (v1, w1) = segment_velocity(band, i);
            let (v2, w2) = segment_velocity(band, i + 1);
            let dt = band.dts[i] + band.dts[i + 1];
            let (a, alpha) = (2.0 * (v2 - v1) / dt, 2.0 * (w2 - w1) / dt);
            accel_residual(a, alpha, p)
        }
        Edge::StartAcceleration => {
            let (v1, w1) = segment_velocity(band, 0);
            let dt = band.dts[0];
            let (a, alpha) = ((v1 - p.start_velocity.v_mps) / dt, (w1 - p.start_velocity.omega_radps) / dt);
            accel_residual(a, alpha, p)
        }
        Edge::Kinematics(i) => {
            let (a, b) = (band.poses[i], band.poses[i + 1]);
            let (dx, dy) = (b.x - a.x, b.y - a.y);
            let nh = (a.theta.cos() + b.theta.cos()) * dy - (a.theta.sin() + b.theta.sin()) * dx;
            let forward = bound_from_below(dx * a.theta.cos() + dy * a.theta.sin(), 0.0, 0.0);
            ([c.weight_kinematics_nh.sqrt() * nh, c.weight_kinematics_forward_drive.sqrt() * forward], 2)
        }
        Edge::TimeOptimal(i) => ([c.weight_optimaltime.sqrt() * band.dts[i], 0.0], 1),
        Edge::ShortestPath(i) => ([c.weight_shortest_path.sqrt() * band.poses[i].distance(&band.poses[i + 1]), 0.0], 1),
        Edge::ViaPoint(i, q) => {
            let s = c.weight_viapoint.sqrt();
            ([s * (band.poses[i].x - q[0]), s * (band.poses[i].y - q[1])], 2)
        }
        Edge::Obstacle(i, q) => {
            let d = (band.poses[i].x - q[0]).hypot(band.poses[i].y - q[1]) - c.robot_radius_m;
            let e0 = bound_from_below(d, c.min_obstacle_dist_m, eps);
            let e1 = bound_from_below(d, c.inflation_dist_m, 0.0);
            ([c.weight_obstacle.sqrt() * e0, c.weight_inflation.sqrt() * e1], 2)
        }
        Edge::StaticRisk(i) => {
            let value = p.risk.as_ref().map_or(0.0, |r| r.map.sample_static(band.poses[i].x, band.poses[i].y).value);
            let w = c.weight_static_risk;
            ([(c.static_information * w).sqrt() * w * value, 0.0], 1)
        }
        Edge::DynamicRisk(i, t_s) => {
            let (x, y) = (band.poses[i].x, band.poses[i].y);
            let value = p.risk.as_ref().map_or(0.0, |r| r.map.sample_dynamic(x, y, t_s, c.risk_time_lookup).value);
            let w = c.weight_dynamic_risk;
            ([(c.dynamic_information * w).sqrt() * w * value, 0.0], 1)
        }
    }
}

fn accel_residual(a: f64, alpha: f64, p: &TebProblem<'_>) -> ([f64; 2], usize) {
    let c = p.config;
    let ea = bound_symmetric(a, c.acc_lim_x, c.penalty_epsilon);
    let eb = bound_symmetric(alpha, c.acc_lim_theta, c.penalty_epsilon);
    ([c.weight_acc_lim_x.sqrt() * ea, c.weight_acc_lim_theta.sqrt() * eb], 2)
}

/// The edges of the band for one outer iteration: risk times, via-point and obstacle
/// associations are fixed here, as TEB rebuilds its graph each outer iteration.
pub(crate) fn build_edges(band: &Band, p: &TebProblem<'_>, edges: &mut Vec<Edge>) {
    let c = p.config;
    let n = band.len();
    edges.clear();
    edges.push(Edge::StartAcceleration);
    for i in 0..n - 1 {
        edges.extend([Edge::Velocity(i), Edge::Kinematics(i), Edge::TimeOptimal(i)]);
        if c.weight_shortest_path > 0.0 {
            edges.push(Edge::ShortestPath(i));
        }
        if i + 2 < n {
            edges.push(Edge::Acceleration(i));
        }
    }
    if c.weight_viapoint > 0.0 {
        let mut from = 1;
        for &q in p.via_points {
            let Some(best) = (from..n - 1).min_by(|&a, &b| dist2(band, a, q).total_cmp(&dist2(band, b, q))) else {
                break;
            };
            edges.push(Edge::ViaPoint(best, q));
            from = best;
        }
    }
    if c.weight_obstacle > 0.0 || c.weight_inflation > 0.0 {
        for i in 1..n - 1 {
            nearest_obstacles(band, i, p, edges);
        }
    }
    if let Some(risk) = &p.risk {
        let times = band.times();
        let layers = risk.map.dynamic_layers();
        let last_s =
            if c.hold_last_risk_layer && layers > 0 { risk.map.dynamic_time_s(layers - 1) } else { f64::INFINITY };
        for (i, &t_s) in times.iter().enumerate().take(n - 1).skip(c.risk_first_pose.max(1)) {
            if c.weight_static_risk > 0.0 {
                edges.push(Edge::StaticRisk(i));
            }
            if c.weight_dynamic_risk > 0.0 {
                edges.push(Edge::DynamicRisk(i, (risk.age_s + t_s).min(last_s)));
            }
        }
    }
}

fn dist2(band: &Band, i: usize, q: [f64; 2]) -> f64 {
    (band.poses[i].x - q[0]).powi(2) + (band.poses[i].y - q[1]).powi(2)
}

/// Adds edges to the `obstacles_per_pose` closest obstacles within the cutoff.
fn nearest_obstacles(band: &Band, i: usize, p: &TebProblem<'_>, edges: &mut Vec<Edge>) {
    let c = p.config;
    let cutoff2 = (c.obstacle_cutoff_m + c.robot_radius_m).powi(2);
    let mut best: Vec<(f64, usize)> = Vec::with_capacity(c.obstacles_per_pose + 1);
    for (k, &q) in p.obstacles.iter().enumerate() {
        let d2 = dist2(band, i, q);
        if d2 > cutoff2 || (best.len() == c.obstacles_per_pose && d2 >= best[best.len() - 1].0) {
            continue;
        }
        let at = best.partition_point(|&(d, _)| d <= d2);
        best.insert(at, (d2, k));
        best.truncate(c.obstacles_per_pose);
    }
    edges.extend(best.into_iter().map(|(_, k)| Edge::Obstacle(i, p.obstacles[k])));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::teb::optimize::RiskContext;
    use crate::{Pose2, TebConfig, VelocityCommand};
    use foresee_core::Stamp;
    use foresee_risk::RiskMap;

    fn dynamic_times(hold: bool) -> Vec<f64> {
        let map = RiskMap {
            stamp: Stamp(0),
            h: 4,
            w: 4,
            cell_m: 1.0,
            origin_xy: [-2.0, -2.0],
            dt_s: 0.1,
            dyn_t0_s: 0.1,
            data: vec![0.0; 41 * 16],
        };
        let config = TebConfig { hold_last_risk_layer: hold, ..TebConfig::default() };
        // 11 poses 1 s apart: most of them past the 4 s horizon.
        let band = Band { poses: (0..=10).map(|i| Pose2::new(0.1 * i as f64, 0.0, 0.0)).collect(), dts: vec![1.0; 10] };
        let problem = TebProblem {
            config: &config,
            start_velocity: VelocityCommand::STOP,
            via_points: &[],
            obstacles: &[],
            risk: Some(RiskContext { map: &map, age_s: 0.25 }),
        };
        let mut edges = Vec::new();
        build_edges(&band, &problem, &mut edges);
        edges
            .iter()
            .filter_map(|e| match e {
                Edge::DynamicRisk(_, t) => Some(*t),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn poses_past_the_horizon_can_hold_the_last_layer() {
        let ignore = dynamic_times(false);
        assert_eq!(ignore.first().copied(), Some(2.25));
        assert_eq!(ignore.last().copied(), Some(9.25));
        let hold = dynamic_times(true);
        assert_eq!(hold.len(), ignore.len());
        assert!(hold.iter().all(|&t| t <= 4.0 + 1e-12), "{hold:?}");
        assert_eq!(hold.iter().filter(|&&t| (t - 4.0).abs() < 1e-12).count(), 6);
    }
}
