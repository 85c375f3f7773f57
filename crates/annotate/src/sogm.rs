//! Per-frame 2D+t SOGM points (paper §III-C last paragraph; reference §5.1): the obstacle
//! points of a labelled frame (permanent, movable, dynamic) projected to the ground plane with
//! their per-point time, grid-subsampled in (x, y, t), isolated dynamic points removed, and the
//! dynamic points opened by the static ones (r = 0.3 m).

use crate::AnnotateConfig;
use foresee_core::Label;
use foresee_morpho::MorphoError;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use std::num::NonZeroUsize;

/// One SOGM point: map-frame x, y (m), per-point time t (s after the frame stamp) and label
/// (permanent, movable or dynamic).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SogmPoint {
    /// x, m (map frame).
    pub x: f32,
    /// y, m (map frame).
    pub y: f32,
    /// Time after the frame stamp, s.
    pub t: f32,
    /// Permanent, movable or dynamic.
    pub label: Label,
}

/// The static obstacles of a session (permanent + movable buffer points) in 2D, for the
/// opening of the dynamic points.
#[derive(Debug)]
pub struct StaticIndex {
    tree: Option<ImmutableKdTree<f32, 2>>,
}

impl StaticIndex {
    /// Indexes the xy of the static points, subsampled on a `dl_m` grid.
    pub fn new(points_xy: &[[f32; 2]], dl_m: f32) -> Result<StaticIndex, MorphoError> {
        let mut keys: Vec<(i32, i32)> =
            points_xy.iter().map(|p| ((p[0] / dl_m).floor() as i32, (p[1] / dl_m).floor() as i32)).collect();
        keys.sort_unstable();
        keys.dedup();
        let cells: Vec<[f32; 2]> =
            keys.iter().map(|&(i, j)| [(i as f32 + 0.5) * dl_m, (j as f32 + 0.5) * dl_m]).collect();
        let tree = if cells.is_empty() {
            None
        } else {
            let skewed: Vec<[f32; 2]> = cells.iter().map(skew2).collect();
            Some(ImmutableKdTree::new_from_slice(&skewed).map_err(|e| MorphoError::Tree { reason: e.to_string() })?)
        };
        Ok(StaticIndex { tree })
    }

    fn within(&self, q: &[f32; 2], r: f32) -> bool {
        self.tree
            .as_ref()
            .is_some_and(|t| t.query(&skew2(q)).nearest_one::<SquaredEuclidean<f32>>().execute().distance <= r * r)
    }
}

/// A fixed rotation of the plane (0.5 rad) for the 2D trees: walls at constant x or y would
/// defeat the axis-aligned splits (see `labels::skew`).
fn skew2(p: &[f32; 2]) -> [f32; 2] {
    const C: f32 = 0.877_582_6;
    const S: f32 = 0.479_425_5;
    [C * p[0] - S * p[1], S * p[0] + C * p[1]]
}

fn tree2(points: &[[f32; 2]]) -> Result<Option<ImmutableKdTree<f32, 2>>, MorphoError> {
    if points.is_empty() {
        return Ok(None);
    }
    ImmutableKdTree::new_from_slice(points).map(Some).map_err(|e| MorphoError::Tree { reason: e.to_string() })
}

/// The SOGM points of one frame: `world[i]` (map frame), `time_s[i]` and `labels[i]` per raw
/// point; `statics` = the session's static obstacles.
pub fn frame_sogm_points(
    world: &[[f32; 3]],
    time_s: &[f32],
    labels: &[Label],
    statics: &StaticIndex,
    cfg: &AnnotateConfig,
) -> Result<Vec<SogmPoint>, MorphoError> {
    let obstacle = |l: Label| matches!(l, Label::Permanent | Label::Movable | Label::Dynamic);
    // Grid subsampling in (x, y, t): barycentres, majority label (ties: the higher label).
    let (dl, dt) = (cfg.sogm_dl_m, cfg.sogm_dt_s);
    let mut keyed: Vec<((i32, i32, i32), u32)> = (0..world.len())
        .filter(|&i| obstacle(labels[i]))
        .map(|i| {
            let p = world[i];
            (((p[0] / dl).floor() as i32, (p[1] / dl).floor() as i32, (time_s[i] / dt).floor() as i32), i as u32)
        })
        .collect();
    keyed.sort_unstable();
    let mut cells: Vec<SogmPoint> = Vec::new();
    let mut k = 0;
    while k < keyed.len() {
        let key = keyed[k].0;
        let (mut sx, mut sy, mut st, mut n) = (0.0f64, 0.0f64, 0.0f64, 0usize);
        let mut votes = [0usize; 5];
        while k < keyed.len() && keyed[k].0 == key {
            let i = keyed[k].1 as usize;
            sx += f64::from(world[i][0]);
            sy += f64::from(world[i][1]);
            st += f64::from(time_s[i]);
            n += 1;
            votes[labels[i].as_u8() as usize] += 1;
            k += 1;
        }
        let best = (2..5).rev().max_by_key(|&c| votes[c]).unwrap_or(2);
        let label = Label::from_u8(best as u8).unwrap_or(Label::Permanent);
        let nf = n as f64;
        cells.push(SogmPoint { x: (sx / nf) as f32, y: (sy / nf) as f32, t: (st / nf) as f32, label });
    }
    // Isolated dynamic points (2D neighbours among the frame's dynamic cells).
    let dyn_idx: Vec<usize> = (0..cells.len()).filter(|&i| cells[i].label == Label::Dynamic).collect();
    let dyn_xy: Vec<[f32; 2]> = dyn_idx.iter().map(|&i| [cells[i].x, cells[i].y]).collect();
    let mut removed = vec![false; cells.len()];
    if let (Some(tree), Some(k)) = (tree2(&dyn_xy)?, NonZeroUsize::new(cfg.sogm_isolated_min_neighbors + 1)) {
        let r2 = cfg.sogm_isolated_radius_m * cfg.sogm_isolated_radius_m;
        for (j, q) in dyn_xy.iter().enumerate() {
            let found = tree.query(q).nearest_n::<SquaredEuclidean<f32>>(k).within(r2).execute();
            if found.len() < k.get() {
                removed[dyn_idx[j]] = true;
            }
        }
    }
    // Opening of dynamic by static: erode the dynamic points near a static one, then the
    // survivors win back the eroded points within the dilation radius.
    let kept: Vec<usize> = dyn_idx.iter().copied().filter(|&i| !removed[i]).collect();
    let eroded: Vec<bool> =
        kept.iter().map(|&i| statics.within(&[cells[i].x, cells[i].y], cfg.sogm_open_erode_m)).collect();
    let survivors: Vec<[f32; 2]> =
        kept.iter().zip(&eroded).filter(|(_, e)| !**e).map(|(&i, _)| [cells[i].x, cells[i].y]).collect();
    let surv_tree = tree2(&survivors)?;
    let r2 = cfg.sogm_open_dilate_m * cfg.sogm_open_dilate_m;
    for (&i, &e) in kept.iter().zip(&eroded) {
        if e {
            let back = surv_tree.as_ref().is_some_and(|t| {
                t.query(&[cells[i].x, cells[i].y]).nearest_one::<SquaredEuclidean<f32>>().execute().distance <= r2
            });
            removed[i] = !back;
        }
    }
    Ok(cells.into_iter().zip(removed).filter(|(_, r)| !r).map(|(c, _)| c).collect())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn person_far_from_walls_survives_speck_near_wall_does_not() {
        let cfg = AnnotateConfig::default();
        let wall: Vec<[f32; 2]> = (0..100).map(|k| [k as f32 * 0.03, 0.0]).collect();
        let statics = StaticIndex::new(&wall, 0.03).unwrap();
        let (mut world, mut t, mut labels) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..10 {
            for j in 0..10 {
                world.push([1.0 + i as f32 * 0.03, 2.0 + j as f32 * 0.03, 1.0]); // a person
                t.push(0.05);
                labels.push(Label::Dynamic);
            }
        }
        for i in 0..4 {
            world.push([1.0 + i as f32 * 0.03, 0.1, 1.0]); // dynamic speck on the wall
            t.push(0.05);
            labels.push(Label::Dynamic);
        }
        world.push([0.5, 0.0, 1.0]); // a wall point
        t.push(0.02);
        labels.push(Label::Permanent);
        world.push([0.0, 0.0, 0.0]); // ground: dropped
        t.push(0.02);
        labels.push(Label::Ground);
        let pts = frame_sogm_points(&world, &t, &labels, &statics, &cfg).unwrap();
        let dynamic: Vec<_> = pts.iter().filter(|p| p.label == Label::Dynamic).collect();
        assert_eq!(dynamic.len(), 100);
        assert!(dynamic.iter().all(|p| p.y > 1.5));
        assert_eq!(pts.iter().filter(|p| p.label == Label::Permanent).count(), 1);
        assert_eq!(pts.len(), 101);
    }
}
