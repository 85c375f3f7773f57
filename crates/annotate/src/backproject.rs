//! Back-projection of the buffer labels to the raw frame points (paper §III-C, Fig. 4 f;
//! reference §8.4 step 6): each raw point, placed in the map with its own time's pose (motion
//! distortion), takes the label of its nearest buffer point; at the foot of a structure, a
//! point above the floor's noise band takes the structure's label ([`LabelIndex::with_feet`]).

use foresee_core::Label;
use foresee_io::store::MapLimits;
use foresee_morpho::MorphoError;
use foresee_slam::geom::{KeyMap, cell_of, pack_cell};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

fn key(p: &[f32; 3], inv: f32) -> u64 {
    pack_cell(cell_of(*p, inv))
}

/// The labelled buffer as a nearest-neighbour index.
#[derive(Debug)]
pub struct LabelIndex {
    tree: Option<ImmutableKdTree<f32, 3>>,
    /// First buffer point of each voxel: a raw point in an occupied voxel takes its label
    /// without a tree query (the buffer is a voxel map, so this is the nearest point up to the
    /// voxel size).
    voxels: KeyMap<u32>,
    inv_voxel: f32,
    labels: Vec<Label>,
    max_d2: f32,
    limits: Option<MapLimits>,
    feet: Option<Feet>,
}

/// The non-ground buffer points, for the raw points above the ground band.
#[derive(Debug)]
struct Feet {
    tree: ImmutableKdTree<f32, 3>,
    /// Buffer index of each tree point.
    index: Vec<u32>,
    band_m: f32,
    r2: f32,
}

impl LabelIndex {
    /// Indexes `points` with their `labels` (`voxel_m`: the buffer's voxel). Raw points farther
    /// than `max_dist_m` from every buffer point, or outside `limits`, are uncertain.
    pub fn new(
        points: &[[f32; 3]],
        labels: Vec<Label>,
        voxel_m: f32,
        max_dist_m: f32,
        limits: Option<MapLimits>,
    ) -> Result<LabelIndex, MorphoError> {
        let tree = if points.is_empty() {
            None
        } else {
            let skewed: Vec<[f32; 3]> = points.iter().map(crate::labels::skew).collect();
            Some(ImmutableKdTree::new_from_slice(&skewed).map_err(|e| MorphoError::Tree { reason: e.to_string() })?)
        };
        let inv_voxel = 1.0 / voxel_m;
        let mut voxels = KeyMap::with_capacity_and_hasher(points.len(), Default::default());
        for (i, p) in points.iter().enumerate() {
            voxels.entry(key(p, inv_voxel)).or_insert(i as u32);
        }
        Ok(LabelIndex { tree, voxels, inv_voxel, labels, max_d2: max_dist_m * max_dist_m, limits, feet: None })
    }

    /// A raw point that would be ground but lies more than `band_m` above the flattened ground
    /// (z = 0) takes the label of the nearest non-ground buffer point within `radius_m`, when
    /// there is one (the bottom of a wall, a chair leg, a foot); `band_m` or `radius_m` 0: off.
    pub fn with_feet(mut self, points: &[[f32; 3]], band_m: f32, radius_m: f32) -> Result<LabelIndex, MorphoError> {
        let index: Vec<u32> = (0..points.len() as u32).filter(|&i| self.labels[i as usize] != Label::Ground).collect();
        self.feet = if band_m > 0.0 && radius_m > 0.0 && !index.is_empty() {
            let skewed: Vec<[f32; 3]> = index.iter().map(|&i| crate::labels::skew(&points[i as usize])).collect();
            let tree =
                ImmutableKdTree::new_from_slice(&skewed).map_err(|e| MorphoError::Tree { reason: e.to_string() })?;
            Some(Feet { tree, index, band_m, r2: radius_m * radius_m })
        } else {
            None
        };
        Ok(self)
    }

    /// The label of each world point.
    pub fn label(&self, world: &[[f32; 3]]) -> Vec<Label> {
        let Some(tree) = &self.tree else { return vec![Label::Uncertain; world.len()] };
        world
            .par_iter()
            .with_min_len(2048)
            .map(|p| {
                if let Some(l) = &self.limits
                    && (0..3).any(|k| f64::from(p[k]) < l[k][0] || f64::from(p[k]) > l[k][1])
                {
                    return Label::Uncertain;
                }
                let label = if let Some(&i) = self.voxels.get(&key(p, self.inv_voxel)) {
                    self.labels[i as usize]
                } else {
                    let nn = tree.query(&crate::labels::skew(p)).nearest_one::<SquaredEuclidean<f32>>().execute();
                    if nn.distance <= self.max_d2 { self.labels[nn.item as usize] } else { Label::Uncertain }
                };
                match &self.feet {
                    Some(f) if label == Label::Ground && p[2] > f.band_m => {
                        let nn = f.tree.query(&crate::labels::skew(p)).nearest_one::<SquaredEuclidean<f32>>().execute();
                        if nn.distance <= f.r2 { self.labels[f.index[nn.item as usize] as usize] } else { label }
                    }
                    _ => label,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn nearest_label_distance_and_limits() {
        let idx = LabelIndex::new(
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
            vec![Label::Ground, Label::Dynamic],
            0.03,
            0.3,
            Some([[-5.0, 1.05], [-5.0, 5.0], [-5.0, 5.0]]),
        )
        .unwrap();
        let got = idx.label(&[[0.1, 0.0, 0.0], [0.9, 0.1, 0.0], [0.5, 2.0, 0.0], [1.1, 0.0, 0.0]]);
        assert_eq!(got, vec![Label::Ground, Label::Dynamic, Label::Uncertain, Label::Uncertain]);
    }

    #[test]
    fn the_foot_of_a_wall_is_the_wall_and_the_floor_beside_it_stays_ground() {
        // flattened floor every 3 cm up to a wall at x = 1, the wall every 3 cm from z = 3 cm
        let mut pts = Vec::new();
        let mut labels = Vec::new();
        for i in 0..34 {
            pts.push([i as f32 * 0.03, 0.0, 0.0]);
            labels.push(Label::Ground);
        }
        for k in 1..20 {
            pts.push([1.0, 0.0, k as f32 * 0.03]);
            labels.push(Label::Permanent);
        }
        let plain = LabelIndex::new(&pts, labels.clone(), 0.03, 0.3, None).unwrap();
        let feet = LabelIndex::new(&pts, labels, 0.03, 0.3, None).unwrap().with_feet(&pts, 0.01, 0.1).unwrap();
        // the wall 2 cm above the floor shares the floor's voxel; 4 mm above is floor noise;
        // the floor 20 cm from the wall is far from it whatever its height
        let q = [[0.995, 0.0, 0.02], [0.99, 0.0, 0.004], [0.8, 0.0, 0.015], [1.0, 0.0, 0.3]];
        assert_eq!(plain.label(&q), [Label::Ground, Label::Ground, Label::Ground, Label::Permanent]);
        assert_eq!(feet.label(&q), [Label::Permanent, Label::Ground, Label::Ground, Label::Permanent]);
        let off = LabelIndex::new(&pts, vec![Label::Ground; pts.len()], 0.03, 0.3, None).unwrap();
        assert_eq!(off.with_feet(&pts, 0.01, 0.1).unwrap().label(&q[..1]), [Label::Ground], "nothing but ground");
    }
}
