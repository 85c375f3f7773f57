//! Grid subsampling that keeps, per cell, the original point nearest the cell centre
//! (ref §1.2.5 `grid_subsampling_centers`: not the barycentre).

use crate::geom::{KeyMap, cell_of, pack_cell};

/// Reusable scratch for [`GridSubsampler::subsample`].
#[derive(Debug, Default, Clone)]
pub struct GridSubsampler {
    slot_of_cell: KeyMap<u32>,
    best: Vec<(u32, f32)>,
}

impl GridSubsampler {
    /// Indices (into `points`) of the points kept by a `dl`-metre grid, restricted to
    /// `candidates`. One point per occupied cell: the one nearest the cell centre; ties keep the
    /// earlier point. Output order is the order in which cells are first met in `candidates`,
    /// so it is deterministic.
    pub fn subsample(&mut self, points: &[[f32; 3]], candidates: &[u32], dl: f32, out: &mut Vec<u32>) {
        self.slot_of_cell.clear();
        self.best.clear();
        let inv = 1.0 / dl;
        for &i in candidates {
            let p = points[i as usize];
            let c = cell_of(p, inv);
            let d2 = (0..3)
                .map(|k| {
                    let centre = (c[k] as f32 + 0.5) * dl;
                    (p[k] - centre) * (p[k] - centre)
                })
                .sum::<f32>();
            let next = self.best.len() as u32;
            let slot = *self.slot_of_cell.entry(pack_cell(c)).or_insert(next);
            if slot == next {
                self.best.push((i, d2));
            } else if d2 < self.best[slot as usize].1 {
                self.best[slot as usize] = (i, d2);
            }
        }
        out.clear();
        out.extend(self.best.iter().map(|b| b.0));
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Brute force: for every cell, scan all points.
    fn brute(points: &[[f32; 3]], dl: f32) -> Vec<u32> {
        let inv = 1.0 / dl;
        let mut cells: Vec<[i32; 3]> = Vec::new();
        for p in points {
            let c = cell_of(*p, inv);
            if !cells.contains(&c) {
                cells.push(c);
            }
        }
        cells
            .iter()
            .map(|c| {
                let mut best = (u32::MAX, f32::INFINITY);
                for (i, p) in points.iter().enumerate() {
                    if cell_of(*p, inv) != *c {
                        continue;
                    }
                    let d2: f32 = (0..3).map(|k| (p[k] - (c[k] as f32 + 0.5) * dl).powi(2)).sum();
                    if d2 < best.1 {
                        best = (i as u32, d2);
                    }
                }
                best.0
            })
            .collect()
    }

    #[test]
    fn matches_brute_force() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let pts: Vec<[f32; 3]> = (0..3000)
            .map(|_| [rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0), rng.random_range(-0.5..0.5)])
            .collect();
        let cand: Vec<u32> = (0..pts.len() as u32).collect();
        let mut s = GridSubsampler::default();
        let mut out = Vec::new();
        s.subsample(&pts, &cand, 0.12, &mut out);
        assert_eq!(out, brute(&pts, 0.12));
        // reuse of scratch gives the same answer
        let mut out2 = Vec::new();
        s.subsample(&pts, &cand, 0.12, &mut out2);
        assert_eq!(out, out2);
    }
}
