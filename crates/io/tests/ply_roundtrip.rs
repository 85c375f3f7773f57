//! Write → read round trips: every scalar type in every format, several elements, lists
//! read and skipped, random tables (proptest), point clouds.
#![allow(clippy::unwrap_used)]

use foresee_core::{Label, PointCloud, SimCategory};
use foresee_io::ply::{self, Column, ListColumn, PlyFormat, PlyView, ScalarType, Table};
use proptest::prelude::*;

/// Column equality where two NaNs are equal (PLY stores NaN; `PartialEq` says NaN != NaN).
fn same_column(a: &Column, b: &Column) -> bool {
    match (a, b) {
        (Column::F32(a), Column::F32(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
        }
        (Column::F64(a), Column::F64(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
        }
        _ => a == b,
    }
}

fn same_table(a: &Table, b: &Table) -> bool {
    a.element == b.element
        && a.len == b.len
        && a.columns.len() == b.columns.len()
        && a.columns.iter().zip(&b.columns).all(|((na, ca), (nb, cb))| na == nb && same_column(ca, cb))
        && a.lists.len() == b.lists.len()
        && a.lists.iter().zip(&b.lists).all(|((na, la), (nb, lb))| {
            na == nb
                && la.count_type == lb.count_type
                && la.offsets == lb.offsets
                && same_column(&la.values, &lb.values)
        })
}

fn extremes() -> Table {
    Table::new("scalars", 4)
        .with_column("c", vec![i8::MIN, -1, 0, i8::MAX])
        .with_column("uc", vec![0u8, 1, 254, u8::MAX])
        .with_column("s", vec![i16::MIN, -1, 0, i16::MAX])
        .with_column("us", vec![0u16, 1, 65534, u16::MAX])
        .with_column("i", vec![i32::MIN, -1, 0, i32::MAX])
        .with_column("ui", vec![0u32, 1, u32::MAX - 1, u32::MAX])
        .with_column("f", vec![f32::MIN_POSITIVE, -0.0, f32::MAX, 1e-40])
        .with_column("d", vec![f64::MIN_POSITIVE, -1.0 / 3.0, f64::MAX, f64::INFINITY])
}

fn lists() -> Table {
    let rows_i8: Vec<Vec<i8>> = vec![vec![-1, 2], vec![], vec![i8::MIN, 0, i8::MAX]];
    let rows_f64: Vec<Vec<f64>> = vec![vec![0.5], vec![1e-300, -2.0], vec![]];
    let rows_u32: Vec<Vec<u32>> = vec![vec![u32::MAX; 3], vec![1], vec![0, 2]];
    Table::new("face", 3)
        .with_column("red", vec![1u8, 2, 3])
        .with_column("weight", vec![0.25f32, 0.5, 0.75])
        .with_list("a", ListColumn::from_rows(ScalarType::U8, &rows_i8))
        .with_list("b", ListColumn::from_rows(ScalarType::I32, &rows_f64))
        .with_list("c", ListColumn::from_rows(ScalarType::U16, &rows_u32))
}

#[test]
fn every_type_every_format_several_elements() {
    let empty = Table::new("empty", 0).with_column("v", Vec::<f64>::new());
    let tables = [extremes(), lists(), empty];
    let views: Vec<_> = tables.iter().map(Table::view).collect();
    let dir = tempfile::tempdir().unwrap();
    for format in PlyFormat::ALL {
        let bytes = ply::write_ply_to_vec(format, &["a comment", ""], &views).unwrap();
        let view = PlyView::parse(&bytes).unwrap();
        assert_eq!(view.header().format, format);
        assert_eq!(view.header().comments, vec!["a comment", ""]);
        let back = view.read_all().unwrap();
        assert_eq!(back.len(), 3);
        for (a, b) in tables.iter().zip(&back) {
            assert!(same_table(a, b), "{format:?}\n{a:?}\n{b:?}");
        }
        // Lists skipped: only the scalars of `face`.
        let face = view.read("face", &["weight"]).unwrap();
        assert!(face.lists.is_empty());
        assert_eq!(face.get("weight"), Some(&Column::F32(vec![0.25, 0.5, 0.75])));
        // A list alone.
        let face = view.read("face", &["b"]).unwrap();
        assert_eq!(face.columns.len(), 0);
        assert_eq!(face.list("b").unwrap().row::<f64>(1), Some(&[1e-300, -2.0][..]));
        // Optional fields.
        let t = view.read_with("scalars", &["i"], &["nope", "d"]).unwrap();
        assert_eq!(t.names().collect::<Vec<_>>(), vec!["i", "d"]);
        // Through a file, atomically written.
        let path = dir.path().join(format!("t_{}.ply", format.name()));
        ply::write_ply(&path, format, &[], &views).unwrap();
        let from_file = ply::read_all(&path).unwrap();
        assert!(tables.iter().zip(&from_file).all(|(a, b)| same_table(a, b)));
        assert_eq!(ply::read_header(&path).unwrap(), *PlyView::parse(&std::fs::read(&path).unwrap()).unwrap().header());
    }
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 3, "no temporary file left: {names:?}");
}

fn full_cloud(n: usize) -> PointCloud {
    let f = |k: f32| (0..n).map(|i| i as f32 * k - 3.0).collect::<Vec<f32>>();
    PointCloud {
        x: f(0.5),
        y: f(-0.25),
        z: f(0.1),
        intensity: Some(f(2.0)),
        ring: Some((0..n).map(|i| (i * 4099 % 65536) as u16).collect()),
        time_s: Some(f(1e-4)),
        label: Some((0..n).map(|i| Label::ALL[i % 5]).collect()),
        category: Some((0..n).map(|i| SimCategory::ALL[i % 7]).collect()),
        normal: Some([f(0.01), f(0.02), f(-0.03)]),
        score: Some(f(0.001)),
    }
}

#[test]
fn clouds_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    for format in PlyFormat::ALL {
        for n in [0, 1, 17, 3000] {
            let cloud = full_cloud(n);
            let path = dir.path().join(format!("c_{n}.ply"));
            ply::write_cloud(&path, &cloud, format).unwrap();
            assert_eq!(ply::read_cloud(&path).unwrap(), cloud, "{format:?} n={n}");
            assert_eq!(ply::parse_cloud(&ply::cloud_to_vec(&cloud, format).unwrap()).unwrap(), cloud);
            // Stored types follow the UTIn3D conventions.
            let header = ply::read_header(&path).unwrap();
            let v = header.element("vertex").unwrap();
            let ty = |f: &str| match v.property(f).unwrap().kind {
                ply::PropertyKind::Scalar(t) => t,
                ply::PropertyKind::List { .. } => panic!("list"),
            };
            for f in ["x", "y", "z", "intensity", "time", "nx", "ny", "nz", "scores"] {
                assert_eq!(ty(f), ScalarType::F32, "{f}");
            }
            for f in ["ring", "classif", "cat"] {
                assert_eq!(ty(f), ScalarType::I32, "{f}");
            }
        }
        let xyz_only = PointCloud { x: vec![1.0], y: vec![2.0], z: vec![3.0], ..Default::default() };
        assert_eq!(ply::parse_cloud(&ply::cloud_to_vec(&xyz_only, format).unwrap()).unwrap(), xyz_only);
    }
}

#[test]
fn doubles_and_other_integer_types_convert() {
    let t = Table::new("vertex", 2)
        .with_column("x", vec![1.0f64, 2.0])
        .with_column("y", vec![0.5f64, 0.25])
        .with_column("z", vec![-1.0f64, 1e10])
        .with_column("intensity", vec![7u8, 200])
        .with_column("ring", vec![3u8, 255])
        .with_column("time", vec![0.1f64, 0.2])
        .with_column("classif", vec![4i8, 0])
        .with_column("cat", vec![6u16, 2]);
    let bytes = ply::write_ply_to_vec(PlyFormat::BinaryBigEndian, &[], &[t.view()]).unwrap();
    let c = ply::parse_cloud(&bytes).unwrap();
    assert_eq!(c.x, vec![1.0, 2.0]);
    assert_eq!(c.z, vec![-1.0, 1e10]);
    assert_eq!(c.intensity, Some(vec![7.0, 200.0]));
    assert_eq!(c.ring, Some(vec![3, 255]));
    assert_eq!(c.time_s, Some(vec![0.1f64 as f32, 0.2f64 as f32]));
    assert_eq!(c.label, Some(vec![Label::Dynamic, Label::Uncertain]));
    assert_eq!(c.category, Some(vec![SimCategory::Door, SimCategory::MovingPerson]));
}

#[test]
fn reader_reuses_its_buffer_across_files() {
    let dir = tempfile::tempdir().unwrap();
    let mut reader = ply::PlyReader::new();
    for n in [1000, 10, 0, 500] {
        let cloud = full_cloud(n);
        let path = dir.path().join(format!("{n}.ply"));
        ply::write_cloud(&path, &cloud, PlyFormat::BinaryLittleEndian).unwrap();
        assert_eq!(reader.read_cloud(&path).unwrap(), cloud);
        assert_eq!(reader.read_element(&path, "vertex", &["ring"]).unwrap().len, n);
    }
}

fn column_strategy(len: usize) -> impl Strategy<Value = Column> {
    let f32s = prop::collection::vec(any::<f32>().prop_map(|v| if v.is_nan() { f32::NAN } else { v }), len);
    let f64s = prop::collection::vec(any::<f64>().prop_map(|v| if v.is_nan() { f64::NAN } else { v }), len);
    prop_oneof![
        prop::collection::vec(any::<i8>(), len).prop_map(Column::I8),
        prop::collection::vec(any::<u8>(), len).prop_map(Column::U8),
        prop::collection::vec(any::<i16>(), len).prop_map(Column::I16),
        prop::collection::vec(any::<u16>(), len).prop_map(Column::U16),
        prop::collection::vec(any::<i32>(), len).prop_map(Column::I32),
        prop::collection::vec(any::<u32>(), len).prop_map(Column::U32),
        f32s.prop_map(Column::F32),
        f64s.prop_map(Column::F64),
    ]
}

fn list_strategy(len: usize) -> impl Strategy<Value = ListColumn> {
    let count =
        prop::sample::select(vec![ScalarType::U8, ScalarType::I8, ScalarType::U16, ScalarType::I32, ScalarType::U32]);
    (count, prop::collection::vec(0usize..5, len)).prop_flat_map(|(count, lens)| {
        let total: usize = lens.iter().sum();
        column_strategy(total).prop_map(move |values| {
            let mut offsets = vec![0];
            for l in &lens {
                offsets.push(offsets.last().unwrap() + l);
            }
            ListColumn { count_type: count, offsets, values }
        })
    })
}

fn table_strategy(index: usize) -> impl Strategy<Value = Table> {
    (0usize..40, 0usize..5, 0usize..3).prop_flat_map(move |(len, ncols, nlists)| {
        (prop::collection::vec(column_strategy(len), ncols), prop::collection::vec(list_strategy(len), nlists))
            .prop_map(move |(cols, lists)| Table {
                element: format!("e{index}"),
                len,
                columns: cols.into_iter().enumerate().map(|(i, c)| (format!("p{i}"), c)).collect(),
                lists: lists.into_iter().enumerate().map(|(i, l)| (format!("l{i}"), l)).collect(),
            })
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]
    #[test]
    fn random_tables_round_trip(
        tables in (table_strategy(0), table_strategy(1), table_strategy(2)).prop_map(|(a, b, c)| vec![a, b, c]),
        format in prop::sample::select(PlyFormat::ALL.to_vec()),
    ) {
        let views: Vec<_> = tables.iter().map(Table::view).collect();
        let bytes = ply::write_ply_to_vec(format, &[], &views).unwrap();
        let back = PlyView::parse(&bytes).unwrap().read_all().unwrap();
        prop_assert_eq!(back.len(), tables.len());
        for (a, b) in tables.iter().zip(&back) {
            prop_assert!(same_table(a, b), "{:?}\n{:?}\n{:?}", format, a, b);
        }
    }
}
