//! Network configuration and its named presets (`paper`, `cpu`, `tiny`).
//!
//! Every default cites `reference/network-annotation-sim.md` (abbreviated "ref") section.

use serde::{Deserialize, Serialize};

use crate::error::{NetError, Result};

/// The whole SOGM network: 3D KP-FCNN backbone, 3D→2D projection grid, 2D U-Net and the
/// propagation chain (paper §IV-C/D, ref §3). `Default` is the `paper` preset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetConfig {
    /// Name of the preset this config was derived from; stored in checkpoints so a checkpoint
    /// of another preset is refused with both names (see [`crate::load_checkpoint`]).
    pub preset: String,
    /// Seed for every random choice made at initialisation: kernel-point dispositions, their
    /// per-layer rotation and noise, and the weights.
    pub seed: u64,
    /// The 3D backbone.
    pub backbone: BackboneConfig,
    /// The 2D grid the point features are projected onto.
    pub grid: GridConfig,
    /// The 2D U-Net ("Initial2DBlock").
    pub unet: UnetConfig,
    /// The propagation chain.
    pub propagation: PropagationConfig,
}

/// The 3D KP-FCNN (ref §3.1, §3.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BackboneConfig {
    /// Input feature channels: the one-hot frame index of the 3 merged frames (ref §3.1
    /// "in_features_dim = 3"). Default 3.
    pub in_features: usize,
    /// 3D classes of the head: ground, still, longT, shortT (ref §3.2, label 0 is ignored,
    /// ref §4.1). Default 4.
    pub num_classes: usize,
    /// `first_features_dim` (ref §3.1): output width of the first resnet level and of the
    /// decoder's last unary; every channel count of the backbone is a power-of-two multiple of
    /// it (ref §3.2 table). Default 128.
    pub first_features_dim: usize,
    /// Number of pyramid levels (ref §3.1: 5 levels, 4 strided blocks). Default 5.
    pub num_levels: usize,
    /// Kernel points per KPConv, one of them at the centre (ref §3.1). Default 15.
    pub num_kernel_points: usize,
    /// Grid size of level 0, metres (ref §3.1 `first_subsampling_dl`); level l uses
    /// `dl · 2^l` (ref §3.2). Default 0.12.
    pub first_subsampling_dl_m: f32,
    /// Convolution radius in units of the level's grid size (ref §3.1 `conv_radius`): r_l =
    /// 2.5·dl_l = 0.3, 0.6, 1.2, 2.4, 4.8 m. Default 2.5.
    pub conv_radius: f32,
    /// Kernel-point influence extent σ in units of the level's grid size (ref §3.2:
    /// `KP_extent_l = r_l·1.2/2.5 = 1.2·dl_l`). Default 1.2.
    pub kp_extent: f32,
    /// Mean distance of the non-centre kernel points to the centre, in units of the layer
    /// radius r_l (ref §3.2: "14 points at radius ≈0.654–0.661"). Default 0.66.
    pub kernel_radius_ratio: f32,
    /// Standard deviation of the Gaussian noise added to the unit kernel disposition before
    /// scaling (ref §3.2 "plus N(0, 0.01) noise"). Default 0.01.
    pub kernel_noise_std: f32,
    /// Batch-norm momentum, PyTorch convention `running = (1−m)·running + m·batch`, which is
    /// also burn's (ref §3.1). Default 0.02.
    pub batch_norm_momentum: f64,
    /// LeakyReLU negative slope everywhere in the network (ref §3.2). Default 0.1.
    pub leaky_relu_slope: f64,
    /// Neighbour-matrix width per level for the convolution and pooling neighbourhoods (ref
    /// §3.2: "cropped to `neighborhood_limits[l]`, calibrated so that 90 % of neighbourhoods are
    /// untouched"). The original calibrates them on the data; the defaults are the values such a
    /// calibration gives for 0.12 m indoor lidar frames at 2.5·dl (≈ the surface density of
    /// π·2.5² cells plus corners). Default [30, 30, 32, 34, 34].
    pub neighbor_limits: Vec<usize>,
    /// Apply LeakyReLU to the 3D logits, as the original does because `no_relu` is not set on
    /// `head_softmax` (ref §3.2, §11.4). Default true.
    pub leaky_relu_on_logits: bool,
}

/// The 2D grid of the SOGM (ref §3.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridConfig {
    /// Cells per side (ref §3.3: `arange(−R/√2, R/√2, 0.12)` with R = 8 m has 95 ticks).
    /// Default 95.
    pub size_cells: usize,
    /// Cell size, metres (ref §3.1 `dl_2D`). Default 0.12.
    pub cell_m: f32,
    /// Maximum number of points max-pooled into one cell, the closest ones kept (ref §3.3
    /// `max_2D_pools`). Default 20.
    pub max_pools: usize,
}

/// The 2D U-Net "Initial2DBlock" (ref §3.4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnetConfig {
    /// Channels of each level, finest first; level l > 0 is at stride 2^l (ref §3.4:
    /// 128, 256, 512 at 95, 48, 24 cells). Default [128, 256, 512].
    pub channels: Vec<usize>,
    /// Bottleneck ResNet blocks per level (ref §3.1 `init_2D_resnets`). Default 2.
    pub resnets_per_level: usize,
    /// 2D batch-norm momentum (ref §3.4: `nn.BatchNorm2d` default). Default 0.1.
    pub batch_norm_momentum: f64,
}

/// The propagation chain (ref §3.4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PropagationConfig {
    /// Future time steps, one non-shared block and head each (ref §3.1 `n_2D_layers`).
    /// Default 40.
    pub steps: usize,
    /// Time between steps, seconds (ref §3.1: T_2D = 4 s / 40). Default 0.1.
    pub dt_s: f32,
    /// ResNet blocks per propagation block (ref §3.1 `prop_2D_resnets`). Default 2.
    pub resnets_per_step: usize,
    /// SOGM classes: permanent, movable, dynamic (ref §3.4). Default 3.
    pub num_classes: usize,
}

/// The names [`NetConfig::preset`] knows.
pub const PRESETS: [&str; 3] = ["paper", "cpu", "tiny"];

impl Default for NetConfig {
    fn default() -> Self {
        Self::paper()
    }
}

impl NetConfig {
    /// The reference configuration, exactly (ref §3.1–§3.4).
    pub fn paper() -> Self {
        Self {
            preset: "paper".into(),
            seed: 42,
            backbone: BackboneConfig {
                in_features: 3,
                num_classes: 4,
                first_features_dim: 128,
                num_levels: 5,
                num_kernel_points: 15,
                first_subsampling_dl_m: 0.12,
                conv_radius: 2.5,
                kp_extent: 1.2,
                kernel_radius_ratio: 0.66,
                kernel_noise_std: 0.01,
                batch_norm_momentum: 0.02,
                leaky_relu_slope: 0.1,
                neighbor_limits: vec![30, 30, 32, 34, 34],
                leaky_relu_on_logits: true,
            },
            grid: GridConfig { size_cells: 95, cell_m: 0.12, max_pools: 20 },
            unet: UnetConfig { channels: vec![128, 256, 512], resnets_per_level: 2, batch_norm_momentum: 0.1 },
            propagation: PropagationConfig { steps: 40, dt_s: 0.1, resnets_per_step: 2, num_classes: 3 },
        }
    }

    /// A network that trains usefully on 2 CPU cores within ~3 h.
    ///
    /// The topology (5 KPConv levels, 3-level U-Net with 2 resnets per level, 40 non-shared
    /// propagation blocks with one head each, the 95×95 grid) is the paper's, so the data
    /// pipeline and the losses are identical; the widths and the resnets per propagation step
    /// change. Why, from `examples/net_bench.rs` on the 2-core dev VM (flex backend, one frame of
    /// 17.9k points after 0.12 m subsampling):
    ///
    /// * The paper network costs 2.4 s forward and 14.2 s forward+backward per frame here. The 2D
    ///   part dominates: the 80 propagation resnets on 95×95 maps cost ≈ 1.9 GFLOP each per frame
    ///   at 128 channels, and work scales with C². So the 2D width is cut by 4 (U-Net
    ///   [32, 64, 128], propagation at 32, bottleneck 8).
    /// * At that width the propagation chain is no longer flop-bound but per-op bound: its
    ///   backward costs ≈ 12 ms per resnet whatever the width (measured 32 ch: 1.93 s for 80
    ///   resnets; 16 ch: 0.75 s for 80; 32 ch with 1 resnet per step: 0.97 s for 40), so the only
    ///   lever left is the number of resnets: **one per step** instead of two (each step still
    ///   has its own block and head, so the output is the paper's [B, 40, 3, H, W]).
    /// * The 3D backbone at `first_features_dim = 32` (level widths 16…512, KPConv widths 8…128)
    ///   keeps the 4.8 m receptive field of the 5 levels at 1/16 of the paper's parameters and
    ///   costs ≈ 0.25 s forward+backward per 18k-point frame.
    ///
    /// Result: 1,148,530 trainable parameters.
    ///
    /// Measured with `examples/prop_cost.rs` (quiet 2-core VM, one synthetic frame of
    /// 17.9k points): burn's `Conv2d`/`BatchNorm` backward on the CPU backend made the
    /// propagation chain cost ≈ 96 ms per step; the 2D part now runs on rows with
    /// matrix-product convolutions ([`crate::unet`]), and forward+backward went from 4.95 s to
    /// 2.47 s per frame (batch of 2: 11.2 → 5.5 s; 1 propagation step instead of 40: 0.84 s, so
    /// the chain is still two thirds of a step). On the demo's annotated Atrium frames (≈ 7.5k
    /// points within 8 m after subsampling) a training step of one frame takes ≈ 2.0 s, i.e.
    /// ≈ 5k steps in 3 h. On a GPU (`cuda` feature) the per-op overhead disappears.
    pub fn cpu() -> Self {
        let mut c = Self::paper();
        c.preset = "cpu".into();
        c.backbone.first_features_dim = 32;
        c.unet.channels = vec![32, 64, 128];
        c.propagation.resnets_per_step = 1;
        c
    }

    /// A minimal network for unit tests (seconds to overfit a toy set); not for real data.
    /// 3 pyramid levels, 8-wide features, a 16×16 grid, 4 propagation steps of 1 resnet.
    pub fn tiny() -> Self {
        let mut c = Self::paper();
        c.preset = "tiny".into();
        c.backbone.first_features_dim = 16;
        c.backbone.num_levels = 3;
        c.backbone.neighbor_limits = vec![16, 16, 16];
        c.grid.size_cells = 16;
        c.grid.max_pools = 8;
        c.unet.channels = vec![16, 32];
        c.unet.resnets_per_level = 1;
        c.propagation.steps = 4;
        c.propagation.resnets_per_step = 1;
        c
    }

    /// The geometry of the network's SOGMs: `grid.size_cells` cells of `grid.cell_m`,
    /// `propagation.steps` layers of `propagation.dt_s` (the network's grid is centred on the
    /// sensor). The checkpoint stores these as f32; they are widened here, and
    /// [`foresee_sogm::SogmGeometry::check_matches`] compares them with a tolerance that
    /// accepts the widening.
    pub fn geometry(&self) -> foresee_sogm::SogmGeometry {
        foresee_sogm::SogmGeometry {
            cells: self.grid.size_cells,
            cell_m: f64::from(self.grid.cell_m),
            t_steps: self.propagation.steps,
            dt_s: f64::from(self.propagation.dt_s),
        }
    }

    /// The preset called `name` (one of [`PRESETS`]).
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "paper" => Ok(Self::paper()),
            "cpu" => Ok(Self::cpu()),
            "tiny" => Ok(Self::tiny()),
            _ => Err(NetError::UnknownPreset { name: name.into(), known: PRESETS.join(", ") }),
        }
    }

    /// Checks every value the network relies on; called by [`NetConfig::init`].
    pub fn validate(&self) -> Result<()> {
        let bad = |field, reason: &str| Err(NetError::InvalidConfig { field, reason: reason.into() });
        let b = &self.backbone;
        if b.num_levels < 2 {
            return bad("backbone.num_levels", "needs at least 2 levels");
        }
        if b.neighbor_limits.len() != b.num_levels {
            return Err(NetError::InvalidConfig {
                field: "backbone.neighbor_limits",
                reason: format!("{} entries for {} levels", b.neighbor_limits.len(), b.num_levels),
            });
        }
        if b.neighbor_limits.contains(&0) {
            return bad("backbone.neighbor_limits", "limits must be positive");
        }
        if b.first_features_dim < 8 || !b.first_features_dim.is_multiple_of(8) {
            return bad("backbone.first_features_dim", "must be a positive multiple of 8");
        }
        if b.num_kernel_points < 2 {
            return bad("backbone.num_kernel_points", "needs the centre point and at least one more");
        }
        if b.num_kernel_points > crate::kernel_points::MAX_KERNEL_POINTS {
            return bad("backbone.num_kernel_points", "at most 64 (the host inference engine's limit)");
        }
        let positive = [
            ("backbone.first_subsampling_dl_m", b.first_subsampling_dl_m),
            ("backbone.conv_radius", b.conv_radius),
            ("backbone.kp_extent", b.kp_extent),
            ("backbone.kernel_radius_ratio", b.kernel_radius_ratio),
            ("grid.cell_m", self.grid.cell_m),
            ("propagation.dt_s", self.propagation.dt_s),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, "must be finite and > 0");
            }
        }
        if b.in_features == 0 || b.num_classes == 0 || self.propagation.num_classes == 0 {
            return bad("backbone.in_features", "feature and class counts must be positive");
        }
        if self.grid.size_cells < 4 || self.grid.max_pools == 0 {
            return bad("grid.size_cells", "grid needs ≥ 4 cells per side and ≥ 1 pool slot");
        }
        let u = &self.unet;
        if u.channels.is_empty() || u.channels.iter().any(|&c| c < 4 || c % 4 != 0) {
            return bad("unet.channels", "needs ≥ 1 level, each a positive multiple of 4");
        }
        if u.resnets_per_level == 0 || self.propagation.resnets_per_step == 0 || self.propagation.steps == 0 {
            return bad("unet.resnets_per_level", "block counts must be positive");
        }
        Ok(())
    }

    /// Grid size of pyramid level `l`, metres (ref §3.2: dl_l = 0.12·2^l).
    pub fn level_dl_m(&self, level: usize) -> f32 {
        self.backbone.first_subsampling_dl_m * (1u32 << level) as f32
    }

    /// Convolution (and pooling) radius of level `l`, metres (ref §3.2: r_l = 2.5·dl_l).
    pub fn level_radius_m(&self, level: usize) -> f32 {
        self.level_dl_m(level) * self.backbone.conv_radius
    }

    /// Kernel-point influence extent σ of level `l`, metres (ref §3.2: 1.2·dl_l).
    pub fn level_extent_m(&self, level: usize) -> f32 {
        self.level_dl_m(level) * self.backbone.kp_extent
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_round_trip() {
        for name in PRESETS {
            let c = NetConfig::preset(name).unwrap();
            c.validate().unwrap();
            let json = serde_json::to_string(&c).unwrap();
            assert_eq!(serde_json::from_str::<NetConfig>(&json).unwrap(), c);
        }
        assert!(matches!(NetConfig::preset("huge"), Err(NetError::UnknownPreset { .. })));
    }

    #[test]
    fn unknown_fields_are_refused() {
        let mut v = serde_json::to_value(NetConfig::paper()).unwrap();
        v["grid"]["cells"] = 3.into();
        assert!(serde_json::from_value::<NetConfig>(v).is_err());
    }

    #[test]
    fn level_geometry_matches_reference() {
        let c = NetConfig::paper();
        let r: Vec<f32> = (0..5).map(|l| c.level_radius_m(l)).collect();
        for (a, b) in r.iter().zip([0.3, 0.6, 1.2, 2.4, 4.8]) {
            assert!((a - b).abs() < 1e-5);
        }
        assert!((c.level_extent_m(0) - 0.144).abs() < 1e-6);
        assert!((c.level_extent_m(4) - 2.304).abs() < 1e-5);
    }
}
