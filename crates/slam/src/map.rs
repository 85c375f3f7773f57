//! The PointMap voxel map (paper §III-A, ref §1.1): a sparse 3 cm voxel hash keeping the
//! **first** point that fell in each voxel, with its normal, score, and the first and last
//! frame that touched it. Normals are replaced only by a strictly better score (no averaging).
//!
//! Storage is an insertion-ordered struct of arrays plus a hash from voxel key to index, so
//! every output is in insertion order (no hash order leaks). The neighbour index used by ICP is
//! either a kiddo k-d tree or a hash grid ([`NnIndexKind`]); both are updated incrementally.

use crate::config::{MapConfig, NnIndexKind};
use crate::geom::{KeyMap, cell_of, pack_cell};
use foresee_core::PointCloud;

const NONE: u32 = u32::MAX;

/// One point of a grid cell, stored inline so that a cell is scanned in contiguous memory.
#[derive(Debug, Clone, Copy)]
struct CellEntry {
    p: [f32; 3],
    i: u32,
}

/// Hash grid of `cell_m` cells, each holding its points inline (contiguous per cell: a cell
/// scan touches one allocation instead of one cache line per point as a linked list would),
/// searched shell by shell with box-distance pruning. Exact nearest neighbour within
/// `cell_m · max_shells`.
#[derive(Debug, Clone)]
pub struct VoxelGridIndex {
    cell_m: f32,
    inv: f32,
    max_shells: i32,
    slot_of_cell: KeyMap<u32>,
    cells: Vec<Vec<CellEntry>>,
    len: usize,
}

impl VoxelGridIndex {
    /// An empty grid.
    pub fn new(cell_m: f32, max_shells: u32) -> Self {
        VoxelGridIndex {
            cell_m,
            inv: 1.0 / cell_m,
            max_shells: max_shells.min(64) as i32,
            slot_of_cell: KeyMap::default(),
            cells: Vec::new(),
            len: 0,
        }
    }

    /// Adds map point `i` at `p`.
    pub fn insert(&mut self, i: u32, p: [f32; 3]) {
        let key = pack_cell(cell_of(p, self.inv));
        let next = self.cells.len() as u32;
        let slot = *self.slot_of_cell.entry(key).or_insert(next);
        if slot == next {
            self.cells.push(Vec::with_capacity(4));
        }
        self.cells[slot as usize].push(CellEntry { p, i });
        self.len += 1;
    }

    /// Number of points indexed.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no point is indexed.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Nearest point within `max_d2` (squared metres), as `(index, squared distance)`.
    pub fn nearest(&self, q: [f32; 3], max_d2: f32) -> Option<(u32, f32)> {
        self.nearest_within_shells(q, max_d2).0
    }

    /// As [`Self::nearest`], and whether the answer is exact (false when the shell limit was
    /// reached before the search radius was covered).
    pub fn nearest_within_shells(&self, q: [f32; 3], max_d2: f32) -> (Option<(u32, f32)>, bool) {
        let c = cell_of(q, self.inv);
        let mut exact = false;
        let mut best = (NONE, max_d2);
        // offsets of q inside its cell, for box distances
        let lo: [f32; 3] = std::array::from_fn(|k| q[k] - c[k] as f32 * self.cell_m);
        let hi: [f32; 3] = std::array::from_fn(|k| self.cell_m - lo[k]);
        let axis_gap = |k: usize, d: i32| -> f32 {
            match d.cmp(&0) {
                std::cmp::Ordering::Equal => 0.0,
                std::cmp::Ordering::Greater => hi[k] + (d - 1) as f32 * self.cell_m,
                std::cmp::Ordering::Less => lo[k] + (-d - 1) as f32 * self.cell_m,
            }
        };
        for s in 0..=self.max_shells {
            for dx in -s..=s {
                let gx = axis_gap(0, dx);
                let gx2 = gx * gx;
                if gx2 >= best.1 {
                    continue;
                }
                for dy in -s..=s {
                    let gy = axis_gap(1, dy);
                    let gxy2 = gx2 + gy * gy;
                    if gxy2 >= best.1 {
                        continue;
                    }
                    let on_shell_xy = dx.abs() == s || dy.abs() == s;
                    let mut dz = -s;
                    while dz <= s {
                        let gz = axis_gap(2, dz);
                        if gxy2 + gz * gz < best.1 {
                            self.scan_cell([c[0] + dx, c[1] + dy, c[2] + dz], q, &mut best);
                        }
                        // interior cells of the cube were visited by earlier shells
                        dz += if on_shell_xy || dz == s { 1 } else { 2 * s };
                    }
                }
            }
            // every unvisited cell is at least (s+1)·cell − (offset) away: stop when that bound
            // exceeds the best distance
            let guaranteed = (0..3).map(|k| lo[k].min(hi[k])).fold(f32::INFINITY, f32::min) + s as f32 * self.cell_m;
            if guaranteed * guaranteed >= best.1 {
                exact = true;
                break;
            }
        }
        ((best.0 != NONE).then_some(best), exact)
    }

    #[inline]
    fn scan_cell(&self, cell: [i32; 3], q: [f32; 3], best: &mut (u32, f32)) {
        let Some(&slot) = self.slot_of_cell.get(&pack_cell(cell)) else {
            return;
        };
        for e in &self.cells[slot as usize] {
            let p = e.p;
            let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
            if d2 < best.1 || (d2 == best.1 && e.i < best.0) {
                *best = (e.i, d2);
            }
        }
    }
}

/// The neighbour index of a [`Map`].
pub enum NnIndex {
    /// kiddo immutable k-d tree, rebuilt after each update that adds points. (kiddo's mutable
    /// tree rejects buckets of points sharing one coordinate, which exact planes produce.)
    KdTree(Option<Box<kiddo::ImmutableKdTree<f32, 3>>>),
    /// Two hash grids: a fine one searched first over a few shells, and the coarse one
    /// (`nn_cell_m`) when the fine search cannot guarantee the answer. Exact either way.
    VoxelGrid {
        /// `nn_fine_cell_m` cells, `nn_fine_shells` shells.
        fine: VoxelGridIndex,
        /// `nn_cell_m` cells, `nn_max_shells` shells.
        coarse: VoxelGridIndex,
    },
    /// The fine grid, and a kiddo immutable k-d tree when the fine search cannot guarantee the
    /// answer (far queries cost O(log n) instead of a scan of every cell within the pairing
    /// distance). The tree is rebuilt after each update that adds points: for static maps.
    GridKdTree {
        /// `nn_fine_cell_m` cells, `nn_fine_shells` shells.
        fine: VoxelGridIndex,
        /// Fallback.
        tree: Option<Box<kiddo::ImmutableKdTree<f32, 3>>>,
    },
    /// No neighbour index (maps that are only accumulated, e.g. the secondary map).
    None,
}

impl std::fmt::Debug for NnIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NnIndex::KdTree(t) => write!(f, "NnIndex::KdTree({} points)", t.as_ref().map_or(0, |t| t.size())),
            NnIndex::VoxelGrid { coarse, .. } => write!(f, "NnIndex::VoxelGrid({} points)", coarse.len()),
            NnIndex::GridKdTree { fine, .. } => write!(f, "NnIndex::GridKdTree({} points)", fine.len()),
            NnIndex::None => write!(f, "NnIndex::None"),
        }
    }
}

impl NnIndex {
    fn new(cfg: &MapConfig) -> Self {
        match cfg.nn_index {
            NnIndexKind::KdTree => NnIndex::KdTree(None),
            NnIndexKind::VoxelGrid => NnIndex::VoxelGrid {
                fine: VoxelGridIndex::new(cfg.nn_fine_cell_m, cfg.nn_fine_shells),
                coarse: VoxelGridIndex::new(cfg.nn_cell_m, cfg.nn_max_shells),
            },
            NnIndexKind::GridKdTree => {
                NnIndex::GridKdTree { fine: VoxelGridIndex::new(cfg.nn_fine_cell_m, cfg.nn_fine_shells), tree: None }
            }
        }
    }

    fn insert(&mut self, i: u32, p: [f32; 3]) {
        if let NnIndex::VoxelGrid { fine, coarse } = self {
            fine.insert(i, p);
            coarse.insert(i, p);
        } else if let NnIndex::GridKdTree { fine, .. } = self {
            fine.insert(i, p);
        }
    }

    /// Rebuilds the k-d tree over all points (no-op for the grid).
    fn refresh(&mut self, points: &[[f32; 3]]) {
        match self {
            NnIndex::KdTree(t) | NnIndex::GridKdTree { tree: t, .. } => {
                *t = kiddo::ImmutableKdTree::new_from_slice(points).ok().map(Box::new);
            }
            _ => {}
        }
    }
}

/// The voxel point map.
#[derive(Debug)]
pub struct Map {
    config: MapConfig,
    inv_voxel: f32,
    slot_of_voxel: KeyMap<u32>,
    points: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    scores: Vec<f32>,
    first_frame: Vec<i32>,
    last_frame: Vec<i32>,
    index: NnIndex,
}

impl Map {
    /// An empty map.
    pub fn new(config: &MapConfig) -> Self {
        Map {
            config: config.clone(),
            inv_voxel: 1.0 / config.voxel_m,
            slot_of_voxel: KeyMap::default(),
            points: Vec::new(),
            normals: Vec::new(),
            scores: Vec::new(),
            first_frame: Vec::new(),
            last_frame: Vec::new(),
            index: NnIndex::new(config),
        }
    }

    /// An empty map without a neighbour index ([`Map::nearest`] finds nothing): for maps that
    /// are only accumulated and written, such as the secondary map of localization.
    pub fn new_unindexed(config: &MapConfig) -> Self {
        let mut m = Map::new(config);
        m.index = NnIndex::None;
        m
    }

    /// A map from a cloud with normals (map frame); missing scores count as 1. Points get frame
    /// index −1 (ref §1.1: "−1 for points from an initial map"). Non-finite points are skipped.
    pub fn from_cloud(cloud: &PointCloud, config: &MapConfig) -> Self {
        let mut m = Map::new(config);
        let n = cloud.len();
        let mut pts = Vec::with_capacity(n);
        let mut nrm = Vec::with_capacity(n);
        let mut sc = Vec::with_capacity(n);
        for i in 0..n {
            let p = [cloud.x[i], cloud.y[i], cloud.z[i]];
            let nv = cloud.normal.as_ref().map_or([0.0, 0.0, 1.0], |[a, b, c]| [a[i], b[i], c[i]]);
            let s = cloud.score.as_ref().map_or(1.0, |s| s[i]);
            if p.iter().chain(nv.iter()).all(|v| v.is_finite()) && s.is_finite() {
                pts.push(p);
                nrm.push(nv);
                sc.push(s);
            }
        }
        m.update(&pts, &nrm, &sc, -1);
        m
    }

    /// The map as a cloud (insertion order) with `normal` and `score`.
    pub fn to_cloud(&self) -> PointCloud {
        let mut c = PointCloud::with_capacity(self.len());
        for p in &self.points {
            c.x.push(p[0]);
            c.y.push(p[1]);
            c.z.push(p[2]);
        }
        c.normal = Some(std::array::from_fn(|k| self.normals.iter().map(|n| n[k]).collect()));
        c.score = Some(self.scores.clone());
        c
    }

    /// The map configuration.
    pub fn config(&self) -> &MapConfig {
        &self.config
    }
    /// Number of voxels (points).
    pub fn len(&self) -> usize {
        self.points.len()
    }
    /// True when the map has no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
    /// Points, map frame, insertion order.
    pub fn points(&self) -> &[[f32; 3]] {
        &self.points
    }
    /// Unit normals.
    pub fn normals(&self) -> &[[f32; 3]] {
        &self.normals
    }
    /// Normal scores.
    pub fn scores(&self) -> &[f32] {
        &self.scores
    }
    /// Index of the frame that created each voxel (−1: initial map).
    pub fn first_frame(&self) -> &[i32] {
        &self.first_frame
    }
    /// Index of the last frame that updated each voxel.
    pub fn last_frame(&self) -> &[i32] {
        &self.last_frame
    }

    /// Adds aligned points (map frame) with their normals and scores, seen in `frame_index`
    /// (ref §1.1 update rule). Returns the number of new voxels.
    pub fn update(&mut self, points: &[[f32; 3]], normals: &[[f32; 3]], scores: &[f32], frame_index: i32) -> usize {
        let before = self.points.len();
        for ((p, n), &s) in points.iter().zip(normals).zip(scores) {
            let key = pack_cell(cell_of(*p, self.inv_voxel));
            let next = self.points.len() as u32;
            let slot = *self.slot_of_voxel.entry(key).or_insert(next);
            if slot == next {
                self.points.push(*p);
                self.normals.push(*n);
                self.scores.push(s);
                self.first_frame.push(frame_index);
                self.last_frame.push(frame_index);
                self.index.insert(next, *p);
            } else {
                let k = slot as usize;
                self.last_frame[k] = frame_index;
                if s > self.scores[k] {
                    self.normals[k] = *n;
                    self.scores[k] = s;
                }
            }
        }
        if self.points.len() > before {
            self.index.refresh(&self.points);
        }
        self.points.len() - before
    }

    /// Nearest map point to `q` within `sqrt(max_d2)` metres: `(index, squared distance)`.
    #[inline]
    pub fn nearest(&self, q: [f32; 3], max_d2: f32) -> Option<(u32, f32)> {
        match &self.index {
            NnIndex::KdTree(t) => {
                let r = t.as_ref()?.query(&q).nearest_one::<kiddo::SquaredEuclidean<f32>>().execute();
                (r.distance <= max_d2).then_some((r.item, r.distance))
            }
            NnIndex::VoxelGrid { fine, coarse } => match fine.nearest_within_shells(q, max_d2) {
                (r, true) => r,
                (_, false) => coarse.nearest(q, max_d2),
            },
            NnIndex::GridKdTree { fine, tree } => match fine.nearest_within_shells(q, max_d2) {
                (r, true) => r,
                (_, false) => {
                    let r = tree.as_ref()?.query(&q).nearest_one::<kiddo::SquaredEuclidean<f32>>().execute();
                    (r.distance <= max_d2).then_some((r.item, r.distance))
                }
            },
            NnIndex::None => None,
        }
    }

    /// Brute-force nearest neighbour (reference for tests and the benchmark baseline).
    pub fn nearest_brute_force(&self, q: [f32; 3], max_d2: f32) -> Option<(u32, f32)> {
        let mut best = (NONE, max_d2);
        for (i, p) in self.points.iter().enumerate() {
            let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
            if d2 < best.1 {
                best = (i as u32, d2);
            }
        }
        (best.0 != NONE).then_some(best)
    }

    /// Same map content with another neighbour index (rebuilt).
    pub fn with_index(&self, kind: NnIndexKind) -> Map {
        let mut cfg = self.config.clone();
        cfg.nn_index = kind;
        let mut index = NnIndex::new(&cfg);
        for (i, p) in self.points.iter().enumerate() {
            index.insert(i as u32, *p);
        }
        index.refresh(&self.points);
        Map {
            config: cfg,
            inv_voxel: self.inv_voxel,
            slot_of_voxel: self.slot_of_voxel.clone(),
            points: self.points.clone(),
            normals: self.normals.clone(),
            scores: self.scores.clone(),
            first_frame: self.first_frame.clone(),
            last_frame: self.last_frame.clone(),
            index,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn random_map(kind: NnIndexKind) -> Map {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let cfg = MapConfig { nn_index: kind, ..MapConfig::default() };
        let mut m = Map::new(&cfg);
        let pts: Vec<[f32; 3]> = (0..20000)
            .map(|_| [rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0), rng.random_range(0.0..2.0)])
            .collect();
        let n = vec![[0.0, 0.0, 1.0]; pts.len()];
        let s = vec![0.5; pts.len()];
        m.update(&pts, &n, &s, 0);
        m
    }

    #[test]
    fn nn_indices_match_brute_force() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for kind in [NnIndexKind::KdTree, NnIndexKind::VoxelGrid, NnIndexKind::GridKdTree] {
            let m = random_map(kind);
            for _ in 0..2000 {
                let q = [rng.random_range(-6.0..6.0), rng.random_range(-6.0..6.0), rng.random_range(-1.0..3.0)];
                let a = m.nearest(q, 4.0);
                let b = m.nearest_brute_force(q, 4.0);
                assert_eq!(a.map(|x| x.1), b.map(|x| x.1), "{kind:?} {q:?}");
            }
        }
    }

    #[test]
    fn nn_indices_exact_on_coplanar_points() {
        // many points sharing z = 0 exactly (kiddo's mutable tree cannot split such buckets)
        let pts: Vec<[f32; 3]> =
            (0..40000).map(|i| [(i % 200) as f32 * 0.031, (i / 200) as f32 * 0.031, 0.0]).collect();
        let n = vec![[0.0, 0.0, 1.0]; pts.len()];
        let s = vec![0.5; pts.len()];
        for kind in [NnIndexKind::KdTree, NnIndexKind::VoxelGrid, NnIndexKind::GridKdTree] {
            let mut m = Map::new(&MapConfig { nn_index: kind, ..MapConfig::default() });
            m.update(&pts, &n, &s, 0);
            for q in [[1.0, 2.0, 0.05], [6.1, 6.1, -0.3], [3.3, 0.2, 0.0]] {
                assert_eq!(m.nearest(q, 4.0).map(|x| x.1), m.nearest_brute_force(q, 4.0).map(|x| x.1), "{kind:?}");
            }
        }
    }

    #[test]
    fn update_rule_first_point_best_normal() {
        let mut m = Map::new(&MapConfig::default());
        assert_eq!(m.update(&[[0.01, 0.01, 0.01]], &[[1.0, 0.0, 0.0]], &[0.5], 0), 1);
        // same voxel, worse score: keeps normal; better: replaces; point never moves
        assert_eq!(m.update(&[[0.02, 0.02, 0.02]], &[[0.0, 1.0, 0.0]], &[0.4], 1), 0);
        assert_eq!(m.normals()[0], [1.0, 0.0, 0.0]);
        m.update(&[[0.02, 0.02, 0.02]], &[[0.0, 0.0, 1.0]], &[0.5], 2);
        assert_eq!(m.normals()[0], [1.0, 0.0, 0.0], "equal score does not replace");
        m.update(&[[0.02, 0.02, 0.02]], &[[0.0, 0.0, 1.0]], &[0.9], 3);
        assert_eq!(m.normals()[0], [0.0, 0.0, 1.0]);
        assert_eq!(m.points()[0], [0.01, 0.01, 0.01]);
        assert_eq!((m.first_frame()[0], m.last_frame()[0]), (0, 3));
        assert_eq!(m.len(), 1);
        let c = m.to_cloud();
        let back = Map::from_cloud(&c, &MapConfig::default());
        assert_eq!(back.points(), m.points());
        assert_eq!(back.first_frame(), &[-1]);
    }
}
