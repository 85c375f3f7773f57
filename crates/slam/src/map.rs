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

/// One point of a grid cell, stored inline with its normal and score so that a cell is scanned
/// in contiguous memory and the matched point needs no further (random) access to the map's
/// arrays: on a million-point map those three extra cache misses cost as much as the search.
#[derive(Debug, Clone, Copy)]
struct CellEntry {
    p: [f32; 3],
    i: u32,
    n: [f32; 3],
    s: f32,
}

/// A map point found by a neighbour query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapMatch {
    /// Index in the map (insertion order).
    pub index: u32,
    /// Squared distance to the query, m².
    pub d2: f32,
    /// The point, map frame.
    pub point: [f32; 3],
    /// Its unit normal.
    pub normal: [f32; 3],
    /// Its normal score.
    pub score: f32,
}

impl CellEntry {
    #[inline]
    fn to_match(self, d2: f32) -> MapMatch {
        MapMatch { index: self.i, d2, point: self.p, normal: self.n, score: self.s }
    }
}

/// Cells per block side (8³ cells a block).
const BLOCK_BITS: i32 = 3;
const BLOCK_SIDE: i32 = 1 << BLOCK_BITS;
const BLOCK_CELLS: usize = (BLOCK_SIDE * BLOCK_SIDE * BLOCK_SIDE) as usize;

/// Sparse grid of `cell_m` cells, each holding its points inline (contiguous per cell: a cell
/// scan touches one allocation instead of one cache line per point as a linked list would),
/// searched shell by shell with box-distance pruning. Exact nearest neighbour within
/// `cell_m · max_shells`.
///
/// Cells are found through blocks of 8³ cells: a hash from block to a dense table of cell
/// slots. A search visits up to 5³ cells that nearly always lie in one or two blocks, so it
/// costs one or two hash lookups instead of one per cell (on a million-point map each hash
/// lookup is a cache miss; per-cell hashing cost 2 µs a query).
#[derive(Debug, Clone)]
pub struct VoxelGridIndex {
    cell_m: f32,
    inv: f32,
    max_shells: i32,
    block_of: KeyMap<u32>,
    blocks: Vec<[u32; BLOCK_CELLS]>,
    cells: Vec<Vec<CellEntry>>,
    len: usize,
}

/// The block of a cell and the cell's place in it.
#[inline]
fn block_split(c: [i32; 3]) -> (u64, usize) {
    let b = [c[0] >> BLOCK_BITS, c[1] >> BLOCK_BITS, c[2] >> BLOCK_BITS];
    let m = BLOCK_SIDE - 1;
    let local = ((c[2] & m) << (2 * BLOCK_BITS)) | ((c[1] & m) << BLOCK_BITS) | (c[0] & m);
    (pack_cell(b), local as usize)
}

/// The last block looked up during one search.
struct BlockCache {
    key: u64,
    block: u32,
}

impl VoxelGridIndex {
    /// An empty grid.
    pub fn new(cell_m: f32, max_shells: u32) -> Self {
        VoxelGridIndex {
            cell_m,
            inv: 1.0 / cell_m,
            max_shells: max_shells.min(64) as i32,
            block_of: KeyMap::default(),
            blocks: Vec::new(),
            cells: Vec::new(),
            len: 0,
        }
    }

    /// Slot of `cell` in `cells`, `NONE` when empty.
    #[inline]
    fn slot(&self, cell: [i32; 3], cache: &mut BlockCache) -> u32 {
        let (key, local) = block_split(cell);
        if key != cache.key {
            cache.key = key;
            cache.block = self.block_of.get(&key).copied().unwrap_or(NONE);
        }
        if cache.block == NONE { NONE } else { self.blocks[cache.block as usize][local] }
    }

    /// Adds map point `i` at `p` with normal `n` and score `s`.
    pub fn insert(&mut self, i: u32, p: [f32; 3], n: [f32; 3], s: f32) {
        let (key, local) = block_split(cell_of(p, self.inv));
        let next_block = self.blocks.len() as u32;
        let b = *self.block_of.entry(key).or_insert(next_block);
        if b == next_block {
            self.blocks.push([NONE; BLOCK_CELLS]);
        }
        let slot = &mut self.blocks[b as usize][local];
        if *slot == NONE {
            *slot = self.cells.len() as u32;
            self.cells.push(Vec::with_capacity(4));
        }
        self.cells[*slot as usize].push(CellEntry { p, i, n, s });
        self.len += 1;
    }

    /// Replaces the normal and score of point `i` (at `p`).
    pub fn set_normal(&mut self, i: u32, p: [f32; 3], n: [f32; 3], s: f32) {
        let slot = self.slot(cell_of(p, self.inv), &mut BlockCache { key: u64::MAX, block: NONE });
        if slot != NONE
            && let Some(e) = self.cells[slot as usize].iter_mut().find(|e| e.i == i)
        {
            e.n = n;
            e.s = s;
        }
    }

    /// Number of points indexed.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no point is indexed.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Nearest point within `max_d2` (squared metres).
    pub fn nearest(&self, q: [f32; 3], max_d2: f32) -> Option<MapMatch> {
        self.nearest_within_shells(q, max_d2).0
    }

    /// As [`Self::nearest`], and whether the answer is exact (false when the shell limit was
    /// reached before the search radius was covered).
    pub fn nearest_within_shells(&self, q: [f32; 3], max_d2: f32) -> (Option<MapMatch>, bool) {
        let c = cell_of(q, self.inv);
        let mut exact = false;
        let mut best = (None::<CellEntry>, max_d2);
        let mut cache = BlockCache { key: u64::MAX, block: NONE };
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
                            self.scan_cell([c[0] + dx, c[1] + dy, c[2] + dz], q, &mut best, &mut cache);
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
        (best.0.map(|e| e.to_match(best.1)), exact)
    }

    #[inline]
    fn scan_cell(&self, cell: [i32; 3], q: [f32; 3], best: &mut (Option<CellEntry>, f32), cache: &mut BlockCache) {
        let slot = self.slot(cell, cache);
        if slot == NONE {
            return;
        }
        for e in &self.cells[slot as usize] {
            let p = e.p;
            let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
            if d2 < best.1 || (d2 == best.1 && best.0.is_some_and(|b| e.i < b.i)) {
                *best = (Some(*e), d2);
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
    /// The fine grid, then the nearest of a representative subset ([`NnIndexKind::GridApprox`]).
    GridApprox {
        /// `nn_fine_cell_m` cells, `nn_fine_shells` shells.
        fine: VoxelGridIndex,
        /// `nn_far_voxel_m`: first point of each voxel.
        far_voxel_m: f32,
        /// The representatives' map indices, in tree order.
        reps: Vec<u32>,
        /// k-d tree over the representatives (item = position in `reps`).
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
            NnIndex::GridApprox { fine, reps, .. } => {
                write!(f, "NnIndex::GridApprox({} points, {} representatives)", fine.len(), reps.len())
            }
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
            NnIndexKind::GridApprox => NnIndex::GridApprox {
                fine: VoxelGridIndex::new(cfg.nn_fine_cell_m, cfg.nn_fine_shells),
                far_voxel_m: cfg.nn_far_voxel_m,
                reps: Vec::new(),
                tree: None,
            },
        }
    }

    fn insert(&mut self, i: u32, p: [f32; 3], n: [f32; 3], s: f32) {
        if let NnIndex::VoxelGrid { fine, coarse } = self {
            fine.insert(i, p, n, s);
            coarse.insert(i, p, n, s);
        } else if let NnIndex::GridKdTree { fine, .. } | NnIndex::GridApprox { fine, .. } = self {
            fine.insert(i, p, n, s);
        }
    }

    fn set_normal(&mut self, i: u32, p: [f32; 3], n: [f32; 3], s: f32) {
        if let NnIndex::VoxelGrid { fine, coarse } = self {
            fine.set_normal(i, p, n, s);
            coarse.set_normal(i, p, n, s);
        } else if let NnIndex::GridKdTree { fine, .. } | NnIndex::GridApprox { fine, .. } = self {
            fine.set_normal(i, p, n, s);
        }
    }

    /// Rebuilds the k-d tree over all points (no-op for the grid).
    fn refresh(&mut self, points: &[[f32; 3]]) {
        match self {
            NnIndex::KdTree(t) | NnIndex::GridKdTree { tree: t, .. } => {
                *t = kiddo::ImmutableKdTree::new_from_slice(points).ok().map(Box::new);
            }
            NnIndex::GridApprox { far_voxel_m, reps, tree, .. } => {
                // first point (insertion order) of each far voxel
                let inv = 1.0 / *far_voxel_m;
                let mut seen = KeyMap::<()>::default();
                reps.clear();
                for (i, p) in points.iter().enumerate() {
                    if seen.insert(pack_cell(cell_of(*p, inv)), ()).is_none() {
                        reps.push(i as u32);
                    }
                }
                let rp: Vec<[f32; 3]> = reps.iter().map(|&i| points[i as usize]).collect();
                *tree = kiddo::ImmutableKdTree::new_from_slice(&rp).ok().map(Box::new);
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
        m.compact_index();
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
                self.index.insert(next, *p, *n, s);
            } else {
                let k = slot as usize;
                self.last_frame[k] = frame_index;
                if s > self.scores[k] {
                    self.normals[k] = *n;
                    self.scores[k] = s;
                    self.index.set_normal(slot, self.points[k], *n, s);
                }
            }
        }
        if self.points.len() > before {
            self.index.refresh(&self.points);
        }
        self.points.len() - before
    }

    /// A neighbour index over all points, filled in the spatial order of the fine grid (block,
    /// then cell) so that neighbouring cells sit next to each other in memory: on a static map
    /// a query then touches a few consecutive cache lines instead of one allocation per cell.
    fn build_index(&self, cfg: &MapConfig) -> NnIndex {
        let mut index = NnIndex::new(cfg);
        let inv = 1.0 / cfg.nn_fine_cell_m;
        let mut order: Vec<(u64, u16, u32)> = self
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let (block, local) = block_split(cell_of(*p, inv));
                (block, local as u16, i as u32)
            })
            .collect();
        order.sort_unstable();
        for (_, _, i) in order {
            let k = i as usize;
            index.insert(i, self.points[k], self.normals[k], self.scores[k]);
        }
        index.refresh(&self.points);
        index
    }

    /// Rebuilds the neighbour index in spatial order (see [`Map::build_index`]); for maps that
    /// will no longer change, such as a prior map for localization. Answers are unchanged.
    pub fn compact_index(&mut self) {
        self.index = self.build_index(&self.config);
    }

    /// Nearest map point to `q` within `sqrt(max_d2)` metres.
    #[inline]
    pub fn nearest(&self, q: [f32; 3], max_d2: f32) -> Option<MapMatch> {
        match &self.index {
            NnIndex::KdTree(t) => {
                let r = t.as_ref()?.query(&q).nearest_one::<kiddo::SquaredEuclidean<f32>>().execute();
                (r.distance <= max_d2).then(|| self.match_of(r.item, r.distance))
            }
            NnIndex::VoxelGrid { fine, coarse } => match fine.nearest_within_shells(q, max_d2) {
                (r, true) => r,
                (_, false) => coarse.nearest(q, max_d2),
            },
            NnIndex::GridKdTree { fine, tree } => match fine.nearest_within_shells(q, max_d2) {
                (r, true) => r,
                (_, false) => {
                    let r = tree.as_ref()?.query(&q).nearest_one::<kiddo::SquaredEuclidean<f32>>().execute();
                    (r.distance <= max_d2).then(|| self.match_of(r.item, r.distance))
                }
            },
            NnIndex::GridApprox { fine, reps, tree, .. } => match fine.nearest_within_shells(q, max_d2) {
                (r, true) => r,
                (_, false) => {
                    let r = tree.as_ref()?.query(&q).nearest_one::<kiddo::SquaredEuclidean<f32>>().execute();
                    (r.distance <= max_d2).then(|| self.match_of(reps[r.item as usize], r.distance))
                }
            },
            NnIndex::None => None,
        }
    }

    fn match_of(&self, i: u32, d2: f32) -> MapMatch {
        let k = i as usize;
        MapMatch { index: i, d2, point: self.points[k], normal: self.normals[k], score: self.scores[k] }
    }

    /// Brute-force nearest neighbour (reference for tests and the benchmark baseline).
    pub fn nearest_brute_force(&self, q: [f32; 3], max_d2: f32) -> Option<MapMatch> {
        let mut best = (NONE, max_d2);
        for (i, p) in self.points.iter().enumerate() {
            let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
            if d2 < best.1 {
                best = (i as u32, d2);
            }
        }
        (best.0 != NONE).then(|| self.match_of(best.0, best.1))
    }

    /// Same map content with another neighbour index (rebuilt).
    pub fn with_index(&self, kind: NnIndexKind) -> Map {
        let mut cfg = self.config.clone();
        cfg.nn_index = kind;
        let index = self.build_index(&cfg);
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
                assert_eq!(a.map(|x| x.d2), b.map(|x| x.d2), "{kind:?} {q:?}");
                if let (Some(a), Some(b)) = (a, b) {
                    assert_eq!((a.point, a.normal, a.score), (b.point, b.normal, b.score), "{kind:?}");
                }
            }
        }
    }

    #[test]
    fn grid_approx_exact_near_and_bounded_far() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let m = random_map(NnIndexKind::GridApprox);
        let bound = 3f32.sqrt() * MapConfig::default().nn_far_voxel_m;
        let (mut far, mut near) = (0, 0);
        for _ in 0..4000 {
            let q = [rng.random_range(-7.0..7.0), rng.random_range(-7.0..7.0), rng.random_range(-2.0..4.0)];
            let exact = m.nearest_brute_force(q, 4.0);
            let got = m.nearest(q, 4.0);
            match (exact, got) {
                (Some(e), Some(g)) if e.d2 < 0.2 * 0.2 => {
                    near += 1;
                    assert_eq!(e.d2, g.d2, "{q:?}");
                }
                (Some(e), Some(g)) => {
                    far += 1;
                    assert!(g.d2 >= e.d2 && g.d2.sqrt() <= e.d2.sqrt() + bound + 1e-6, "{q:?}");
                    assert_eq!(g.point, m.points()[g.index as usize]);
                }
                (None, g) => assert!(g.is_none()),
                (Some(e), None) => assert!(e.d2.sqrt() + bound > 2.0, "{q:?}"),
            }
        }
        assert!(far > 100 && near > 100, "{far} {near}");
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
                assert_eq!(m.nearest(q, 4.0).map(|x| x.d2), m.nearest_brute_force(q, 4.0).map(|x| x.d2), "{kind:?}");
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
        // the neighbour index answers with the replaced normal and score
        let hit = m.nearest([0.0, 0.0, 0.0], 1.0).unwrap();
        assert_eq!((hit.index, hit.normal, hit.score), (0, [0.0, 0.0, 1.0], 0.9));
        assert_eq!(m.points()[0], [0.01, 0.01, 0.01]);
        assert_eq!((m.first_frame()[0], m.last_frame()[0]), (0, 3));
        assert_eq!(m.len(), 1);
        let c = m.to_cloud();
        let back = Map::from_cloud(&c, &MapConfig::default());
        assert_eq!(back.points(), m.points());
        assert_eq!(back.first_frame(), &[-1]);
    }
}
