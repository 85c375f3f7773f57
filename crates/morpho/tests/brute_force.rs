//! Point and raster morphology against brute-force O(n·m) implementations, plus the algebraic
//! properties (duality, extensivity, idempotence) on seeded random data.
#![allow(clippy::unwrap_used)]

use foresee_morpho::{Raster, Selection, closing, closing_masked, dilation, erosion, opening, opening_masked, within};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn cloud<const K: usize>(rng: &mut ChaCha8Rng, n: usize, extent: f32) -> Vec<[f32; K]> {
    (0..n).map(|_| std::array::from_fn(|_| rng.random_range(0.0..extent))).collect()
}

/// Clustered clouds, so that the operators have something to do at every radius.
fn blobs<const K: usize>(rng: &mut ChaCha8Rng, n: usize, extent: f32, spread: f32) -> Vec<[f32; K]> {
    let centres: Vec<[f32; K]> = cloud(rng, 6, extent);
    (0..n)
        .map(|i| {
            let c = centres[i % centres.len()];
            std::array::from_fn(|a| c[a] + rng.random_range(-spread..spread))
        })
        .collect()
}

fn brute_within<const K: usize>(x: &[[f32; K]], y: &[[f32; K]], r: f32) -> Vec<bool> {
    x.iter().map(|p| y.iter().any(|q| (0..K).map(|a| (p[a] - q[a]) * (p[a] - q[a])).sum::<f32>() <= r * r)).collect()
}

fn pick<const K: usize>(pts: &[[f32; K]], mask: &[bool], keep: bool) -> Vec<[f32; K]> {
    pts.iter().zip(mask).filter(|(_, m)| **m == keep).map(|(p, _)| *p).collect()
}

fn brute_closing<const K: usize>(a: &[[f32; K]], b: &[[f32; K]], rd: f32, re: f32) -> Selection {
    let b_gain = brute_within(b, a, rd);
    let rem = pick(b, &b_gain, false);
    let a_lost = brute_within(a, &rem, re);
    let b_lost = brute_within(b, &rem, re);
    Selection {
        positive: a_lost.iter().map(|l| !l).collect(),
        negative: b_gain.iter().zip(&b_lost).map(|(g, l)| *g && !l).collect(),
    }
}

fn brute_opening<const K: usize>(a: &[[f32; K]], b: &[[f32; K]], re: f32, rd: f32) -> Selection {
    let a_lost = brute_within(a, b, re);
    let surv = pick(a, &a_lost, false);
    let a_back = brute_within(a, &surv, rd);
    Selection {
        positive: a_lost.iter().zip(&a_back).map(|(l, b)| !l || *b).collect(),
        negative: brute_within(b, &surv, rd),
    }
}

fn differential<const K: usize>(seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let a: Vec<[f32; K]> = blobs(&mut rng, 700, 5.0, 0.8);
    let b: Vec<[f32; K]> = blobs(&mut rng, 500, 5.0, 0.8);
    for r in [0.0f32, 0.05, 0.2, 0.5, 1.3] {
        assert_eq!(within(&a, &b, r).unwrap(), brute_within(&a, &b, r), "within K={K} r={r}");
        let d = dilation(&a, &b, r).unwrap();
        assert_eq!(d.negative, brute_within(&b, &a, r));
        assert!(d.positive.iter().all(|v| *v));
        let e = erosion(&a, &b, r).unwrap();
        assert_eq!(e.positive, brute_within(&a, &b, r).iter().map(|v| !v).collect::<Vec<_>>());
        assert!(e.negative.iter().all(|v| !v));
        for (r1, r2) in [(r, r), (r, 0.9 * r), (r, 1.5 * r)] {
            assert_eq!(closing(&a, &b, r1, r2).unwrap(), brute_closing(&a, &b, r1, r2), "closing K={K} {r1} {r2}");
            assert_eq!(opening(&a, &b, r1, r2).unwrap(), brute_opening(&a, &b, r1, r2), "opening K={K} {r1} {r2}");
        }
    }
}

#[test]
fn point_ops_match_brute_force_3d() {
    differential::<3>(1);
    differential::<3>(2);
}

#[test]
fn point_ops_match_brute_force_2d_and_2d_plus_time() {
    differential::<2>(3);
    differential::<3>(4); // (x, y, t)
}

/// Re-partitions A ∪ B by a selection: (new positives, new negatives).
fn apply<const K: usize>(a: &[[f32; K]], b: &[[f32; K]], s: &Selection) -> (Vec<[f32; K]>, Vec<[f32; K]>) {
    let mut pos = pick(a, &s.positive, true);
    pos.extend(pick(b, &s.negative, true));
    let mut neg = pick(a, &s.positive, false);
    neg.extend(pick(b, &s.negative, false));
    pos.sort_by(|p, q| p.partial_cmp(q).unwrap());
    neg.sort_by(|p, q| p.partial_cmp(q).unwrap());
    (pos, neg)
}

#[test]
fn point_ops_properties() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let a: Vec<[f32; 3]> = blobs(&mut rng, 800, 6.0, 1.0);
    let b: Vec<[f32; 3]> = blobs(&mut rng, 800, 6.0, 1.0);
    for r in [0.1f32, 0.3, 0.8] {
        // Closing is extensive and opening anti-extensive when erode ≤ dilate (resp. dilate ≤ erode).
        let c = closing(&a, &b, r, 0.9 * r).unwrap();
        assert!(c.positive.iter().all(|v| *v), "closing keeps every positive");
        let o = opening(&a, &b, r, 0.9 * r).unwrap();
        assert!(o.negative.iter().all(|v| !v), "opening adds no negative");
        // Ordering: E ⊆ O ⊆ A ⊆ C ⊆ D.
        let d = dilation(&a, &b, r).unwrap();
        let e = erosion(&a, &b, r).unwrap();
        let c = closing(&a, &b, r, r).unwrap();
        let o = opening(&a, &b, r, r).unwrap();
        assert!(e.positive.iter().zip(&o.positive).all(|(e, o)| !e || *o));
        assert!(c.negative.iter().zip(&d.negative).all(|(c, d)| !c || *d));
        // Duality: closing(A, B) is the complement of opening(B, A), for any radii.
        for (r1, r2) in [(r, r), (r, 0.7 * r), (r, 1.4 * r)] {
            let c = closing(&a, &b, r1, r2).unwrap();
            let o = opening(&b, &a, r1, r2).unwrap();
            assert!(c.positive.iter().zip(&o.negative).all(|(c, o)| c != o));
            assert!(c.negative.iter().zip(&o.positive).all(|(c, o)| c != o));
        }
        // Idempotence (equal radii): applying twice changes nothing.
        let (pa, pb) = apply(&a, &b, &o);
        let (qa, qb) = apply(&pa, &pb, &opening(&pa, &pb, r, r).unwrap());
        assert_eq!((pa, pb), (qa, qb), "opening is idempotent, r={r}");
        let (pa, pb) = apply(&a, &b, &c);
        let (qa, qb) = apply(&pa, &pb, &closing(&pa, &pb, r, r).unwrap());
        assert_eq!((pa, pb), (qa, qb), "closing is idempotent, r={r}");
    }
}

#[test]
fn masked_variants_and_errors() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let pts: Vec<[f32; 3]> = blobs(&mut rng, 900, 4.0, 0.7);
    let label: Vec<u8> = (0..pts.len()).map(|_| rng.random_range(0..3u8)).collect();
    let pos: Vec<bool> = label.iter().map(|l| *l == 1).collect();
    let neg: Vec<bool> = label.iter().map(|l| *l == 2).collect();
    let (a, b) = (pick(&pts, &pos, true), pick(&pts, &neg, true));
    let full = closing(&a, &b, 0.3, 0.25).unwrap();
    let masked = closing_masked(&pts, &pos, &neg, 0.3, 0.25).unwrap();
    let (mut ia, mut ib) = (0, 0);
    for i in 0..pts.len() {
        match label[i] {
            1 => {
                assert_eq!(masked[i], full.positive[ia]);
                ia += 1;
            }
            2 => {
                assert_eq!(masked[i], full.negative[ib]);
                ib += 1;
            }
            _ => assert!(!masked[i], "points in neither set stay out"),
        }
    }
    let om = opening_masked(&pts, &pos, &neg, 0.3, 0.27).unwrap();
    assert_eq!(om.iter().filter(|v| **v).count(), {
        let o = opening(&a, &b, 0.3, 0.27).unwrap();
        o.positive.iter().chain(&o.negative).filter(|v| **v).count()
    });
    // Empty sets.
    let none: Vec<[f32; 3]> = Vec::new();
    assert_eq!(within(&a, &none, 1.0).unwrap(), vec![false; a.len()]);
    assert_eq!(closing(&none, &b, 1.0, 1.0).unwrap().negative, vec![false; b.len()]);
    // Errors name the culprit.
    assert!(within(&a, &b, -1.0).unwrap_err().to_string().contains("'r'"));
    assert!(closing(&a, &b, f32::NAN, 0.1).unwrap_err().to_string().contains("dilate_r"));
    let mut bad = a.clone();
    bad[3][1] = f32::INFINITY;
    assert!(opening(&bad, &b, 0.1, 0.1).unwrap_err().to_string().contains("positive point 3"));
    assert!(closing_masked(&pts, &pos[1..], &neg, 0.1, 0.1).is_err());
    let both = vec![true; pts.len()];
    assert!(closing_masked(&pts, &both, &both, 0.1, 0.1).unwrap_err().to_string().contains("both"));
}

fn random_raster(rng: &mut ChaCha8Rng, w: usize, h: usize, density: f64) -> Raster {
    Raster::from_data(w, h, (0..w * h).map(|_| rng.random_bool(density)).collect()).unwrap()
}

fn disk(r: f32) -> Vec<(isize, isize)> {
    let k = r.floor() as isize;
    let mut v = Vec::new();
    for dy in -k..=k {
        for dx in -k..=k {
            if ((dx * dx + dy * dy) as f32) <= r * r {
                v.push((dx, dy));
            }
        }
    }
    v
}

fn brute_dilate(x: &Raster, r: f32) -> Raster {
    let d = disk(r);
    let mut out = Raster::new(x.w, x.h);
    for y in 0..x.h {
        for xx in 0..x.w {
            let hit = d.iter().any(|&(dx, dy)| {
                let (a, b) = (xx as isize + dx, y as isize + dy);
                a >= 0 && b >= 0 && (a as usize) < x.w && (b as usize) < x.h && x.get(a as usize, b as usize)
            });
            out.set(xx, y, hit);
        }
    }
    out
}

fn brute_erode(x: &Raster, r: f32) -> Raster {
    let d = disk(r);
    let mut out = Raster::new(x.w, x.h);
    for y in 0..x.h {
        for xx in 0..x.w {
            let all = d.iter().all(|&(dx, dy)| {
                let (a, b) = (xx as isize + dx, y as isize + dy);
                // Outside the raster counts as foreground.
                !(a >= 0 && b >= 0 && (a as usize) < x.w && (b as usize) < x.h) || x.get(a as usize, b as usize)
            });
            out.set(xx, y, all);
        }
    }
    out
}

fn subset(a: &Raster, b: &Raster) -> bool {
    a.data.iter().zip(&b.data).all(|(x, y)| !x || *y)
}

#[test]
fn raster_ops_match_brute_force_and_properties() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for (w, h, density) in [(37, 23, 0.05), (64, 48, 0.3), (20, 31, 0.7), (1, 9, 0.5)] {
        let x = random_raster(&mut rng, w, h, density);
        for r in [0.0f32, 1.0, 1.5, 2.0, 3.2, 4.7] {
            let d = x.dilate(r);
            let e = x.erode(r);
            assert_eq!(d, brute_dilate(&x, r), "dilate {w}x{h} r={r}");
            assert_eq!(e, brute_erode(&x, r), "erode {w}x{h} r={r}");
            assert_eq!(x.close(r), brute_erode(&brute_dilate(&x, r), r));
            assert_eq!(x.open(r), brute_dilate(&brute_erode(&x, r), r));
            let (c, o) = (x.close(r), x.open(r));
            assert!(subset(&x, &c) && subset(&o, &x) && subset(&e, &o) && subset(&c, &d));
            assert_eq!(c.close(r), c, "closing is idempotent");
            assert_eq!(o.open(r), o, "opening is idempotent");
            assert_eq!(x.not().dilate(r).not(), e, "duality");
        }
    }
    // Pepper noise: an isolated pixel disappears under the reference's opening (2 px), a blob stays.
    let mut x = Raster::new(40, 40);
    x.set(5, 5, true);
    for y in 20..30 {
        for xx in 20..30 {
            x.set(xx, y, true);
        }
    }
    let cleaned = x.close(3.2).open(2.0).dilate(3.2);
    assert!(!cleaned.get(5, 5) && cleaned.get(25, 25));
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let a: Vec<[f32; 3]> = blobs(&mut rng, 5000, 8.0, 1.5);
    let b: Vec<[f32; 3]> = blobs(&mut rng, 5000, 8.0, 1.5);
    let x = random_raster(&mut rng, 200, 150, 0.2);
    let with = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            (closing(&a, &b, 0.4, 0.35).unwrap(), opening(&a, &b, 0.3, 0.27).unwrap(), x.close(3.2).open(2.0))
        })
    };
    assert_eq!(with(1), with(2));
}
