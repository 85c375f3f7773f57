//! Small synthetic scenes for tests and benchmarks: a floor, two walls and a walking person seen
//! in 3 merged frames, with point labels and SOGM targets. Not a data set — the real data
//! pipeline lives elsewhere.

use burn::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::NetConfig;
use crate::grid2d::Grid2d;
use crate::subsample::{Cloud, grid_subsample};

/// A synthetic scene: where the person is and how it moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scene {
    /// Half-size of the square room, metres.
    pub half_m: f32,
    /// Person position at t = 0 (x, y), metres.
    pub person_xy: [f32; 2],
    /// Person velocity, m/s.
    pub velocity: [f32; 2],
}

impl Scene {
    /// A random scene in a room of half-size `half_m`.
    pub fn random(seed: u64, half_m: f32) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut u = |a: f32| (rng.random::<f32>() * 2.0 - 1.0) * a;
        Self { half_m, person_xy: [u(half_m * 0.4), u(half_m * 0.4)], velocity: [u(1.0), u(1.0)] }
    }

    /// About `n` raw points (before subsampling): floor, walls at x = ±0.8·half and the person
    /// (a 0.25 m cylinder, 1.7 m tall) in each of the 3 frames at t = −0.2, −0.1, 0 s. Features are
    /// the one-hot frame index (ref §3.5.4); labels 1 ground, 2 still (walls), 4 shortT (person).
    pub fn raw_cloud(&self, n: usize, seed: u64) -> Cloud {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let h = self.half_m;
        let mut cloud = Cloud { dim: 3, ..Default::default() };
        for i in 0..n {
            let frame = i % 3;
            let kind = rng.random::<f32>();
            let (p, label) = if kind < 0.45 {
                ([(rng.random::<f32>() * 2.0 - 1.0) * h, (rng.random::<f32>() * 2.0 - 1.0) * h, 0.0], 1)
            } else if kind < 0.85 {
                let x = if rng.random::<bool>() { 0.8 * h } else { -0.8 * h };
                ([x, (rng.random::<f32>() * 2.0 - 1.0) * h, rng.random::<f32>() * 2.0], 2)
            } else {
                let t = (frame as f32 - 2.0) * 0.1;
                let a = rng.random::<f32>() * std::f32::consts::TAU;
                let c = self.position(t);
                ([c[0] + 0.25 * a.cos(), c[1] + 0.25 * a.sin(), rng.random::<f32>() * 1.7], 4)
            };
            cloud.points.push(p);
            let mut f = [0.0; 3];
            f[frame] = 1.0;
            cloud.features.extend_from_slice(&f);
            cloud.labels.push(label);
        }
        cloud
    }

    /// The raw cloud subsampled at the config's level-0 grid.
    pub fn cloud(&self, n: usize, seed: u64, config: &NetConfig) -> Cloud {
        grid_subsample(&self.raw_cloud(n, seed), config.backbone.first_subsampling_dl_m)
    }

    /// Person position at time `t_s`.
    pub fn position(&self, t_s: f32) -> [f32; 2] {
        [self.person_xy[0] + self.velocity[0] * t_s, self.person_xy[1] + self.velocity[1] * t_s]
    }

    /// SOGM targets `[3, H, W]` at `t_s`: permanent = the wall cells, movable = 0, dynamic = the
    /// cells within 0.3 m of the person.
    pub fn target(&self, grid: &Grid2d, t_s: f32) -> Vec<f32> {
        let n = grid.size;
        let mut out = vec![0.0; 3 * n * n];
        let c = self.position(t_s);
        for row in 0..n {
            for col in 0..n {
                let [x, y] = grid.cell_centre(row, col);
                if ((x.abs() - 0.8 * self.half_m).abs() < grid.cell_m / 2.0) && y.abs() <= self.half_m {
                    out[row * n + col] = 1.0;
                }
                if (x - c[0]).powi(2) + (y - c[1]).powi(2) < 0.09 {
                    out[2 * n * n + row * n + col] = 1.0;
                }
            }
        }
        out
    }
}

/// Stacked targets of a batch of scenes: `(now [B, 3, H, W], future [B, T, 3, H, W])`.
pub fn targets(scenes: &[Scene], config: &NetConfig, device: &Device) -> (Tensor<4>, Tensor<5>) {
    let grid = Grid2d::from_config(&config.grid);
    let (n, t) = (grid.size, config.propagation.steps);
    let now: Vec<f32> = scenes.iter().flat_map(|s| s.target(&grid, 0.0)).collect();
    let future: Vec<f32> = scenes
        .iter()
        .flat_map(|s| (1..=t).flat_map(move |k| s.target(&grid, k as f32 * config.propagation.dt_s)))
        .collect();
    let b = scenes.len();
    (
        Tensor::from_data(TensorData::new(now, [b, 3, n, n]), device),
        Tensor::from_data(TensorData::new(future, [b, t, 3, n, n]), device),
    )
}
