//! Mutation fuzzing with proptest (cargo-fuzz needs nightly): valid files of every format
//! get random byte flips, truncations, insertions, deletions and header-token edits; the
//! reader must return `Ok` or `Err`, never panic, and never decode more than a small
//! multiple of the input size.
//!
//! Default case count keeps this test well under 5 s in release; for a long run:
//! `PROPTEST_CASES=200000 cargo test --release -p foresee-io --test ply_fuzz`.
#![allow(clippy::unwrap_used)]

use foresee_core::{Label, PointCloud, SimCategory};
use foresee_io::ply::{self, Column, ListColumn, PlyFormat, PlyView, ScalarType, Table};
use proptest::prelude::*;
use std::sync::OnceLock;

fn seeds() -> &'static [Vec<u8>] {
    static SEEDS: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    SEEDS.get_or_init(|| {
        let mut seeds = Vec::new();
        let n = 6;
        let cloud = PointCloud {
            x: (0..n).map(|i| i as f32).collect(),
            y: vec![0.5; n],
            z: vec![-1.0; n],
            intensity: Some(vec![3.0; n]),
            ring: Some((0..n as u16).collect()),
            time_s: Some(vec![0.01; n]),
            label: Some(vec![Label::Ground; n]),
            category: Some(vec![SimCategory::Wall; n]),
            normal: None,
            score: Some(vec![0.9; n]),
        };
        let mesh = [
            Table::new("vertex", 3)
                .with_column("x", vec![0.0f32, 1.0, 2.0])
                .with_column("y", vec![0.0f64, 1.0, 2.0])
                .with_column("z", vec![0.0f32; 3]),
            Table::new("face", 2)
                .with_column("flags", vec![1u16, 2])
                .with_list("vertex_indices", ListColumn::from_rows(ScalarType::U8, &[vec![0i32, 1, 2], vec![2, 1]]))
                .with_list("w", ListColumn::from_rows(ScalarType::I8, &[vec![0.5f64], vec![]])),
            Table::new("other", 2).with_column("c", vec![-1i8, 1]).with_column("u", vec![7u32, 8]),
        ];
        let views: Vec<_> = mesh.iter().map(Table::view).collect();
        for format in PlyFormat::ALL {
            seeds.push(ply::cloud_to_vec(&cloud, format).unwrap());
            seeds.push(ply::write_ply_to_vec(format, &["c1"], &views).unwrap());
        }
        for name in ["scalars_le", "aliases_ascii", "mesh_be", "loc_pose_ascii", "frame_be"] {
            let path = format!("{}/tests/data/ply/{name}.ply", env!("CARGO_MANIFEST_DIR"));
            seeds.push(std::fs::read(path).unwrap());
        }
        seeds
    })
}

/// Header tokens to substitute: counts (huge, negative, zero), types, keywords, formats.
const TOKENS: &[&str] = &[
    "0",
    "1",
    "7",
    "-1",
    "1000000000000",
    "18446744073709551615",
    "4294967296",
    "list",
    "char",
    "uchar",
    "int",
    "uint",
    "float",
    "double",
    "float16",
    "vertex",
    "face",
    "element",
    "property",
    "end_header",
    "ascii",
    "binary_little_endian",
    "binary_big_endian",
    "1.0",
    "x",
    "",
    "comment",
];

#[derive(Clone, Debug)]
enum Mutation {
    Flip { at: Pos, bit: u8 },
    Set { at: Pos, byte: u8 },
    Truncate { at: Pos },
    Insert { at: Pos, bytes: Vec<u8> },
    Remove { at: Pos, len: usize },
    HeaderToken { line: usize, token: usize, with: usize },
}

/// A byte position: anywhere, or (half the time) inside the data after the header, where
/// most mutations would otherwise just break the header text.
#[derive(Clone, Copy, Debug)]
struct Pos {
    at: usize,
    in_data: bool,
}

impl Pos {
    /// The position in `data` (`extra` = 1 allows the end).
    fn resolve(self, data: &[u8], extra: usize) -> usize {
        let start = if self.in_data { header_end(data).min(data.len()) } else { 0 };
        start + self.at % (data.len() - start + extra).max(1)
    }
}

fn header_end(data: &[u8]) -> usize {
    data.windows(11).position(|w| w == b"end_header\n").map_or(0, |p| p + 11)
}

fn pos() -> impl Strategy<Value = Pos> {
    (any::<usize>(), any::<bool>()).prop_map(|(at, in_data)| Pos { at, in_data })
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (pos(), 0u8..8).prop_map(|(at, bit)| Mutation::Flip { at, bit }),
        (pos(), any::<u8>()).prop_map(|(at, byte)| Mutation::Set { at, byte }),
        pos().prop_map(|at| Mutation::Truncate { at }),
        (pos(), prop::collection::vec(any::<u8>(), 1..16)).prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
        (pos(), 1usize..32).prop_map(|(at, len)| Mutation::Remove { at, len }),
        (any::<usize>(), any::<usize>(), any::<usize>()).prop_map(|(line, token, with)| Mutation::HeaderToken {
            line,
            token,
            with
        }),
    ]
}

fn apply(data: &mut Vec<u8>, m: &Mutation) {
    match m {
        Mutation::Flip { at, bit } => {
            let at = at.resolve(data, 0);
            if let Some(b) = data.get_mut(at) {
                *b ^= 1 << bit;
            }
        }
        Mutation::Set { at, byte } => {
            let at = at.resolve(data, 0);
            if let Some(b) = data.get_mut(at) {
                *b = *byte;
            }
        }
        Mutation::Truncate { at } => data.truncate(at.resolve(data, 0)),
        Mutation::Insert { at, bytes } => {
            let at = at.resolve(data, 1);
            data.splice(at..at, bytes.iter().copied());
        }
        Mutation::Remove { at, len } => {
            let at = at.resolve(data, 0);
            let end = (at + len).min(data.len());
            if at < end {
                data.drain(at..end);
            }
        }
        Mutation::HeaderToken { line, token, with } => {
            let end = header_end(data);
            let Ok(text) = std::str::from_utf8(&data[..end]) else { return };
            let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
            let k = line % lines.len().max(1);
            if let Some(l) = lines.get_mut(k) {
                let mut toks: Vec<&str> = l.split(' ').collect();
                let t = token % toks.len().max(1);
                if let Some(slot) = toks.get_mut(t) {
                    *slot = TOKENS[with % TOKENS.len()];
                }
                *l = toks.join(" ");
            }
            let mut out = lines.join("\n").into_bytes();
            out.push(b'\n');
            out.extend_from_slice(&data[end..]);
            *data = out;
        }
    }
}

fn decoded_bytes(t: &Table) -> usize {
    let col = |c: &Column| c.len() * c.scalar_type().size();
    t.columns.iter().map(|(_, c)| col(c)).sum::<usize>()
        + t.lists.iter().map(|(_, l)| col(&l.values) + l.offsets.len() * 8).sum::<usize>()
}

/// Everything a caller may do with untrusted bytes; only checks that nothing panics and
/// that outputs are bounded by the input size.
fn exercise(data: &[u8]) {
    let bound = 16 * data.len() + 4096;
    let _ = ply::parse_header(data);
    let _ = ply::parse_cloud(data);
    let Ok(view) = PlyView::parse(data) else { return };
    let _ = view.read("vertex", &["x", "y", "z"]);
    let _ = view.read_with("face", &[], &["vertex_indices", "flags"]);
    if let Ok(tables) = view.read_all() {
        let total: usize = tables.iter().map(decoded_bytes).sum();
        assert!(total <= bound, "decoded {total} bytes from {} input bytes", data.len());
        // What we read, we can write and read back identically (names permitting).
        let views: Vec<_> = tables.iter().map(Table::view).collect();
        if let Ok(bytes) = ply::write_ply_to_vec(view.header().format, &[], &views) {
            let again = PlyView::parse(&bytes).unwrap().read_all().unwrap();
            assert_eq!(again.len(), tables.len());
            for (a, b) in tables.iter().zip(&again) {
                assert_eq!(a.len, b.len);
                assert_eq!(a.columns.len(), b.columns.len());
                assert_eq!(a.lists.len(), b.lists.len());
            }
        }
    }
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]
    #[test]
    fn mutated_files_never_panic(seed in any::<prop::sample::Index>(), mutations in prop::collection::vec(mutation(), 1..6)) {
        let seeds = seeds();
        let mut data = seed.get(seeds).clone();
        for m in &mutations {
            apply(&mut data, m);
        }
        exercise(&data);
    }
}

#[test]
fn seeds_are_valid() {
    for (i, s) in seeds().iter().enumerate() {
        assert!(PlyView::parse(s).unwrap().read_all().is_ok(), "seed {i}");
    }
}

/// The mutations reach deep: across a fixed sample, many error variants occur, and some
/// mutated files still parse.
#[test]
fn mutations_reach_many_error_classes() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::{Config, TestRng, TestRunner};
    let mut runner =
        TestRunner::new_with_rng(Config::default(), TestRng::deterministic_rng(Config::default().rng_algorithm));
    let strategy = (any::<prop::sample::Index>(), prop::collection::vec(mutation(), 1..4));
    let mut outcomes = std::collections::BTreeMap::<String, usize>::new();
    for _ in 0..3000 {
        let (seed, mutations) = strategy.new_tree(&mut runner).unwrap().current();
        let mut data = seed.get(seeds()).clone();
        for m in &mutations {
            apply(&mut data, m);
        }
        let outcome = match PlyView::parse(&data).and_then(|v| v.read_all()) {
            Ok(_) => "Ok".to_string(),
            Err(e) => format!("{e:?}").split([' ', '{']).next().unwrap_or_default().to_string(),
        };
        *outcomes.entry(outcome).or_default() += 1;
    }
    eprintln!("{outcomes:?}");
    assert!(outcomes.get("Ok").is_some_and(|&n| n > 100), "{outcomes:?}");
    assert!(outcomes.len() >= 9, "{outcomes:?}");
}
