//! Counter-based random numbers: the noise of a ray is a pure function of
//! (noise key, column, ring), so a scan is identical whatever the thread count or the
//! order in which rays are cast.

/// SplitMix64 finaliser (Steele, Lea & Flood 2014): a bijective 64-bit mixer.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The noise key of frame `frame_index` of a run seeded with `seed`.
pub fn noise_key(seed: u64, frame_index: u64) -> u64 {
    mix64(seed ^ mix64(frame_index.wrapping_add(0x9e37_79b9_7f4a_7c15)))
}

/// Two independent standard normal samples for rings `2·pair` and `2·pair + 1` of
/// `column` in the frame with `key` (Box–Muller on two 53-bit uniforms derived from the
/// counter; both outputs are used, halving the cost per ray).
#[inline]
pub fn ray_gaussian_pair(key: u64, column: u32, pair: u32) -> (f64, f64) {
    let h1 = mix64(key ^ mix64(((column as u64) << 32) | pair as u64));
    let h2 = mix64(h1 ^ 0x6a09_e667_f3bc_c909);
    const SCALE: f64 = 1.0 / (1u64 << 53) as f64;
    let u1 = ((h1 >> 11) + 1) as f64 * SCALE; // (0, 1]
    let u2 = (h2 >> 11) as f64 * SCALE; // [0, 1)
    let r = (-2.0 * u1.ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
    (r * c, r * s)
}

/// Fills `out[ring]` with the standard normal sample of every ring of `column`.
#[inline]
pub fn column_gaussians(key: u64, column: u32, out: &mut [f64]) {
    for (pair, chunk) in out.chunks_mut(2).enumerate() {
        let (a, b) = ray_gaussian_pair(key, column, pair as u32);
        chunk[0] = a;
        if let Some(x) = chunk.get_mut(1) {
            *x = b;
        }
    }
}

/// Independent uniforms in [0, 1) for draw `k` of ray (`column`, `ring`) of the frame with
/// `key` (a stream separate from [`ray_gaussian_pair`]'s for any `salt`).
#[inline]
pub fn ray_uniform(key: u64, salt: u64, column: u32, ring: u32, k: u32) -> f64 {
    let h = mix64(key ^ mix64(salt ^ ((u64::from(column) << 32) | u64::from(ring))) ^ mix64(u64::from(k) + 1));
    const SCALE: f64 = 1.0 / (1u64 << 53) as f64;
    (h >> 11) as f64 * SCALE
}

/// A standard normal sample for draw `k` of ray (`column`, `ring`) (Box–Muller on two
/// [`ray_uniform`]s, `k` and `k + 1`).
#[inline]
pub fn ray_normal(key: u64, salt: u64, column: u32, ring: u32, k: u32) -> f64 {
    let u1 = 1.0 - ray_uniform(key, salt, column, ring, k); // (0, 1]
    let u2 = ray_uniform(key, salt, column, ring, k + 1);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_moments() {
        let key = noise_key(42, 7);
        let n = 200_000;
        let (mut s, mut s2, mut cross) = (0.0, 0.0, 0.0);
        let mut col = [0.0; 32];
        for c in 0..n / 32 {
            column_gaussians(key, c, &mut col);
            for (k, g) in col.iter().enumerate() {
                s += g;
                s2 += g * g;
                if k % 2 == 1 {
                    cross += g * col[k - 1];
                }
            }
        }
        assert!((cross / (n / 2) as f64).abs() < 0.01, "pairs are uncorrelated");
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.02, "{var}");
        assert_ne!(noise_key(42, 7), noise_key(42, 8));
        assert_ne!(noise_key(42, 7), noise_key(43, 7));
    }

    #[test]
    fn ray_draws_are_uniform_normal_and_independent() {
        let key = noise_key(3, 1);
        let n = 100_000u32;
        let u: Vec<f64> = (0..n).map(|i| ray_uniform(key, 9, i % 1024, i / 1024, 0)).collect();
        let mean = u.iter().sum::<f64>() / f64::from(n);
        assert!((mean - 0.5).abs() < 0.005 && u.iter().all(|v| (0.0..1.0).contains(v)), "{mean}");
        let below = u.iter().filter(|&&v| v < 0.1).count() as f64 / f64::from(n);
        assert!((below - 0.1).abs() < 0.005, "{below}");
        let other: Vec<f64> = (0..n).map(|i| ray_uniform(key, 9, i % 1024, i / 1024, 2)).collect();
        let cov = u.iter().zip(&other).map(|(a, b)| (a - 0.5) * (b - 0.5)).sum::<f64>() / f64::from(n);
        assert!(cov.abs() < 0.002, "draws of one ray are independent: {cov}");
        let g: Vec<f64> = (0..n).map(|i| ray_normal(key, 5, i % 1024, i / 1024, 0)).collect();
        let m = g.iter().sum::<f64>() / f64::from(n);
        let var = g.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / f64::from(n);
        assert!(m.abs() < 0.02 && (var - 1.0).abs() < 0.03, "{m} {var}");
    }
}
