//! Binary 2D raster morphology with disk structuring elements (reference
//! `network-annotation-sim.md` §5.1 step 4 and `slam-ray-teb.md` §3 `pepper_noise_removal`:
//! closing with a disk of 1.6·margin/dl px, opening with margin/dl px, dilation with
//! 1.6·margin/dl px on the 3 cm SOGM raster).
//!
//! The disk of radius `r` pixels holds the offsets `(dx, dy)` with `dx² + dy² ≤ r²`. Dilation
//! is computed row by row with prefix counts (a pixel is set when some row of the disk has a set
//! pixel in its span), so the cost is `O(w·h·(2⌊r⌋+1))` for any radius. Erosion is the dual,
//! `E(X) = ¬D(¬X)`, so pixels outside the raster count as background for dilation and as
//! foreground for erosion: closing always contains the input and opening is always contained
//! in it. (scipy's `binary_erosion` uses `border_value = 0` instead, which erodes from the
//! border; pad the raster by the radius to get scipy's result away from the border.)

use crate::MorphoError;
use rayon::prelude::*;

/// A binary image, row-major: pixel `(x, y)` is `data[y * w + x]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Raster {
    /// Width, pixels.
    pub w: usize,
    /// Height, pixels.
    pub h: usize,
    /// Pixels, row-major.
    pub data: Vec<bool>,
}

/// Half-widths of the disk rows `dy = -R..=R`: `⌊√(r² − dy²)⌋`.
fn disk_rows(r: f32) -> Vec<(isize, usize)> {
    let rr = r.max(0.0).floor() as isize;
    let r2 = f64::from(r) * f64::from(r);
    (-rr..=rr)
        .filter_map(|dy| {
            let rest = r2 - (dy * dy) as f64;
            // Tolerance so that integer radii include their axis points exactly.
            (rest >= -1e-9).then(|| (dy, (rest.max(0.0) + 1e-9).sqrt().floor() as usize))
        })
        .collect()
}

impl Raster {
    /// An empty (all false) raster.
    pub fn new(w: usize, h: usize) -> Raster {
        Raster { w, h, data: vec![false; w * h] }
    }

    /// A raster from row-major pixels.
    pub fn from_data(w: usize, h: usize, data: Vec<bool>) -> Result<Raster, MorphoError> {
        if w.checked_mul(h) != Some(data.len()) {
            return Err(MorphoError::RasterSize { w, h, expected: w.saturating_mul(h), got: data.len() });
        }
        Ok(Raster { w, h, data })
    }

    /// Pixel `(x, y)`.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> bool {
        self.data[y * self.w + x]
    }

    /// Sets pixel `(x, y)`.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, v: bool) {
        self.data[y * self.w + x] = v;
    }

    /// Number of set pixels.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|v| **v).count()
    }

    /// The complement.
    pub fn not(&self) -> Raster {
        Raster { w: self.w, h: self.h, data: self.data.iter().map(|v| !v).collect() }
    }

    /// Dilation by the disk of radius `r` pixels (outside = background).
    pub fn dilate(&self, r: f32) -> Raster {
        let (w, h) = (self.w, self.h);
        if w == 0 || h == 0 {
            return self.clone();
        }
        // prefix[y * (w + 1) + x] = set pixels of row y in columns < x.
        let mut prefix = vec![0u32; h * (w + 1)];
        prefix.par_chunks_mut(w + 1).zip(self.data.par_chunks(w)).for_each(|(p, row)| {
            for x in 0..w {
                p[x + 1] = p[x] + u32::from(row[x]);
            }
        });
        let rows = disk_rows(r);
        let mut out = vec![false; w * h];
        out.par_chunks_mut(w).enumerate().for_each(|(y, o)| {
            for (x, px) in o.iter_mut().enumerate() {
                *px = rows.iter().any(|&(dy, hw)| {
                    let yy = y as isize + dy;
                    if yy < 0 || yy >= h as isize {
                        return false;
                    }
                    let p = &prefix[yy as usize * (w + 1)..(yy as usize + 1) * (w + 1)];
                    let (lo, hi) = (x.saturating_sub(hw), (x + hw + 1).min(w));
                    p[hi] > p[lo]
                });
            }
        });
        Raster { w, h, data: out }
    }

    /// Erosion by the disk of radius `r` pixels, `¬D(¬X)` (outside = foreground).
    pub fn erode(&self, r: f32) -> Raster {
        self.not().dilate(r).not()
    }

    /// Closing: dilation then erosion (fills holes and gaps narrower than the disk).
    pub fn close(&self, r: f32) -> Raster {
        self.dilate(r).erode(r)
    }

    /// Opening: erosion then dilation (removes specks smaller than the disk).
    pub fn open(&self, r: f32) -> Raster {
        self.erode(r).dilate(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disk_shapes() {
        assert_eq!(disk_rows(0.0), vec![(0, 0)]);
        assert_eq!(disk_rows(1.0), vec![(-1, 0), (0, 1), (1, 0)]);
        // 3.2 px (the reference's 1.6·0.06/0.03): 7 rows, 7 wide in the middle.
        let d = disk_rows(3.2);
        assert_eq!(d.len(), 7);
        assert_eq!(d[3], (0, 3));
        assert_eq!(d[0], (-3, 1));
        assert_eq!(disk_rows(2.0), vec![(-2, 0), (-1, 1), (0, 2), (1, 1), (2, 0)]);
    }

    #[test]
    fn single_pixel_dilates_to_a_disk() {
        let mut r = Raster::new(9, 9);
        r.set(4, 4, true);
        let d = r.dilate(2.0);
        assert_eq!(d.count(), 13);
        assert!(d.get(4, 2) && d.get(6, 4) && d.get(5, 5) && !d.get(6, 6));
        assert_eq!(d.erode(2.0), r);
        assert!(Raster::from_data(2, 2, vec![true; 3]).is_err());
    }
}
