//! The layer table: each layer's output and trainable parameter count (ref §3.2 "Parameter
//! count").
//!
//! # The `paper` total: 18,870,594, not 18,870,726
//!
//! The reference reports 18,885,450 trainable parameters (PyTorch `requires_grad` count). Its
//! per-module numbers are reproduced exactly if every `BatchNormBlock` wrapper of the 3D network
//! holds **3·C** parameters: a `BatchNorm1d` (γ, β = 2·C) *and* a `bias` (C). Which of the two is
//! used depends on `use_bn`:
//!
//! * the 33 wrappers with batch norm (all `simple`/`resnetb`/decoder unaries) use γ, β; their
//!   `bias` is dead: Σ C = **14,592** unused parameters;
//! * the 2 head wrappers (`head_mlp` 128, `head_softmax` 4) have `use_bn = False` ("no BN, so a
//!   bias is added", ref §3.2): they *use* the bias and leave γ, β dead: 2·132 = **264** unused.
//!
//! The brief's 18,870,726 = 18,885,450 − 14,724 subtracts the bias of all 35 wrappers (14,592 +
//! 132), i.e. it removes the two heads' biases, which are used, and keeps their batch-norm γ, β,
//! which are not. Counting only what the forward pass uses gives 18,885,450 − 14,592 − 264 =
//! **18,870,594** = 18,870,726 − 132, which is what this implementation has: the heads are
//! `Linear` with bias (128·128 + 128 = 16,512 and 128·4 + 4 = 516, against the reference's
//! module counts 16,768 and 524). Every other module matches the reference's count minus its
//! dead biases: encoder 12,145,600 − 12,672, decoder 4,175,488 − 1,920, U-Net 1,107,456,
//! init/merge heads 387 each, propagation 1,423,360, future heads 15,480.

use std::fmt;

use burn::module::Module;
use burn::prelude::*;

use crate::backbone::encoder_channels;
use crate::config::NetConfig;
use crate::error::Result;
use crate::model::SogmNet;

/// One row: a layer, its output and its trainable parameters.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LayerRow {
    /// Module path, e.g. `backbone.encoder.3 resnetb_strided L1→L2`.
    pub name: String,
    /// Output shape (`N_l` = points of level l, B = batch).
    pub output: String,
    /// Trainable parameters (batch-norm running statistics excluded).
    pub params: usize,
}

/// All layers of a network, with group subtotals in the reference's module split.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LayerTable {
    /// The preset the table describes.
    pub preset: String,
    /// Per-layer rows, in forward order.
    pub rows: Vec<LayerRow>,
    /// `(group, params)` in the reference's split (encoder, decoder, head_mlp, …).
    pub groups: Vec<(String, usize)>,
    /// Sum of all rows.
    pub total: usize,
}

/// The layer table of a named preset (builds the model on the flex CPU device).
pub fn info(preset: &str) -> Result<LayerTable> {
    info_for(&NetConfig::preset(preset)?)
}

/// The layer table of any config.
pub fn info_for(config: &NetConfig) -> Result<LayerTable> {
    let model = config.init(&Device::flex())?;
    Ok(model.layer_table())
}

impl SogmNet {
    /// This network's layer table.
    pub fn layer_table(&self) -> LayerTable {
        let c = &self.config;
        let mut t = TableBuilder::default();
        let plan = encoder_channels(c);
        for (b, block) in self.backbone.encoder.iter().enumerate() {
            let (kind, level) = match b {
                0 => ("simple L0".to_string(), 0),
                _ if b % 2 == 1 => (format!("resnetb_strided L{}→L{}", b / 2, b / 2 + 1), b / 2 + 1),
                _ => (format!("resnetb L{}", b / 2), b / 2),
            };
            t.row(
                "encoder",
                format!("backbone.encoder.{b} {kind}"),
                format!("[N{level}, {}]", plan[b].1),
                block.trainable_params(),
            );
        }
        let nl = c.backbone.num_levels;
        for (d, u) in self.backbone.decoder.iter().enumerate() {
            let l = nl - 2 - d;
            let out = u.linear.weight.shape().dims::<2>()[1];
            t.row(
                "decoder",
                format!("backbone.decoder.{d} upsample→L{l} + unary"),
                format!("[N{l}, {out}]"),
                u.trainable_params(),
            );
        }
        let f = c.backbone.first_features_dim;
        t.row("head_mlp", "backbone.head_mlp".into(), format!("[N0, {f}]"), self.backbone.head_mlp.trainable_params());
        let k = c.backbone.num_classes;
        t.row(
            "head_softmax",
            "backbone.head_softmax".into(),
            format!("[N0, {k}]"),
            self.backbone.head_softmax.trainable_params(),
        );
        let mut size = c.grid.size_cells;
        t.row("projection", "projection (max-pool, no parameters)".into(), format!("[B, {f}, {size}, {size}]"), 0);
        for (l, level) in self.unet.levels.iter().enumerate() {
            if l > 0 {
                size = (size - 1) / 2 + 1;
            }
            for (r, block) in level.iter().enumerate() {
                let ch = c.unet.channels[l];
                t.row(
                    "initial_net",
                    format!("unet.levels.{l}.{r} resnet2d"),
                    format!("[B, {ch}, {size}, {size}]"),
                    block.trainable_params(),
                );
            }
        }
        let mut sizes = vec![c.grid.size_cells];
        for _ in 1..c.unet.channels.len() {
            let s = sizes[sizes.len() - 1];
            sizes.push((s - 1) / 2 + 1);
        }
        for (d, u) in self.unet.decoder.iter().enumerate() {
            let l = c.unet.channels.len() - 2 - d;
            let (ch, s) = (c.unet.channels[l], sizes[l]);
            let p = u.conv.num_params() + crate::backbone::bn_trainable(&u.bn);
            t.row("initial_net", format!("unet.decoder.{d} upsample→{s} + unary2d"), format!("[B, {ch}, {s}, {s}]"), p);
        }
        let (g, cls) = (c.grid.size_cells, c.propagation.num_classes);
        let grid_out = format!("[B, {cls}, {g}, {g}]");
        t.row("init_head", "init_head".into(), grid_out.clone(), self.init_head.num_params());
        t.row("merge_head", "merge_head".into(), grid_out.clone(), self.merge_head.num_params());
        let c0 = c.unet.channels[0];
        for (k, (p, h)) in self.propagation.iter().zip(&self.future_heads).enumerate() {
            t.row("prop_net", format!("propagation.{k}"), format!("[B, {c0}, {g}, {g}]"), p.trainable_params());
            t.row(
                "head_softmax_2D",
                format!("future_heads.{k} (t = {:.1} s)", (k + 1) as f32 * c.propagation.dt_s),
                grid_out.clone(),
                h.num_params(),
            );
        }
        LayerTable {
            preset: c.preset.clone(),
            total: t.rows.iter().map(|r| r.params).sum(),
            rows: t.rows,
            groups: t.groups,
        }
    }
}

#[derive(Default)]
struct TableBuilder {
    rows: Vec<LayerRow>,
    groups: Vec<(String, usize)>,
}

impl TableBuilder {
    fn row(&mut self, group: &str, name: String, output: String, params: usize) {
        match self.groups.iter_mut().find(|(g, _)| g == group) {
            Some((_, n)) => *n += params,
            None => self.groups.push((group.to_string(), params)),
        }
        self.rows.push(LayerRow { name, output, params });
    }
}

impl fmt::Display for LayerTable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "preset `{}`", self.preset)?;
        writeln!(f, "{:<46} {:<22} {:>12}", "layer", "output", "params")?;
        for r in &self.rows {
            writeln!(f, "{:<46} {:<22} {:>12}", r.name, r.output, r.params)?;
        }
        writeln!(f, "{:-<82}", "")?;
        for (g, n) in &self.groups {
            writeln!(f, "{:<69} {:>12}", g, n)?;
        }
        writeln!(f, "{:<69} {:>12}", "total", self.total)
    }
}
