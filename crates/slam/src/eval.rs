//! Trajectory metrics: absolute trajectory error (ATE) with or without an SE(3) alignment,
//! and relative pose error (RPE) per metre of travel.
//!
//! Both trajectories are `world_from_body` for the same body. The estimate is associated to
//! the reference at the estimate's stamps (the reference is interpolated by eq. 1; stamps
//! outside the reference's span are skipped). Without alignment both must be in the same map
//! frame (localization on a prior map); with alignment the rigid transform minimizing the
//! squared translation error is applied to the estimate first (Umeyama 1991 without scale),
//! for SLAM runs whose map frame is arbitrary.

use foresee_core::{Iso3, Trajectory};
use nalgebra::{Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Pairs `(estimate, reference)` of poses at the same stamps.
pub fn associate(estimate: &Trajectory, reference: &Trajectory) -> Vec<(Iso3, Iso3)> {
    estimate.iter().filter_map(|(s, e)| reference.at(s).map(|r| (*e, r))).collect()
}

/// The rigid transform `T` minimizing `Σ |T·src_i − dst_i|²` (Umeyama 1991, no scale).
/// Returns the identity for fewer than one pair; degenerate configurations (all points on a
/// line) still give a proper rotation (determinant +1).
pub fn umeyama_se3(src: &[Point3<f64>], dst: &[Point3<f64>]) -> Iso3 {
    let n = src.len().min(dst.len());
    if n == 0 {
        return Iso3::identity();
    }
    let mean = |p: &[Point3<f64>]| p[..n].iter().fold(Vector3::zeros(), |a, q| a + q.coords) / n as f64;
    let (ms, md) = (mean(src), mean(dst));
    let mut cov = Matrix3::zeros();
    for (s, d) in src[..n].iter().zip(&dst[..n]) {
        cov += (d.coords - md) * (s.coords - ms).transpose();
    }
    cov /= n as f64;
    let svd = cov.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Iso3::from_parts(Translation3::from(md - ms), UnitQuaternion::identity());
    };
    let mut s = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let r = u * s * v_t;
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = md - rot * ms;
    Iso3::from_parts(Translation3::from(t), rot)
}

/// Absolute trajectory error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ate {
    /// Associated pose pairs.
    pub pairs: usize,
    /// RMSE of the translation error, m.
    pub rmse_m: f64,
    /// Mean translation error, m.
    pub mean_m: f64,
    /// Largest translation error, m.
    pub max_m: f64,
    /// RMSE of the rotation error angle, degrees.
    pub rot_rmse_deg: f64,
    /// Largest rotation error angle, degrees.
    pub rot_max_deg: f64,
    /// The alignment applied to the estimate (`reference_from_estimate`; identity when none).
    pub reference_from_estimate: Iso3,
}

/// ATE of `pairs` (estimate, reference) after applying `reference_from_estimate` to the estimate.
pub fn ate_with(pairs: &[(Iso3, Iso3)], reference_from_estimate: Iso3) -> Ate {
    let mut out = Ate {
        pairs: pairs.len(),
        rmse_m: 0.0,
        mean_m: 0.0,
        max_m: 0.0,
        rot_rmse_deg: 0.0,
        rot_max_deg: 0.0,
        reference_from_estimate,
    };
    if pairs.is_empty() {
        return out;
    }
    let (mut sq, mut sum, mut sq_rot) = (0.0, 0.0, 0.0);
    for (e, r) in pairs {
        let e = reference_from_estimate * e;
        let d = (e.translation.vector - r.translation.vector).norm();
        let a = e.rotation.angle_to(&r.rotation).to_degrees();
        sq += d * d;
        sum += d;
        sq_rot += a * a;
        out.max_m = out.max_m.max(d);
        out.rot_max_deg = out.rot_max_deg.max(a);
    }
    let n = pairs.len() as f64;
    out.rmse_m = (sq / n).sqrt();
    out.mean_m = sum / n;
    out.rot_rmse_deg = (sq_rot / n).sqrt();
    out
}

/// ATE with no alignment (both trajectories in the same map frame).
pub fn ate(pairs: &[(Iso3, Iso3)]) -> Ate {
    ate_with(pairs, Iso3::identity())
}

/// ATE after the SE(3) alignment of the estimate's positions onto the reference's.
pub fn ate_aligned(pairs: &[(Iso3, Iso3)]) -> Ate {
    let src: Vec<Point3<f64>> = pairs.iter().map(|(e, _)| Point3::from(e.translation.vector)).collect();
    let dst: Vec<Point3<f64>> = pairs.iter().map(|(_, r)| Point3::from(r.translation.vector)).collect();
    ate_with(pairs, umeyama_se3(&src, &dst))
}

/// Relative pose error over segments of a given length of reference travel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rpe {
    /// Segments evaluated.
    pub segments: usize,
    /// Segment length, m (reference path length).
    pub segment_m: f64,
    /// Mean translation error per metre travelled (m/m; ×100 for %).
    pub trans_per_m: f64,
    /// Mean rotation error per metre travelled, degrees/m.
    pub rot_deg_per_m: f64,
}

/// RPE (KITTI-style): for each pair `i`, the first `j` whose reference path length from `i` is
/// at least `segment_m`; error of `(ref_i⁻¹ ref_j)⁻¹ (est_i⁻¹ est_j)`, divided by the travelled
/// reference length. Independent of any global alignment.
pub fn rpe_per_metre(pairs: &[(Iso3, Iso3)], segment_m: f64) -> Rpe {
    let mut path = Vec::with_capacity(pairs.len());
    let mut acc = 0.0;
    for (k, (_, r)) in pairs.iter().enumerate() {
        if k > 0 {
            acc += (r.translation.vector - pairs[k - 1].1.translation.vector).norm();
        }
        path.push(acc);
    }
    let (mut n, mut st, mut sr) = (0usize, 0.0, 0.0);
    let mut j = 0;
    for i in 0..pairs.len() {
        j = j.max(i);
        while j < pairs.len() && path[j] - path[i] < segment_m {
            j += 1;
        }
        if j >= pairs.len() {
            break;
        }
        let len = path[j] - path[i];
        let rel_ref = pairs[i].1.inverse() * pairs[j].1;
        let rel_est = pairs[i].0.inverse() * pairs[j].0;
        let err = rel_ref.inverse() * rel_est;
        st += err.translation.vector.norm() / len;
        sr += err.rotation.angle().to_degrees() / len;
        n += 1;
    }
    let d = n.max(1) as f64;
    Rpe { segments: n, segment_m, trans_per_m: st / d, rot_deg_per_m: sr / d }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use foresee_core::Stamp;

    fn pose(x: f64, y: f64, yaw: f64) -> Iso3 {
        Iso3::new(Vector3::new(x, y, 0.0), Vector3::new(0.0, 0.0, yaw))
    }

    #[test]
    fn ate_hand_computed() {
        // errors 0.03, 0.04 m (3-4-5 triangle halves) and 0: RMSE = sqrt((9+16+0)/3) cm
        let pairs = [
            (pose(0.03, 0.0, 0.0), pose(0.0, 0.0, 0.0)),
            (pose(1.0, 0.04, 0.0), pose(1.0, 0.0, 0.0)),
            (pose(2.0, 0.0, 2f64.to_radians()), pose(2.0, 0.0, 0.0)),
        ];
        let a = ate(&pairs);
        assert_eq!(a.pairs, 3);
        assert!((a.rmse_m - (25e-4f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((a.mean_m - 0.07 / 3.0).abs() < 1e-12);
        assert!((a.max_m - 0.04).abs() < 1e-12);
        assert!((a.rot_rmse_deg - (4.0f64 / 3.0).sqrt()).abs() < 1e-9);
        assert!((a.rot_max_deg - 2.0).abs() < 1e-9);
    }

    #[test]
    fn aligned_ate_removes_a_rigid_offset() {
        let truth: Vec<Iso3> = (0..20).map(|k| pose(k as f64 * 0.3, (k as f64 * 0.4).sin(), k as f64 * 0.1)).collect();
        let offset = Iso3::new(Vector3::new(5.0, -2.0, 0.3), Vector3::new(0.01, -0.02, 1.2));
        let pairs: Vec<_> = truth.iter().map(|t| (offset * t, *t)).collect();
        assert!(ate(&pairs).rmse_m > 1.0);
        let a = ate_aligned(&pairs);
        assert!(a.rmse_m < 1e-9, "{}", a.rmse_m);
        assert!(a.rot_rmse_deg < 1e-6);
        let back = a.reference_from_estimate * offset;
        assert!((back.to_homogeneous() - Iso3::identity().to_homogeneous()).norm() < 1e-9);
    }

    #[test]
    fn umeyama_of_a_line_is_a_rotation() {
        let src: Vec<_> = (0..5).map(|k| Point3::new(k as f64, 0.0, 0.0)).collect();
        let dst: Vec<_> = (0..5).map(|k| Point3::new(0.0, k as f64, 1.0)).collect();
        let t = umeyama_se3(&src, &dst);
        for (s, d) in src.iter().zip(&dst) {
            assert!((t * s - d).norm() < 1e-9);
        }
        assert!((t.rotation.to_rotation_matrix().matrix().determinant() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn rpe_hand_computed() {
        // reference: straight line, 1 m steps; estimate: 1.1 m steps (10 % scale error)
        let pairs: Vec<_> = (0..6).map(|k| (pose(k as f64 * 1.1, 0.0, 0.0), pose(k as f64, 0.0, 0.0))).collect();
        let r = rpe_per_metre(&pairs, 2.0);
        assert_eq!(r.segments, 4);
        assert!((r.trans_per_m - 0.1).abs() < 1e-12);
        assert!(r.rot_deg_per_m.abs() < 1e-12);
        // a constant yaw offset is invisible to RPE; a yaw rate of 1°/m is seen as such
        let pairs: Vec<_> =
            (0..6).map(|k| (pose(k as f64, 0.0, (k as f64).to_radians()), pose(k as f64, 0.0, 0.0))).collect();
        let r = rpe_per_metre(&pairs, 1.0);
        assert!((r.rot_deg_per_m - 1.0).abs() < 1e-9);
    }

    #[test]
    fn associate_interpolates_and_skips_outside() {
        let reference =
            Trajectory::new(vec![Stamp(0), Stamp(1_000_000_000)], vec![pose(0.0, 0.0, 0.0), pose(1.0, 0.0, 0.0)])
                .unwrap();
        let est = Trajectory::new(
            vec![Stamp(500_000_000), Stamp(2_000_000_000)],
            vec![pose(0.5, 0.0, 0.0), pose(9.0, 0.0, 0.0)],
        )
        .unwrap();
        let p = associate(&est, &reference);
        assert_eq!(p.len(), 1);
        assert!(ate(&p).rmse_m < 1e-12);
    }
}
