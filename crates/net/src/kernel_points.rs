//! Rigid KPConv kernel points: the repulsion disposition and its per-layer placement.
//!
//! The reference ships a precomputed disposition (`k_015_center_3D.ply`: point 0 at the centre,
//! 14 points at radius ≈ 0.654–0.661, ref §3.2), produced by the KPConv paper's kernel-point
//! optimisation. We regenerate it deterministically from a seed instead of shipping a file.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Most kernel points per KPConv (the paper uses 15; `NetConfig::validate` enforces it, and
/// the host engines size their per-point buffers with it).
pub const MAX_KERNEL_POINTS: usize = 64;

/// A kernel-point disposition: positions relative to the kernel centre.
pub type KernelPoints = Vec<[f32; 3]>;

/// Gradient-descent steps per candidate disposition.
const STEPS: usize = 600;
/// Independent random starts; the lowest-energy result is kept.
const CANDIDATES: usize = 8;
/// Strength of the attraction to the centre (the `a` in the energy below).
const ATTRACTION: f64 = 5.0;

/// The repulsion energy minimised by [`optimized_disposition`], for points inside the unit
/// sphere:
///
/// `E(x) = Σ_{i<j} 1/‖x_i − x_j‖ + a·Σ_i ‖x_i‖²`, with a = 5,
///
/// i.e. Coulomb repulsion between the points plus a quadratic attraction to the centre, which
/// keeps them in a shell instead of pushing them to infinity. Point 0 is fixed at the centre.
pub fn disposition_energy(points: &[[f64; 3]]) -> f64 {
    let mut e = 0.0;
    for (i, p) in points.iter().enumerate() {
        e += ATTRACTION * dot(p, p);
        for q in &points[i + 1..] {
            let d = sub(p, q);
            e += 1.0 / dot(&d, &d).sqrt().max(1e-9);
        }
    }
    e
}

/// A disposition of `n` kernel points with point 0 at the centre, the others placed by
/// minimising [`disposition_energy`] by normalised gradient descent with a step capped at 0.1
/// and decaying geometrically, from `CANDIDATES` uniform starts in the unit ball (the
/// lowest-energy one wins). The result is rescaled so the mean distance of points 1..n to the
/// centre is `radius_ratio` (ref §3.2: 0.66). Deterministic for a given `seed`.
pub fn optimized_disposition(n: usize, radius_ratio: f32, seed: u64) -> KernelPoints {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut best: Option<(f64, Vec<[f64; 3]>)> = None;
    for _ in 0..CANDIDATES {
        let pts = descend(random_start(n, &mut rng));
        let e = disposition_energy(&pts);
        if best.as_ref().is_none_or(|(be, _)| e < *be) {
            best = Some((e, pts));
        }
    }
    let pts = best.map(|(_, p)| p).unwrap_or_default();
    let mean_r = if n > 1 { pts[1..].iter().map(|p| dot(p, p).sqrt()).sum::<f64>() / (n - 1) as f64 } else { 1.0 };
    let scale = f64::from(radius_ratio) / mean_r.max(1e-12);
    pts.iter().map(|p| [(p[0] * scale) as f32, (p[1] * scale) as f32, (p[2] * scale) as f32]).collect()
}

/// The kernel points of one layer: the unit disposition plus N(0, `noise_std`) noise, rotated by
/// a random angle about z and scaled by the layer radius (ref §3.2). The centre point stays at
/// the centre (the noise is not applied to it, so the "center" property holds per layer).
pub fn layer_kernel_points(unit: &[[f32; 3]], radius_m: f32, noise_std: f32, seed: u64) -> KernelPoints {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let theta: f32 = rng.random::<f32>() * std::f32::consts::TAU;
    let (s, c) = theta.sin_cos();
    unit.iter()
        .enumerate()
        .map(|(i, p)| {
            let mut q = *p;
            if i > 0 {
                for v in &mut q {
                    *v += noise_std * gaussian(&mut rng);
                }
            }
            [(c * q[0] - s * q[1]) * radius_m, (s * q[0] + c * q[1]) * radius_m, q[2] * radius_m]
        })
        .collect()
}

fn random_start(n: usize, rng: &mut ChaCha8Rng) -> Vec<[f64; 3]> {
    let mut pts = vec![[0.0; 3]];
    while pts.len() < n {
        let p = [rng.random::<f64>() * 2.0 - 1.0, rng.random::<f64>() * 2.0 - 1.0, rng.random::<f64>() * 2.0 - 1.0];
        if dot(&p, &p) <= 1.0 {
            pts.push(p);
        }
    }
    pts
}

fn descend(mut pts: Vec<[f64; 3]>) -> Vec<[f64; 3]> {
    let n = pts.len();
    let mut factor = 0.01;
    let mut grads = vec![[0.0; 3]; n];
    for _ in 0..STEPS {
        for (i, g) in grads.iter_mut().enumerate() {
            // dE/dx_i = Σ_j −(x_i − x_j)/‖x_i − x_j‖³ + 2a·x_i
            let mut acc = [0.0; 3];
            for (j, q) in pts.iter().enumerate() {
                if i != j {
                    let d = sub(&pts[i], q);
                    let r2 = dot(&d, &d).max(1e-12);
                    let inv = 1.0 / (r2 * r2.sqrt());
                    for k in 0..3 {
                        acc[k] -= d[k] * inv;
                    }
                }
            }
            for k in 0..3 {
                g[k] = acc[k] + 2.0 * ATTRACTION * pts[i][k];
            }
        }
        for (p, g) in pts.iter_mut().zip(&grads).skip(1) {
            let norm = dot(g, g).sqrt();
            let step = (factor * norm).min(0.1) / (norm + 1e-12);
            for k in 0..3 {
                p[k] -= step * g[k];
            }
        }
        factor *= 0.995;
    }
    pts
}

/// A standard normal draw (Box–Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f32 {
    let u1: f32 = rng.random::<f32>().max(1e-12);
    let u2: f32 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn norm(p: &[f32; 3]) -> f32 {
        (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
    }

    #[test]
    fn fifteen_points_centre_and_shell() {
        let k = optimized_disposition(15, 0.66, 7);
        assert_eq!(k.len(), 15);
        assert_eq!(k[0], [0.0, 0.0, 0.0]);
        for p in &k[1..] {
            let r = norm(p);
            // the reference disposition has its 14 points at 0.654–0.661
            assert!((r - 0.66).abs() < 0.03, "radius {r}");
        }
        // well spread: no two outer points closer than 0.3 (ideal spacing on the shell ≈ 0.35–0.4)
        for i in 1..15 {
            for j in i + 1..15 {
                let d = [k[i][0] - k[j][0], k[i][1] - k[j][1], k[i][2] - k[j][2]];
                assert!(norm(&d) > 0.3, "points {i},{j} too close");
            }
        }
    }

    #[test]
    fn deterministic_by_seed() {
        assert_eq!(optimized_disposition(15, 0.66, 3), optimized_disposition(15, 0.66, 3));
        assert_ne!(optimized_disposition(15, 0.66, 3), optimized_disposition(15, 0.66, 4));
        let u = optimized_disposition(15, 0.66, 3);
        assert_eq!(layer_kernel_points(&u, 0.3, 0.01, 9), layer_kernel_points(&u, 0.3, 0.01, 9));
    }

    #[test]
    fn layer_points_are_scaled_rotated_copies() {
        let u = optimized_disposition(15, 0.66, 3);
        let l = layer_kernel_points(&u, 0.3, 0.0, 1);
        assert_eq!(l[0], [0.0, 0.0, 0.0]);
        for (a, b) in u.iter().zip(&l) {
            assert!((norm(a) * 0.3 - norm(b)).abs() < 1e-5);
            assert!((a[2] * 0.3 - b[2]).abs() < 1e-6);
        }
    }

    #[test]
    fn descent_lowers_energy() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let start = random_start(15, &mut rng);
        let e0 = disposition_energy(&start);
        assert!(disposition_energy(&descend(start)) < e0);
    }
}
