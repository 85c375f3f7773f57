//! Reading speed of a UTIn3D-like frame: 60 000 points, binary little endian, fields
//! x, y, z, intensity (float), ring (int), time (float), read into a `PointCloud`.
//!
//! Compares our columnar reader with a naive row-by-row reader (one generic match per value)
//! in the same process. Run: `cargo run --release -p foresee-io --example ply_bench [frames]`.

use foresee_core::PointCloud;
use foresee_io::ply::{self, PlyFormat, PlyReader, ScalarType};
use std::path::Path;
use std::time::Instant;

const POINTS: usize = 60_000;

fn frame() -> PointCloud {
    let mut c = PointCloud::with_capacity(POINTS);
    let (mut intensity, mut ring, mut time) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..POINTS {
        let a = i as f32 * 0.001;
        c.x.push(10.0 * a.cos());
        c.y.push(10.0 * a.sin());
        c.z.push((i % 32) as f32 * 0.1 - 1.0);
        intensity.push((i % 255) as f32);
        ring.push((i % 32) as u16);
        time.push(i as f32 * 1e-6);
    }
    c.intensity = Some(intensity);
    c.ring = Some(ring);
    c.time_s = Some(time);
    c
}

/// A value decoded by the naive reader.
enum Value {
    Int(i64),
    Float(f64),
}

/// The naive baseline: reads the whole file into a new buffer, then decodes row by row,
/// value by value, through a match on the property type and one on the property name.
fn naive_read(path: &Path) -> PointCloud {
    let bytes = std::fs::read(path).unwrap_or_default();
    let header_end = bytes.windows(11).position(|w| w == b"end_header\n").map_or(bytes.len(), |p| p + 11);
    let header = ply::parse_header(&bytes).unwrap_or_else(|e| panic!("{e}"));
    let vertex = header.element("vertex").unwrap_or_else(|| panic!("no vertex"));
    let props: Vec<(String, ScalarType)> = vertex
        .properties
        .iter()
        .filter_map(|p| match p.kind {
            ply::PropertyKind::Scalar(t) => Some((p.name.clone(), t)),
            ply::PropertyKind::List { .. } => None,
        })
        .collect();
    let mut cloud = PointCloud::default();
    let (mut intensity, mut ring, mut time) = (Vec::new(), Vec::new(), Vec::new());
    let mut pos = header_end;
    for _ in 0..vertex.count {
        for (name, ty) in &props {
            let b = &bytes[pos..pos + ty.size()];
            pos += ty.size();
            let value = match ty {
                ScalarType::I8 => Value::Int(i8::from_le_bytes([b[0]]).into()),
                ScalarType::U8 => Value::Int(b[0].into()),
                ScalarType::I16 => Value::Int(i16::from_le_bytes([b[0], b[1]]).into()),
                ScalarType::U16 => Value::Int(u16::from_le_bytes([b[0], b[1]]).into()),
                ScalarType::I32 => Value::Int(i32::from_le_bytes([b[0], b[1], b[2], b[3]]).into()),
                ScalarType::U32 => Value::Int(u32::from_le_bytes([b[0], b[1], b[2], b[3]]).into()),
                ScalarType::F32 => Value::Float(f32::from_le_bytes([b[0], b[1], b[2], b[3]]).into()),
                ScalarType::F64 => Value::Float(f64::from_le_bytes(b.try_into().unwrap_or_default())),
            };
            let f = match value {
                Value::Int(i) => i as f64,
                Value::Float(f) => f,
            };
            match name.as_str() {
                "x" => cloud.x.push(f as f32),
                "y" => cloud.y.push(f as f32),
                "z" => cloud.z.push(f as f32),
                "intensity" => intensity.push(f as f32),
                "ring" => ring.push(f as u16),
                "time" => time.push(f as f32),
                _ => {}
            }
        }
    }
    cloud.intensity = Some(intensity);
    cloud.ring = Some(ring);
    cloud.time_s = Some(time);
    cloud
}

fn time_it(frames: usize, mut read: impl FnMut() -> PointCloud) -> f64 {
    let mut points = 0;
    let start = Instant::now();
    for _ in 0..frames {
        points += std::hint::black_box(read()).len();
    }
    assert_eq!(points, frames * POINTS);
    start.elapsed().as_secs_f64()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let frames: usize = std::env::args().nth(1).map(|a| a.parse()).transpose()?.unwrap_or(2000);
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("1638806400.123456.ply");
    let cloud = frame();
    ply::write_cloud(&path, &cloud, PlyFormat::BinaryLittleEndian)?;
    let size_mb = std::fs::metadata(&path)?.len() as f64 / 1e6;

    let mut reader = PlyReader::new();
    assert_eq!(reader.read_cloud(&path)?, cloud);
    assert_eq!(naive_read(&path), cloud);
    let ours = time_it(frames, || reader.read_cloud(&path).unwrap_or_default());
    // The floor: reading the file into the reused buffer and checking its layout, no decoding.
    let start = Instant::now();
    for _ in 0..frames {
        std::hint::black_box(reader.open(&path)?.header().elements.len());
    }
    let open_only = start.elapsed().as_secs_f64();
    let naive_frames = (frames / 10).max(10);
    let naive = time_it(naive_frames, || naive_read(&path));

    let report = |name: &str, n: usize, s: f64| {
        let fps = n as f64 / s;
        println!("{name:>9}: {n:>6} frames in {s:7.3} s = {fps:8.1} frames/s, {:7.1} MB/s", fps * size_mb);
        fps
    };
    println!("frame: {POINTS} points, {size_mb:.3} MB (binary_little_endian, x y z intensity ring time)");
    let a = report("columnar", frames, ours);
    let b = report("naive", naive_frames, naive);
    report("read only", frames, open_only);
    println!("speed-up: {:.1}x", a / b);
    Ok(())
}
