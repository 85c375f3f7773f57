//! Frame sampling (ref §4.3, §4.4): a root is drawn by its share, then the dynamic class with
//! probability r/(r+1) (paper: r = 10; the code's proportions give 20), then the frame of that
//! class with the lowest potential, whose potential is raised to the next integer plus
//! U(0.1, 0.2) so that frames cycle.
//!
//! Deterministic by seed: draw k uses its own RNG seeded from (seed, k), so the sampler's whole
//! state is the draw counter and the potentials ([`SamplerState`], saved in checkpoints).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::data::{DataError, DataResult, RootIndex};

/// Sampler options. `Default` = paper.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SamplerConfig {
    /// Dynamic frames drawn per other frame (paper §IV-D: 10; ref §4.3 code: 20). Default 10.
    pub dynamic_ratio: f64,
    /// Share of each dataset root, in the order of the roots; empty = equal shares (ref §4.4:
    /// real/sim 0.7/0.3). Normalised. Default empty.
    pub shares: Vec<f64>,
    /// Draw only from the first n usable frames of each training session: a smaller dataset,
    /// seen more often (the lifelong study's data-limited regime). None: every frame. Default
    /// None.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub session_frames: Option<usize>,
}

impl Default for SamplerConfig {
    fn default() -> Self {
        Self { dynamic_ratio: 10.0, shares: Vec::new(), session_frames: None }
    }
}

/// Everything that changes while sampling.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SamplerState {
    /// Draws made so far.
    pub draws: u64,
    /// Per root, per class (0 = other, 1 = dynamic), per frame of the class list.
    pub potentials: Vec<[Vec<f64>; 2]>,
}

/// One draw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Draw {
    /// Root index.
    pub root: usize,
    /// Index into the root's [`RootIndex::frames`].
    pub frame: usize,
    /// Seed for this example's augmentation.
    pub seed: u64,
}

/// The sampler over a set of roots.
#[derive(Clone, Debug)]
pub struct Sampler {
    config: SamplerConfig,
    seed: u64,
    /// Per root, per class: indices into the root's frames.
    classes: Vec<[Vec<usize>; 2]>,
    shares: Vec<f64>,
    /// The current state.
    pub state: SamplerState,
}

/// SplitMix64 of `seed` and `k`: the seed of draw `k`.
fn mix(seed: u64, k: u64) -> u64 {
    let mut z = seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Sampler {
    /// A sampler over `roots` given as the dynamic flag of each usable frame.
    pub fn new(config: &SamplerConfig, dynamic_flags: &[Vec<bool>], seed: u64) -> DataResult<Self> {
        let n = dynamic_flags.len();
        let shares = if config.shares.is_empty() { vec![1.0; n] } else { config.shares.clone() };
        if shares.len() != n
            || shares.iter().any(|s| !(s.is_finite() && *s >= 0.0))
            || shares.iter().sum::<f64>() <= 0.0
        {
            return Err(DataError::Option {
                field: "sampler.shares",
                reason: format!(
                    "{} non-negative shares for {n} roots, not all zero: {:?}",
                    shares.len(),
                    config.shares
                ),
            });
        }
        if !(config.dynamic_ratio.is_finite() && config.dynamic_ratio >= 0.0) {
            return Err(DataError::Option {
                field: "sampler.dynamic_ratio", reason: "must be finite and ≥ 0".into()
            });
        }
        let classes: Vec<[Vec<usize>; 2]> = dynamic_flags
            .iter()
            .map(|flags| {
                let pick = |want: bool| flags.iter().enumerate().filter(|(_, d)| **d == want).map(|(i, _)| i).collect();
                [pick(false), pick(true)]
            })
            .collect();
        if classes.iter().zip(&shares).all(|(c, &s)| s == 0.0 || c[0].len() + c[1].len() == 0) {
            return Err(DataError::NoFrames { what: "the training roots".into(), reason: "no frame to sample".into() });
        }
        let mut init = ChaCha8Rng::seed_from_u64(mix(seed, u64::MAX));
        let potentials =
            classes.iter().map(|c| [0, 1].map(|k| c[k].iter().map(|_| init.random::<f64>() * 0.1).collect())).collect();
        Ok(Self { config: config.clone(), seed, classes, shares, state: SamplerState { draws: 0, potentials } })
    }

    /// A sampler over indexed roots.
    pub fn for_roots(config: &SamplerConfig, roots: &[RootIndex], seed: u64) -> DataResult<Self> {
        let flags: Vec<Vec<bool>> = roots.iter().map(|r| r.frames.iter().map(|f| f.dynamic).collect()).collect();
        Self::new(config, &flags, seed)
    }

    /// Restores a saved state (checked against the class sizes).
    pub fn restore(&mut self, state: SamplerState) -> DataResult<()> {
        let ok = state.potentials.len() == self.classes.len()
            && state
                .potentials
                .iter()
                .zip(&self.classes)
                .all(|(p, c)| p[0].len() == c[0].len() && p[1].len() == c[1].len());
        if !ok {
            return Err(DataError::Option {
                field: "resume",
                reason: "the saved sampler state does not match the frames of these roots (different data?)".into(),
            });
        }
        self.state = state;
        Ok(())
    }

    /// The next frame.
    pub fn draw(&mut self) -> Draw {
        let mut rng = ChaCha8Rng::seed_from_u64(mix(self.seed, self.state.draws));
        self.state.draws += 1;
        let weights: Vec<f64> = self
            .classes
            .iter()
            .zip(&self.shares)
            .map(|(c, &s)| if c[0].len() + c[1].len() == 0 { 0.0 } else { s })
            .collect();
        let total: f64 = weights.iter().sum();
        let mut u = rng.random::<f64>() * total;
        let mut root = weights.iter().rposition(|&w| w > 0.0).unwrap_or(0);
        for (i, &w) in weights.iter().enumerate() {
            if w > 0.0 && u < w {
                root = i;
                break;
            }
            u -= w;
        }
        let c = &self.classes[root];
        let r = self.config.dynamic_ratio;
        let want_dynamic = rng.random::<f64>() < r / (r + 1.0);
        let class = match (c[0].is_empty(), c[1].is_empty()) {
            (true, _) => 1,
            (_, true) => 0,
            _ => usize::from(want_dynamic),
        };
        let pots = &mut self.state.potentials[root][class];
        let mut best = 0;
        for (i, p) in pots.iter().enumerate() {
            if *p < pots[best] {
                best = i;
            }
        }
        pots[best] = pots[best].ceil() + 0.1 + 0.1 * rng.random::<f64>();
        if pots[best] == pots[best].floor() {
            pots[best] += 0.1;
        }
        Draw { root, frame: c[class][best], seed: rng.random::<u64>() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proportions_follow_shares_and_ratio() {
        // root 0: 20 frames, 5 dynamic; root 1: 10 frames, 2 dynamic
        let r0: Vec<bool> = (0..20).map(|i| i % 4 == 0).collect();
        let r1: Vec<bool> = (0..10).map(|i| i % 5 == 0).collect();
        let cfg = SamplerConfig { dynamic_ratio: 10.0, shares: vec![0.7, 0.3], ..SamplerConfig::default() };
        let mut s = Sampler::new(&cfg, &[r0.clone(), r1.clone()], 3).unwrap();
        let n = 22_000;
        let (mut root0, mut dynamic) = (0usize, 0usize);
        let mut seen0 = [0usize; 20];
        for _ in 0..n {
            let d = s.draw();
            if d.root == 0 {
                root0 += 1;
                seen0[d.frame] += 1;
            }
            let flags = if d.root == 0 { &r0 } else { &r1 };
            dynamic += usize::from(flags[d.frame]);
        }
        let share0 = root0 as f64 / n as f64;
        let dyn_share = dynamic as f64 / n as f64;
        assert!((share0 - 0.7).abs() < 0.015, "root share {share0}");
        assert!((dyn_share - 10.0 / 11.0).abs() < 0.01, "dynamic share {dyn_share}");
        // potentials cycle: the 5 dynamic frames of root 0 are drawn equally often (±1)
        let dyn_counts: Vec<usize> = (0..20).filter(|i| r0[*i]).map(|i| seen0[i]).collect();
        let (lo, hi) = (dyn_counts.iter().min().unwrap(), dyn_counts.iter().max().unwrap());
        assert!(hi - lo <= 1, "{dyn_counts:?}");
        // code ratio 20:1
        let cfg = SamplerConfig { dynamic_ratio: 20.0, ..SamplerConfig::default() };
        let mut s = Sampler::new(&cfg, std::slice::from_ref(&r0), 3).unwrap();
        let d = (0..21_000).filter(|_| r0[s.draw().frame]).count() as f64 / 21_000.0;
        assert!((d - 20.0 / 21.0).abs() < 0.01, "{d}");
    }

    #[test]
    fn deterministic_and_resumable() {
        let flags = vec![(0..30).map(|i| i % 3 == 0).collect::<Vec<bool>>()];
        let cfg = SamplerConfig::default();
        let mut a = Sampler::new(&cfg, &flags, 9).unwrap();
        let first: Vec<Draw> = (0..50).map(|_| a.draw()).collect();
        let saved = a.state.clone();
        let rest: Vec<Draw> = (0..50).map(|_| a.draw()).collect();
        let mut b = Sampler::new(&cfg, &flags, 9).unwrap();
        assert_eq!((0..50).map(|_| b.draw()).collect::<Vec<_>>(), first);
        let mut c = Sampler::new(&cfg, &flags, 9).unwrap();
        c.restore(saved).unwrap();
        assert_eq!((0..50).map(|_| c.draw()).collect::<Vec<_>>(), rest);
        assert!(Sampler::new(&SamplerConfig { shares: vec![1.0, 1.0], ..cfg }, &flags, 9).is_err());
    }
}
