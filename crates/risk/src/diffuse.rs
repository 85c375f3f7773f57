//! Fast diffusion kernels (eqs. 4–6).
//!
//! The spatial kernel `max(0, 1 - d·dl/d0)^p` is radial, hence not separable. It is applied
//! by *scattering*: every non-zero input cell adds the kernel, row slice by row slice
//! (contiguous, auto-vectorised), to the output. The inputs of eqs. 4 and 6 are the
//! thresholded mask and the normalised mask, which are zero almost everywhere, so the cost
//! is proportional to the risky area instead of the grid size; a dense input costs the same
//! as a direct convolution. The time kernel is a short 1D filter applied layer by layer.

use crate::TimePadding;

/// One row of the spatial kernel: weights for `dx = -half ..= half`.
#[derive(Clone, Debug)]
struct KernelRow {
    half: usize,
    weights: Vec<f32>,
}

/// The radial spatial kernel of eq. 4, truncated where it is zero.
#[derive(Clone, Debug)]
pub(crate) struct SpatialKernel {
    radius: usize,
    rows: Vec<KernelRow>,
}

/// Weight of the polynomial-decreasing kernel at `distance / range` (eq. 4's `C^p`).
pub(crate) fn kernel_weight(distance_over_range: f64, power: f32) -> f32 {
    let c = (1.0 - distance_over_range).max(0.0);
    (c as f32).powf(power)
}

impl SpatialKernel {
    /// Kernel for influence distance `range_m` on cells of `cell_m`, power `power`.
    pub(crate) fn new(range_m: f64, cell_m: f64, power: f32) -> Self {
        let radius = (range_m / cell_m).ceil() as usize;
        let r = radius as i64;
        let rows = (-r..=r)
            .map(|dy| {
                let full: Vec<f32> = (-r..=r)
                    .map(|dx| {
                        let d = ((dx * dx + dy * dy) as f64).sqrt();
                        kernel_weight(d * cell_m / range_m, power)
                    })
                    .collect();
                // Trim the zero tails: the support is a disc, not a square.
                let half = (0..=radius).rev().find(|&k| full[radius + k] > 0.0).unwrap_or(0);
                KernelRow { half, weights: full[radius - half..=radius + half].to_vec() }
            })
            .collect();
        SpatialKernel { radius, rows }
    }

    /// `dst = K * src` on an `h × w` layer with zero padding (overwrites `dst`).
    pub(crate) fn apply(&self, src: &[f32], h: usize, w: usize, dst: &mut [f32]) {
        dst.fill(0.0);
        for (i, &v) in src.iter().enumerate() {
            if v != 0.0 {
                self.splat(v, i / w, i % w, h, w, dst);
            }
        }
    }

    /// Adds `v * K` centred on `(row, col)`.
    fn splat(&self, v: f32, row: usize, col: usize, h: usize, w: usize, dst: &mut [f32]) {
        let row_lo = row.saturating_sub(self.radius);
        let row_hi = (row + self.radius).min(h - 1);
        for rr in row_lo..=row_hi {
            let k = &self.rows[rr + self.radius - row];
            let c0 = col.saturating_sub(k.half);
            let c1 = (col + k.half).min(w - 1);
            let weights = &k.weights[c0 + k.half - col..=c1 + k.half - col];
            let out = &mut dst[rr * w + c0..=rr * w + c1];
            for (o, &kw) in out.iter_mut().zip(weights) {
                *o += v * kw;
            }
        }
    }
}

/// The 1D time kernel of eq. 5: taps `max(0, 1 - |k|·dt/Δ0)^p` for `k = -half ..= half`.
#[derive(Clone, Debug)]
pub(crate) struct TimeKernel {
    half: usize,
    taps: Vec<f32>,
    padding: TimePadding,
}

impl TimeKernel {
    /// Kernel for influence range `range_s` on layers `dt_s` apart.
    pub(crate) fn new(range_s: f64, dt_s: f64, power: f32, padding: TimePadding) -> Self {
        let radius = (range_s / dt_s).ceil() as i64;
        let full: Vec<f32> =
            (-radius..=radius).map(|k| kernel_weight((k as f64).abs() * dt_s / range_s, power)).collect();
        let r = radius as usize;
        let half = (0..=r).rev().find(|&k| full[r + k] > 0.0).unwrap_or(0);
        TimeKernel { half, taps: full[r - half..=r + half].to_vec(), padding }
    }

    /// The identity kernel (no time diffusion).
    pub(crate) fn identity() -> Self {
        TimeKernel { half: 0, taps: vec![1.0], padding: TimePadding::Zero }
    }

    /// Source layer for output layer `k` and tap offset `dk`, or `None` when it falls
    /// outside with zero padding.
    fn source(&self, k: usize, dk: i64, layers: usize) -> Option<usize> {
        let l = k as i64 + dk;
        match self.padding {
            TimePadding::Zero => (0..layers as i64).contains(&l).then_some(l as usize),
            TimePadding::Replicate => Some(l.clamp(0, layers as i64 - 1) as usize),
        }
    }

    /// `dst[k] = Σ_dk taps[dk] · src[k + dk]` over `layers` layers of `n` cells.
    /// `nonzero[l]` tells which source layers hold any non-zero value (the others are skipped).
    pub(crate) fn apply(&self, src: &[f32], n: usize, nonzero: &[bool], dst: &mut [f32]) {
        let layers = nonzero.len();
        dst.fill(0.0);
        for k in 0..layers {
            let out = &mut dst[k * n..(k + 1) * n];
            for (j, &tap) in self.taps.iter().enumerate() {
                let dk = j as i64 - self.half as i64;
                let Some(l) = self.source(k, dk, layers) else { continue };
                if !nonzero[l] {
                    continue;
                }
                for (o, &s) in out.iter_mut().zip(&src[l * n..(l + 1) * n]) {
                    *o += tap * s;
                }
            }
        }
    }

    /// The time-diffused value of one cell `i` at layer `k` only (used where the full
    /// diffused volume is not needed: the divisor of eq. 6 at the risky cells).
    pub(crate) fn at(&self, src: &[f32], n: usize, layers: usize, k: usize, i: usize) -> f32 {
        let mut sum = 0.0;
        for (j, &tap) in self.taps.iter().enumerate() {
            let dk = j as i64 - self.half as i64;
            if let Some(l) = self.source(k, dk, layers) {
                sum += tap * src[l * n + i];
            }
        }
        sum
    }
}

/// `x^(1/p)` for non-negative `x`, with the common p = 3 on the fast cube root.
pub(crate) fn root(x: f32, power: f32) -> f32 {
    if x <= 0.0 {
        0.0
    } else if power == 3.0 {
        x.cbrt()
    } else if power == 1.0 {
        x
    } else {
        x.powf(1.0 / power)
    }
}
