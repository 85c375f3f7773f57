//! A top-view canvas: world x to the right, world y up, metres mapped to pixels.

use crate::color::Rgb;

/// The world window a canvas shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// World x of the left edge, metres.
    pub x_min: f64,
    /// World y of the bottom edge, metres.
    pub y_min: f64,
    /// Pixels per metre.
    pub px_per_m: f64,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

impl View {
    /// A view of the rectangle `[x_min, x_max] × [y_min, y_max]` plus `margin_m`, scaled to
    /// at most `max_px` pixels on the longer side.
    pub fn fit(x_min: f64, x_max: f64, y_min: f64, y_max: f64, margin_m: f64, max_px: u32) -> View {
        let (x0, x1) = (x_min - margin_m, x_max + margin_m);
        let (y0, y1) = (y_min - margin_m, y_max + margin_m);
        let span = (x1 - x0).max(y1 - y0).max(1e-6);
        let px_per_m = max_px as f64 / span;
        View {
            x_min: x0,
            y_min: y0,
            px_per_m,
            width: (((x1 - x0) * px_per_m).ceil() as u32).max(1),
            height: (((y1 - y0) * px_per_m).ceil() as u32).max(1),
        }
    }

    /// World (x, y) to continuous pixel coordinates (column, row).
    #[inline]
    pub fn to_px(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.x_min) * self.px_per_m, self.height as f64 - (y - self.y_min) * self.px_per_m)
    }
}

/// An RGB raster with a world view.
#[derive(Debug, Clone)]
pub struct Canvas {
    /// The view.
    pub view: View,
    /// Row-major RGB bytes, `width * height * 3`.
    pub pixels: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with `background`.
    pub fn new(view: View, background: Rgb) -> Canvas {
        let n = view.width as usize * view.height as usize;
        let mut pixels = Vec::with_capacity(n * 3);
        for _ in 0..n {
            pixels.extend_from_slice(&background.0);
        }
        Canvas { view, pixels }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.view.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.view.height
    }

    /// Sets one pixel (ignored outside).
    #[inline]
    pub fn put(&mut self, col: i64, row: i64, c: Rgb) {
        if col < 0 || row < 0 || col >= self.view.width as i64 || row >= self.view.height as i64 {
            return;
        }
        let i = (row as usize * self.view.width as usize + col as usize) * 3;
        self.pixels[i..i + 3].copy_from_slice(&c.0);
    }

    /// A one-pixel horizontal line in pixel coordinates, from column `x0` to `x1` inclusive.
    pub fn hline_px(&mut self, x0: i64, x1: i64, row: i64, c: Rgb) {
        for x in x0.min(x1)..=x0.max(x1) {
            self.put(x, row, c);
        }
    }

    /// A one-pixel vertical line in pixel coordinates, from row `y0` to `y1` inclusive.
    pub fn vline_px(&mut self, col: i64, y0: i64, y1: i64, c: Rgb) {
        for y in y0.min(y1)..=y0.max(y1) {
            self.put(col, y, c);
        }
    }

    /// Blends one pixel toward `c` by `alpha` in [0, 1].
    #[inline]
    pub fn blend(&mut self, col: i64, row: i64, c: Rgb, alpha: f32) {
        if col < 0 || row < 0 || col >= self.view.width as i64 || row >= self.view.height as i64 {
            return;
        }
        let i = (row as usize * self.view.width as usize + col as usize) * 3;
        let old = Rgb([self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]);
        self.pixels[i..i + 3].copy_from_slice(&old.lerp(c, alpha).0);
    }

    /// The colour of a pixel.
    pub fn get(&self, col: u32, row: u32) -> Option<Rgb> {
        if col >= self.view.width || row >= self.view.height {
            return None;
        }
        let i = (row as usize * self.view.width as usize + col as usize) * 3;
        Some(Rgb([self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]))
    }

    /// A point of `size_px` pixels at world (x, y).
    pub fn point(&mut self, x: f64, y: f64, size_px: u32, c: Rgb) {
        let (u, v) = self.view.to_px(x, y);
        let h = size_px as i64 / 2;
        let (u, v) = (u.floor() as i64, v.floor() as i64);
        for dv in -h..=(size_px as i64 - 1 - h) {
            for du in -h..=(size_px as i64 - 1 - h) {
                self.put(u + du, v + dv, c);
            }
        }
    }

    /// A filled disk of world radius `r_m`.
    pub fn disk(&mut self, x: f64, y: f64, r_m: f64, c: Rgb) {
        let (u, v) = self.view.to_px(x, y);
        let r = (r_m * self.view.px_per_m).max(0.5);
        let (c0, c1) = ((u - r).floor() as i64, (u + r).ceil() as i64);
        let (r0, r1) = ((v - r).floor() as i64, (v + r).ceil() as i64);
        for row in r0..=r1 {
            for col in c0..=c1 {
                let (du, dv) = (col as f64 + 0.5 - u, row as f64 + 0.5 - v);
                if du * du + dv * dv <= r * r {
                    self.put(col, row, c);
                }
            }
        }
    }

    /// A line between two world points, `width_px` wide.
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), width_px: f64, c: Rgb) {
        let (u0, v0) = self.view.to_px(a.0, a.1);
        let (u1, v1) = self.view.to_px(b.0, b.1);
        let len = ((u1 - u0).powi(2) + (v1 - v0).powi(2)).sqrt();
        let steps = (len.ceil() as usize).max(1);
        let r = (width_px / 2.0).max(0.5);
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let (u, v) = (u0 + (u1 - u0) * t, v0 + (v1 - v0) * t);
            let ri = r.ceil() as i64;
            for dv in -ri..=ri {
                for du in -ri..=ri {
                    if ((du * du + dv * dv) as f64) <= r * r {
                        self.put(u.floor() as i64 + du, v.floor() as i64 + dv, c);
                    }
                }
            }
        }
    }

    /// A filled convex or concave polygon (even–odd rule) in world coordinates.
    pub fn polygon(&mut self, world_xy: &[(f64, f64)], c: Rgb) {
        if world_xy.len() < 3 {
            return;
        }
        let px: Vec<(f64, f64)> = world_xy.iter().map(|&(x, y)| self.view.to_px(x, y)).collect();
        let (mut vmin, mut vmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(_, v) in &px {
            vmin = vmin.min(v);
            vmax = vmax.max(v);
        }
        let r0 = vmin.floor().max(0.0) as i64;
        let r1 = vmax.ceil().min(self.view.height as f64) as i64;
        let mut xs = Vec::with_capacity(8);
        for row in r0..r1 {
            let yc = row as f64 + 0.5;
            xs.clear();
            for i in 0..px.len() {
                let (a, b) = (px[i], px[(i + 1) % px.len()]);
                if (a.1 <= yc && b.1 > yc) || (b.1 <= yc && a.1 > yc) {
                    xs.push(a.0 + (yc - a.1) / (b.1 - a.1) * (b.0 - a.0));
                }
            }
            xs.sort_by(|p, q| p.total_cmp(q));
            for pair in xs.chunks_exact(2) {
                let c0 = (pair[0] - 0.5).ceil() as i64;
                let c1 = (pair[1] - 0.5).floor() as i64;
                for col in c0..=c1 {
                    self.put(col, row, c);
                }
            }
        }
    }

    /// A rotated rectangle (centre, half extents, yaw) in world coordinates.
    pub fn rotated_rect(&mut self, cx: f64, cy: f64, hx: f64, hy: f64, yaw: f64, c: Rgb) {
        let (s, co) = yaw.sin_cos();
        let corners: Vec<(f64, f64)> = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
            .iter()
            .map(|&(x, y)| (cx + co * x - s * y, cy + s * x + co * y))
            .collect();
        self.polygon(&corners, c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view() -> View {
        View { x_min: 0.0, y_min: 0.0, px_per_m: 10.0, width: 100, height: 50 }
    }

    #[test]
    fn world_to_pixel_flips_y() {
        let v = view();
        assert_eq!(v.to_px(0.0, 0.0), (0.0, 50.0));
        assert_eq!(v.to_px(10.0, 5.0), (100.0, 0.0));
        let f = View::fit(0.0, 20.0, 0.0, 10.0, 0.0, 200);
        assert_eq!((f.width, f.height), (200, 100));
    }

    #[test]
    fn disk_area_matches() {
        let mut c = Canvas::new(view(), Rgb::WHITE);
        c.disk(5.0, 2.5, 1.0, Rgb::BLACK);
        let black = (0..100)
            .flat_map(|u| (0..50).map(move |v| (u, v)))
            .filter(|&(u, v)| c.get(u, v) == Some(Rgb::BLACK))
            .count();
        let expected = std::f64::consts::PI * 100.0;
        assert!((black as f64 - expected).abs() / expected < 0.05, "{black} vs {expected}");
    }

    #[test]
    fn polygon_fills_rectangle() {
        let mut c = Canvas::new(view(), Rgb::WHITE);
        c.rotated_rect(5.0, 2.5, 1.0, 0.5, 0.0, Rgb::BLACK);
        let black = (0..100)
            .flat_map(|u| (0..50).map(move |v| (u, v)))
            .filter(|&(u, v)| c.get(u, v) == Some(Rgb::BLACK))
            .count();
        assert_eq!(black, 20 * 10);
        assert_eq!(c.get(50, 25), Some(Rgb::BLACK));
        assert_eq!(c.get(30, 25), Some(Rgb::WHITE));
    }
}
