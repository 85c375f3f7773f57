//! The one disk rasteriser: actors as disks on a SOGM plane (`gt_sogm.py`: LinSOGM and
//! GtSOGM draw each person as a disk). The evaluation's baselines (`foresee-net`, on the
//! sensor-centred grid) and the closed loop's (`foresee-nav`, on the world-aligned window) both
//! draw with [`rasterize_disk`].

/// A square plane of `cells × cells` cells of `cell_m`, row along +y, column along +x, with
/// the corner of cell (0, 0) at `origin_xy`: cell `(row, col)` has its centre at
/// `origin + (col + 0.5, row + 0.5)·cell_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Cells per side.
    pub cells: usize,
    /// Cell size, m.
    pub cell_m: f64,
    /// World x, y of the corner of cell (0, 0), m.
    pub origin_xy: [f64; 2],
}

impl Plane {
    /// The plane of `cells` cells of `cell_m` centred on `centre_xy`: the centre of cell
    /// `(r, c)` is `centre + (c − h, r − h)·cell_m`, `h = (cells − 1)/2` (the network's grid).
    pub fn centred(cells: usize, cell_m: f64, centre_xy: [f64; 2]) -> Plane {
        let half = 0.5 * cells as f64 * cell_m;
        Plane { cells, cell_m, origin_xy: [centre_xy[0] - half, centre_xy[1] - half] }
    }

    /// World (x, y) of the centre of cell `(row, col)`.
    pub fn cell_center(&self, row: usize, col: usize) -> [f64; 2] {
        [self.origin_xy[0] + (col as f64 + 0.5) * self.cell_m, self.origin_xy[1] + (row as f64 + 0.5) * self.cell_m]
    }

    /// The cell `(row, col)` containing world `(x, y)`, if inside.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let [ox, oy] = self.origin_xy;
        let (u, v) = ((x - ox) / self.cell_m, (y - oy) / self.cell_m);
        let n = self.cells as f64;
        (u >= 0.0 && v >= 0.0 && u < n && v < n).then_some((v as usize, u as usize))
    }
}

/// Sets to 1 every cell of `layer` (the `cells × cells` values of `plane`, row-major) whose
/// centre lies within `radius_m` of `(x, y)`. Disks outside the plane draw nothing.
pub fn rasterize_disk(layer: &mut [f32], plane: &Plane, x: f64, y: f64, radius_m: f64) {
    let c = plane.cell_m;
    let [ox, oy] = plane.origin_xy;
    let n = plane.cells as i64;
    let (u, v) = ((x - ox) / c - 0.5, (y - oy) / c - 0.5);
    let k = (radius_m / c).ceil() as i64 + 1;
    let (cu, cv) = (u.round() as i64, v.round() as i64);
    if cu + k < 0 || cv + k < 0 || cu - k >= n || cv - k >= n {
        return;
    }
    let r2 = (radius_m / c).powi(2);
    for row in (cv - k).max(0)..(cv + k + 1).min(n) {
        let dv = row as f64 - v;
        for col in (cu - k).max(0)..(cu + k + 1).min(n) {
            let du = col as f64 - u;
            if du * du + dv * dv <= r2 {
                layer[(row * n + col) as usize] = 1.0;
            }
        }
    }
}

/// A fresh plane (`cells²` values) with a disk of `radius_m` at each of `centres`.
pub fn disks(plane: &Plane, centres: &[[f64; 2]], radius_m: f64) -> Vec<f32> {
    let mut layer = vec![0.0; plane.cells * plane.cells];
    for &[x, y] in centres {
        rasterize_disk(&mut layer, plane, x, y, radius_m);
    }
    layer
}

/// Where an actor moving at constant velocity `v` from `xy` is after `t_s` (LinSOGM).
pub fn extrapolate(xy: [f64; 2], v: [f64; 2], t_s: f64) -> [f64; 2] {
    [xy[0] + v[0] * t_s, xy[1] + v[1] * t_s]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: every cell centre tested against the disk.
    fn brute(plane: &Plane, x: f64, y: f64, r: f64) -> Vec<f32> {
        let n = plane.cells;
        (0..n * n)
            .map(|i| {
                let [cx, cy] = plane.cell_center(i / n, i % n);
                if (cx - x).hypot(cy - y) <= r { 1.0 } else { 0.0 }
            })
            .collect()
    }

    #[test]
    fn disk_equals_the_brute_force_cell_test() {
        let plane = Plane { cells: 31, cell_m: 0.12, origin_xy: [-1.9, 0.37] };
        for (k, &(x, y, r)) in
            [(0.0, 2.2, 0.19), (-1.85, 0.4, 0.3), (1.7, 4.0, 0.5), (-3.0, 2.0, 0.4), (0.013, 1.99, 0.06)]
                .iter()
                .enumerate()
        {
            let mut got = vec![0.0; 31 * 31];
            rasterize_disk(&mut got, &plane, x, y, r);
            let want = brute(&plane, x, y, r);
            // equal except where a centre lies on the circle to rounding
            let differ: Vec<usize> = (0..got.len()).filter(|&i| got[i] != want[i]).collect();
            for &i in &differ {
                let [cx, cy] = plane.cell_center(i / 31, i % 31);
                assert!(((cx - x).hypot(cy - y) - r).abs() < 1e-9, "case {k}: cell {i}");
            }
        }
    }

    #[test]
    fn a_centred_plane_has_its_middle_cell_on_the_centre() {
        let p = Plane::centred(95, 0.12, [3.0, -2.0]);
        let [x, y] = p.cell_center(47, 47);
        assert!((x - 3.0).abs() < 1e-12 && (y + 2.0).abs() < 1e-12);
        assert_eq!(p.cell_of(3.0, -2.0), Some((47, 47)));
        assert_eq!(p.cell_of(3.0 + 5.71, -2.0), None);
        let lit = disks(&p, &[[3.0, -2.0]], 0.19);
        assert_eq!(lit[47 * 95 + 47], 1.0);
        // 0.19 m at 0.12 m cells: the centre, its 4 neighbours (0.12 m) and the 4 diagonals
        // (0.17 m)
        assert_eq!(lit.iter().filter(|&&v| v > 0.0).count(), 9);
        assert_eq!(extrapolate([1.0, 2.0], [0.5, -1.0], 2.0), [2.0, 0.0]);
    }
}
