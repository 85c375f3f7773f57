//! Linearized point-to-plane step (ref §1.4, after Kok-Lim Low 2004).
//!
//! For a source point `s` (already moved by the current estimate), a reference point `d` with
//! unit normal `n` and weight `w`, the small-angle residual of the increment
//! `x = [r; t]` (`R ≈ I + [r]×`) is `n·(s + r×s + t − d) = aᵀx − b` with
//! `a = [s×n; n]`, `b = n·(d − s)`. The 6×6 normal equations `Σ w a aᵀ x = Σ w a b` are solved
//! by Cholesky, falling back to an SVD least-squares solve when `H` is singular (degenerate
//! geometry such as a corridor), as the reference falls back to QR.

use foresee_core::Iso3;
use nalgebra::{Matrix6, Point3, Translation3, UnitQuaternion, Vector3, Vector6};

/// Accumulated normal equations of one ICP iteration.
#[derive(Debug, Clone, Copy)]
pub struct PlaneSystem {
    h: Matrix6<f64>,
    g: Vector6<f64>,
    count: usize,
}

impl Default for PlaneSystem {
    fn default() -> Self {
        PlaneSystem { h: Matrix6::zeros(), g: Vector6::zeros(), count: 0 }
    }
}

/// How the increment was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveKind {
    /// Cholesky of a positive-definite `H`.
    Cholesky,
    /// SVD least squares (rank-deficient `H`).
    Svd,
}

impl PlaneSystem {
    /// Adds one weighted pair.
    #[inline]
    pub fn add(&mut self, s: &Point3<f64>, d: &Point3<f64>, n: &Vector3<f64>, w: f64) {
        let c = s.coords.cross(n);
        let a = Vector6::new(c.x, c.y, c.z, n.x, n.y, n.z);
        let b = n.dot(&(d - s));
        self.h.ger(w, &a, &a, 1.0);
        self.g.axpy(w * b, &a, 1.0);
        self.count += 1;
    }

    /// Number of pairs added.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The normal matrix `H = Σ w a aᵀ`.
    pub fn hessian(&self) -> &Matrix6<f64> {
        &self.h
    }

    /// The right-hand side `g = Σ w a b`.
    pub fn rhs(&self) -> &Vector6<f64> {
        &self.g
    }

    /// The minimizer `x = [rx, ry, rz, tx, ty, tz]`, or `None` if not finite.
    pub fn solve_vector(&self) -> Option<(Vector6<f64>, SolveKind)> {
        if self.count < 6 {
            return None;
        }
        let scale = self.h.diagonal().max().max(1e-300);
        if let Some(ch) = self.h.cholesky() {
            // reject near-singular factorizations: fall through to the SVD
            let dmin = ch.l_dirty().diagonal().iter().fold(f64::INFINITY, |a, &b| a.min(b * b));
            if dmin > 1e-10 * scale {
                let x = ch.solve(&self.g);
                if x.iter().all(|v| v.is_finite()) {
                    return Some((x, SolveKind::Cholesky));
                }
            }
        }
        let svd = self.h.svd(true, true);
        let x = svd.solve(&self.g, 1e-9 * scale).ok()?;
        x.iter().all(|v| v.is_finite()).then_some((x, SolveKind::Svd))
    }

    /// The increment as a rigid transform: `R = exp(r)` (axis-angle), `t` (ref §1.4).
    pub fn solve(&self) -> Option<(Iso3, SolveKind)> {
        let (x, kind) = self.solve_vector()?;
        Some((increment_from_vector(&x), kind))
    }
}

/// `[r; t] ↦ (exp(r), t)`.
pub fn increment_from_vector(x: &Vector6<f64>) -> Iso3 {
    let r = Vector3::new(x[0], x[1], x[2]);
    Iso3::from_parts(Translation3::new(x[3], x[4], x[5]), UnitQuaternion::from_scaled_axis(r))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    type Pairs = Vec<(Point3<f64>, Point3<f64>, Vector3<f64>, f64)>;

    /// Points on 3 orthogonal-ish random planes, moved by `motion`.
    fn synthetic(motion: &Iso3, seed: u64) -> Pairs {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        let planes = [
            (Vector3::new(1.0, 0.1, 0.0).normalize(), 3.0),
            (Vector3::new(0.0, 1.0, -0.2).normalize(), -2.0),
            (Vector3::new(0.1, 0.0, 1.0).normalize(), 0.5),
            (Vector3::new(-0.7, 0.7, 0.1).normalize(), 4.0),
        ];
        for (n, off) in planes {
            let (u, v) = (n.cross(&Vector3::z()).normalize(), n.cross(&n.cross(&Vector3::z()).normalize()));
            for _ in 0..150 {
                let d = Point3::from(n * off + u * rng.random_range(-3.0..3.0) + v * rng.random_range(-3.0..3.0));
                let s = motion.inverse() * d; // source s such that motion * s lies on the plane
                out.push((s, d, n, rng.random_range(0.2..1.0)));
            }
        }
        out
    }

    fn cost(pairs: &Pairs, x: &Vector6<f64>, linear: bool) -> f64 {
        let t = increment_from_vector(x);
        pairs
            .iter()
            .map(|(s, d, n, w)| {
                let r = if linear {
                    let c = s.coords.cross(n);
                    let a = Vector6::new(c.x, c.y, c.z, n.x, n.y, n.z);
                    a.dot(x) - n.dot(&(d - s))
                } else {
                    n.dot(&(t * s - d))
                };
                w * r * r
            })
            .sum()
    }

    /// Brute-force numeric optimizer: coordinate descent with shrinking steps.
    fn numeric_min(pairs: &Pairs, linear: bool) -> Vector6<f64> {
        let mut x = Vector6::zeros();
        let mut step = 0.1;
        let mut c = cost(pairs, &x, linear);
        while step > 1e-10 {
            let mut improved = false;
            for k in 0..6 {
                for sgn in [-1.0, 1.0] {
                    let mut y = x;
                    y[k] += sgn * step;
                    let cy = cost(pairs, &y, linear);
                    if cy < c {
                        x = y;
                        c = cy;
                        improved = true;
                    }
                }
            }
            if !improved {
                step *= 0.5;
            }
        }
        x
    }

    #[test]
    fn solve_matches_numeric_optimizer() {
        let motion = Iso3::new(Vector3::new(0.05, -0.03, 0.02), Vector3::new(0.01, -0.02, 0.03));
        let pairs = synthetic(&motion, 1);
        let mut sys = PlaneSystem::default();
        for (s, d, n, w) in &pairs {
            sys.add(s, d, n, *w);
        }
        let (x, kind) = sys.solve_vector().unwrap();
        assert_eq!(kind, SolveKind::Cholesky);
        // 1. the linear solve is the minimizer of the linearized cost
        let xl = numeric_min(&pairs, true);
        assert!((x - xl).norm() < 1e-6, "linear {x} vs numeric {xl}");
        // 2. and close to the minimizer of the exact (nonlinear) point-to-plane cost
        let xn = numeric_min(&pairs, false);
        assert!((x - xn).norm() < 2e-3, "linear {x} vs nonlinear numeric {xn}");
        // 3. iterating the step recovers the motion exactly
        let mut est = Iso3::identity();
        for _ in 0..10 {
            let mut sys = PlaneSystem::default();
            for (s, d, n, w) in &pairs {
                sys.add(&(est * s), d, n, *w);
            }
            est = sys.solve().unwrap().0 * est;
        }
        assert!((est.to_homogeneous() - motion.to_homogeneous()).norm() < 1e-9);
    }

    #[test]
    fn degenerate_corridor_uses_svd() {
        // two parallel walls only: translation along the corridor is unobservable
        let mut sys = PlaneSystem::default();
        for i in 0..50 {
            let x = i as f64 * 0.1;
            for z in [0.0, 1.0] {
                sys.add(&Point3::new(x, 1.0, z), &Point3::new(x, 1.01, z), &Vector3::y(), 1.0);
                sys.add(&Point3::new(x, -1.0, z), &Point3::new(x, -0.99, z), &-Vector3::y(), 1.0);
            }
        }
        let (x, kind) = sys.solve_vector().unwrap();
        assert_eq!(kind, SolveKind::Svd);
        assert!(x.iter().all(|v| v.is_finite()));
        assert!((x[4] - 0.01).abs() < 1e-9 && x[3].abs() < 1e-9);
    }
}
