//! SOGM windows on the world's 0.12 m lattice, disk rasterisation and the static raster of
//! a world instance (its walls, doors and pillars: the permanent channel).

use foresee_core::{SimCategory, Stamp};
use foresee_sim::WorldInstance;
use foresee_sogm::raster::Plane;
use foresee_sogm::{Sogm, SogmClass, SogmGeometry};

/// Where one SOGM lies: its corner on the world lattice (index `col0`, `row0` of cells of
/// `cell_m`, so the corner is at `(col0·cell, row0·cell)`) and its size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SogmWindow {
    /// Lattice column of the corner cell.
    pub col0: i64,
    /// Lattice row of the corner cell.
    pub row0: i64,
    /// Cells per side.
    pub cells: usize,
    /// Cell size in µm (exact integer, so that windows compare exactly).
    cell_um: i64,
}

impl SogmWindow {
    /// The window of `geometry` around the robot at `robot_xy`: corner at
    /// `robot − corner_offset_m` in x and y, snapped down to the lattice.
    pub fn around(robot_xy: [f64; 2], geometry: &SogmGeometry, corner_offset_m: f64) -> SogmWindow {
        let c = geometry.cell_m;
        let snap = |v: f64| ((v - corner_offset_m) / c).floor() as i64;
        SogmWindow {
            col0: snap(robot_xy[0]),
            row0: snap(robot_xy[1]),
            cells: geometry.cells,
            cell_um: (c * 1e6).round() as i64,
        }
    }

    /// Cell size, m.
    pub fn cell_m(&self) -> f64 {
        self.cell_um as f64 * 1e-6
    }

    /// World x, y of the corner of cell (0, 0).
    pub fn origin_xy(&self) -> [f64; 2] {
        [self.col0 as f64 * self.cell_m(), self.row0 as f64 * self.cell_m()]
    }

    /// The window as a raster plane.
    pub fn plane(&self) -> Plane {
        Plane { cells: self.cells, cell_m: self.cell_m(), origin_xy: self.origin_xy() }
    }

    /// An all-zero SOGM on this window stamped `stamp`, with the time layers of `geometry`;
    /// layer j is the prediction for `stamp + (j + 1)·dt` (the network's convention).
    pub fn zeros(&self, stamp: Stamp, geometry: &SogmGeometry) -> Sogm {
        let g = SogmGeometry { cells: self.cells, cell_m: self.cell_m(), ..*geometry };
        Sogm::zeros(stamp, &g, self.origin_xy())
    }

    /// The cell `(row, col)` containing world `(x, y)`, if inside.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        self.plane().cell_of(x, y)
    }
}

/// The permanent structure of a world instance (walls, doors and pillars, categories
/// `Wall` and `Door`) rasterised once on the lattice: a cell is occupied when its centre
/// is within half a cell of a footprint.
#[derive(Debug, Clone)]
pub struct StaticRaster {
    col0: i64,
    row0: i64,
    w: usize,
    h: usize,
    permanent: Vec<bool>,
}

impl StaticRaster {
    /// Rasterises `world` on the lattice of `cell_m`.
    pub fn from_world(world: &WorldInstance, cell_m: f64) -> StaticRaster {
        let col0 = (world.bounds_min.x / cell_m).floor() as i64 - 1;
        let row0 = (world.bounds_min.y / cell_m).floor() as i64 - 1;
        let w = ((world.bounds_max.x / cell_m).ceil() as i64 + 1 - col0).max(1) as usize;
        let h = ((world.bounds_max.y / cell_m).ceil() as i64 + 1 - row0).max(1) as usize;
        let mut permanent = vec![false; w * h];
        let items = world.obstacles.items();
        for o in items.iter().filter(|o| matches!(o.category, SimCategory::Wall | SimCategory::Door)) {
            let (lo, hi) = o.footprint.aabb();
            let c_lo = ((lo.x / cell_m).floor() as i64 - 1 - col0).max(0) as usize;
            let r_lo = ((lo.y / cell_m).floor() as i64 - 1 - row0).max(0) as usize;
            let c_hi = ((hi.x / cell_m).ceil() as i64 + 1 - col0).clamp(0, w as i64) as usize;
            let r_hi = ((hi.y / cell_m).ceil() as i64 + 1 - row0).clamp(0, h as i64) as usize;
            for r in r_lo..r_hi {
                for c in c_lo..c_hi {
                    let p = nalgebra::Point2::new(
                        (col0 + c as i64) as f64 * cell_m + 0.5 * cell_m,
                        (row0 + r as i64) as f64 * cell_m + 0.5 * cell_m,
                    );
                    if o.footprint.signed_distance(p).0 <= 0.5 * cell_m {
                        permanent[r * w + c] = true;
                    }
                }
            }
        }
        StaticRaster { col0, row0, w, h, permanent }
    }

    /// Writes the permanent channel of `window` into every time layer of `sogm`.
    pub fn fill_permanent(&self, sogm: &mut Sogm, window: &SogmWindow) {
        let n = window.cells;
        let layer0 = sogm.layer_mut(0, SogmClass::Permanent);
        for r in 0..n {
            let gr = window.row0 + r as i64 - self.row0;
            if gr < 0 || gr >= self.h as i64 {
                continue;
            }
            for c in 0..n {
                let gc = window.col0 + c as i64 - self.col0;
                if gc >= 0 && gc < self.w as i64 && self.permanent[gr as usize * self.w + gc as usize] {
                    layer0[r * n + c] = 1.0;
                }
            }
        }
        copy_layer0(sogm, SogmClass::Permanent);
    }
}

/// Copies layer 0 of a (time-constant) class channel to every other layer.
pub fn copy_layer0(sogm: &mut Sogm, class: SogmClass) {
    let first = sogm.layer(0, class).to_vec();
    for t in 1..sogm.t_steps {
        sogm.layer_mut(t, class).copy_from_slice(&first);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_is_snapped_and_contains_the_robot() {
        let g = SogmGeometry::default();
        let w = SogmWindow::around([12.31, 4.07], &g, 8.0 / 2f64.sqrt());
        let [ox, oy] = w.origin_xy();
        assert!((ox / 0.12 - (ox / 0.12).round()).abs() < 1e-9);
        assert!(12.31 - ox >= 5.657 - 1e-9 && 12.31 - ox < 5.657 + 0.12);
        assert!(4.07 - oy >= 5.657 - 1e-9 && 4.07 - oy < 5.657 + 0.12);
        assert!(w.cell_of(12.31, 4.07).is_some());
        assert_eq!(w.cell_of(ox - 0.01, oy), None);
    }
}
