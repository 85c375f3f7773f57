//! A tiny 5 × 7 bitmap font (upper case, digits, a few signs) for plot labels: no font
//! file is needed. Lower case is drawn as upper case; unknown characters as a box. Also the
//! "nice" tick steps and labels of plot axes.

use crate::{Canvas, Rgb};

/// Glyph rows, top first; bit 4 is the leftmost pixel.
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        ' ' => [0; 7],
        '.' => [0, 0, 0, 0, 0, 0x0C, 0x0C],
        ',' => [0, 0, 0, 0, 0x0C, 0x04, 0x08],
        '-' => [0, 0, 0, 0x1F, 0, 0, 0],
        '+' => [0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0],
        '_' => [0, 0, 0, 0, 0, 0, 0x1F],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '/' => [0, 0x01, 0x02, 0x04, 0x08, 0x10, 0],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        ':' => [0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0],
        '=' => [0, 0, 0x1F, 0, 0x1F, 0, 0],
        _ => [0x1F, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1F],
    }
}

/// Width in pixels of `text` at `scale` (6 px per character including spacing).
pub fn text_width(text: &str, scale: u32) -> i64 {
    (text.chars().count() as i64 * 6 - 1).max(0) * i64::from(scale)
}

/// Draws `text` with its top-left corner at pixel `(col, row)`.
pub fn draw_text(canvas: &mut Canvas, col: i64, row: i64, text: &str, scale: u32, color: Rgb) {
    let s = i64::from(scale.max(1));
    for (i, ch) in text.chars().enumerate() {
        let g = glyph(ch);
        let x0 = col + i as i64 * 6 * s;
        for (r, bits) in g.iter().enumerate() {
            for b in 0..5 {
                if bits & (0x10 >> b) != 0 {
                    for dy in 0..s {
                        for dx in 0..s {
                            canvas.put(x0 + b as i64 * s + dx, row + r as i64 * s + dy, color);
                        }
                    }
                }
            }
        }
    }
}

/// Draws `text` rotated 90° counter-clockwise (reading bottom to top), its glyphs'
/// top side facing left, with the bottom-left of the string at `(col, row)`.
pub fn draw_text_vertical(canvas: &mut Canvas, col: i64, row: i64, text: &str, scale: u32, color: Rgb) {
    let s = i64::from(scale.max(1));
    for (i, ch) in text.chars().enumerate() {
        let g = glyph(ch);
        let y0 = row - i as i64 * 6 * s;
        for (r, bits) in g.iter().enumerate() {
            for b in 0..5 {
                if bits & (0x10 >> b) != 0 {
                    for dy in 0..s {
                        for dx in 0..s {
                            canvas.put(col + r as i64 * s + dx, y0 - b as i64 * s - dy, color);
                        }
                    }
                }
            }
        }
    }
}

/// A "nice" tick step for a span.
pub fn tick_step(span: f64) -> f64 {
    let raw = (span / 5.0).max(1e-12);
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag)
}

/// The label of tick `v`, with as many decimals as the tick step `step` needs.
pub fn fmt_tick(v: f64, step: f64) -> String {
    let digits = (0..6).find(|&d| {
        let x = step * 10f64.powi(d);
        (x - x.round()).abs() < 1e-6 * x.max(1.0)
    });
    let digits = digits.unwrap_or(6) as usize;
    // No "-0" for a tick that is zero up to rounding.
    let v = if v.abs() < 1e-6 * step { 0.0 } else { v };
    format!("{v:.digits$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice() {
        assert_eq!(tick_step(10.0), 2.0);
        assert_eq!(tick_step(0.9), 0.2);
        assert_eq!(fmt_tick(0.4, 0.2), "0.4");
        assert_eq!(fmt_tick(120.0, 20.0), "120");
        assert_eq!(fmt_tick(0.25, 0.25), "0.25");
        assert_eq!(fmt_tick(-1e-17, 2.0), "0");
    }

    #[test]
    fn glyphs_are_drawn_pixel_for_pixel() {
        let view = crate::View { x_min: 0.0, y_min: 0.0, px_per_m: 1.0, width: 40, height: 20 };
        let mut c = Canvas::new(view, Rgb::WHITE);
        // '1' has 1 + 2 + 4 × 1 + 3 = 10 pixels set; at scale 2 each is a 2 × 2 block.
        draw_text(&mut c, 0, 0, "1", 1, Rgb::BLACK);
        draw_text(&mut c, 10, 0, "1", 2, Rgb::BLACK);
        let black = |cols: std::ops::Range<u32>| {
            cols.flat_map(|x| (0..20).map(move |y| (x, y))).filter(|&(x, y)| c.get(x, y) == Some(Rgb::BLACK)).count()
        };
        assert_eq!(black(0..10), 10);
        assert_eq!(black(10..40), 40);
        // The stem of '1' is the middle column: rows 0..7 at column 2.
        assert!((0..7).all(|y| c.get(2, y) == Some(Rgb::BLACK)));
        assert_eq!(text_width("AB", 1), 11);
        assert_eq!(text_width("", 3), 0);
    }
}
