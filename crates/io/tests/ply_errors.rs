//! Every class of bad input gives its own error variant, naming the file and the place.
#![allow(clippy::unwrap_used)]

use foresee_core::PointCloud;
use foresee_io::ply::{self, PlyError, PlyFormat, PlyView, Table};
use std::path::Path;

fn frame_bytes(format: PlyFormat) -> Vec<u8> {
    let t = Table::new("vertex", 3)
        .with_column("x", vec![1.0f32, 2.0, 3.0])
        .with_column("y", vec![0.0f32; 3])
        .with_column("z", vec![0.5f32; 3])
        .with_column("ring", vec![1i32, 2, 3]);
    ply::write_ply_to_vec(format, &[], &[t.view()]).unwrap()
}

fn ascii(body: &str) -> Result<PointCloud, PlyError> {
    ply::parse_cloud(body.as_bytes())
}

const XYZ: &str =
    "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n";

#[test]
fn io_error_names_the_file() {
    let e = ply::read_cloud(Path::new("/nonexistent/dir/f.ply")).unwrap_err();
    assert!(matches!(&e, PlyError::Io { path, .. } if path == Path::new("/nonexistent/dir/f.ply")));
    assert!(e.to_string().contains("/nonexistent/dir/f.ply"), "{e}");
    assert!(matches!(ply::read_header(Path::new("/nonexistent.ply")), Err(PlyError::Io { .. })));
}

#[test]
fn an_io_error_is_printed_once_in_an_error_chain() {
    use std::error::Error as _;
    let e = ply::read_cloud(Path::new("/nonexistent/dir/f.ply")).unwrap_err();
    // the operating system's reason is in the message; as a `source()` too, a printed chain
    // (`error: …: No such file or directory (os error 2): No such file or directory (os
    // error 2)`) would repeat it
    assert!(e.to_string().contains("(os error 2)"), "{e}");
    assert!(e.source().is_none(), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a file");
    std::fs::write(&file, b"").unwrap();
    let e = foresee_io::Dataset::create(file.join("root")).map(|_| ()).unwrap_err();
    assert!(matches!(&e, foresee_io::StoreError::Io { .. }), "{e}");
    assert_eq!(e.to_string().matches("(os error").count(), 1, "{e}");
    assert!(e.source().is_none(), "{e}");
    let e = foresee_io::lock::WriterLock::acquire(&file.join("x"), "t").unwrap_err();
    assert_eq!(e.to_string().matches("(os error").count(), 1, "{e}");
    assert!(e.source().is_none(), "{e}");
    let e = foresee_io::config::load_toml::<toml::Value>(Path::new("/nonexistent.toml")).unwrap_err();
    assert!(e.to_string().contains("(os error 2)") && e.source().is_none(), "{e}");
}

#[test]
fn the_size_check_finds_short_and_long_binary_files_from_the_header_alone() {
    let dir = tempfile::tempdir().unwrap();
    for format in [PlyFormat::BinaryLittleEndian, PlyFormat::BinaryBigEndian] {
        let bytes = frame_bytes(format);
        let path = dir.path().join("f.ply");
        std::fs::write(&path, &bytes).unwrap();
        assert_eq!(ply::read_header_checked(&path).unwrap().element("vertex").unwrap().count, 3);
        std::fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
        let e = ply::read_header_checked(&path).unwrap_err();
        // 3 rows of 16 bytes, 43 left: row 2 is the first incomplete one
        assert!(matches!(&e, PlyError::Truncated { row: 2, expected_bytes: 48, available_bytes: 43, .. }), "{e}");
        assert!(e.to_string().contains("f.ply"), "{e}");
        // plain `read_header` reads the header only and does not notice
        assert!(ply::read_header(&path).is_ok());
        let mut long = bytes.clone();
        long.extend_from_slice(b"xyz");
        std::fs::write(&path, &long).unwrap();
        let e = ply::read_header_checked(&path).unwrap_err();
        assert!(matches!(&e, PlyError::TrailingData { bytes: 3, .. }), "{e}");
    }
    // ASCII and list elements are left to the full parse
    let path = dir.path().join("a.ply");
    std::fs::write(&path, format!("{XYZ}1 2 3\n")).unwrap();
    assert!(ply::read_header_checked(&path).is_ok());
    assert!(ply::read_all(&path).is_err());
}

#[test]
fn errors_name_the_file_or_memory() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.ply");
    std::fs::write(&path, b"PLY\n").unwrap();
    let e = ply::read_cloud(&path).unwrap_err();
    assert!(matches!(&e, PlyError::NotPly { .. }));
    assert_eq!(e.path(), path);
    assert!(e.to_string().contains("bad.ply"), "{e}");
    let e = ply::parse_cloud(b"").unwrap_err();
    assert!(e.to_string().starts_with("<memory>: not a PLY file"), "{e}");
}

#[test]
fn header_errors() {
    assert!(matches!(ascii("plyx\n"), Err(PlyError::NotPly { .. })));
    let e = ascii("ply\nformat binary_middle_endian 1.0\nend_header\n").unwrap_err();
    assert!(
        matches!(&e, PlyError::UnknownFormat { line: 2, format, .. } if format == "binary_middle_endian 1.0"),
        "{e}"
    );
    let e = ascii("ply\nformat ascii 1.0\ncomment ok\nelement vertex many\nend_header\n").unwrap_err();
    assert!(matches!(e, PlyError::BadHeader { line: 4, .. }), "{e}");
    let e = ascii("ply\nformat ascii 1.0\nelement vertex 1\nproperty half x\nend_header\n").unwrap_err();
    assert!(matches!(&e, PlyError::UnknownScalarType { line: 4, name, .. } if name == "half"), "{e}");
    let e = ascii("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n").unwrap_err();
    assert!(matches!(e, PlyError::BadHeader { line: 5, .. }), "{e}");
    let e = ascii("ply\nformat ascii 1.0\nelement vertex 1\nelemnt x 2\nend_header\n").unwrap_err();
    assert!(matches!(&e, PlyError::BadHeader { line: 4, reason, .. } if reason.contains("elemnt")), "{e}");
}

#[test]
fn truncated_binary() {
    for format in [PlyFormat::BinaryLittleEndian, PlyFormat::BinaryBigEndian] {
        let bytes = frame_bytes(format);
        // 3 rows of 16 bytes; cut 5 bytes: row 2 is incomplete.
        let e = ply::parse_cloud(&bytes[..bytes.len() - 5]).unwrap_err();
        match e {
            PlyError::Truncated { element, row, expected_bytes, available_bytes, .. } => {
                assert_eq!((element.as_str(), row, expected_bytes, available_bytes), ("vertex", 2, 48, 43));
            }
            other => panic!("{other}"),
        }
    }
    // In an element with lists.
    let t = Table::new("face", 2)
        .with_list("idx", ply::ListColumn::from_rows(ply::ScalarType::U8, &[vec![1i32, 2], vec![3]]));
    let bytes = ply::write_ply_to_vec(PlyFormat::BinaryLittleEndian, &[], &[t.view()]).unwrap();
    let e = PlyView::parse(&bytes[..bytes.len() - 1]).unwrap_err();
    assert!(matches!(e, PlyError::Truncated { row: 1, expected_bytes: 14, available_bytes: 13, .. }), "{e}");
}

#[test]
fn too_few_rows_and_trailing_data() {
    let e = ascii(&format!("{XYZ}1 2 3\n")).unwrap_err();
    assert!(matches!(e, PlyError::TooFewRows { declared: 2, found: 1, .. }), "{e}");
    let e = ascii(&format!("{XYZ}1 2 3\n4 5 6\n7 8 9\n")).unwrap_err();
    assert!(matches!(e, PlyError::TrailingData { bytes: 6, .. }), "{e}");
    assert!(ascii(&format!("{XYZ}1 2 3\n4 5 6\n\n  \n")).is_ok(), "blank text after the last row is fine");
    assert!(ascii(&format!("{XYZ}1 2 3\r\n4 5 6")).is_ok(), "CRLF and no final newline are fine");
    for format in [PlyFormat::BinaryLittleEndian, PlyFormat::BinaryBigEndian] {
        let mut bytes = frame_bytes(format);
        let len = bytes.len() as u64;
        bytes.extend_from_slice(b"\0\0\0");
        let e = ply::parse_cloud(&bytes).unwrap_err();
        assert!(matches!(e, PlyError::TrailingData { offset, bytes: 3, .. } if offset == len), "{e}");
    }
}

#[test]
fn ascii_values_and_rows() {
    let e = ascii(&format!("{XYZ}1 2 3\n4 five 6\n")).unwrap_err();
    assert!(
        matches!(&e, PlyError::AsciiValue { line: 9, token, property, .. } if token == "five" && property == "y"),
        "{e}"
    );
    let e = ascii(&format!("{XYZ}1 2 3\n4 5\n")).unwrap_err();
    assert!(matches!(&e, PlyError::AsciiRow { line: 9, reason, .. } if reason.contains("'z'")), "{e}");
    let e = ascii(&format!("{XYZ}1 2 3 4\n4 5 6\n")).unwrap_err();
    assert!(matches!(e, PlyError::AsciiRow { line: 8, .. }), "{e}");
    let ints = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nproperty uchar ring\nend_header\n";
    let e = ascii(&format!("{ints}0 0 0 256\n")).unwrap_err();
    assert!(matches!(&e, PlyError::AsciiValue { token, .. } if token == "256"), "{e}");
}

#[test]
fn negative_list_length() {
    let text = "ply\nformat ascii 1.0\nelement face 2\nproperty list char int idx\nend_header\n1 5\n-1\n";
    let e = PlyView::parse(text.as_bytes()).unwrap().read_all().unwrap_err();
    assert!(matches!(&e, PlyError::InvalidListLength { row: 1, value: -1, property, .. } if property == "idx"), "{e}");
    let mut bin =
        b"ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list char int idx\nend_header\n".to_vec();
    bin.push(0xff);
    let e = PlyView::parse(&bin).unwrap_err();
    assert!(matches!(e, PlyError::InvalidListLength { row: 0, value: -1, .. }), "{e}");
}

#[test]
fn missing_element_and_field() {
    let traj = "ply\nformat ascii 1.0\nelement trajectory 0\nproperty double time\nend_header\n";
    let e = ascii(traj).unwrap_err();
    assert!(
        matches!(&e, PlyError::MissingElement { element, available, .. } if element == "vertex" && available == &["trajectory"])
    );
    let no_z = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n";
    let e = ascii(no_z).unwrap_err();
    assert!(
        matches!(&e, PlyError::MissingField { field, available, .. } if field == "z" && available == &["x", "y"]),
        "{e}"
    );
    assert!(e.to_string().contains("properties: x, y"), "{e}");
    let e = PlyView::parse(no_z.as_bytes()).unwrap().read("vertex", &["x", "w"]).unwrap_err();
    assert!(matches!(&e, PlyError::MissingField { field, .. } if field == "w"));
    // Normals are all or none.
    let nx = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nend_header\n";
    assert!(matches!(ascii(nx), Err(PlyError::MissingField { field, .. }) if field == "ny"));
}

#[test]
fn wrong_types_and_lists() {
    let head = |x: &str, extra: &str| {
        format!(
            "ply\nformat ascii 1.0\nelement vertex 0\nproperty {x} x\nproperty float y\nproperty float z\n{extra}end_header\n"
        )
    };
    let e = ascii(&head("int", "")).unwrap_err();
    assert!(matches!(&e, PlyError::WrongType { field, found: ply::ScalarType::I32, .. } if field == "x"), "{e}");
    let e = ascii(&head("float", "property float ring\n")).unwrap_err();
    assert!(matches!(&e, PlyError::WrongType { field, .. } if field == "ring"), "{e}");
    let e = ascii(&head("float", "property int time\n")).unwrap_err();
    assert!(matches!(&e, PlyError::WrongType { field, .. } if field == "time"), "{e}");
    let e = ascii(&head("list uchar float", "")).unwrap_err();
    assert!(matches!(&e, PlyError::ListNotScalar { field, .. } if field == "x"), "{e}");
    assert!(ascii(&head("double", "property short intensity\nproperty uint ring\n")).unwrap().is_empty());
}

#[test]
fn non_finite_coordinates() {
    let e = ascii(&format!("{XYZ}1 2 3\n4 nan 6\n")).unwrap_err();
    assert!(matches!(&e, PlyError::NonFinite { field, row: 1, .. } if field == "y"), "{e}");
    let e = ascii(&format!("{XYZ}1 2 inf\n4 nan 6\n")).unwrap_err();
    assert!(matches!(&e, PlyError::NonFinite { field, row: 0, .. } if field == "z"), "{e}");
    let mut cloud = PointCloud { x: vec![1.0, f32::NAN], y: vec![0.0; 2], z: vec![0.0; 2], ..Default::default() };
    let e = ply::cloud_to_vec(&cloud, PlyFormat::Ascii).unwrap_err();
    assert!(matches!(&e, PlyError::NonFinite { field, row: 1, .. } if field == "x"), "{e}");
    cloud.x[1] = 0.0;
    cloud.intensity = Some(vec![1.0]);
    assert!(matches!(ply::cloud_to_vec(&cloud, PlyFormat::Ascii), Err(PlyError::InvalidTable { .. })));
}

#[test]
fn invalid_values() {
    let head = |ty: &str, name: &str| {
        format!(
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty {ty} {name}\nend_header\n"
        )
    };
    let e = ascii(&format!("{}0 0 0 1\n0 0 0 9\n0 0 0 2\n", head("int", "classif"))).unwrap_err();
    assert!(
        matches!(&e, PlyError::InvalidValue { field, row: 1, value, .. } if field == "classif" && value == "9"),
        "{e}"
    );
    let e = ascii(&format!("{}0 0 0 -1\n0 0 0 1\n0 0 0 2\n", head("char", "classif"))).unwrap_err();
    assert!(matches!(&e, PlyError::InvalidValue { row: 0, value, .. } if value == "-1"), "{e}");
    let e = ascii(&format!("{}0 0 0 1\n0 0 0 2\n0 0 0 7\n", head("uchar", "cat"))).unwrap_err();
    assert!(matches!(&e, PlyError::InvalidValue { field, row: 2, .. } if field == "cat"), "{e}");
    let e = ascii(&format!("{}0 0 0 1\n0 0 0 70000\n0 0 0 2\n", head("int", "ring"))).unwrap_err();
    assert!(
        matches!(&e, PlyError::InvalidValue { field, row: 1, value, .. } if field == "ring" && value == "70000"),
        "{e}"
    );
}

#[test]
fn invalid_tables_never_replace_a_good_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.ply");
    let good = Table::new("vertex", 1).with_column("x", vec![1.0f32]);
    ply::write_ply(&path, PlyFormat::Ascii, &[], &[good.view()]).unwrap();
    let before = std::fs::read(&path).unwrap();
    let bad = [
        Table::new("vertex", 2).with_column("x", vec![1.0f32]),
        Table::new("two words", 0),
        Table::new("vertex", 0).with_column("x", Vec::<f32>::new()).with_column("x", Vec::<u8>::new()),
        Table::new("face", 1).with_list("l", ply::ListColumn::from_rows(ply::ScalarType::I8, &[vec![0u8; 200]])),
        Table::new("face", 1).with_list(
            "l",
            ply::ListColumn { count_type: ply::ScalarType::U8, offsets: vec![0, 3], values: ply::Column::U8(vec![1]) },
        ),
    ];
    for t in &bad {
        let e = ply::write_ply(&path, PlyFormat::BinaryLittleEndian, &[], &[t.view()]).unwrap_err();
        assert!(matches!(e, PlyError::InvalidTable { .. }), "{e}");
    }
    let e = ply::write_ply(&path, PlyFormat::Ascii, &["two\nlines"], &[good.view()]).unwrap_err();
    assert!(matches!(e, PlyError::InvalidTable { .. }), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    // The parent "good.ply" is a file: no folder can be created there.
    let e = ply::write_ply(&path.join("x.ply"), PlyFormat::Ascii, &[], &[good.view()]).unwrap_err();
    assert!(matches!(e, PlyError::Io { .. }), "{e}");
}

#[test]
fn huge_declared_counts_fail_without_allocating() {
    for format in ["ascii", "binary_little_endian", "binary_big_endian"] {
        for prop in ["property float x\nproperty float y\nproperty float z\n", "property list uchar int x\n"] {
            let text = format!("ply\nformat {format} 1.0\nelement vertex 1000000000000\n{prop}end_header\n0 0 0\n");
            let e = PlyView::parse(text.as_bytes()).unwrap_err();
            assert!(matches!(e, PlyError::Truncated { .. } | PlyError::TooFewRows { .. }), "{e}");
        }
    }
    let text =
        "ply\nformat binary_little_endian 1.0\nelement vertex 18446744073709551615\nproperty double x\nend_header\n";
    assert!(matches!(PlyView::parse(text.as_bytes()), Err(PlyError::Truncated { .. })));
    // An element without properties takes no byte in binary files: its rows cost nothing.
    let text = "ply\nformat binary_little_endian 1.0\nelement nothing 1000000000000\nend_header\n";
    assert_eq!(PlyView::parse(text.as_bytes()).unwrap().read_all().unwrap()[0].len, 1_000_000_000_000);
}

#[test]
fn empty_frames_are_clouds() {
    for format in PlyFormat::ALL {
        let bytes = ply::cloud_to_vec(&PointCloud::default(), format).unwrap();
        assert!(ply::parse_cloud(&bytes).unwrap().is_empty());
    }
    assert!(ascii("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n").unwrap().is_empty());
}
