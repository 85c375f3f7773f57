//! Writes, with our writer, the same files as `scripts/make_ply_fixtures.py` generates with
//! plyfile, so that the script can check them with plyfile:
//!
//! ```text
//! cargo run --release -p foresee-io --example ply_write_samples -- /tmp/ours
//! python3 scripts/make_ply_fixtures.py --check /tmp/ours
//! ```
// The literals mirror the script's digit for digit, on purpose.
#![allow(clippy::approx_constant)]

use foresee_core::PointCloud;
use foresee_io::ply::{self, ListColumn, PlyFormat, ScalarType, Table};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(std::env::args().nth(1).ok_or("usage: ply_write_samples <dir>")?);
    std::fs::create_dir_all(&dir)?;
    let scalars = Table::new("scalars", 3)
        .with_column("c", vec![-128i8, 0, 127])
        .with_column("uc", vec![0u8, 128, 255])
        .with_column("s", vec![-32768i16, 1, 32767])
        .with_column("us", vec![0u16, 1000, 65535])
        .with_column("i", vec![i32::MIN, 7, i32::MAX])
        .with_column("ui", vec![0u32, 123456789, u32::MAX])
        .with_column("f", vec![-1.5f32, 0.1, f32::MAX])
        .with_column("d", vec![-2.5f64, 0.1, 1e300]);
    let vertex = Table::new("vertex", 4)
        .with_column("x", vec![0.0f32, 1.0, 1.0, 0.0])
        .with_column("y", vec![0.0f32, 0.0, 1.0, 1.0])
        .with_column("z", vec![0.0f32, 0.0, 0.0, 0.5]);
    let face = Table::new("face", 3)
        .with_list(
            "vertex_indices",
            ListColumn::from_rows(ScalarType::U8, &[vec![0i32, 1, 2], vec![0, 2, 3], vec![1, 2, 3, 0]]),
        )
        .with_column("red", vec![255u8, 0, 10]);
    let frame = PointCloud {
        x: vec![1.0, -2.5, 0.25, 10.0, 0.1],
        y: vec![0.0, 3.75, -0.5, 20.0, 0.2],
        z: vec![-1.0, 0.5, 0.125, 0.0, 0.3],
        intensity: Some(vec![0.0, 12.0, 255.0, 7.5, 1.0]),
        ring: Some(vec![0, 5, 31, 15, 1]),
        time_s: Some(vec![0.0, 0.001, 0.05, 0.099, 0.1]),
        ..PointCloud::default()
    };
    let trajectory = Table::new("trajectory", 3)
        .with_column("pos_x", vec![0.0f64, 1.5, 3.0])
        .with_column("pos_y", vec![0.0f64, -0.25, -0.5])
        .with_column("pos_z", vec![0.0f64, 0.0, 0.01])
        .with_column("rot_x", vec![0.0f64; 3])
        .with_column("rot_y", vec![0.0f64; 3])
        .with_column("rot_z", vec![0.0f64, 0.3826834323650898, 0.7071067811865476])
        .with_column("rot_w", vec![1.0f64, 0.9238795325112867, 0.7071067811865476])
        .with_column("time", vec![1638806400.123456f64, 1638806400.223456, 1638806400.323456]);
    for (suffix, format) in
        [("ascii", PlyFormat::Ascii), ("le", PlyFormat::BinaryLittleEndian), ("be", PlyFormat::BinaryBigEndian)]
    {
        let comments = ["golden fixture written by plyfile", "second comment"];
        ply::write_ply(&dir.join(format!("scalars_{suffix}.ply")), format, &comments, &[scalars.view()])?;
        ply::write_ply(&dir.join(format!("mesh_{suffix}.ply")), format, &[], &[vertex.view(), face.view()])?;
        ply::write_cloud(&dir.join(format!("frame_{suffix}.ply")), &frame, format)?;
        ply::write_ply(&dir.join(format!("loc_pose_{suffix}.ply")), format, &[], &[trajectory.view()])?;
    }
    println!("wrote 12 files to {}", dir.display());
    Ok(())
}
