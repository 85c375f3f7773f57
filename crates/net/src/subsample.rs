//! Grid subsampling with barycentres (ref §3.2 "the pooled points are barycenters", §3.5.5).

use foresee_core::voxel::{KeyMap, pack_cell};

/// A point cloud with per-point features (row-major, `features.len() = points.len() · dim`)
/// and optional per-point labels, in the sensor-centred frame (the sensor at the origin).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cloud {
    /// Positions, metres, sensor-centred.
    pub points: Vec<[f32; 3]>,
    /// Row-major features, `dim` per point.
    pub features: Vec<f32>,
    /// Feature channels per point.
    pub dim: usize,
    /// Per-point labels (0 = uncertain … 4 = shortT), or empty.
    pub labels: Vec<u8>,
}

impl Cloud {
    /// Appends `point` with the one-hot feature of channel `k` (of `dim`), without allocating.
    pub fn push_one_hot(&mut self, point: [f32; 3], k: usize) {
        debug_assert!(k < self.dim, "channel {k} of {}", self.dim);
        self.points.push(point);
        self.features.extend((0..self.dim).map(|j| if j == k { 1.0 } else { 0.0 }));
    }
}

/// Subsamples `cloud` on a grid of `dl_m` cells: one output point per occupied cell at the
/// barycentre of its points, the mean of their features and the majority label (ties → the
/// smaller label). Output order is the order in which cells are first met, so the result is
/// deterministic for a given input order.
pub fn grid_subsample(cloud: &Cloud, dl_m: f32) -> Cloud {
    let dim = cloud.dim;
    let with_labels = !cloud.labels.is_empty();
    let mut cell_of: KeyMap<usize> = KeyMap::with_capacity_and_hasher(cloud.points.len() / 2, Default::default());
    let mut sums: Vec<[f64; 3]> = Vec::new();
    let mut counts: Vec<u32> = Vec::new();
    let mut feats: Vec<f64> = Vec::new();
    // one vote slot per label value present (labels are small: 0..=4 in practice)
    let n_labels = cloud.labels.iter().copied().max().map_or(0, |m| usize::from(m) + 1);
    let mut votes: Vec<u32> = Vec::new();
    for (i, p) in cloud.points.iter().enumerate() {
        let key = pack_cell([(p[0] / dl_m).floor() as i32, (p[1] / dl_m).floor() as i32, (p[2] / dl_m).floor() as i32]);
        let c = *cell_of.entry(key).or_insert_with(|| {
            sums.push([0.0; 3]);
            counts.push(0);
            feats.extend(std::iter::repeat_n(0.0, dim));
            votes.extend(std::iter::repeat_n(0, n_labels));
            counts.len() - 1
        });
        for k in 0..3 {
            sums[c][k] += f64::from(p[k]);
        }
        counts[c] += 1;
        for (acc, f) in feats[c * dim..(c + 1) * dim].iter_mut().zip(&cloud.features[i * dim..(i + 1) * dim]) {
            *acc += f64::from(*f);
        }
        if with_labels {
            votes[c * n_labels + usize::from(cloud.labels[i])] += 1;
        }
    }
    let points = sums
        .iter()
        .zip(&counts)
        .map(|(s, &n)| {
            let n = f64::from(n);
            [(s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32]
        })
        .collect();
    let features =
        feats.chunks(dim.max(1)).zip(&counts).flat_map(|(f, &n)| f.iter().map(move |v| (v / f64::from(n)) as f32));
    let features = if dim == 0 { Vec::new() } else { features.collect() };
    let labels = votes
        .chunks(n_labels.max(1))
        .map(|v| {
            let mut best = 0;
            for (l, &n) in v.iter().enumerate() {
                if n > v[best] {
                    best = l;
                }
            }
            best as u8
        })
        .collect();
    Cloud { points, features, dim, labels }
}

/// Grid subsampling of positions only (the pyramid levels > 0).
/// Same cells, order and barycentres as [`grid_subsample`], without the copies.
pub(crate) fn subsample_points(points: &[[f32; 3]], dl_m: f32) -> Vec<[f32; 3]> {
    let mut cell_of: KeyMap<u32> = KeyMap::with_capacity_and_hasher(points.len() / 2, Default::default());
    let mut sums: Vec<([f64; 3], u32)> = Vec::new();
    for p in points {
        let key = pack_cell([(p[0] / dl_m).floor() as i32, (p[1] / dl_m).floor() as i32, (p[2] / dl_m).floor() as i32]);
        let c = *cell_of.entry(key).or_insert_with(|| {
            sums.push(([0.0; 3], 0));
            sums.len() as u32 - 1
        });
        let (s, n) = &mut sums[c as usize];
        for k in 0..3 {
            s[k] += f64::from(p[k]);
        }
        *n += 1;
    }
    sums.iter()
        .map(|(s, n)| {
            let n = f64::from(*n);
            [(s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn barycentres_mean_features_majority_labels() {
        let cloud = Cloud {
            points: vec![[0.01, 0.01, 0.0], [0.05, 0.03, 0.02], [0.11, 0.0, 0.0], [0.5, 0.5, 0.5], [0.02, 0.02, 0.02]],
            features: vec![1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0],
            dim: 2,
            labels: vec![2, 3, 2, 4, 3],
        };
        let s = grid_subsample(&cloud, 0.12);
        assert_eq!(s.points.len(), 2);
        let b = [(0.01 + 0.05 + 0.11 + 0.02) / 4.0, (0.01 + 0.03 + 0.0 + 0.02) / 4.0, (0.0 + 0.02 + 0.0 + 0.02) / 4.0];
        for (got, want) in s.points[0].iter().zip(b) {
            assert!((got - want).abs() < 1e-6);
        }
        assert_eq!(s.features[..2], [0.5, 0.5]);
        assert_eq!(s.labels, vec![2, 4]); // 2 vs 3 tie → 2
        assert_eq!(s.points[1], [0.5, 0.5, 0.5]);
        assert_eq!(subsample_points(&cloud.points, 0.12), s.points);
        let unlabelled = grid_subsample(&Cloud { labels: Vec::new(), ..cloud }, 0.12);
        assert!(unlabelled.labels.is_empty());
    }
}
