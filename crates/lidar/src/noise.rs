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
}
