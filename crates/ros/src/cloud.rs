//! A `sensor_msgs/PointCloud2` as a [`PointCloud`] in the recorder's fields: x y z, and
//! intensity, ring and per-point time (seconds after the frame stamp) when the cloud has them.
//!
//! Two driver layouts are recognised (any other cloud with x, y, z float32 is read for its
//! coordinates, and intensity when present):
//!
//! | layout | time | ring |
//! |---|---|---|
//! | Velodyne (`velodyne_pointcloud`) | `time` float32, s after the stamp | `ring` uint16 |
//! | Ouster (`ouster_ros`) | `t` uint32, ns after the stamp | `ring` uint8 or uint16 |
//!
//! `time` may also be float64. Points with a non-finite coordinate are skipped; rows are
//! `row_step` bytes apart and points `point_step` bytes apart, in the byte order the message
//! says.

use crate::msg::{Datatype, PointCloud2, PointField};
use foresee_core::PointCloud;

/// Why a cloud cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    /// A required field is absent.
    #[error("no field '{field}' (the cloud's fields: {fields}); x, y and z float32 are required")]
    Missing {
        /// The field.
        field: &'static str,
        /// The fields the cloud has, as `name:type`.
        fields: String,
    },
    /// A field has a type this reader does not take.
    #[error("field '{field}' is {found}, expected {expected}")]
    Mistyped {
        /// The field.
        field: String,
        /// Its type (or datatype code).
        found: String,
        /// What is accepted.
        expected: &'static str,
    },
    /// A field reaches past the end of a point.
    #[error("field '{field}' at offset {offset} ({size} bytes) does not fit in point_step {point_step}")]
    OutsidePoint {
        /// The field.
        field: String,
        /// Its offset.
        offset: u32,
        /// Its size.
        size: usize,
        /// The point size.
        point_step: u32,
    },
    /// The sizes of the message disagree.
    #[error("{reason}")]
    Size {
        /// What disagrees.
        reason: String,
    },
}

/// Which driver layout a cloud has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    /// `time` float32 (s) per point.
    Velodyne,
    /// `t` uint32 (ns) per point.
    Ouster,
    /// Neither: no per-point time.
    Other,
}

impl Layout {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Layout::Velodyne => "velodyne",
            Layout::Ouster => "ouster",
            Layout::Other => "other",
        }
    }
}

/// A cloud read from a message.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    /// The valid points.
    pub cloud: PointCloud,
    /// The layout recognised.
    pub layout: Layout,
    /// Points skipped for a non-finite coordinate.
    pub skipped: usize,
}

#[derive(Debug, Clone, Copy)]
struct Slot {
    offset: usize,
    ty: Datatype,
}

fn field_list(msg: &PointCloud2<'_>) -> String {
    if msg.fields.is_empty() {
        return "none".into();
    }
    let ty = |f: &PointField| {
        Datatype::from_code(f.datatype).map_or_else(|| format!("type {}", f.datatype), |t| t.name().into())
    };
    msg.fields.iter().map(|f| format!("{}:{}", f.name, ty(f))).collect::<Vec<_>>().join(", ")
}

/// The slot of field `name`, when present, checked against `accept`.
fn slot(
    msg: &PointCloud2<'_>,
    name: &str,
    accept: &[Datatype],
    expected: &'static str,
) -> Result<Option<Slot>, LayoutError> {
    let Some(f) = msg.field(name) else { return Ok(None) };
    let ty = Datatype::from_code(f.datatype).filter(|t| accept.contains(t)).ok_or_else(|| LayoutError::Mistyped {
        field: name.into(),
        found: Datatype::from_code(f.datatype)
            .map_or_else(|| format!("datatype code {}", f.datatype), |t| t.name().into()),
        expected,
    })?;
    if u64::from(f.offset) + ty.size() as u64 > u64::from(msg.point_step) {
        return Err(LayoutError::OutsidePoint {
            field: name.into(),
            offset: f.offset,
            size: ty.size(),
            point_step: msg.point_step,
        });
    }
    Ok(Some(Slot { offset: f.offset as usize, ty }))
}

fn required(msg: &PointCloud2<'_>, name: &'static str) -> Result<Slot, LayoutError> {
    slot(msg, name, &[Datatype::F32], "float32")?
        .ok_or_else(|| LayoutError::Missing { field: name, fields: field_list(msg) })
}

const NUMERIC: [Datatype; 8] = [
    Datatype::I8,
    Datatype::U8,
    Datatype::I16,
    Datatype::U16,
    Datatype::I32,
    Datatype::U32,
    Datatype::F32,
    Datatype::F64,
];

fn read<const N: usize>(point: &[u8], at: usize, big: bool) -> [u8; N] {
    let mut b = [0u8; N];
    b.copy_from_slice(&point[at..at + N]);
    if big {
        b.reverse();
    }
    b
}

/// The value of a slot as f64 (every slot was checked to fit in the point).
fn value(point: &[u8], s: Slot, big: bool) -> f64 {
    let at = s.offset;
    match s.ty {
        Datatype::I8 => f64::from(point[at] as i8),
        Datatype::U8 => f64::from(point[at]),
        Datatype::I16 => f64::from(i16::from_le_bytes(read(point, at, big))),
        Datatype::U16 => f64::from(u16::from_le_bytes(read(point, at, big))),
        Datatype::I32 => f64::from(i32::from_le_bytes(read(point, at, big))),
        Datatype::U32 => f64::from(u32::from_le_bytes(read(point, at, big))),
        Datatype::F32 => f64::from(f32::from_le_bytes(read(point, at, big))),
        Datatype::F64 => f64::from_le_bytes(read(point, at, big)),
    }
}

fn f32_at(point: &[u8], at: usize, big: bool) -> f32 {
    f32::from_le_bytes(read(point, at, big))
}

/// Reads the points of `msg`. `time_offset_s` is added to every per-point time (the frame
/// stamp a file name can hold is rounded to the microsecond; the offset keeps each point's
/// absolute time).
pub fn decode_cloud(msg: &PointCloud2<'_>, time_offset_s: f64) -> Result<Decoded, LayoutError> {
    let [x, y, z] = [required(msg, "x")?, required(msg, "y")?, required(msg, "z")?];
    let intensity = slot(msg, "intensity", &NUMERIC, "a number")?;
    let ring = slot(msg, "ring", &[Datatype::U8, Datatype::U16], "uint8 or uint16")?;
    let (time, scale, layout) = match slot(msg, "time", &[Datatype::F32, Datatype::F64], "float32 or float64 (s)")? {
        Some(s) => (Some(s), 1.0, Layout::Velodyne),
        None => match slot(msg, "t", &[Datatype::U32], "uint32 (ns)")? {
            Some(s) => (Some(s), 1e-9, Layout::Ouster),
            None => (None, 1.0, Layout::Other),
        },
    };

    let (h, w) = (msg.height as u64, msg.width as u64);
    let (step, row_step) = (u64::from(msg.point_step), u64::from(msg.row_step));
    if w * step > row_step && h > 0 {
        return Err(LayoutError::Size {
            reason: format!("row_step {row_step} is less than width {w} × point_step {step}"),
        });
    }
    let need = if h == 0 || w == 0 { 0 } else { (h - 1) * row_step + w * step };
    if (msg.data.len() as u64) < need {
        return Err(LayoutError::Size {
            reason: format!(
                "data has {} bytes, height {h} × width {w} (row_step {row_step}, point_step {step}) needs {need}",
                msg.data.len()
            ),
        });
    }

    let n = (h * w) as usize;
    let big = msg.is_bigendian;
    let mut cloud = PointCloud::with_capacity(n);
    let mut inten = intensity.map(|_| Vec::with_capacity(n));
    let mut rings = ring.map(|_| Vec::with_capacity(n));
    let mut times = time.map(|_| Vec::with_capacity(n));
    let mut skipped = 0;
    for row in 0..h {
        for col in 0..w {
            let start = (row * row_step + col * step) as usize;
            let point = &msg.data[start..start + msg.point_step as usize];
            let (px, py, pz) =
                (f32_at(point, x.offset, big), f32_at(point, y.offset, big), f32_at(point, z.offset, big));
            if !(px.is_finite() && py.is_finite() && pz.is_finite()) {
                skipped += 1;
                continue;
            }
            cloud.x.push(px);
            cloud.y.push(py);
            cloud.z.push(pz);
            if let (Some(v), Some(s)) = (inten.as_mut(), intensity) {
                v.push(value(point, s, big) as f32);
            }
            if let (Some(v), Some(s)) = (rings.as_mut(), ring) {
                v.push(value(point, s, big) as u16);
            }
            if let (Some(v), Some(s)) = (times.as_mut(), time) {
                v.push((value(point, s, big) * scale + time_offset_s) as f32);
            }
        }
    }
    cloud.intensity = inten;
    cloud.ring = rings;
    cloud.time_s = times;
    Ok(Decoded { cloud, layout, skipped })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::Header;
    use foresee_core::Stamp;

    fn field(name: &str, offset: u32, datatype: u8) -> PointField {
        PointField { name: name.into(), offset, datatype, count: 1 }
    }

    fn msg(
        fields: Vec<PointField>,
        height: u32,
        width: u32,
        point_step: u32,
        row_step: u32,
        data: &[u8],
    ) -> PointCloud2<'_> {
        PointCloud2 {
            header: Header { seq: 0, stamp: Stamp(0), frame_id: "velodyne".into() },
            height,
            width,
            fields,
            is_bigendian: false,
            point_step,
            row_step,
            data,
            is_dense: false,
        }
    }

    fn velodyne_fields() -> Vec<PointField> {
        vec![
            field("x", 0, 7),
            field("y", 4, 7),
            field("z", 8, 7),
            field("intensity", 12, 7),
            field("ring", 16, 4),
            field("time", 18, 7),
        ]
    }

    fn velodyne_point(out: &mut Vec<u8>, p: [f32; 4], ring: u16, t: f32, big: bool) {
        let f = |v: f32| if big { v.to_be_bytes() } else { v.to_le_bytes() };
        for v in p {
            out.extend_from_slice(&f(v));
        }
        out.extend_from_slice(&if big { ring.to_be_bytes() } else { ring.to_le_bytes() });
        out.extend_from_slice(&f(t));
    }

    #[test]
    fn velodyne_layout_with_nan_points_and_row_padding() {
        // 2 rows of 2 points of 22 bytes, rows 50 bytes apart (6 bytes of padding)
        let mut data = Vec::new();
        for r in 0..2u16 {
            for c in 0..2u16 {
                let nan = r == 1 && c == 0;
                let x = if nan { f32::NAN } else { f32::from(c) + 0.5 };
                velodyne_point(&mut data, [x, f32::from(r), -1.0, 10.0 * f32::from(c)], r, 0.001 * f32::from(c), false);
            }
            data.extend_from_slice(&[0xaa; 6]);
        }
        let m = msg(velodyne_fields(), 2, 2, 22, 50, &data);
        let d = decode_cloud(&m, 0.0).unwrap();
        assert_eq!((d.layout, d.skipped, d.cloud.len()), (Layout::Velodyne, 1, 3));
        assert_eq!(d.cloud.x, [0.5, 1.5, 1.5]);
        assert_eq!(d.cloud.y, [0.0, 0.0, 1.0]);
        assert_eq!(d.cloud.ring, Some(vec![0, 0, 1]));
        assert_eq!(d.cloud.intensity, Some(vec![0.0, 10.0, 10.0]));
        assert_eq!(d.cloud.time_s, Some(vec![0.0, 0.001, 0.001]));
    }

    #[test]
    fn big_endian_values() {
        let mut data = Vec::new();
        velodyne_point(&mut data, [1.25, -2.0, 3.5, 7.0], 513, 0.0625, true);
        let mut m = msg(velodyne_fields(), 1, 1, 22, 22, &data);
        m.is_bigendian = true;
        let d = decode_cloud(&m, 0.0).unwrap();
        assert_eq!((d.cloud.x[0], d.cloud.y[0], d.cloud.z[0]), (1.25, -2.0, 3.5));
        assert_eq!(d.cloud.ring, Some(vec![513]));
        assert_eq!(d.cloud.time_s, Some(vec![0.0625]));
    }

    #[test]
    fn ouster_layout_time_in_nanoseconds_plus_offset() {
        let fields = vec![
            field("x", 0, 7),
            field("y", 4, 7),
            field("z", 8, 7),
            field("intensity", 16, 7),
            field("t", 20, 6),
            field("reflectivity", 24, 4),
            field("ring", 26, 2),
        ];
        let mut data = vec![0u8; 2 * 32];
        for (i, p) in data.chunks_mut(32).enumerate() {
            p[0..4].copy_from_slice(&(i as f32).to_le_bytes());
            p[20..24].copy_from_slice(&(50_000_000u32 * i as u32).to_le_bytes());
            p[26] = 3 + i as u8;
        }
        let m = msg(fields, 1, 2, 32, 64, &data);
        let d = decode_cloud(&m, 4e-7).unwrap();
        assert_eq!(d.layout, Layout::Ouster);
        assert_eq!(d.cloud.ring, Some(vec![3, 4]));
        assert_eq!(d.cloud.time_s, Some(vec![4e-7f64 as f32, (0.05f64 + 4e-7) as f32]));
    }

    #[test]
    fn missing_and_mistyped_fields_are_named() {
        let data = [0u8; 16];
        let m = msg(vec![field("x", 0, 7), field("y", 4, 7), field("intensity", 8, 7)], 1, 1, 16, 16, &data);
        let e = decode_cloud(&m, 0.0).unwrap_err();
        assert_eq!(e, LayoutError::Missing { field: "z", fields: "x:float32, y:float32, intensity:float32".into() });
        let m = msg(vec![field("x", 0, 7), field("y", 4, 7), field("z", 8, 8)], 1, 1, 16, 16, &data);
        let e = decode_cloud(&m, 0.0).unwrap_err();
        assert_eq!(e.to_string(), "field 'z' is float64, expected float32");
        let m =
            msg(vec![field("x", 0, 7), field("y", 4, 7), field("z", 8, 7), field("ring", 12, 7)], 1, 1, 16, 16, &data);
        assert!(decode_cloud(&m, 0.0).unwrap_err().to_string().contains("'ring' is float32"));
        let m = msg(vec![field("x", 0, 7), field("y", 4, 7), field("z", 14, 7)], 1, 1, 16, 16, &data);
        assert!(matches!(decode_cloud(&m, 0.0).unwrap_err(), LayoutError::OutsidePoint { .. }));
    }

    #[test]
    fn short_data_and_rows_are_refused() {
        let data = [0u8; 12];
        let xyz = || vec![field("x", 0, 7), field("y", 4, 7), field("z", 8, 7)];
        let e = decode_cloud(&msg(xyz(), 2, 1, 12, 12, &data), 0.0).unwrap_err();
        assert!(e.to_string().contains("needs 24"), "{e}");
        let e = decode_cloud(&msg(xyz(), 1, 2, 12, 12, &data), 0.0).unwrap_err();
        assert!(e.to_string().contains("row_step 12 is less than"), "{e}");
        let d = decode_cloud(&msg(xyz(), 0, 0, 12, 0, &[]), 0.0).unwrap();
        assert_eq!((d.cloud.len(), d.layout, d.cloud.time_s), (0, Layout::Other, None));
    }
}
