//! The SOGM → SRM conversion (paper eqs. 3–7; the original variant in
//! reference network-annotation-sim.md §6).

use crate::diffuse::{SpatialKernel, TimeKernel, root};
use crate::{RiskError, RiskMap, SrmConfig, SrmVariant};
use foresee_sogm::{Sogm, SogmClass};

/// Converts SOGMs into risk maps, keeping its scratch buffers between frames.
#[derive(Debug, Clone)]
pub struct SrmComputer {
    config: SrmConfig,
    buf_a: Vec<f32>,
    buf_b: Vec<f32>,
    buf_c: Vec<f32>,
    nonzero: Vec<bool>,
}

/// The kernels of one conversion (they depend on the grid's cell size and time step).
struct Kernels {
    spatial_static: SpatialKernel,
    spatial_dynamic: SpatialKernel,
    time: TimeKernel,
}

impl SrmComputer {
    /// A computer for `config` (validated here).
    pub fn new(config: SrmConfig) -> Result<Self, RiskError> {
        config.validate()?;
        Ok(SrmComputer { config, buf_a: Vec::new(), buf_b: Vec::new(), buf_c: Vec::new(), nonzero: Vec::new() })
    }

    /// The configuration in use.
    pub fn config(&self) -> &SrmConfig {
        &self.config
    }

    /// The risk map of `sogm`: layer 0 static risk, layers `1..=t_steps` dynamic risk at
    /// times `t0_s + k·dt_s` after the stamp. Values are clamped to [0, 1] (the original
    /// stores `min(255·risk, 255)` as uint8).
    pub fn compute(&mut self, sogm: &Sogm) -> Result<RiskMap, RiskError> {
        sogm.validate()?;
        let cfg = &self.config;
        let kernels = Kernels {
            spatial_static: SpatialKernel::new(cfg.static_range_m, sogm.cell_m, cfg.power),
            spatial_dynamic: SpatialKernel::new(cfg.dynamic_range_m, sogm.cell_m, cfg.power),
            time: if cfg.time_diffusion {
                TimeKernel::new(cfg.time_range_s, sogm.dt_s, cfg.power, cfg.time_padding)
            } else {
                TimeKernel::identity()
            },
        };
        let n = sogm.h * sogm.w;
        let mut data = vec![0.0f32; (1 + sogm.t_steps) * n];
        let (static_out, dynamic_out) = data.split_at_mut(n);
        self.static_risk(sogm, &kernels.spatial_static, static_out);
        self.dynamic_risk(sogm, &kernels, dynamic_out);
        Ok(RiskMap::on_grid_of(sogm, data))
    }

    /// Static risk into `out` (one layer), from layer 0 of the permanent and movable channels.
    fn static_risk(&mut self, sogm: &Sogm, kernel: &SpatialKernel, out: &mut [f32]) {
        let (h, w, n) = (sogm.h, sogm.w, sogm.h * sogm.w);
        let cfg = self.config.clone();
        let perm = sogm.layer(0, SogmClass::Permanent);
        let movable = sogm.layer(0, SogmClass::Movable);
        resize(&mut self.buf_a, n);
        resize(&mut self.buf_b, n);
        let (src, diffused) = (&mut self.buf_a, &mut self.buf_b);
        match cfg.variant {
            // eq. 3 on max(permanent, movable); eqs. 4, 6 (space only), 7.
            SrmVariant::Paper => {
                for (s, (&a, &b)) in src.iter_mut().zip(perm.iter().zip(movable)) {
                    *s = f32::from(u8::from(a.max(b) > cfg.risk_threshold));
                }
                kernel.apply(src, h, w, diffused);
                for (s, &d) in src.iter_mut().zip(diffused.iter()) {
                    *s = if *s > 0.0 { 1.0 / d } else { 0.0 };
                }
                kernel.apply(src, h, w, out);
                out.iter_mut().for_each(|v| *v = root(*v, cfg.power));
            }
            // Continuous probabilities, normalised by their own diffusion (+ε).
            SrmVariant::Original => {
                for (s, (&a, &b)) in src.iter_mut().zip(perm.iter().zip(movable)) {
                    *s = hysteresis(a, &cfg).max(hysteresis(b, &cfg));
                }
                kernel.apply(src, h, w, diffused);
                for (s, &d) in src.iter_mut().zip(diffused.iter()) {
                    *s /= d + cfg.epsilon;
                }
                kernel.apply(src, h, w, out);
                out.iter_mut().for_each(|v| *v = root(*v, cfg.power) * cfg.output_scale);
            }
        }
    }

    /// Dynamic risk into `out` (`t_steps` layers).
    fn dynamic_risk(&mut self, sogm: &Sogm, kernels: &Kernels, out: &mut [f32]) {
        let (t_steps, n) = (sogm.t_steps, sogm.h * sogm.w);
        let cfg = self.config.clone();
        resize(&mut self.buf_a, t_steps * n);
        for t in 0..t_steps {
            let dst = &mut self.buf_a[t * n..(t + 1) * n];
            dst.copy_from_slice(sogm.layer(t, SogmClass::Dynamic));
            if cfg.variant == SrmVariant::Original {
                dst.iter_mut().for_each(|p| *p = hysteresis(*p, &cfg));
            }
        }
        self.thresholded_dynamic(sogm, kernels, out);
        if cfg.variant == SrmVariant::Original {
            self.low_risk_term(sogm, &kernels.spatial_dynamic);
            for (o, &low) in out.iter_mut().zip(&self.buf_c) {
                *o = o.max(low) * cfg.output_scale;
            }
        }
    }

    /// Eqs. 3–7 on the dynamic probabilities held in `buf_a` (left untouched) → `out`.
    fn thresholded_dynamic(&mut self, sogm: &Sogm, kernels: &Kernels, out: &mut [f32]) {
        let (t_steps, h, w, n) = (sogm.t_steps, sogm.h, sogm.w, sogm.h * sogm.w);
        let cfg = self.config.clone();
        // eq. 3: R1 (mask) in buf_c.
        resize(&mut self.buf_c, t_steps * n);
        self.nonzero.clear();
        for (m, p) in self.buf_c.chunks_exact_mut(n).zip(self.buf_a.chunks_exact(n)) {
            let mut any = false;
            for (mv, &pv) in m.iter_mut().zip(p) {
                let risky = pv > cfg.risk_threshold;
                any |= risky;
                *mv = f32::from(u8::from(risky));
            }
            self.nonzero.push(any);
        }
        // eq. 4: R2 = C^p * R1, layer by layer, in buf_b.
        resize(&mut self.buf_b, t_steps * n);
        self.spatial_layers(&kernels.spatial_dynamic, h, w);
        // eqs. 5–6: R1 / R3, where R3 = C_t^p * R2 is only needed at the risky cells.
        let eps = if cfg.variant == SrmVariant::Original { cfg.epsilon } else { 0.0 };
        for t in 0..t_steps {
            if !self.nonzero[t] {
                continue;
            }
            for i in 0..n {
                if self.buf_c[t * n + i] > 0.0 {
                    let r3 = kernels.time.at(&self.buf_b, n, t_steps, t, i);
                    self.buf_c[t * n + i] = 1.0 / (r3 + eps);
                }
            }
        }
        // eq. 6: R4 = C_t^p * (C^p * (R1/R3)); eq. 7: the 1/p root.
        self.spatial_layers(&kernels.spatial_dynamic, h, w);
        kernels.time.apply(&self.buf_b, n, &self.nonzero, out);
        out.iter_mut().for_each(|v| *v = root(*v, cfg.power));
    }

    /// `buf_b[t] = K * buf_c[t]` for every layer (zero layers skipped).
    fn spatial_layers(&mut self, kernel: &SpatialKernel, h: usize, w: usize) {
        let n = h * w;
        for (t, (dst, src)) in self.buf_b.chunks_exact_mut(n).zip(self.buf_c.chunks_exact(n)).enumerate() {
            if self.nonzero[t] {
                kernel.apply(src, h, w, dst);
            } else {
                dst.fill(0.0);
            }
        }
    }

    /// The original's low-risk term `low_max · (K_d * D)^(1/p) / (max + ε)` into `buf_c`,
    /// from the hysteresis-filtered probabilities in `buf_a`.
    fn low_risk_term(&mut self, sogm: &Sogm, kernel: &SpatialKernel) {
        let (h, w, n) = (sogm.h, sogm.w, sogm.h * sogm.w);
        let cfg = &self.config;
        for (dst, src) in self.buf_c.chunks_exact_mut(n).zip(self.buf_a.chunks_exact(n)) {
            kernel.apply(src, h, w, dst);
        }
        let mut max = 0.0f32;
        for v in &mut self.buf_c {
            *v = root(*v, cfg.power);
            max = max.max(*v);
        }
        let scale = cfg.low_risk_max / (max + cfg.epsilon);
        self.buf_c.iter_mut().for_each(|v| *v *= scale);
    }
}

fn resize(buf: &mut Vec<f32>, n: usize) {
    buf.clear();
    buf.resize(n, 0.0);
}

/// Soft hysteresis of the original code: 0 below `low`, a smooth ramp up to `high`.
fn hysteresis(p: f32, cfg: &SrmConfig) -> f32 {
    let (low, high) = (cfg.hysteresis_low, cfg.hysteresis_high);
    if p <= low {
        0.0
    } else if p < high {
        let u = (p - high) / (high - low);
        p * (1.0 - u * u).powi(2)
    } else {
        p
    }
}
