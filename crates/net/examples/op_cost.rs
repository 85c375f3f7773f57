//! Forward+backward cost of the 2D building blocks on the CPU backend (one 95 × 95 map at
//! the `cpu` preset's widths): burn's `Conv2d` and `BatchNorm` against the row layout of
//! `foresee_net::unet` (matrix-product convolutions, row batch norm), and one ResNet block
//! both ways, all in one process.
//!
//! `cargo run --release -p foresee-net --example op_cost`

use burn::nn::conv::Conv2dConfig;
use burn::nn::{BatchNormConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::Distribution;
use burn::tensor::activation::leaky_relu;
use foresee_net::layers::{ConvCl, Gathers, Map, Resnet2d, batch_norm_rows};

fn time(reps: usize, f: impl FnMut()) -> f64 {
    foresee_core::bench::median_ms(reps, f)
}

fn main() {
    let d = Device::flex().autodiff();
    let (b, h) = (1, 95);
    let n = b * h * h;
    let reps = 7;
    let g = Gathers::new(b, &[((h, h), 1)], &d);
    let leaf4 = |c: usize| Tensor::<4>::random([b, c, h, h], Distribution::Default, &d).require_grad();
    let leaf2 = |c: usize| Tensor::<2>::random([n, c], Distribution::Default, &d).require_grad();
    for (ci, co, k) in [(32, 8, 1), (8, 8, 3), (8, 32, 1)] {
        let (x, rows) = (leaf4(ci), leaf2(ci));
        let p = k / 2;
        let conv = Conv2dConfig::new([ci, co], [k, k])
            .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
            .with_bias(false)
            .init(&d);
        let ours = ConvCl::new(ci, co, k, 1, &d);
        let t_burn = time(reps, || {
            let _ = conv.forward(x.clone()).sum().backward();
        });
        let t_ours = time(reps, || {
            let _ = ours.forward(&Map { x: rows.clone(), b, h, w: h }, &g).x.sum().backward();
        });
        println!(
            "conv {k}×{k} {ci:>2}→{co:<2} fwd+bwd: burn Conv2d {t_burn:6.2} ms | rows + matrix product {t_ours:6.2} ms (×{:.1})",
            t_burn / t_ours
        );
    }
    let (x, rows) = (leaf4(32), leaf2(32));
    let bn = BatchNormConfig::new(32).init(&d);
    let t_burn = time(reps, || {
        let _ = bn.forward(x.clone()).sum().backward();
    });
    let t_ours = time(reps, || {
        let _ = batch_norm_rows(&bn, rows.clone()).sum().backward();
    });
    println!("batch norm 32 ch fwd+bwd: burn BatchNorm (NCHW) {t_burn:6.2} ms | rows {t_ours:6.2} ms");
    let t = time(reps, || {
        let _ = leaky_relu(rows.clone(), 0.1).sum().backward();
    });
    println!("leaky relu 32 ch fwd+bwd: {t:.2} ms");
    let block = Resnet2d::new(32, 32, 1, 0.1, 0.1, &d);
    let fw = time(reps, || {
        let _ = block.forward(&Map { x: rows.clone(), b, h, w: h }, &g).x.sum().into_scalar::<f32>();
    });
    let fb = time(reps, || {
        let _ = block.forward(&Map { x: rows.clone(), b, h, w: h }, &g).x.sum().backward();
    });
    println!("one propagation ResNet block (32 ch, rows): forward {fw:.2} ms, fwd+bwd {fb:.2} ms");
}
