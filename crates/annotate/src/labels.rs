//! Labels of the buffer cloud (paper §III-C, Fig. 4 b–e; reference §8.4 steps 2–5): closings
//! of the map's permanent and ground points over the new points, occupancy thresholds on the
//! remaining points, and the two noise-removal closings.

use crate::AnnotateConfig;
use foresee_core::Label;
use foresee_morpho::{BallIndex, MorphoError, closing_masked};
use foresee_ray::Occupancy;

/// A fixed generic rotation applied to the points of every k-d tree and to its queries
/// (distances are unchanged). Maps are made of axis-aligned planes (the flattened ground at
/// exactly z = 0, walls at constant x or y): split planes of an axis-aligned k-d tree then pass
/// through thousands of points at distance zero, nothing is pruned and a query costs 10–100×
/// more (measured: 2.5 s instead of ~0.1 s for 200k queries on a 1M-point map).
pub(crate) fn skew(p: &[f32; 3]) -> [f32; 3] {
    // Rotation by 0.9 rad about (0.3, 0.5, 0.7)/|…| (Rodrigues), rows of the matrix.
    const R: [[f32; 3]; 3] = [
        [0.662_640_2, -0.533_485_4, 0.525_643_7],
        [0.670_252_8, 0.735_582_9, -0.098_381_8],
        [-0.334_169_3, 0.417_506, 0.844_996_9],
    ];
    [0, 1, 2].map(|r| R[r][0] * p[0] + R[r][1] * p[1] + R[r][2] * p[2])
}

/// "Is any point of the set within r of q": [`BallIndex`] in 3-D (a hash grid sized for one
/// radius at construction; `Tree3::new(points, r)`, `near(queries, active, r)`).
pub type Tree3 = BallIndex<3>;

/// The map's proximity indices, built once and shared by the sessions annotated with it.
#[derive(Debug)]
pub struct MapTrees {
    /// Every map point (new-point test).
    pub all: Tree3,
    /// Permanent points (closing of permanent over new points).
    pub permanent: Tree3,
    /// Ground points (closing of ground over new points).
    pub ground: Tree3,
    /// Points with `|z| ≥ ground_max_abs_z_m` (flat-ground clearance).
    pub high: Tree3,
}

impl MapTrees {
    /// Trees of a map given its points and labels.
    pub fn new(points: &[[f32; 3]], labels: &[Label], cfg: &AnnotateConfig) -> Result<MapTrees, MorphoError> {
        let pick = |f: &dyn Fn(usize) -> bool| -> Vec<[f32; 3]> {
            (0..points.len()).filter(|&i| f(i)).map(|i| points[i]).collect()
        };
        Ok(MapTrees {
            all: Tree3::new(points, cfg.new_point_dist_m)?,
            permanent: Tree3::new(&pick(&|i| labels[i] == Label::Permanent), cfg.permanent_dilate_m)?,
            ground: Tree3::new(&pick(&|i| labels[i] == Label::Ground), cfg.ground_dilate_m)?,
            high: Tree3::new(&pick(&|i| points[i][2].abs() >= cfg.ground_max_abs_z_m), cfg.ground_clearance_m)?,
        })
    }
}

/// Which session points are new: no map point within `dist_m`.
pub fn new_point_mask(map: &MapTrees, session: &[[f32; 3]], dist_m: f32) -> Vec<bool> {
    map.all.near(session, None, dist_m).into_iter().map(|near| !near).collect()
}

/// The closing `C(A, B)` of a positive set `A` (as a tree) over the negatives `B` with
/// `active[j]` (paper §III-C; as [`foresee_morpho::closing`], reference
/// `sparse_point_closing`), returning only which negatives turn positive: the original
/// positives never change when `erode_r ≤ dilate_r`, so they need not be queried.
pub fn close_over(
    positive: &Tree3,
    negatives: &[[f32; 3]],
    active: &[bool],
    dilate_r: f32,
    erode_r: f32,
) -> Result<Vec<bool>, MorphoError> {
    let near_a = positive.near(negatives, Some(active), dilate_r);
    let remaining: Vec<[f32; 3]> =
        (0..negatives.len()).filter(|&j| active[j] && !near_a[j]).map(|j| negatives[j]).collect();
    let lost = Tree3::new(&remaining, erode_r)?.near(negatives, Some(&near_a), erode_r);
    Ok(near_a.iter().zip(lost).map(|(&n, l)| n && !l).collect())
}

/// Static labels of the new points (Fig. 4 b): closed by the map's permanent points →
/// `Permanent`; closed by the map's ground points at ground height, or on the flat ground
/// (ground seen only in this session, e.g. under furniture that moved away) → `Ground`; the
/// rest `None` (to be ray-traced).
pub fn close_static(map: &MapTrees, new: &[[f32; 3]], cfg: &AnnotateConfig) -> Result<Vec<Option<Label>>, MorphoError> {
    let mut labels: Vec<Option<Label>> = vec![None; new.len()];
    // Closing of the permanent points over the new points (paper r = 0.9 m).
    let all = vec![true; new.len()];
    let perm = close_over(&map.permanent, new, &all, cfg.permanent_dilate_m, cfg.permanent_erode_m)?;
    for (l, &p) in labels.iter_mut().zip(&perm) {
        if p {
            *l = Some(Label::Permanent);
        }
    }
    // Closing of the ground points over the remaining new points (paper r = 0.2 m).
    let rest: Vec<bool> = perm.iter().map(|p| !p).collect();
    let ground = close_over(&map.ground, new, &rest, cfg.ground_dilate_m, cfg.ground_erode_m)?;
    // Flat ground: low and clear of every high point (map or new).
    let zmax = cfg.ground_max_abs_z_m;
    let low: Vec<bool> = (0..new.len()).map(|j| rest[j] && new[j][2].abs() < zmax).collect();
    let high_new: Vec<[f32; 3]> = new.iter().filter(|p| p[2].abs() >= zmax).copied().collect();
    let blocked_map = map.high.near(new, Some(&low), cfg.ground_clearance_m);
    let blocked_new = Tree3::new(&high_new, cfg.ground_clearance_m)?.near(new, Some(&low), cfg.ground_clearance_m);
    for j in 0..new.len() {
        let flat = low[j] && !blocked_map[j] && !blocked_new[j];
        if rest[j] && ((ground[j] && new[j][2].abs() < zmax) || flat) {
            labels[j] = Some(Label::Ground);
        }
    }
    Ok(labels)
}

/// The label of a ray-traced point from its counts: dynamic when `p = o/n < τ_s`, movable when
/// `p > τ_m`, uncertain otherwise or when seen fewer than `n_min` times.
pub fn occupancy_label(seen: u32, occupied: u32, n_min: u32, cfg: &AnnotateConfig) -> Label {
    if seen < n_min.max(1) {
        return Label::Uncertain;
    }
    let p = occupied as f32 / seen as f32;
    if p < cfg.dynamic_max_occupancy {
        Label::Dynamic
    } else if p > cfg.movable_min_occupancy {
        Label::Movable
    } else {
        Label::Uncertain
    }
}

/// Labels of the ray-traced points from their occupancy.
pub fn classify(occupancy: &Occupancy, n_min: u32, cfg: &AnnotateConfig) -> Vec<Label> {
    occupancy.seen.iter().zip(&occupancy.occupied).map(|(&n, &o)| occupancy_label(n, o, n_min, cfg)).collect()
}

/// The two noise-removal steps on the ray-traced points (Fig. 4 e): a closing of dynamic over
/// movable (0.12 m) cleans tiny movable groups inside dynamic areas, then closings of movable
/// over dynamic (0.9, 0.4, 0.2 m) keep only large dynamic groups.
pub fn remove_noise(points: &[[f32; 3]], labels: &mut [Label], cfg: &AnnotateConfig) -> Result<(), MorphoError> {
    let masks = |labels: &[Label], a: Label, b: Label| -> (Vec<bool>, Vec<bool>) {
        (labels.iter().map(|l| *l == a).collect(), labels.iter().map(|l| *l == b).collect())
    };
    let (pos, neg) = masks(labels, Label::Dynamic, Label::Movable);
    let closed = closing_masked(points, &pos, &neg, cfg.dynamic_dilate_m, cfg.dynamic_erode_m)?;
    for (l, c) in labels.iter_mut().zip(&closed) {
        if *c {
            *l = Label::Dynamic;
        }
    }
    for &d in &cfg.movable_dilate_m {
        let (pos, neg) = masks(labels, Label::Movable, Label::Dynamic);
        let closed = closing_masked(points, &pos, &neg, d, d * cfg.movable_erode_factor)?;
        for (l, c) in labels.iter_mut().zip(&closed) {
            if *c {
                *l = Label::Movable;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn skew_is_a_rotation() {
        let a = [1.0, 2.0, 3.0];
        let b = [-0.5, 0.25, 2.0];
        let d =
            |p: [f32; 3], q: [f32; 3]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
        assert!((d(a, b) - d(skew(&a), skew(&b))).abs() < 1e-5);
        assert!((d(a, [0.0; 3]) - d(skew(&a), [0.0; 3])).abs() < 1e-5);
    }

    #[test]
    fn thresholds_follow_the_paper() {
        let c = AnnotateConfig::default();
        assert_eq!(occupancy_label(20, 2, 10, &c), Label::Dynamic); // p = 0.1
        assert_eq!(occupancy_label(20, 18, 10, &c), Label::Movable); // p = 0.9
        assert_eq!(occupancy_label(20, 9, 10, &c), Label::Uncertain); // p = 0.45
        assert_eq!(occupancy_label(5, 0, 10, &c), Label::Uncertain); // too few rays
    }

    #[test]
    fn small_movable_group_inside_dynamic_becomes_dynamic() {
        let c = AnnotateConfig::default();
        let mut pts = Vec::new();
        let mut labels = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                pts.push([i as f32 * 0.05, j as f32 * 0.05, 1.0]);
                labels.push(if (i, j) == (20, 20) { Label::Movable } else { Label::Dynamic });
            }
        }
        remove_noise(&pts, &mut labels, &c).unwrap();
        assert!(labels.iter().all(|l| *l == Label::Dynamic));
    }

    #[test]
    fn new_points_near_walls_become_permanent_far_ones_stay() {
        for c in [AnnotateConfig::default(), AnnotateConfig::paper()] {
            near_walls_permanent_far_stay(&c);
        }
    }

    fn near_walls_permanent_far_stay(c: &AnnotateConfig) {
        let mut map = Vec::new();
        let mut labels = Vec::new();
        for k in 0..100 {
            map.push([k as f32 * 0.05, 0.0, 1.0]); // wall line
            labels.push(Label::Permanent);
            map.push([k as f32 * 0.05, -1.0, 0.0]); // floor line
            labels.push(Label::Ground);
        }
        let trees = MapTrees::new(&map, &labels, c).unwrap();
        let mut new = vec![[2.0, 0.1, 1.0]]; // a new point on the wall
        for k in 0..20 {
            new.push([2.0 + k as f32 * 0.05, 3.0, 1.0]); // a new object far from the wall
        }
        new.push([1.0, 5.0, 0.01]); // floor seen only now, far from everything
        let got = close_static(&trees, &new, c).unwrap();
        assert_eq!(got[0], Some(Label::Permanent));
        assert!(got[1..21].iter().all(Option::is_none));
        assert_eq!(got[21], Some(Label::Ground));
        // the closing over positives agrees with foresee-morpho's
        let all: Vec<[f32; 3]> = map.iter().chain(&new).copied().collect();
        let pos: Vec<bool> = (0..all.len()).map(|i| i < map.len() && labels[i] == Label::Permanent).collect();
        let neg: Vec<bool> = (0..all.len()).map(|i| i >= map.len()).collect();
        let (d, e) = (c.permanent_dilate_m, c.permanent_erode_m);
        let reference = closing_masked(&all, &pos, &neg, d, e).unwrap();
        let ours = close_over(&trees.permanent, &new, &vec![true; new.len()], d, e).unwrap();
        assert_eq!(&reference[map.len()..], &ours[..]);
    }
}
