//! The frustum grid of one slice (paper §III-B): rows = lidar rings, columns = azimuth bins of
//! dφ; each cell keeps the smallest range of the slice's frame points falling in it.

use crate::angles::{Spherical, floor_index, wrap_pi};
#[cfg(test)]
use crate::rings::RingModel;

/// One slice's projection frame and its frustum grid. Buffers are reused across frames.
#[derive(Debug, Clone, Default)]
pub(crate) struct SliceGrid {
    /// `sensor_from_world` rotation (rows = sensor axes in the map frame).
    pub rot_t: [[f32; 3]; 3],
    /// Slice sensor origin in the map frame.
    pub origin: [f32; 3],
    /// Azimuth the columns are measured from (circular mean of the slice's points), radians.
    pub phi_centre: f32,
    /// Lower edge of column 0, radians relative to `phi_centre`.
    pub phi_lo: f32,
    /// Column width dφ, radians.
    pub phi_res: f32,
    /// Number of columns (0 when the slice has no usable point).
    pub n_cols: usize,
    /// Number of rows (rings).
    pub n_rows: usize,
    /// Smallest range per cell, row-major (`row * n_cols + col`); `INFINITY` = empty.
    pub ranges: Vec<f32>,
    /// Largest finite cell range, metres (0 when empty).
    pub reach: f32,
    /// Per column: the largest finite cell range, metres (0 when the column is empty).
    pub col_reach: Vec<f32>,
    /// Unit xy directions (sensor frame) of the grid's azimuth edges, widened by
    /// [`WEDGE_SLACK`], for a trigonometry-free pre-test; `None` when the grid spans ≥ π.
    pub wedge: Option<([f32; 2], [f32; 2])>,
}

/// Angular slack of the wedge pre-test, radians (well above the 2e-5 error of `fast_atan2`).
const WEDGE_SLACK: f32 = 1e-4;

impl SliceGrid {
    /// Expresses a map-frame point in the slice's sensor frame.
    #[inline]
    pub fn to_sensor(&self, p: [f32; 3]) -> [f32; 3] {
        let d = [p[0] - self.origin[0], p[1] - self.origin[1], p[2] - self.origin[2]];
        self.rot_t.map(|r| r[0] * d[0] + r[1] * d[1] + r[2] * d[2])
    }

    /// Builds the grid from the slice's points given in its sensor frame (`sph` = spherical
    /// coordinates, `ring` = row of each, `None` = unusable).
    pub fn fill(&mut self, sph: &[Spherical], rows: &[Option<u16>], n_rows: usize, phi_res: f32) {
        self.n_rows = n_rows;
        self.phi_res = phi_res;
        self.reach = 0.0;
        let (mut s, mut c) = (0.0f64, 0.0f64);
        for (q, r) in sph.iter().zip(rows) {
            if r.is_some() {
                s += f64::from(q.azimuth.sin());
                c += f64::from(q.azimuth.cos());
            }
        }
        if s == 0.0 && c == 0.0 {
            self.n_cols = 0;
            self.ranges.clear();
            self.col_reach.clear();
            self.reach = 0.0;
            return;
        }
        self.phi_centre = s.atan2(c) as f32;
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for (q, r) in sph.iter().zip(rows) {
            if r.is_some() {
                let rel = wrap_pi(q.azimuth - self.phi_centre);
                lo = lo.min(rel);
                hi = hi.max(rel);
            }
        }
        self.phi_lo = lo - phi_res / 2.0;
        self.n_cols = ((hi - self.phi_lo) / phi_res).floor() as usize + 1;
        self.ranges.clear();
        self.ranges.resize(self.n_rows * self.n_cols, f32::INFINITY);
        for (q, r) in sph.iter().zip(rows) {
            if let Some(row) = r
                && let Some(col) = self.column_of(q.azimuth)
            {
                let cell = &mut self.ranges[usize::from(*row) * self.n_cols + col];
                *cell = cell.min(q.range_m);
            }
        }
        self.col_reach.clear();
        self.col_reach.resize(self.n_cols, 0.0);
        for row in self.ranges.chunks_exact(self.n_cols) {
            for (reach, &r) in self.col_reach.iter_mut().zip(row) {
                if r.is_finite() {
                    *reach = reach.max(r);
                }
            }
        }
        self.reach = self.col_reach.iter().copied().fold(0.0, f32::max);
        let span = self.n_cols as f32 * phi_res;
        self.wedge = (span + 2.0 * WEDGE_SLACK < std::f32::consts::PI).then(|| {
            let a = self.phi_centre + self.phi_lo - WEDGE_SLACK;
            let b = a + span + 2.0 * WEDGE_SLACK;
            ([a.cos(), a.sin()], [b.cos(), b.sin()])
        });
    }

    /// Conservative pre-test: false only if the sensor-frame point `q` is certainly outside the
    /// grid's azimuth range (two cross products instead of an atan2).
    #[inline]
    pub fn may_contain(&self, q: [f32; 3]) -> bool {
        match &self.wedge {
            Some((lo, hi)) => lo[0] * q[1] - lo[1] * q[0] >= 0.0 && q[0] * hi[1] - q[1] * hi[0] >= 0.0,
            None => true,
        }
    }

    /// Column of an absolute azimuth (sensor frame), if inside the grid.
    #[inline]
    pub fn column_of(&self, azimuth: f32) -> Option<usize> {
        floor_index((wrap_pi(azimuth - self.phi_centre) - self.phi_lo) / self.phi_res, self.n_cols)
    }

    /// The frustum range `ρ0` and row of a sensor-frame point, or `None` if outside or empty.
    #[cfg(test)]
    pub fn lookup(&self, q: &Spherical, rings: &RingModel) -> Option<(f32, usize)> {
        let row = rings.ring_of(q.elevation)?;
        let col = self.column_of(q.azimuth)?;
        let r0 = self.ranges[row * self.n_cols + col];
        r0.is_finite().then_some((r0, row))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn point(range: f32, elev_deg: f32, az_deg: f32) -> Spherical {
        let (e, a) = (elev_deg.to_radians(), az_deg.to_radians());
        Spherical::of([range * e.cos() * a.cos(), range * e.cos() * a.sin(), range * e.sin()])
    }

    #[test]
    fn points_land_in_the_expected_cells() {
        let rings = RingModel::new(&[-4.0f32, -2.0, 0.0, 2.0, 4.0].map(f32::to_radians), 0.33f32.to_radians()).unwrap();
        // A slice straddling the ±180° seam: azimuths 170°..190°.
        let pts: Vec<Spherical> = vec![
            point(5.0, 0.0, 170.0),
            point(4.0, 0.1, 170.1), // same cell, shorter: kept
            point(7.0, 2.0, 175.0),
            point(3.0, -4.0, 180.0),
            point(9.0, 4.1, -170.0), // = 190°
        ];
        let rows: Vec<Option<u16>> = pts.iter().map(|q| rings.ring_of(q.elevation).map(|r| r as u16)).collect();
        assert_eq!(rows, vec![Some(2), Some(2), Some(3), Some(0), Some(4)]);
        let mut grid = SliceGrid { rot_t: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], ..Default::default() };
        let res = 0.5f32.to_radians();
        grid.fill(&pts, &rows, rings.len(), res);
        // 170°..190° plus half a column on each side: 41 columns of 0.5°.
        assert_eq!(grid.n_cols, 41);
        // Circular mean of the azimuths: 177.02°.
        assert!(wrap_pi(grid.phi_centre - 177.02f32.to_radians()).abs() < 0.05f32.to_radians());
        let cell = |elev: f32, az: f32| {
            grid.lookup(&point(1.0, elev, az), &rings).map(|(r, row)| ((r * 1e3).round() / 1e3, row))
        };
        assert_eq!(cell(0.0, 170.0), Some((4.0, 2)));
        assert_eq!(cell(0.9, 170.2), Some((4.0, 2))); // nearest ring 0°, same column
        assert_eq!(cell(1.1, 170.2), None); // ring 2° is empty in that column
        assert_eq!(cell(2.0, 175.0).map(|c| c.1), Some(3));
        assert_eq!(cell(-3.5, -180.0).map(|c| c.0), Some(3.0));
        assert_eq!(cell(4.0, -170.1).map(|c| c.0), Some(9.0));
        assert_eq!(cell(0.0, 165.0), None); // outside the slice's azimuth range
        assert_eq!(cell(6.0, 175.0), None); // above the top ring's half gap
        // Column borders every 0.5° from 169.75°.
        assert_eq!(grid.column_of(169.8f32.to_radians()), Some(0));
        assert_eq!(grid.column_of(170.3f32.to_radians()), Some(1));
        assert_eq!(grid.column_of((-170.0f32 + 0.2).to_radians()), Some(40));
        assert!((grid.col_reach[0] - 4.0).abs() < 1e-5);
        assert!((grid.reach - 9.0).abs() < 1e-5);
        // The wedge pre-test never rejects a point the grid contains, and rejects far ones.
        assert!(!grid.may_contain([1.0, 0.0, 0.0]) && !grid.may_contain([0.0, 1.0, 0.0]));
        for k in 0..4000 {
            let az = -180.0 + k as f32 * 0.09;
            let q = point(2.0, 0.0, az);
            let inside = grid.column_of(q.azimuth).is_some();
            let a = az.to_radians();
            assert!(!inside || grid.may_contain([a.cos(), a.sin(), 0.0]), "azimuth {az}");
        }
    }
}
