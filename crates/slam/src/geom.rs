//! Small geometric helpers shared by the stages: voxel keys, a fast hasher for them, PCA
//! normals and the pose interpolation of paper eq. 1 prepared for many evaluations.

use foresee_core::Iso3;
use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};

pub use foresee_core::voxel::{KeyHasher, KeyMap};

/// Integer cell coordinates `floor(p / dl)` (ref §1.1 `VoxKey`).
#[inline]
pub fn cell_of(p: [f32; 3], inv_dl: f32) -> [i32; 3] {
    [(p[0] * inv_dl).floor() as i32, (p[1] * inv_dl).floor() as i32, (p[2] * inv_dl).floor() as i32]
}

/// Packs cell coordinates into one `u64` (21 bits per axis: ±10⁶ cells, ±31 km at 3 cm).
#[inline]
pub fn pack_cell(c: [i32; 3]) -> u64 {
    foresee_core::voxel::pack_cell(c)
}

/// Result of a PCA on a neighbourhood (ref §1.2.6 `pca_features`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PcaNormal {
    /// Unit eigenvector of the smallest eigenvalue (sign not yet oriented).
    pub normal: Vector3<f64>,
    /// `1 − λ0 / (λ2 + 1e-9)`: planarity + linearity (ref §1.2.6).
    pub score: f64,
}

/// Running sums of a neighbourhood, relative to an anchor point for numerical stability.
#[derive(Debug, Clone, Copy, Default)]
pub struct CovAccumulator {
    n: u32,
    s: [f64; 3],
    ss: [f64; 6],
}

impl CovAccumulator {
    /// Adds a point already expressed relative to the anchor.
    #[inline]
    pub fn add(&mut self, d: [f32; 3]) {
        let (x, y, z) = (f64::from(d[0]), f64::from(d[1]), f64::from(d[2]));
        self.n += 1;
        self.s[0] += x;
        self.s[1] += y;
        self.s[2] += z;
        self.ss[0] += x * x;
        self.ss[1] += x * y;
        self.ss[2] += x * z;
        self.ss[3] += y * y;
        self.ss[4] += y * z;
        self.ss[5] += z * z;
    }

    /// Number of points added.
    pub fn count(&self) -> usize {
        self.n as usize
    }

    /// Mean-centred covariance / N, eigen-decomposed (ascending λ0 ≤ λ1 ≤ λ2).
    pub fn normal(&self) -> Option<PcaNormal> {
        if self.n < 3 {
            return None;
        }
        let inv = 1.0 / f64::from(self.n);
        let m = [self.s[0] * inv, self.s[1] * inv, self.s[2] * inv];
        let c = [
            self.ss[0] * inv - m[0] * m[0],
            self.ss[1] * inv - m[0] * m[1],
            self.ss[2] * inv - m[0] * m[2],
            self.ss[3] * inv - m[1] * m[1],
            self.ss[4] * inv - m[1] * m[2],
            self.ss[5] * inv - m[2] * m[2],
        ];
        let (ev, normal) = sym3_eigen_min(c)?;
        let (l0, l2) = (ev[0].max(0.0), ev[2].max(0.0));
        Some(PcaNormal { normal, score: 1.0 - l0 / (l2 + 1e-9) })
    }
}

/// Eigenvalues (ascending) of the symmetric 3×3 matrix `[xx, xy, xz, yy, yz, zz]` and the unit
/// eigenvector of the smallest, in closed form (trigonometric solution of the characteristic
/// cubic; the eigenvector is the largest cross product of two rows of `C − λ0·I`). About ten
/// times faster than an iterative decomposition; tested against nalgebra's `symmetric_eigen`.
/// `None` for non-finite input and for the zero matrix.
pub fn sym3_eigen_min(c: [f64; 6]) -> Option<([f64; 3], Vector3<f64>)> {
    let [a00, a01, a02, a11, a12, a22] = c;
    if !c.iter().all(|v| v.is_finite()) {
        return None;
    }
    let off = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    let (b00, b11, b22) = (a00 - q, a11 - q, a22 - q);
    let p2 = (b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0;
    let scale = a00.abs().max(a11.abs()).max(a22.abs()).max(off.sqrt());
    if p2 <= (f64::EPSILON * scale) * (f64::EPSILON * scale) {
        // a multiple of the identity: every direction is an eigenvector; none for the zero
        // matrix (coincident points have no normal)
        return (q > f64::MIN_POSITIVE).then_some(([q, q, q], Vector3::z()));
    }
    let p = p2.sqrt();
    // det((A − qI)/p) / 2, clamped against rounding
    let det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) + a02 * (a01 * a12 - b11 * a02);
    let r = (det / (2.0 * p * p2)).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let l2 = q + 2.0 * p * phi.cos();
    let l0 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let l1 = 3.0 * q - l0 - l2;
    let rows = [Vector3::new(a00 - l0, a01, a02), Vector3::new(a01, a11 - l0, a12), Vector3::new(a02, a12, a22 - l0)];
    let crosses = [rows[0].cross(&rows[1]), rows[0].cross(&rows[2]), rows[1].cross(&rows[2])];
    let (mut best, mut best_n2) = (crosses[0], crosses[0].norm_squared());
    for v in &crosses[1..] {
        let n2 = v.norm_squared();
        if n2 > best_n2 {
            (best, best_n2) = (*v, n2);
        }
    }
    let row_max = rows.iter().map(|r| r.norm_squared()).fold(0.0, f64::max);
    let normal = if best_n2 > 1e-20 * row_max * row_max && best_n2 > 0.0 {
        best / best_n2.sqrt()
    } else {
        // λ0 = λ1: C − λ0·I has rank 1, its null space is the plane orthogonal to any non-zero
        // row; take one direction of it
        let r = rows.iter().copied().max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))?;
        let ortho = if r.x.abs() < 0.9 * r.norm() { Vector3::x() } else { Vector3::y() };
        let v = r.cross(&ortho);
        let n = v.norm();
        if n <= 0.0 { Vector3::z() } else { v / n }
    };
    normal.iter().all(|v| v.is_finite()).then_some(([l0, l1, l2], normal))
}

/// Paper eq. 1 prepared once for a pair of poses: `ω ↦ (lerp(t0, t1, ω), slerp(R0, R1, ω))`.
///
/// Identical to [`foresee_core::interpolate_pose`] but computes the relative rotation's log
/// only once, so that per-point evaluation costs one `exp`.
#[derive(Debug, Clone, Copy)]
pub struct PoseInterpolator {
    t0: Vector3<f64>,
    dt: Vector3<f64>,
    q0: UnitQuaternion<f64>,
    axis_angle: Vector3<f64>,
}

impl PoseInterpolator {
    /// Interpolator between `a` (ω = 0) and `b` (ω = 1).
    pub fn new(a: &Iso3, b: &Iso3) -> Self {
        let rel = a.rotation.rotation_to(&b.rotation);
        PoseInterpolator {
            t0: a.translation.vector,
            dt: b.translation.vector - a.translation.vector,
            q0: a.rotation,
            axis_angle: rel.scaled_axis(),
        }
    }

    /// The pose at fraction `omega`.
    #[inline]
    pub fn at(&self, omega: f64) -> Iso3 {
        let q = UnitQuaternion::from_scaled_axis(self.axis_angle * omega) * self.q0;
        Iso3::from_parts(Translation3::from(self.t0 + self.dt * omega), q)
    }
}

/// `iso * p` for an `f32` point, computed in `f64`.
#[inline]
pub fn transform_point(iso: &Iso3, p: [f32; 3]) -> Point3<f64> {
    iso * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

/// Rotation angle between two poses, rad, and translation distance, m.
pub fn pose_delta(a: &Iso3, b: &Iso3) -> (f64, f64) {
    ((a.translation.vector - b.translation.vector).norm(), a.rotation.angle_to(&b.rotation))
}

/// Rotation taking unit vector `u` to unit vector `v` (Rodrigues, ref §1.7 `rot_u_to_v`).
pub fn rotation_u_to_v(u: &Vector3<f64>, v: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(u, v).unwrap_or_else(|| {
        // antiparallel: half turn about any axis orthogonal to u
        let ortho = if u.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let axis = nalgebra::Unit::new_normalize(u.cross(&ortho));
        UnitQuaternion::from_axis_angle(&axis, std::f64::consts::PI)
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn interpolator_matches_core_eq1() {
        let a = Iso3::new(Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.3, -0.2, 1.0));
        let b = Iso3::new(Vector3::new(-1.0, 0.0, 0.2), Vector3::new(-0.1, 0.4, 2.0));
        let it = PoseInterpolator::new(&a, &b);
        for w in [0.0, 0.1, 0.5, 0.77, 1.0, 1.3] {
            let ours = it.at(w);
            let core = foresee_core::interpolate_pose(&a, &b, w);
            assert!((ours.to_homogeneous() - core.to_homogeneous()).norm() < 1e-12);
        }
    }

    #[test]
    fn eq1_known_values() {
        // yaw 0 → 90°, x 0 → 2: ω = 0.5 gives yaw 45°, x 1 (slerp midpoint).
        let a = Iso3::identity();
        let b = Iso3::new(Vector3::new(2.0, 0.0, 0.0), Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        let m = PoseInterpolator::new(&a, &b).at(0.5);
        assert!((m.translation.vector - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((m.rotation.euler_angles().2 - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        let q = PoseInterpolator::new(&a, &b).at(0.25);
        let expect = a.rotation.slerp(&b.rotation, 0.25);
        assert!(q.rotation.angle_to(&expect) < 1e-12);
    }

    #[test]
    fn pca_plane_and_line() {
        let mut acc = CovAccumulator::default();
        for i in 0..5 {
            for j in 0..5 {
                acc.add([i as f32 * 0.1, j as f32 * 0.1, 0.0]);
            }
        }
        let n = acc.normal().unwrap();
        assert!((n.normal.z.abs() - 1.0).abs() < 1e-9);
        assert!((n.score - 1.0).abs() < 1e-6);
        let mut iso = CovAccumulator::default();
        for p in
            [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
        {
            iso.add(p);
        }
        assert!(iso.normal().unwrap().score < 1e-6);
    }

    #[test]
    fn keys_distinct_for_negative_cells() {
        let a = pack_cell(cell_of([-0.01, 0.0, 0.0], 1.0 / 0.03));
        let b = pack_cell(cell_of([0.01, 0.0, 0.0], 1.0 / 0.03));
        assert_ne!(a, b);
        assert_eq!(cell_of([-0.01, 0.0, 0.0], 1.0 / 0.03), [-1, 0, 0]);
    }

    #[test]
    fn closed_form_eigen_matches_nalgebra() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        assert!(sym3_eigen_min([0.0; 6]).is_none());
        for k in 0..20000 {
            // random rotation and spectrum, including planar (λ0 ≪ λ2), linear and repeated cases
            let rot = nalgebra::Rotation3::from_scaled_axis(Vector3::new(
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
            ));
            let mut l = [rng.random_range(0.0..1.0), rng.random_range(0.0..1.0), rng.random_range(0.0..1.0f64)];
            match k % 5 {
                1 => l[0] = 1e-7 * l[1],
                2 => l[1] = l[0],
                3 => l[2] = l[1],
                4 => l = [l[0], l[0], l[0]],
                _ => {}
            }
            let m = rot.matrix() * Matrix3::from_diagonal(&Vector3::from(l)) * rot.matrix().transpose();
            let (ev, n) = sym3_eigen_min([m[(0, 0)], m[(0, 1)], m[(0, 2)], m[(1, 1)], m[(1, 2)], m[(2, 2)]]).unwrap();
            let mut want = l;
            want.sort_by(f64::total_cmp);
            for i in 0..3 {
                assert!((ev[i] - want[i]).abs() < 1e-7 * want[2].max(1e-9), "{k}: {ev:?} vs {want:?}");
            }
            assert!((n.norm() - 1.0).abs() < 1e-9);
            // n is an eigenvector of λ0: ‖M n − λ0 n‖ small relative to the spread
            let res = (m * n - n * ev[0]).norm();
            assert!(res < 1e-7 * (want[2] + 1e-12), "{k}: residual {res}");
            let eig = m.symmetric_eigen();
            let i_min = (0..3).min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b])).unwrap();
            if want[1] - want[0] > 1e-3 {
                assert!(eig.eigenvectors.column(i_min).dot(&n).abs() > 1.0 - 1e-9);
            }
        }
    }
}
