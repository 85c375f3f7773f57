//! Existence queries "is a point within r" on a surface-like cloud (axis-aligned planes at
//! 3 cm spacing, as the maps of annotation), near and far queries, for the radii of the
//! annotation pipeline: the hash grid ([`foresee_morpho::BallIndex`]) against the exact
//! nearest-neighbour query of a kiddo k-d tree (the previous implementation), in one run, one
//! thread, with the answers checked equal.
//!
//! `cargo run --release -p foresee-morpho --example ball_index_bench`
#![allow(clippy::unwrap_used)]

use foresee_morpho::BallIndex;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rand::{RngExt, SeedableRng};
use std::time::Instant;

fn main() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    // a 20 × 15 m floor and four 3 m walls at 3 cm spacing, with 8 mm noise
    let mut pts: Vec<[f32; 3]> = Vec::new();
    let n = |r: &mut rand_chacha::ChaCha8Rng| r.random_range(-0.008..0.008f32);
    for i in 0..667 {
        for j in 0..500 {
            pts.push([i as f32 * 0.03, j as f32 * 0.03, n(&mut rng)]);
        }
    }
    for i in 0..667 {
        for k in 0..100 {
            pts.push([i as f32 * 0.03, n(&mut rng), k as f32 * 0.03]);
            pts.push([i as f32 * 0.03, 15.0 + n(&mut rng), k as f32 * 0.03]);
        }
    }
    for j in 0..500 {
        for k in 0..100 {
            pts.push([n(&mut rng), j as f32 * 0.03, k as f32 * 0.03]);
            pts.push([20.0 + n(&mut rng), j as f32 * 0.03, k as f32 * 0.03]);
        }
    }
    // queries: half near the surfaces (≤ 5 cm), half in the free space (people, clutter)
    let queries: Vec<[f32; 3]> = (0..200_000)
        .map(|k| {
            if k % 2 == 0 {
                let p = pts[rng.random_range(0..pts.len())];
                [p[0] + n(&mut rng) * 6.0, p[1] + n(&mut rng) * 6.0, p[2] + n(&mut rng) * 6.0]
            } else {
                [rng.random_range(1.0..19.0), rng.random_range(1.0..14.0), rng.random_range(0.3..2.0)]
            }
        })
        .collect();
    let tree = ImmutableKdTree::<f32, 3>::new_from_slice(&pts).unwrap();
    // the k-d tree on rotated coordinates (axis-aligned planes defeat its splits)
    let rot = |p: &[f32; 3]| {
        let (c, s) = (0.6f32.cos(), 0.6f32.sin());
        let (c2, s2) = (0.4f32.cos(), 0.4f32.sin());
        let a = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
        [a[0], c2 * a[1] - s2 * a[2], s2 * a[1] + c2 * a[2]]
    };
    let rpts: Vec<[f32; 3]> = pts.iter().map(rot).collect();
    let rtree = ImmutableKdTree::<f32, 3>::new_from_slice(&rpts).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    println!(
        "{} points, {} queries (half near the surfaces, half in free space), one thread",
        pts.len(),
        queries.len()
    );
    println!("{:>6} | {:>9} {:>13} {:>9} | {:>12}", "r (m)", "k-d ns", "rotated k-d ns", "grid ns", "ratio (rot.)");
    for r in [0.06f32, 0.15, 0.2, 0.3, 0.9] {
        let t = Instant::now();
        let kd: Vec<bool> = queries
            .iter()
            .map(|q| tree.query(q).nearest_one::<SquaredEuclidean<f32>>().execute().distance <= r * r)
            .collect();
        let t_kd = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let rkd: Vec<bool> = queries
            .iter()
            .map(|q| rtree.query(&rot(q)).nearest_one::<SquaredEuclidean<f32>>().execute().distance <= r * r)
            .collect();
        let t_rkd = t.elapsed().as_secs_f64();
        let flips = kd.iter().zip(&rkd).filter(|(a, b)| a != b).count();
        let t = Instant::now();
        let idx = BallIndex::new(&pts, r).unwrap();
        let t_build = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let grid = pool.install(|| idx.near(&queries, None, r));
        let t_grid = t.elapsed().as_secs_f64();
        assert_eq!(kd, grid, "answers differ at r = {r}");
        let per = |s: f64| s / queries.len() as f64 * 1e9;
        println!(
            "{r:>6.2} | {:>9.0} {:>13.0} {:>9.0} | {:>5.1} ({:>4.1})   (grid build {:.0} ms; rotation rounding flips {flips})",
            per(t_kd),
            per(t_rkd),
            per(t_grid),
            t_kd / t_grid,
            t_rkd / t_grid,
            t_build * 1e3
        );
    }
}
