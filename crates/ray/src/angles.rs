//! Spherical coordinates of the frustum grid (paper §III-B: `(ρ, θ, φ)`), with a fast atan2.
//!
//! θ is the elevation `atan2(z, √(x²+y²))`, φ the azimuth `atan2(y, x)`, both radians in the
//! frame of a slice's sensor pose. (The reference adds π/2 to φ and negates it so that it grows
//! with time; PointRay here works with azimuths relative to each slice's centre instead, which
//! needs no unwrapping, reference §2 step 4.)

/// `atan2(y, x)` with an absolute error below 2e-5 rad (an odd minimax polynomial of degree 11
/// on [0, 1] plus octant folding). The frustum cells are ≥ 0.0058 rad wide, so the error only
/// moves points lying within 2e-5 rad of a cell border; frame and map points share it.
#[inline]
pub fn fast_atan2(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    let ax = x.abs();
    let ay = y.abs();
    let (num, den) = if ay > ax { (ax, ay) } else { (ay, ax) };
    if den == 0.0 {
        return 0.0;
    }
    let t = num / den;
    let t2 = t * t;
    let mut a = t
        * (0.999_977_26
            + t2 * (-0.332_623_47
                + t2 * (0.193_543_46 + t2 * (-0.116_432_87 + t2 * (0.052_653_32 - t2 * 0.011_721_2)))));
    if ay > ax {
        a = FRAC_PI_2 - a;
    }
    if x < 0.0 {
        a = PI - a;
    }
    if y < 0.0 { -a } else { a }
}

/// `⌊x⌋` as an index when `0 ≤ x < n`, else `None` (NaN included), without the libm `floorf`
/// call that `f32::floor` compiles to on baseline x86-64 (a truncation equals the floor for
/// non-negative values).
#[inline]
pub fn floor_index(x: f32, n: usize) -> Option<usize> {
    if x >= 0.0 {
        let c = x as usize;
        (c < n).then_some(c)
    } else {
        None
    }
}

/// Wraps an angle to (-π, π].
#[inline]
pub fn wrap_pi(a: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    // Fast path for differences of two angles in (-π, π] (the only use in the hot loops).
    let mut a = if a > PI && a <= 3.0 * PI {
        a - TAU
    } else if a <= -PI && a > -3.0 * PI {
        a + TAU
    } else if a > PI || a <= -PI {
        a % TAU
    } else {
        return a;
    };
    if a > PI {
        a -= TAU;
    } else if a <= -PI {
        a += TAU;
    }
    a
}

/// Range, elevation and azimuth of a point given in the sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spherical {
    /// Range ρ, metres.
    pub range_m: f32,
    /// Elevation θ, radians.
    pub elevation: f32,
    /// Azimuth φ, radians in (-π, π].
    pub azimuth: f32,
}

impl Spherical {
    /// Spherical coordinates of `[x, y, z]` (sensor frame).
    #[inline]
    pub fn of(q: [f32; 3]) -> Spherical {
        let h2 = q[0] * q[0] + q[1] * q[1];
        let h = h2.sqrt();
        Spherical {
            range_m: (h2 + q[2] * q[2]).sqrt(),
            elevation: fast_atan2(q[2], h),
            azimuth: fast_atan2(q[1], q[0]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_index_equals_the_floor_check() {
        let reference = |x: f32, n: usize| {
            let c = x.floor();
            if c >= 0.0 && (c as usize) < n { Some(c as usize) } else { None }
        };
        for i in -3000..3000 {
            let x = i as f32 * 0.0137;
            for n in [0, 1, 7, 40] {
                assert_eq!(floor_index(x, n), reference(x, n), "x = {x}, n = {n}");
            }
        }
        for x in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.0, 0.0, 1e30, -1e-30, 6.999_999] {
            assert_eq!(floor_index(x, 7), reference(x, 7), "x = {x}");
        }
    }

    #[test]
    fn fast_atan2_matches_std() {
        let mut worst = 0.0f32;
        for i in 0..2000 {
            let a = i as f32 * 0.0031;
            for r in [0.01f32, 1.0, 37.0] {
                let (y, x) = (r * a.sin(), r * a.cos());
                for (yy, xx) in [(y, x), (-y, x), (y, -x), (-y, -x)] {
                    let e = (fast_atan2(yy, xx) - yy.atan2(xx)).abs();
                    // Compare modulo 2π at the ±π seam.
                    worst = worst.max(e.min((e - std::f32::consts::TAU).abs()));
                }
            }
        }
        assert!(worst < 2e-5, "worst error {worst}");
        assert_eq!(fast_atan2(0.0, 0.0), 0.0);
    }

    #[test]
    fn wrap_is_in_range() {
        for a in [-10.0f32, -3.2, -1.0, 0.0, 3.1, 3.2, 7.0, 100.0] {
            let w = wrap_pi(a);
            assert!(w > -std::f32::consts::PI - 1e-6 && w <= std::f32::consts::PI + 1e-6);
            assert!(
                ((a - w) / std::f32::consts::TAU).fract().abs() < 1e-4
                    || ((a - w) / std::f32::consts::TAU).fract().abs() > 1.0 - 1e-4
            );
        }
    }
}
