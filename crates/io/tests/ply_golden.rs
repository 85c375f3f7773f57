//! Golden files written by plyfile (`scripts/make_ply_fixtures.py`): we must read exactly
//! the values the script wrote. The expected values are literals copied from the script.
#![allow(clippy::unwrap_used)]
// The literals mirror the script's digit for digit, on purpose.
#![allow(clippy::approx_constant, clippy::excessive_precision)]

use foresee_io::ply::{self, Column, PlyFormat, PropertyKind, ScalarType};
use std::path::PathBuf;

const SUFFIXES: [(&str, PlyFormat); 3] =
    [("ascii", PlyFormat::Ascii), ("le", PlyFormat::BinaryLittleEndian), ("be", PlyFormat::BinaryBigEndian)];

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/ply").join(name)
}

#[test]
fn scalars_and_aliases() {
    let expected: Vec<(&str, ScalarType, Column)> = vec![
        ("c", ScalarType::I8, Column::I8(vec![-128, 0, 127])),
        ("uc", ScalarType::U8, Column::U8(vec![0, 128, 255])),
        ("s", ScalarType::I16, Column::I16(vec![-32768, 1, 32767])),
        ("us", ScalarType::U16, Column::U16(vec![0, 1000, 65535])),
        ("i", ScalarType::I32, Column::I32(vec![-2147483648, 7, 2147483647])),
        ("ui", ScalarType::U32, Column::U32(vec![0, 123456789, 4294967295])),
        ("f", ScalarType::F32, Column::F32(vec![-1.5, 0.1, 3.4028234663852886e38])),
        ("d", ScalarType::F64, Column::F64(vec![-2.5, 0.1, 1e300])),
    ];
    for prefix in ["scalars", "aliases"] {
        for (suffix, format) in SUFFIXES {
            let path = fixture(&format!("{prefix}_{suffix}.ply"));
            let header = ply::read_header(&path).unwrap();
            assert_eq!(header.format, format);
            assert_eq!(header.comments, vec!["golden fixture written by plyfile", "second comment"]);
            assert_eq!(header.obj_info, vec!["foresee test"]);
            let def = header.element("scalars").unwrap();
            assert_eq!(def.count, 3);
            for ((name, ty, values), prop) in expected.iter().zip(&def.properties) {
                assert_eq!(prop.name, *name);
                assert_eq!(prop.kind, PropertyKind::Scalar(*ty), "{path:?} {name}");
                let table = ply::read_element(&path, "scalars", &[name]).unwrap();
                assert_eq!(table.columns.len(), 1);
                assert_eq!(table.get(name), Some(values), "{path:?} {name}");
            }
            let all = ply::read_all(&path).unwrap();
            assert_eq!(all.len(), 1);
            assert_eq!(all[0].columns.len(), 8);
            assert_eq!(all[0].get("f").unwrap().as_f32(), Some(&[-1.5f32, 0.1, f32::MAX][..]));
        }
    }
}

#[test]
fn mesh_with_list_property() {
    for (suffix, _) in SUFFIXES {
        let path = fixture(&format!("mesh_{suffix}.ply"));
        let header = ply::read_header(&path).unwrap();
        assert_eq!(header.comments, vec!["mesh with a list property"]);
        assert_eq!(
            header.element("face").unwrap().property("vertex_indices").unwrap().kind,
            PropertyKind::List { count: ScalarType::U8, item: ScalarType::I32 }
        );
        // Read the list.
        let face = ply::read_element(&path, "face", &["vertex_indices", "red"]).unwrap();
        assert_eq!(face.len, 3);
        let lists = face.list("vertex_indices").unwrap();
        assert_eq!(lists.offsets, vec![0, 3, 6, 10]);
        assert_eq!(lists.values, Column::I32(vec![0, 1, 2, 0, 2, 3, 1, 2, 3, 0]));
        assert_eq!(lists.row::<i32>(2), Some(&[1, 2, 3, 0][..]));
        assert_eq!(face.get("red"), Some(&Column::U8(vec![255, 0, 10])));
        // Skip the list.
        let face = ply::read_element(&path, "face", &["red"]).unwrap();
        assert!(face.lists.is_empty());
        assert_eq!(face.get("red"), Some(&Column::U8(vec![255, 0, 10])));
        // The element before the lists.
        let v = ply::read_element(&path, "vertex", &["z", "x"]).unwrap();
        assert_eq!(v.get("x"), Some(&Column::F32(vec![0.0, 1.0, 1.0, 0.0])));
        assert_eq!(v.get("z"), Some(&Column::F32(vec![0.0, 0.0, 0.0, 0.5])));
        assert_eq!(v.columns.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(), vec!["x", "z"], "file order");
        let cloud = ply::read_cloud(&path).unwrap();
        assert_eq!(cloud.y, vec![0.0, 0.0, 1.0, 1.0]);
        assert_eq!(cloud.intensity, None);
    }
}

#[test]
fn utin3d_frame() {
    for (suffix, _) in SUFFIXES {
        let path = fixture(&format!("frame_{suffix}.ply"));
        let cloud = ply::read_cloud(&path).unwrap();
        assert_eq!(cloud.x, vec![1.0, -2.5, 0.25, 10.0, 0.1]);
        assert_eq!(cloud.y, vec![0.0, 3.75, -0.5, 20.0, 0.2]);
        assert_eq!(cloud.z, vec![-1.0, 0.5, 0.125, 0.0, 0.3]);
        assert_eq!(cloud.intensity, Some(vec![0.0, 12.0, 255.0, 7.5, 1.0]));
        assert_eq!(cloud.ring, Some(vec![0, 5, 31, 15, 1]));
        assert_eq!(cloud.time_s, Some(vec![0.0, 0.001, 0.05, 0.099, 0.1]));
        assert_eq!(cloud.label, None);
        assert_eq!(cloud.normal, None);
        let mut reader = ply::PlyReader::new();
        assert_eq!(reader.read_cloud(&path).unwrap(), cloud);
        assert_eq!(reader.read_cloud(&path).unwrap(), cloud, "the reused buffer gives the same result");
    }
}

#[test]
fn loc_pose_trajectory() {
    for (suffix, _) in SUFFIXES {
        let path = fixture(&format!("loc_pose_{suffix}.ply"));
        let fields = ["pos_x", "pos_y", "pos_z", "rot_x", "rot_y", "rot_z", "rot_w", "time"];
        let t = ply::read_element(&path, "trajectory", &fields).unwrap();
        let col = |n: &str| t.get(n).unwrap().as_f64().unwrap().to_vec();
        assert_eq!(col("pos_x"), vec![0.0, 1.5, 3.0]);
        assert_eq!(col("pos_y"), vec![0.0, -0.25, -0.5]);
        assert_eq!(col("pos_z"), vec![0.0, 0.0, 0.01]);
        assert_eq!(col("rot_x"), vec![0.0; 3]);
        assert_eq!(col("rot_y"), vec![0.0; 3]);
        assert_eq!(col("rot_z"), vec![0.0, 0.3826834323650898, 0.7071067811865476]);
        assert_eq!(col("rot_w"), vec![1.0, 0.9238795325112867, 0.7071067811865476]);
        assert_eq!(col("time"), vec![1638806400.123456, 1638806400.223456, 1638806400.323456]);
        assert!(matches!(ply::read_cloud(&path), Err(ply::PlyError::MissingElement { .. })));
    }
}
