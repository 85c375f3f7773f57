//! The message types a bag import reads, decoded from their ROS 1 serialization
//! ([`crate::wire`]) after their published definitions:
//!
//! - `std_msgs/Header`: `uint32 seq`, `time stamp`, `string frame_id`;
//! - `sensor_msgs/PointField`: `string name`, `uint32 offset`, `uint8 datatype`, `uint32 count`;
//! - `sensor_msgs/PointCloud2`: `Header header`, `uint32 height`, `uint32 width`,
//!   `PointField[] fields`, `bool is_bigendian`, `uint32 point_step`, `uint32 row_step`,
//!   `uint8[] data`, `bool is_dense`;
//! - `nav_msgs/Odometry`: `Header header`, `string child_frame_id`,
//!   `geometry_msgs/PoseWithCovariance pose` (position xyz, orientation xyzw, `float64[36]`),
//!   `geometry_msgs/TwistWithCovariance twist` (linear xyz, angular xyz, `float64[36]`);
//! - `tf2_msgs/TFMessage`: `geometry_msgs/TransformStamped[] transforms`, each `Header header`,
//!   `string child_frame_id`, `Transform transform` (translation xyz, rotation xyzw).

use crate::wire::{Reader, WireError};
use foresee_core::{Iso3, Stamp};
use nalgebra::{Quaternion, Translation3, UnitQuaternion};

/// `sensor_msgs/PointCloud2`.
pub const POINT_CLOUD2: &str = "sensor_msgs/PointCloud2";
/// `nav_msgs/Odometry`.
pub const ODOMETRY: &str = "nav_msgs/Odometry";
/// `tf2_msgs/TFMessage`.
pub const TF_MESSAGE: &str = "tf2_msgs/TFMessage";

/// The md5sum ROS computes for [`POINT_CLOUD2`] from its definition.
pub const POINT_CLOUD2_MD5: &str = "1158d486dd51d683ce2f1be655c3c181";
/// The md5sum of [`ODOMETRY`].
pub const ODOMETRY_MD5: &str = "cd5e73d190d741a2f92e81eda573aca7";
/// The md5sum of [`TF_MESSAGE`].
pub const TF_MESSAGE_MD5: &str = "94810edda583a504dfda3829e70d7eec";

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Header {
    /// Sequence number.
    pub seq: u32,
    /// Stamp, integer nanoseconds of ROS time.
    pub stamp: Stamp,
    /// Coordinate frame of the data.
    pub frame_id: String,
}

pub(crate) fn header(r: &mut Reader<'_>) -> Result<Header, WireError> {
    Ok(Header { seq: r.u32("header.seq")?, stamp: r.time("header.stamp")?, frame_id: r.string("header.frame_id")? })
}

/// The scalar type of a [`PointField`] (`sensor_msgs/PointField` constants 1–8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Datatype {
    /// INT8 = 1.
    I8,
    /// UINT8 = 2.
    U8,
    /// INT16 = 3.
    I16,
    /// UINT16 = 4.
    U16,
    /// INT32 = 5.
    I32,
    /// UINT32 = 6.
    U32,
    /// FLOAT32 = 7.
    F32,
    /// FLOAT64 = 8.
    F64,
}

impl Datatype {
    /// From the message's code; `None` for a code outside 1–8.
    pub fn from_code(code: u8) -> Option<Datatype> {
        Some(match code {
            1 => Datatype::I8,
            2 => Datatype::U8,
            3 => Datatype::I16,
            4 => Datatype::U16,
            5 => Datatype::I32,
            6 => Datatype::U32,
            7 => Datatype::F32,
            8 => Datatype::F64,
            _ => return None,
        })
    }

    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            Datatype::I8 | Datatype::U8 => 1,
            Datatype::I16 | Datatype::U16 => 2,
            Datatype::I32 | Datatype::U32 | Datatype::F32 => 4,
            Datatype::F64 => 8,
        }
    }

    /// The ROS name (`float32`, `uint16`, …).
    pub fn name(self) -> &'static str {
        match self {
            Datatype::I8 => "int8",
            Datatype::U8 => "uint8",
            Datatype::I16 => "int16",
            Datatype::U16 => "uint16",
            Datatype::I32 => "int32",
            Datatype::U32 => "uint32",
            Datatype::F32 => "float32",
            Datatype::F64 => "float64",
        }
    }
}

/// `sensor_msgs/PointField`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointField {
    /// Field name.
    pub name: String,
    /// Byte offset in a point.
    pub offset: u32,
    /// Datatype code (see [`Datatype::from_code`]).
    pub datatype: u8,
    /// Number of values.
    pub count: u32,
}

/// `sensor_msgs/PointCloud2`, its data borrowed from the payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointCloud2<'a> {
    /// Header (stamp: the frame's time).
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Points per row.
    pub width: u32,
    /// The point layout.
    pub fields: Vec<PointField>,
    /// Whether the values are big-endian.
    pub is_bigendian: bool,
    /// Bytes per point.
    pub point_step: u32,
    /// Bytes per row.
    pub row_step: u32,
    /// The points.
    pub data: &'a [u8],
    /// True when no point is invalid.
    pub is_dense: bool,
}

impl PointCloud2<'_> {
    /// The field named `name`, if any.
    pub fn field(&self, name: &str) -> Option<&PointField> {
        self.fields.iter().find(|f| f.name == name)
    }
}

/// Decodes a `sensor_msgs/PointCloud2` payload.
pub fn decode_point_cloud2(payload: &[u8]) -> Result<PointCloud2<'_>, WireError> {
    let mut r = Reader::new(payload);
    let header = header(&mut r)?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let n = r.length("fields")?;
    let mut fields = Vec::with_capacity(n.min(64));
    for _ in 0..n {
        fields.push(PointField {
            name: r.string("fields.name")?,
            offset: r.u32("fields.offset")?,
            datatype: r.u8("fields.datatype")?,
            count: r.u32("fields.count")?,
        });
    }
    let is_bigendian = r.u8("is_bigendian")? != 0;
    let point_step = r.u32("point_step")?;
    let row_step = r.u32("row_step")?;
    let data = r.byte_array("data")?;
    let is_dense = r.u8("is_dense")? != 0;
    r.finish()?;
    Ok(PointCloud2 { header, height, width, fields, is_bigendian, point_step, row_step, data, is_dense })
}

/// A pose as the messages carry it: position xyz and orientation quaternion xyzw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawPose {
    /// Position (or translation), metres.
    pub position: [f64; 3],
    /// Orientation (or rotation) quaternion `[x, y, z, w]`.
    pub orientation: [f64; 4],
}

impl RawPose {
    /// As an isometry, the quaternion normalised; `None` when a value is not finite or the
    /// quaternion is (near) zero.
    pub fn to_iso(&self) -> Option<Iso3> {
        let [x, y, z, w] = self.orientation;
        let q = Quaternion::new(w, x, y, z);
        let finite = self.position.iter().chain(&self.orientation).all(|v| v.is_finite());
        if !finite || q.norm() < 1e-6 {
            return None;
        }
        let [px, py, pz] = self.position;
        Some(Iso3::from_parts(Translation3::new(px, py, pz), UnitQuaternion::from_quaternion(q)))
    }
}

pub(crate) fn raw_pose(
    r: &mut Reader<'_>,
    position: &'static str,
    orientation: &'static str,
) -> Result<RawPose, WireError> {
    Ok(RawPose { position: r.f64s::<3>(position)?, orientation: r.f64s::<4>(orientation)? })
}

/// `nav_msgs/Odometry` (the twist is read and dropped).
#[derive(Debug, Clone, PartialEq)]
pub struct Odometry {
    /// Header (frame_id: the odometry frame).
    pub header: Header,
    /// The moving frame (base_link).
    pub child_frame_id: String,
    /// `header.frame_id ← child_frame_id`.
    pub pose: RawPose,
}

/// Decodes a `nav_msgs/Odometry` payload.
pub fn decode_odometry(payload: &[u8]) -> Result<Odometry, WireError> {
    let mut r = Reader::new(payload);
    let header = header(&mut r)?;
    let child_frame_id = r.string("child_frame_id")?;
    let pose = raw_pose(&mut r, "pose.pose.position", "pose.pose.orientation")?;
    r.f64s::<36>("pose.covariance")?;
    r.f64s::<6>("twist.twist")?;
    r.f64s::<36>("twist.covariance")?;
    r.finish()?;
    Ok(Odometry { header, child_frame_id, pose })
}

/// `geometry_msgs/TransformStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct TransformStamped {
    /// Header (frame_id: the parent frame).
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// `header.frame_id ← child_frame_id`.
    pub transform: RawPose,
}

/// Decodes a `tf2_msgs/TFMessage` payload.
pub fn decode_tf_message(payload: &[u8]) -> Result<Vec<TransformStamped>, WireError> {
    let mut r = Reader::new(payload);
    let n = r.length("transforms")?;
    let mut out = Vec::with_capacity(n.min(1024));
    for _ in 0..n {
        let header = header(&mut r)?;
        let child_frame_id = r.string("transforms.child_frame_id")?;
        let transform = raw_pose(&mut r, "transforms.transform.translation", "transforms.transform.rotation")?;
        out.push(TransformStamped { header, child_frame_id, transform });
    }
    r.finish()?;
    Ok(out)
}

/// A tf frame name without its leading `/` (tf1 wrote `/odom`, tf2 writes `odom`).
pub fn frame_name(name: &str) -> &str {
    name.strip_prefix('/').unwrap_or(name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::Writer;

    fn header(w: &mut Writer, seq: u32, stamp: Stamp, frame: &str) {
        w.u32(seq).time(stamp).string(frame);
    }

    #[test]
    fn point_cloud2_fields_in_order() {
        let mut w = Writer::default();
        header(&mut w, 3, Stamp(1_000_000_007), "velodyne");
        w.u32(2).u32(1).u32(2);
        w.string("x").u32(0).u8(7).u32(1);
        w.string("ring").u32(4).u8(4).u32(1);
        w.u8(1).u32(6).u32(6).byte_array(&[9; 12]).u8(0);
        let c = decode_point_cloud2(&w.buf).unwrap();
        assert_eq!(c.header, Header { seq: 3, stamp: Stamp(1_000_000_007), frame_id: "velodyne".into() });
        assert_eq!((c.height, c.width, c.point_step, c.row_step), (2, 1, 6, 6));
        assert!(c.is_bigendian && !c.is_dense);
        assert_eq!(c.fields[1], PointField { name: "ring".into(), offset: 4, datatype: 4, count: 1 });
        assert_eq!(c.field("ring").map(|f| f.offset), Some(4));
        assert_eq!(c.data, &[9; 12]);
        // a String message is not a cloud
        let mut s = Writer::default();
        s.string("not a cloud");
        assert!(decode_point_cloud2(&s.buf).is_err());
    }

    fn odometry_payload(extra: usize) -> Vec<u8> {
        let mut w = Writer::default();
        header(&mut w, 0, Stamp(5_500_000_000), "odom");
        w.string("base_link");
        for v in [1.0, 2.0, 3.0, 0.0, 0.0, 0.6, 0.8] {
            w.f64(v);
        }
        for i in 0..36 + 6 + 36 {
            w.f64(f64::from(i));
        }
        w.buf.extend(std::iter::repeat_n(0, extra));
        w.buf
    }

    #[test]
    fn odometry_pose() {
        let o = decode_odometry(&odometry_payload(0)).unwrap();
        assert_eq!(o.header.stamp, Stamp(5_500_000_000));
        assert_eq!((o.header.frame_id.as_str(), o.child_frame_id.as_str()), ("odom", "base_link"));
        assert_eq!(o.pose.position, [1.0, 2.0, 3.0]);
        let iso = o.pose.to_iso().unwrap();
        assert!((iso.rotation.angle() - 2.0 * 0.6f64.atan2(0.8)).abs() < 1e-12);
        assert!(matches!(decode_odometry(&odometry_payload(3)), Err(WireError::Trailing { left: 3, .. })));
        let full = odometry_payload(0);
        assert!(matches!(decode_odometry(&full[..full.len() - 1]), Err(WireError::Truncated { .. })));
    }

    #[test]
    fn tf_message_transforms() {
        let mut w = Writer::default();
        w.u32(2);
        for (child, x) in [("base_link", 1.0), ("velodyne", 0.5)] {
            header(&mut w, 0, Stamp(7), "/odom");
            w.string(child);
            for v in [x, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] {
                w.f64(v);
            }
        }
        let t = decode_tf_message(&w.buf).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(frame_name(&t[0].header.frame_id), "odom");
        assert_eq!(t[1].child_frame_id, "velodyne");
        assert_eq!(t[1].transform.position, [0.5, 0.0, 0.0]);
    }

    #[test]
    fn degenerate_quaternions_are_refused() {
        let zero = RawPose { position: [0.0; 3], orientation: [0.0; 4] };
        assert!(zero.to_iso().is_none());
        let nan = RawPose { position: [f64::NAN, 0.0, 0.0], orientation: [0.0, 0.0, 0.0, 1.0] };
        assert!(nan.to_iso().is_none());
        let scaled = RawPose { position: [0.0; 3], orientation: [0.0, 0.0, 0.0, 2.0] };
        assert!(scaled.to_iso().unwrap().rotation.angle().abs() < 1e-12);
    }
}
