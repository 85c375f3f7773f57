//! The lidar rings: frustum rows are rings, found through a fine elevation lookup grid
//! (paper §III-B: dθ = 0.33° grid, "nearest-neighbour interpolation to fill the empty pixels
//! along this dimension"; reference §2 step 5 `theta_to_ring`, pitfall §7.2).

use crate::RayError;
use foresee_core::PointCloud;

/// Ring elevations and the lookup table elevation → nearest ring.
#[derive(Debug, Clone, PartialEq)]
pub struct RingModel {
    /// Ring elevations, radians, strictly ascending (row 0 = lowest beam).
    elevations: Vec<f32>,
    /// Per ring: the larger gap to its neighbours, radians (reference `ring_d_thetas`).
    d_theta: Vec<f32>,
    /// Elevation of the lower edge of lookup cell 0, radians.
    lut_lo: f32,
    /// Lookup cell size, radians.
    lut_res: f32,
    /// `1 / lut_res`.
    lut_inv: f32,
    /// Lookup cell → ring.
    lut: Vec<u16>,
}

impl RingModel {
    /// A ring model from known elevations (radians, any order; duplicates merged) and the
    /// lookup resolution `theta_res_rad`. The lookup covers half a gap beyond the end rings.
    pub fn new(elevations_rad: &[f32], theta_res_rad: f32) -> Result<RingModel, RayError> {
        if !(theta_res_rad.is_finite() && theta_res_rad > 0.0) {
            return Err(RayError::Rings { reason: "the lookup resolution must be positive" });
        }
        let mut e: Vec<f32> = elevations_rad.to_vec();
        if e.is_empty() || e.len() > usize::from(u16::MAX) {
            return Err(RayError::Rings { reason: "need between 1 and 65535 ring elevations" });
        }
        if e.iter().any(|v| !v.is_finite() || v.abs() >= std::f32::consts::FRAC_PI_2) {
            return Err(RayError::Rings { reason: "ring elevations must be finite and in (-π/2, π/2)" });
        }
        e.sort_by(f32::total_cmp);
        e.dedup();
        let n = e.len();
        let gap = |i: usize| -> (f32, f32) {
            let below = if i > 0 { e[i] - e[i - 1] } else { f32::NAN };
            let above = if i + 1 < n { e[i + 1] - e[i] } else { f32::NAN };
            match (below.is_nan(), above.is_nan()) {
                (true, true) => (2.0 * theta_res_rad, 2.0 * theta_res_rad),
                (true, false) => (above, above),
                (false, true) => (below, below),
                (false, false) => (below, above),
            }
        };
        let d_theta: Vec<f32> = (0..n)
            .map(|i| {
                let (b, a) = gap(i);
                b.max(a)
            })
            .collect();
        let lut_lo = e[0] - gap(0).0 / 2.0;
        let lut_hi = e[n - 1] + gap(n - 1).1 / 2.0;
        let cells = ((lut_hi - lut_lo) / theta_res_rad).ceil().max(1.0) as usize;
        let mut lut = Vec::with_capacity(cells);
        let mut ring = 0usize;
        for c in 0..cells {
            let centre = lut_lo + (c as f32 + 0.5) * theta_res_rad;
            // Advance while the centre is past the midpoint to the next ring.
            while ring + 1 < n && centre > 0.5 * (e[ring] + e[ring + 1]) {
                ring += 1;
            }
            lut.push(ring as u16);
        }
        Ok(RingModel { elevations: e, d_theta, lut_lo, lut_res: theta_res_rad, lut_inv: 1.0 / theta_res_rad, lut })
    }

    /// Derives the rings from a frame in the sensor frame. With a `ring` field: the median
    /// elevation of each ring number. Without: the sorted elevations are cut where two
    /// consecutive ones differ by at least `ring_gap_rad` (reference `get_lidar_angles`), each
    /// cluster giving its median.
    pub fn from_frame(frame: &PointCloud, ring_gap_rad: f32, theta_res_rad: f32) -> Result<RingModel, RayError> {
        let n = frame.len();
        let usable = |i: usize| {
            let (x, y, z) = (frame.x[i], frame.y[i], frame.z[i]);
            (x * x + y * y + z * z) > 1e-6 && x.is_finite() && y.is_finite() && z.is_finite()
        };
        let elev = |i: usize| frame.z[i].atan2(frame.x[i].hypot(frame.y[i]));
        let mut medians = Vec::new();
        match frame.ring.as_deref() {
            Some(rings) if rings.len() == n => {
                let mut pairs: Vec<(u16, f32)> = (0..n).filter(|&i| usable(i)).map(|i| (rings[i], elev(i))).collect();
                pairs.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
                for group in pairs.chunk_by(|a, b| a.0 == b.0) {
                    medians.push(group[group.len() / 2].1);
                }
            }
            _ => {
                let mut el: Vec<f32> = (0..n).filter(|&i| usable(i)).map(elev).collect();
                el.sort_by(f32::total_cmp);
                for group in el.chunk_by(|a, b| b - a < ring_gap_rad) {
                    medians.push(group[group.len() / 2]);
                }
            }
        }
        if medians.is_empty() {
            return Err(RayError::Rings { reason: "the frame has no point away from the sensor origin" });
        }
        RingModel::new(&medians, theta_res_rad)
    }

    /// Number of rings (frustum rows).
    pub fn len(&self) -> usize {
        self.elevations.len()
    }

    /// Always false: a model has at least one ring.
    pub fn is_empty(&self) -> bool {
        self.elevations.is_empty()
    }

    /// Ring elevations, radians, ascending.
    pub fn elevations(&self) -> &[f32] {
        &self.elevations
    }

    /// The larger elevation gap of ring `r` to its neighbours, radians.
    #[inline]
    pub fn d_theta(&self, r: usize) -> f32 {
        self.d_theta[r]
    }

    /// The ring of elevation `theta` (radians) through the lookup grid, or `None` beyond half a
    /// gap past the end rings.
    #[inline]
    pub fn ring_of(&self, theta: f32) -> Option<usize> {
        crate::angles::floor_index((theta - self.lut_lo) * self.lut_inv, self.lut.len())
            .map(|c| usize::from(self.lut[c]))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn nearest_ring_via_midpoints() {
        let deg = |d: f32| d.to_radians();
        // Uneven rings, as on a VLP-32C.
        let rings = RingModel::new(&[deg(-25.0), deg(-15.0), deg(-1.0), deg(0.0), deg(15.0)], deg(0.33)).unwrap();
        assert_eq!(rings.len(), 5);
        assert_eq!(rings.ring_of(deg(-25.0)), Some(0));
        assert_eq!(rings.ring_of(deg(-20.5)), Some(0));
        assert_eq!(rings.ring_of(deg(-19.5)), Some(1));
        assert_eq!(rings.ring_of(deg(-8.5)), Some(1));
        assert_eq!(rings.ring_of(deg(-7.5)), Some(2));
        assert_eq!(rings.ring_of(deg(-0.7)), Some(2));
        assert_eq!(rings.ring_of(deg(-0.3)), Some(3));
        assert_eq!(rings.ring_of(deg(7.0)), Some(3));
        assert_eq!(rings.ring_of(deg(8.0)), Some(4));
        assert_eq!(rings.ring_of(deg(22.0)), Some(4));
        // Beyond half a gap past the end rings.
        assert_eq!(rings.ring_of(deg(23.0)), None);
        assert_eq!(rings.ring_of(deg(-30.5)), None);
        assert!((rings.d_theta(2) - deg(14.0)).abs() < 1e-6);
        assert!((rings.d_theta(4) - deg(15.0)).abs() < 1e-6);
    }

    #[test]
    fn rings_from_frame_with_and_without_ring_field() {
        let elevations_deg = [-15.0f32, -5.0, -1.0, 3.0, 10.0];
        let mut frame = PointCloud::default();
        let mut ring = Vec::new();
        for (r, e) in elevations_deg.iter().enumerate() {
            for k in 0..50 {
                let (az, el) = ((k as f32 * 7.2).to_radians(), e.to_radians());
                let range = 3.0 + k as f32 * 0.1;
                frame.x.push(range * el.cos() * az.cos());
                frame.y.push(range * el.cos() * az.sin());
                frame.z.push(range * el.sin());
                ring.push(r as u16);
            }
        }
        let a = RingModel::from_frame(&frame, 0.002, 0.33f32.to_radians()).unwrap();
        frame.ring = Some(ring);
        let b = RingModel::from_frame(&frame, 0.002, 0.33f32.to_radians()).unwrap();
        for m in [a, b] {
            assert_eq!(m.len(), 5);
            for (got, want) in m.elevations().iter().zip(elevations_deg) {
                assert!((got - want.to_radians()).abs() < 1e-4);
            }
        }
        assert!(RingModel::from_frame(&PointCloud::default(), 0.002, 0.01).is_err());
    }
}
