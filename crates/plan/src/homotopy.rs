//! Homotopy classes of candidate bands, seeded by point obstacles at the local maxima of the
//! dynamic risk (paper §V-A; reference slam-ray-teb.md §4.2). These seeds only shape the
//! exploration: they add no cost. A class is identified by the winding angle of the band
//! around every seed: two paths with the same ends are homotopic around point obstacles iff
//! their winding angles agree (they differ by multiples of 2π otherwise).

use foresee_risk::PeakConfig;
use serde::{Deserialize, Serialize};

/// Parameters of the homotopy-class exploration and selection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HomotopyConfig {
    /// Maximal number of candidate bands. Default 5 (sogm yaml `max_number_classes`).
    pub max_classes: usize,
    /// A new best band replaces the current one only if its cost is below this factor times
    /// the current cost. Default 0.99 (sogm yaml `selection_cost_hysteresis`).
    pub selection_cost_hysteresis: f64,
    /// Seeds farther than this from the start–goal segment are ignored, m. Default 2.5
    /// (about half of `roadmap_graph_area_width` 5).
    pub corridor_m: f64,
    /// Lateral distance of the detour points from a seed, m. Default 1.0.
    pub detour_m: f64,
    /// Seeds used (the closest to the robot first). Default 4.
    pub max_seeds: usize,
    /// Peak extraction on the dynamic risk.
    pub peaks: PeakConfig,
}

impl Default for HomotopyConfig {
    fn default() -> Self {
        HomotopyConfig {
            max_classes: 5,
            selection_cost_hysteresis: 0.99,
            corridor_m: 2.5,
            detour_m: 1.0,
            max_seeds: 4,
            peaks: PeakConfig::default(),
        }
    }
}

/// Winding angle (radians) of the polyline around each obstacle.
pub fn winding_signature(path: &[[f64; 2]], obstacles: &[[f64; 2]]) -> Vec<f64> {
    obstacles
        .iter()
        .map(|o| {
            path.windows(2)
                .map(|w| {
                    let (ax, ay) = (w[0][0] - o[0], w[0][1] - o[1]);
                    let (bx, by) = (w[1][0] - o[0], w[1][1] - o[1]);
                    (ax * by - ay * bx).atan2(ax * bx + ay * by)
                })
                .sum()
        })
        .collect()
}

/// Same class: every winding angle agrees within π.
pub(crate) fn same_class(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < std::f64::consts::PI)
}

/// Candidate polylines (each ending at `goal`): the global path itself, then for each
/// seed near the start–goal segment a detour on its left and on its right.
pub(crate) fn candidate_paths(
    start: [f64; 2],
    goal: [f64; 2],
    via_path: &[[f64; 2]],
    seeds: &[[f64; 2]],
    cfg: &HomotopyConfig,
) -> Vec<Vec<[f64; 2]>> {
    let mut out = vec![via_path.to_vec()];
    let (dx, dy) = (goal[0] - start[0], goal[1] - start[1]);
    let len2 = dx * dx + dy * dy;
    if len2 < 1e-9 {
        return out;
    }
    let len = len2.sqrt();
    let normal = [-dy / len, dx / len];
    let mut near: Vec<(f64, [f64; 2])> = seeds
        .iter()
        .filter_map(|&o| {
            let t = ((o[0] - start[0]) * dx + (o[1] - start[1]) * dy) / len2;
            let lateral = ((o[0] - start[0]) * normal[0] + (o[1] - start[1]) * normal[1]).abs();
            (t > 0.05 && t < 0.95 && lateral < cfg.corridor_m).then_some((t, o))
        })
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, o) in near.into_iter().take(cfg.max_seeds) {
        for side in [1.0, -1.0] {
            let q = [o[0] + side * cfg.detour_m * normal[0], o[1] + side * cfg.detour_m * normal[1]];
            out.push(vec![q, goal]);
        }
    }
    out
}
