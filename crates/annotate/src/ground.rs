//! The ground as the z = 0 plane (flat-ground prior; reference `extract_flat_ground`,
//! `network-annotation-sim.md` §8.1 step 6, §8.4 step 2).

use foresee_morpho::MorphoError;

/// Ground mask over `points`: a point with `candidate[i]` is ground when `|z| < max_abs_z_m`
/// and no point of the whole set with `|z| ≥ max_abs_z_m` lies within `clearance_m` (so the
/// bases of walls, furniture legs and feet are not ground).
pub fn flat_ground(
    points: &[[f32; 3]],
    candidate: &[bool],
    max_abs_z_m: f32,
    clearance_m: f32,
) -> Result<Vec<bool>, MorphoError> {
    let low: Vec<usize> = (0..points.len()).filter(|&i| candidate[i] && points[i][2].abs() < max_abs_z_m).collect();
    let high: Vec<[f32; 3]> = points.iter().filter(|p| p[2].abs() >= max_abs_z_m).copied().collect();
    let low_pts: Vec<[f32; 3]> = low.iter().map(|&i| points[i]).collect();
    let near = if clearance_m > 0.0 {
        foresee_morpho::within(&low_pts, &high, clearance_m)?
    } else {
        vec![false; low_pts.len()]
    };
    let mut ground = vec![false; points.len()];
    for (k, &i) in low.iter().enumerate() {
        ground[i] = !near[k];
    }
    Ok(ground)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn floor_is_ground_but_not_under_a_wall() {
        let mut pts = Vec::new();
        for i in 0..50 {
            pts.push([i as f32 * 0.05, 0.0, 0.0]); // floor along x
        }
        for k in 0..20 {
            pts.push([2.5, 0.0, k as f32 * 0.05]); // a wall at x = 2.5 from z = 0
        }
        let cand = vec![true; pts.len()];
        let g = flat_ground(&pts, &cand, 0.25, 0.24).unwrap();
        assert!(g[0] && g[30]);
        assert!(g[49], "floor 5 cm from the wall is 0.255 m from its points above 0.25 m: ground");
        assert!(!g[52], "wall base (z = 0.1 m, 0.15 m under the wall's points above 0.25 m) is not ground");
        assert!(!g[50 + 10], "wall is not ground");
    }
}
