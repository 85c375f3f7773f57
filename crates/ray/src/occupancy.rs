//! [`Occupancy`]: the per-map-point counts of PointRay (paper §III-B).

/// Seen and occupied counts of every map point, aligned with the map given to
/// [`crate::PointRay::new`]. Persistent state: the caller owns it and may keep one per session
/// (the reference's `refine_map` takes a maximum over days).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Occupancy {
    /// `n_i`: frames in which the point was seen (hit, or crossed by a free-space frustum).
    pub seen: Vec<u32>,
    /// `o_i`: frames in which the point was hit (occupied), `o_i ≤ n_i`.
    pub occupied: Vec<u32>,
}

impl Occupancy {
    /// Zero counts for a map of `n` points.
    pub fn new(n: usize) -> Occupancy {
        Occupancy { seen: vec![0; n], occupied: vec![0; n] }
    }

    /// Number of map points.
    pub fn len(&self) -> usize {
        self.seen.len()
    }

    /// True for an empty map.
    pub fn is_empty(&self) -> bool {
        self.seen.is_empty()
    }

    /// Occupancy probability of point `i`: `o_i / n_i` when `n_i ≥ n_min`, else 0.5 (paper
    /// §III-B: "a point has to be seen at least n_min = 10 times to be considered valid").
    #[inline]
    pub fn probability(&self, i: usize, n_min: u32) -> f32 {
        let n = self.seen[i];
        if n >= n_min.max(1) { self.occupied[i] as f32 / n as f32 } else { 0.5 }
    }

    /// [`Occupancy::probability`] of every point.
    pub fn probabilities(&self, n_min: u32) -> Vec<f32> {
        (0..self.len()).map(|i| self.probability(i, n_min)).collect()
    }

    /// Adds the counts of `other` (same map), e.g. to merge sessions.
    pub fn accumulate(&mut self, other: &Occupancy) {
        for (a, b) in self.seen.iter_mut().zip(&other.seen) {
            *a += b;
        }
        for (a, b) in self.occupied.iter_mut().zip(&other.occupied) {
            *a += b;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probability_rule() {
        let occ = Occupancy { seen: vec![0, 9, 10, 20], occupied: vec![0, 9, 3, 20] };
        assert_eq!(occ.probabilities(10), vec![0.5, 0.5, 0.3, 1.0]);
        assert_eq!(occ.probability(1, 1), 1.0);
    }
}
