//! Back-projection of the buffer labels to the raw frame points (paper §III-C, Fig. 4 f;
//! reference §8.4 step 6): each raw point, placed in the map with its own time's pose (motion
//! distortion), takes the label of its nearest buffer point.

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
        Ok(LabelIndex { tree, voxels, inv_voxel, labels, max_d2: max_dist_m * max_dist_m, limits })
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
                if let Some(&i) = self.voxels.get(&key(p, self.inv_voxel)) {
                    return self.labels[i as usize];
                }
                let nn = tree.query(&crate::labels::skew(p)).nearest_one::<SquaredEuclidean<f32>>().execute();
                if nn.distance <= self.max_d2 { self.labels[nn.item as usize] } else { Label::Uncertain }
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
}
