//! Planar footprints of obstacles (the floor-plane shadow of walls and furniture) and
//! their signed distances. Everything the crowd and the robot collide with is one of
//! these; the 3D solids the lidar sees are built from the same items.

use nalgebra::{Point2, Vector2};

/// A planar footprint, in world metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Footprint {
    /// An oriented rectangle.
    Rect {
        /// Centre.
        center: Point2<f64>,
        /// Half extents along the rectangle's own axes, metres.
        half: Vector2<f64>,
        /// Rotation about z, radians.
        yaw_rad: f64,
    },
    /// A disc.
    Disc {
        /// Centre.
        center: Point2<f64>,
        /// Radius, metres.
        radius: f64,
    },
}

impl Footprint {
    /// The rectangle swept by a wall segment `a`–`b` of the given thickness (square ends).
    pub fn from_segment(a: Point2<f64>, b: Point2<f64>, thickness_m: f64) -> Footprint {
        let d = b - a;
        let center = nalgebra::center(&a, &b);
        Footprint::Rect { center, half: Vector2::new(d.norm() * 0.5, thickness_m * 0.5), yaw_rad: d.y.atan2(d.x) }
    }

    /// Signed distance from `p` to the footprint boundary (negative inside) and the unit
    /// outward direction at the closest boundary point.
    pub fn signed_distance(&self, p: Point2<f64>) -> (f64, Vector2<f64>) {
        match *self {
            Footprint::Disc { center, radius } => {
                let d = p - center;
                let n = d.norm();
                let dir = if n > 1e-12 { d / n } else { Vector2::x() };
                (n - radius, dir)
            }
            Footprint::Rect { center, half, yaw_rad } => rect_signed_distance(p, center, half, yaw_rad),
        }
    }

    /// Axis-aligned bounding box `(min, max)`.
    pub fn aabb(&self) -> (Point2<f64>, Point2<f64>) {
        match *self {
            Footprint::Disc { center, radius } => {
                let r = Vector2::new(radius, radius);
                (center - r, center + r)
            }
            Footprint::Rect { center, half, yaw_rad } => {
                let (s, c) = yaw_rad.sin_cos();
                let ex = (c * half.x).abs() + (s * half.y).abs();
                let ey = (s * half.x).abs() + (c * half.y).abs();
                let e = Vector2::new(ex, ey);
                (center - e, center + e)
            }
        }
    }
}

fn rect_signed_distance(p: Point2<f64>, center: Point2<f64>, half: Vector2<f64>, yaw_rad: f64) -> (f64, Vector2<f64>) {
    let (s, c) = yaw_rad.sin_cos();
    let w = p - center;
    // Into the rectangle's frame.
    let l = Vector2::new(c * w.x + s * w.y, -s * w.x + c * w.y);
    let q = Vector2::new(l.x.abs() - half.x, l.y.abs() - half.y);
    let (dist, local_dir) = if q.x > 0.0 || q.y > 0.0 {
        let out = Vector2::new(q.x.max(0.0), q.y.max(0.0));
        let n = out.norm();
        let dir = Vector2::new(out.x * l.x.signum(), out.y * l.y.signum()) / n;
        (n, dir)
    } else if q.x > q.y {
        (q.x, Vector2::new(l.x.signum(), 0.0))
    } else {
        (q.y, Vector2::new(0.0, l.y.signum()))
    };
    (dist, Vector2::new(c * local_dir.x - s * local_dir.y, s * local_dir.x + c * local_dir.y))
}

/// True when `p` is inside the simple polygon `poly` (even-odd rule).
pub fn point_in_polygon(p: Point2<f64>, poly: &[Point2<f64>]) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + n - 1) % n];
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Area of a simple polygon (shoelace formula), m².
pub fn polygon_area(poly: &[Point2<f64>]) -> f64 {
    let n = poly.len();
    let mut twice = 0.0;
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        twice += a.x * b.y - b.x * a.y;
    }
    twice.abs() * 0.5
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI { w + std::f64::consts::TAU } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rect_distance_inside_and_outside() {
        let r = Footprint::Rect { center: Point2::new(1.0, 1.0), half: Vector2::new(1.0, 0.5), yaw_rad: 0.0 };
        let (d, n) = r.signed_distance(Point2::new(3.0, 1.0));
        assert!((d - 1.0).abs() < 1e-12 && (n.x - 1.0).abs() < 1e-12);
        let (d, n) = r.signed_distance(Point2::new(1.0, 1.3));
        assert!((d + 0.2).abs() < 1e-12 && (n.y - 1.0).abs() < 1e-12);
        let rot = Footprint::Rect {
            center: Point2::origin(),
            half: Vector2::new(1.0, 0.1),
            yaw_rad: std::f64::consts::FRAC_PI_2,
        };
        let (d, _) = rot.signed_distance(Point2::new(0.0, 1.5));
        assert!((d - 0.5).abs() < 1e-12);
    }

    #[test]
    fn polygon_helpers() {
        let sq = [Point2::new(0.0, 0.0), Point2::new(2.0, 0.0), Point2::new(2.0, 2.0), Point2::new(0.0, 2.0)];
        assert!((polygon_area(&sq) - 4.0).abs() < 1e-12);
        assert!(point_in_polygon(Point2::new(1.0, 1.0), &sq));
        assert!(!point_in_polygon(Point2::new(3.0, 1.0), &sq));
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}
