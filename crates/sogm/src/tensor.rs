//! The SOGM tensor on a world-aligned grid.

use foresee_core::Stamp;

use crate::{SogmError, SogmGeometry};

/// Number of SOGM class channels: permanent, movable, dynamic.
pub const SOGM_CLASSES: usize = 3;

/// The class channels of a SOGM (paper §IV-B).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SogmClass {
    /// Walls, furniture that never moves.
    Permanent = 0,
    /// Objects that can move but are still (parked chairs, standing people).
    Movable = 1,
    /// Moving objects (walking people).
    Dynamic = 2,
}

/// Per-class occupancy probabilities on a 2D+t grid.
///
/// Layout: `data[((t * 3 + class) * h + row) * w + col]`, row along +y, col along +x.
/// Cell `(row, col)` covers `[origin + col*cell, origin + (col+1)*cell)` in x (and the same in y),
/// so its centre is at `origin + (col + 0.5) * cell_m`.
#[derive(Clone, Debug, PartialEq)]
pub struct Sogm {
    /// Stamp of the lidar frame the prediction was made from.
    pub stamp: Stamp,
    /// Number of time layers (40 for the network's 4 s horizon).
    pub t_steps: usize,
    /// Rows (y).
    pub h: usize,
    /// Columns (x).
    pub w: usize,
    /// Cell size in metres (0.12 in the paper).
    pub cell_m: f64,
    /// World x, y of the corner of cell (0, 0), metres.
    pub origin_xy: [f64; 2],
    /// Time between layers in seconds (0.1 in the paper).
    pub dt_s: f64,
    /// Time of layer 0 after `stamp`, in seconds: 0.1 for the network output (layers
    /// t = 0.1 … 4.0 s), 0.0 when the tensor starts with the current (t = 0) layer.
    pub t0_s: f64,
    /// Probabilities in [0, 1], layout above.
    pub data: Vec<f32>,
}

impl Sogm {
    /// An all-zero square SOGM of `geometry` with the corner of cell (0, 0) at `origin_xy`;
    /// layer j is the prediction for `stamp + (j + 1)·dt` (`t0_s = dt`).
    pub fn zeros(stamp: Stamp, geometry: &SogmGeometry, origin_xy: [f64; 2]) -> Self {
        Self::zeros_rect(stamp, geometry, [geometry.cells, geometry.cells], origin_xy)
    }

    /// An all-zero SOGM of `h × w` cells (`[h, w]`, `geometry.cells` unused) with the cell
    /// size and time layers of `geometry`.
    pub fn zeros_rect(stamp: Stamp, geometry: &SogmGeometry, [h, w]: [usize; 2], origin_xy: [f64; 2]) -> Self {
        let t_steps = geometry.t_steps;
        let data = vec![0.0; t_steps * SOGM_CLASSES * h * w];
        let (cell_m, dt_s) = (geometry.cell_m, geometry.dt_s);
        Sogm { stamp, t_steps, h, w, cell_m, origin_xy, dt_s, t0_s: dt_s, data }
    }

    /// The geometry of a square SOGM (`cells` is the column count of a rectangular one).
    pub fn geometry(&self) -> SogmGeometry {
        SogmGeometry { cells: self.w, cell_m: self.cell_m, t_steps: self.t_steps, dt_s: self.dt_s }
    }

    /// Flat index of `(t, class, row, col)`.
    pub fn index(&self, t: usize, class: SogmClass, row: usize, col: usize) -> usize {
        ((t * SOGM_CLASSES + class as usize) * self.h + row) * self.w + col
    }

    /// One class channel of one time layer, `h * w` values row-major.
    pub fn layer(&self, t: usize, class: SogmClass) -> &[f32] {
        let n = self.h * self.w;
        let start = (t * SOGM_CLASSES + class as usize) * n;
        &self.data[start..start + n]
    }

    /// Mutable access to one class channel of one time layer.
    pub fn layer_mut(&mut self, t: usize, class: SogmClass) -> &mut [f32] {
        let n = self.h * self.w;
        let start = (t * SOGM_CLASSES + class as usize) * n;
        &mut self.data[start..start + n]
    }

    /// World (x, y) of the centre of cell `(row, col)`.
    pub fn cell_center(&self, row: usize, col: usize) -> [f64; 2] {
        [self.origin_xy[0] + (col as f64 + 0.5) * self.cell_m, self.origin_xy[1] + (row as f64 + 0.5) * self.cell_m]
    }

    /// Checks sizes, geometry and that every value is finite (the check at a crate boundary).
    pub fn validate(&self) -> Result<(), SogmError> {
        if self.t_steps == 0 || self.h == 0 || self.w == 0 {
            return Err(SogmError::EmptyGrid { t_steps: self.t_steps, h: self.h, w: self.w });
        }
        let expected = self.t_steps * SOGM_CLASSES * self.h * self.w;
        if self.data.len() != expected {
            return Err(SogmError::DataSize { expected, actual: self.data.len() });
        }
        check_geometry(self.cell_m, self.dt_s, self.origin_xy)?;
        if !self.t0_s.is_finite() {
            return Err(SogmError::Geometry { field: "t0_s", value: self.t0_s });
        }
        if let Some(index) = first_non_finite(&self.data) {
            let per_t = SOGM_CLASSES * self.h * self.w;
            let t = index / per_t;
            let class = (index % per_t) / (self.h * self.w);
            return Err(SogmError::NonFinite { index, t, class, value: self.data[index] });
        }
        Ok(())
    }
}

/// Index of the first NaN or infinity in `data`. Blocks are checked with a branch-free fold
/// (vectorised; an early-exit scan is not), and only a failing block is searched.
fn first_non_finite(data: &[f32]) -> Option<usize> {
    const BLOCK: usize = 1024;
    data.chunks(BLOCK).enumerate().find_map(|(b, block)| {
        let ok = block.iter().fold(true, |ok, v| ok & v.is_finite());
        if ok { None } else { block.iter().position(|v| !v.is_finite()).map(|i| b * BLOCK + i) }
    })
}

/// Geometry checks of a SOGM.
fn check_geometry(cell_m: f64, dt_s: f64, origin_xy: [f64; 2]) -> Result<(), SogmError> {
    if !(cell_m.is_finite() && cell_m > 0.0) {
        return Err(SogmError::Geometry { field: "cell_m", value: cell_m });
    }
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(SogmError::Geometry { field: "dt_s", value: dt_s });
    }
    for (field, value) in [("origin_x", origin_xy[0]), ("origin_y", origin_xy[1])] {
        if !value.is_finite() {
            return Err(SogmError::Geometry { field, value });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_non_finite_matches_a_plain_scan() {
        let n = 3 * 1024 + 17;
        let plain = |d: &[f32]| d.iter().position(|v| !v.is_finite());
        let clean = vec![0.5f32; n];
        assert_eq!(first_non_finite(&clean), None);
        assert_eq!(first_non_finite(&[]), None);
        for (at, bad) in [(0, f32::NAN), (1023, f32::INFINITY), (1024, f32::NEG_INFINITY), (n - 1, f32::NAN)] {
            let mut d = clean.clone();
            d[at] = bad;
            // A second bad value later must not win over the first.
            if at + 5 < n {
                d[at + 5] = f32::NAN;
            }
            assert_eq!(first_non_finite(&d), Some(at));
            assert_eq!(first_non_finite(&d), plain(&d));
        }
    }

    #[test]
    fn validate_names_the_layer_and_class_of_a_nan() {
        let mut s =
            Sogm::zeros_rect(Stamp(0), &SogmGeometry { t_steps: 4, ..SogmGeometry::default() }, [5, 6], [0.0, 0.0]);
        let k = s.index(2, SogmClass::Movable, 3, 4);
        s.data[k] = f32::NAN;
        match s.validate() {
            Err(SogmError::NonFinite { index, t, class, .. }) => {
                assert_eq!((index, t, class), (k, 2, SogmClass::Movable as usize));
            }
            other => panic!("expected NonFinite, got {other:?}"),
        }
    }
}
