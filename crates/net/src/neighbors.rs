//! Fixed-radius and nearest-point queries on a uniform cell grid, for the neighbour pyramid
//! (ref §3.2).
//!
//! The grid's cells have the side of the search radius, so a radius query reads the 27 cells
//! around its own; points are sorted by cell once (ties by index) and each occupied cell maps to
//! its run of that order. Results are exact: every point within the radius is a candidate, the
//! closest `limit` are kept, sorted by (squared distance, index), so the output does not depend
//! on the thread count. Rows are written into one flat, padded array: no allocation per query.

use foresee_core::voxel::{KeyMap, pack_cell};
use rayon::prelude::*;

/// Marker of an empty slot in a padded row.
pub const NONE: u32 = u32::MAX;

/// Queries per rayon task: fixed, so the work split does not depend on the thread count.
const CHUNK: usize = 256;

/// Per-task buffers of a radius search: the gathered candidates `(index, position)` of the
/// current cell and the hits `(squared distance, index)` of the current query.
type Scratch = (Vec<(u32, [f32; 3])>, Vec<(f32, u32)>);

/// Neighbour rows of a set of queries: `width` slots per query, the first `counts[q]` used,
/// the rest [`NONE`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Rows {
    /// Slots per query.
    pub width: usize,
    /// `queries × width` indices.
    pub idx: Vec<u32>,
    /// Used slots per query.
    pub counts: Vec<u32>,
}

impl Rows {
    /// The most slots any query uses.
    pub fn max_count(&self) -> usize {
        self.counts.iter().copied().max().unwrap_or(0) as usize
    }

    /// Row `q`, its used slots only.
    pub fn row(&self, q: usize) -> &[u32] {
        &self.idx[q * self.width..q * self.width + self.counts[q] as usize]
    }
}

/// Points bucketed in cubic cells of side `cell_m`.
#[derive(Debug)]
pub struct CellGrid {
    cell_m: f32,
    /// Point indices sorted by (cell key, index).
    order: Vec<u32>,
    /// The points in that order (contiguous per cell).
    sorted: Vec<[f32; 3]>,
    /// Cell key → run `[start, end)` in `order`.
    runs: KeyMap<(u32, u32)>,
}

impl CellGrid {
    /// Buckets `points` in cells of side `cell_m` (> 0).
    pub fn new(points: &[[f32; 3]], cell_m: f32) -> Self {
        let mut keyed: Vec<(u64, u32)> =
            points.iter().enumerate().map(|(i, p)| (pack_cell(cell_of(p, cell_m)), i as u32)).collect();
        keyed.sort_unstable();
        let mut runs = KeyMap::with_capacity_and_hasher(keyed.len() / 4 + 1, Default::default());
        let mut start = 0usize;
        for i in 1..=keyed.len() {
            if i == keyed.len() || keyed[i].0 != keyed[start].0 {
                runs.insert(keyed[start].0, (start as u32, i as u32));
                start = i;
            }
        }
        let order: Vec<u32> = keyed.into_iter().map(|(_, i)| i).collect();
        let sorted = order.iter().map(|&i| points[i as usize]).collect();
        Self { cell_m, order, sorted, runs }
    }

    /// Calls `f(index, squared distance)` for every point of the cells at Chebyshev distance
    /// exactly `ring` (0: the query's own cell) from the cell of `q` whose box is within
    /// `reach2` (squared) of `q`.
    fn visit_ring(&self, q: &[f32; 3], ring: i32, reach2: f32, mut f: impl FnMut(u32, f32)) {
        let c = cell_of(q, self.cell_m);
        // squared distance from q to the slab of cell offset d along axis k
        let gap = |k: usize, d: i32| -> f32 {
            let lo = (c[k] + d) as f32 * self.cell_m;
            let g = if d < 0 {
                q[k] - (lo + self.cell_m)
            } else if d > 0 {
                lo - q[k]
            } else {
                0.0
            };
            g.max(0.0) * g.max(0.0)
        };
        for dx in -ring..=ring {
            let gx = gap(0, dx);
            for dy in -ring..=ring {
                let gxy = gx + gap(1, dy);
                for dz in -ring..=ring {
                    if dx.abs().max(dy.abs()).max(dz.abs()) != ring || gxy + gap(2, dz) > reach2 {
                        continue;
                    }
                    let Some(&(s, e)) = self.runs.get(&pack_cell([c[0] + dx, c[1] + dy, c[2] + dz])) else {
                        continue;
                    };
                    let (s, e) = (s as usize, e as usize);
                    for (&i, p) in self.order[s..e].iter().zip(&self.sorted[s..e]) {
                        f(i, dist2(p, q));
                    }
                }
            }
        }
    }

    /// Up to `limit` points within `radius_m` (≤ the cell side) of each query, closest first.
    ///
    /// Queries are processed in cell order: the candidates of the 27 cells around a cell are
    /// gathered once for all the queries in it, then the rows are put back in query order.
    pub fn radius(&self, queries: &[[f32; 3]], radius_m: f32, limit: usize) -> Rows {
        debug_assert!(radius_m <= self.cell_m * 1.0001, "radius {radius_m} above the cell side {}", self.cell_m);
        let n = queries.len();
        let mut rows = Rows { width: limit, idx: vec![NONE; n * limit], counts: vec![0; n] };
        if limit == 0 || n == 0 {
            return rows;
        }
        let r2 = radius_m * radius_m;
        let mut keyed: Vec<(u64, u32)> =
            queries.iter().enumerate().map(|(i, q)| (pack_cell(cell_of(q, self.cell_m)), i as u32)).collect();
        keyed.sort_unstable();
        // rows in cell order, then scattered back
        let mut idx = vec![NONE; n * limit];
        let mut counts = vec![0u32; n];
        idx.par_chunks_mut(CHUNK * limit).zip(counts.par_chunks_mut(CHUNK)).enumerate().for_each_init(
            || (Vec::new(), Vec::new()),
            |(cand, found): &mut Scratch, (chunk, (idx, counts))| {
                let mut current = None;
                for (k, (row, count)) in idx.chunks_mut(limit).zip(counts.iter_mut()).enumerate() {
                    let (key, qi) = keyed[chunk * CHUNK + k];
                    let q = &queries[qi as usize];
                    if current != Some(key) {
                        current = Some(key);
                        cand.clear();
                        self.gather(cell_of(q, self.cell_m), cand);
                    }
                    found.clear();
                    found.extend(cand.iter().map(|(i, p)| (dist2(p, q), *i)).filter(|c| c.0 <= r2));
                    let by = |a: &(f32, u32), b: &(f32, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
                    if found.len() > limit {
                        found.select_nth_unstable_by(limit - 1, by);
                        found.truncate(limit);
                    }
                    found.sort_unstable_by(by);
                    for (slot, &(_, i)) in row.iter_mut().zip(found.iter()) {
                        *slot = i;
                    }
                    *count = found.len() as u32;
                }
            },
        );
        for (s, &(_, qi)) in keyed.iter().enumerate() {
            let q = qi as usize;
            rows.idx[q * limit..(q + 1) * limit].copy_from_slice(&idx[s * limit..(s + 1) * limit]);
            rows.counts[q] = counts[s];
        }
        rows
    }

    /// Appends the points of the 27 cells around cell `c` to `out`.
    fn gather(&self, c: [i32; 3], out: &mut Vec<(u32, [f32; 3])>) {
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(&(s, e)) = self.runs.get(&pack_cell([c[0] + dx, c[1] + dy, c[2] + dz])) {
                        let (s, e) = (s as usize, e as usize);
                        out.extend(self.order[s..e].iter().copied().zip(self.sorted[s..e].iter().copied()));
                    }
                }
            }
        }
    }

    /// The closest point to each query (ties: the smaller index); [`NONE`] when the grid is
    /// empty. Rings of cells are read outwards until no unread cell can hold a closer point.
    pub fn nearest(&self, queries: &[[f32; 3]]) -> Vec<u32> {
        if self.sorted.is_empty() {
            return vec![NONE; queries.len()];
        }
        queries
            .par_iter()
            .with_min_len(CHUNK)
            .map(|q| {
                let mut best = (f32::INFINITY, NONE);
                let mut ring = 0;
                loop {
                    self.visit_ring(q, ring, best.0, |i, d2| {
                        if d2 < best.0 || (d2 == best.0 && i < best.1) {
                            best = (d2, i);
                        }
                    });
                    // every unread point is more than ring·cell away from q
                    let reach = ring as f32 * self.cell_m;
                    if best.1 != NONE && best.0 <= reach * reach {
                        break best.1;
                    }
                    ring += 1;
                }
            })
            .collect()
    }
}

fn cell_of(p: &[f32; 3], cell_m: f32) -> [i32; 3] {
    [(p[0] / cell_m).floor() as i32, (p[1] / cell_m).floor() as i32, (p[2] / cell_m).floor() as i32]
}

fn dist2(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn cloud(n: usize, seed: u64, span: f32) -> Vec<[f32; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let mut p = [0.0; 3];
                for v in &mut p {
                    // a coarse lattice makes exact distance ties common
                    *v = (rng.random::<f32>() * span * 20.0).round() / 20.0 - span / 2.0;
                }
                p
            })
            .collect()
    }

    fn brute_radius(points: &[[f32; 3]], q: &[f32; 3], r: f32, limit: usize) -> Vec<u32> {
        let mut all: Vec<(f32, u32)> =
            points.iter().enumerate().map(|(i, p)| (dist2(p, q), i as u32)).filter(|x| x.0 <= r * r).collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.into_iter().take(limit).map(|x| x.1).collect()
    }

    #[test]
    fn radius_rows_equal_brute_force_with_ties() {
        let points = cloud(1500, 1, 3.0);
        let queries = cloud(300, 2, 3.5);
        for (r, limit) in [(0.3f32, 30usize), (0.6, 8), (0.25, 1)] {
            let rows = CellGrid::new(&points, r).radius(&queries, r, limit);
            for (q, query) in queries.iter().enumerate() {
                assert_eq!(rows.row(q), brute_radius(&points, query, r, limit).as_slice(), "r {r} query {q}");
            }
            assert!(rows.idx[rows.counts[0] as usize..limit].iter().all(|&i| i == NONE));
        }
    }

    #[test]
    fn nearest_equals_brute_force_far_queries_included() {
        let points = cloud(400, 3, 2.0);
        // queries up to several cells away from any point: the ring search must widen
        let queries = cloud(200, 4, 8.0);
        let got = CellGrid::new(&points, 0.3).nearest(&queries);
        for (q, query) in queries.iter().enumerate() {
            let want = points
                .iter()
                .enumerate()
                .map(|(i, p)| (dist2(p, query), i as u32))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                .map(|x| x.1);
            assert_eq!(Some(got[q]), want, "query {q}");
        }
        assert_eq!(CellGrid::new(&[], 0.3).nearest(&queries[..2]), vec![NONE, NONE]);
    }

    #[test]
    fn rows_do_not_depend_on_the_thread_count() {
        let points = cloud(3000, 5, 4.0);
        let run = |threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let g = CellGrid::new(&points, 0.3);
                (g.radius(&points, 0.3, 20), g.nearest(&points))
            })
        };
        assert_eq!(run(1), run(3));
    }
}
