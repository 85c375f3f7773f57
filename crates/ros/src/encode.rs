//! The messages foresee's nodes publish, serialized after their definitions
//! ([`crate::defs`]), and decoders of those they receive besides clouds and odometry
//! (velocity commands, goals) or that tests read back (voxel grids, occupancy grids).

use crate::msg::{Datatype, Header, RawPose, header, raw_pose};
use crate::wire::{Reader, WireError, Writer};
use foresee_core::{Iso3, Stamp};

/// A message ready to send: its payload (without the 4-byte length of TCPROS framing).
pub type Payload = Vec<u8>;

fn write_header(w: &mut Writer, h: &Header) {
    w.u32(h.seq).time(h.stamp).string(&h.frame_id);
}

fn write_point(w: &mut Writer, p: [f64; 3]) {
    w.f64(p[0]).f64(p[1]).f64(p[2]);
}

/// `geometry_msgs/Pose` (or `Transform`: translation then rotation, the same layout).
fn write_pose(w: &mut Writer, p: &Iso3) {
    let t = p.translation.vector;
    let q = p.rotation.quaternion().coords; // x, y, z, w
    w.f64(t.x).f64(t.y).f64(t.z).f64(q.x).f64(q.y).f64(q.z).f64(q.w);
}

/// One field of a cloud to write: name, type, offset in the point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldSpec {
    /// Field name.
    pub name: &'static str,
    /// Its type.
    pub datatype: Datatype,
    /// Byte offset in a point.
    pub offset: u32,
}

fn datatype_code(d: Datatype) -> u8 {
    match d {
        Datatype::I8 => 1,
        Datatype::U8 => 2,
        Datatype::I16 => 3,
        Datatype::U16 => 4,
        Datatype::I32 => 5,
        Datatype::U32 => 6,
        Datatype::F32 => 7,
        Datatype::F64 => 8,
    }
}

/// An unorganised `sensor_msgs/PointCloud2` (height 1) of `data.len() / point_step` points
/// laid out little-endian by the caller.
pub fn point_cloud2(h: &Header, fields: &[FieldSpec], point_step: u32, data: &[u8], is_dense: bool) -> Payload {
    let width = data.len() as u32 / point_step.max(1);
    let mut w = Writer::default();
    write_header(&mut w, h);
    w.u32(1).u32(width).u32(fields.len() as u32);
    for f in fields {
        w.string(f.name).u32(f.offset).u8(datatype_code(f.datatype)).u32(1);
    }
    w.u8(0).u32(point_step).u32(width * point_step).byte_array(data).u8(u8::from(is_dense));
    w.buf
}

/// The fields of [`labelled_cloud`]: `x y z` float32 and `classif` uint8 (16-byte points).
pub const LABELLED_FIELDS: [FieldSpec; 4] = [
    FieldSpec { name: "x", datatype: Datatype::F32, offset: 0 },
    FieldSpec { name: "y", datatype: Datatype::F32, offset: 4 },
    FieldSpec { name: "z", datatype: Datatype::F32, offset: 8 },
    FieldSpec { name: "classif", datatype: Datatype::U8, offset: 12 },
];

/// Points `x y z` with a `classif` byte each (the label codes of `foresee_core::Label`).
pub fn labelled_cloud(h: &Header, xyz: impl Iterator<Item = [f32; 3]>, classif: &[u8]) -> Payload {
    let mut data = Vec::with_capacity(classif.len() * 16);
    for (p, &c) in xyz.zip(classif) {
        for v in p {
            data.extend_from_slice(&v.to_le_bytes());
        }
        data.extend_from_slice(&[c, 0, 0, 0]);
    }
    point_cloud2(h, &LABELLED_FIELDS, 16, &data, true)
}

/// The fields of a Velodyne driver's cloud (`velodyne_pointcloud`): `x y z intensity`
/// float32, `ring` uint16, `time` float32 (s after the stamp); 22-byte points.
pub const VELODYNE_FIELDS: [FieldSpec; 6] = [
    FieldSpec { name: "x", datatype: Datatype::F32, offset: 0 },
    FieldSpec { name: "y", datatype: Datatype::F32, offset: 4 },
    FieldSpec { name: "z", datatype: Datatype::F32, offset: 8 },
    FieldSpec { name: "intensity", datatype: Datatype::F32, offset: 12 },
    FieldSpec { name: "ring", datatype: Datatype::U16, offset: 16 },
    FieldSpec { name: "time", datatype: Datatype::F32, offset: 18 },
];

/// A cloud in the Velodyne layout: per point `[x, y, z, intensity]`, ring and time (s after
/// the header's stamp).
pub fn velodyne_cloud(h: &Header, points: impl Iterator<Item = ([f32; 4], u16, f32)>) -> Payload {
    let mut data = Vec::new();
    for (p, ring, t) in points {
        for v in p {
            data.extend_from_slice(&v.to_le_bytes());
        }
        data.extend_from_slice(&ring.to_le_bytes());
        data.extend_from_slice(&t.to_le_bytes());
    }
    point_cloud2(h, &VELODYNE_FIELDS, 22, &data, true)
}

/// `vox_msgs/VoxGrid` (the original system's): a 2D + t grid of bytes, cell `(row, col)` of
/// layer `t` at `data[col + width·(row + height·t)]`.
#[derive(Debug, Clone, PartialEq)]
pub struct VoxGrid {
    /// Header (frame: the map; stamp: the frame the prediction was made from).
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Time layers.
    pub depth: u32,
    /// Cell size, m.
    pub dl: f32,
    /// Time between layers, s.
    pub dt: f32,
    /// Corner of cell (0, 0) in x, y, m; time of layer 0 after the stamp in z, s.
    pub origin: [f64; 3],
    /// Orientation of the grid in the plane, rad.
    pub theta: f32,
    /// `width·height·depth` bytes.
    pub data: Vec<u8>,
}

/// Serializes a [`VoxGrid`].
pub fn vox_grid(v: &VoxGrid) -> Payload {
    let mut w = Writer::default();
    write_header(&mut w, &v.header);
    w.u32(v.height).u32(v.width).u32(v.depth).f32(v.dl).f32(v.dt);
    write_point(&mut w, v.origin);
    w.f32(v.theta).byte_array(&v.data);
    w.buf
}

/// Decodes a `vox_msgs/VoxGrid` payload.
pub fn decode_vox_grid(payload: &[u8]) -> Result<VoxGrid, WireError> {
    let mut r = Reader::new(payload);
    let header = header(&mut r)?;
    let (height, width, depth) = (r.u32("height")?, r.u32("width")?, r.u32("depth")?);
    let (dl, dt) = (r.f32("dl")?, r.f32("dt")?);
    let origin = r.f64s::<3>("origin")?;
    let theta = r.f32("theta")?;
    let data = r.byte_array("data")?.to_vec();
    r.finish()?;
    Ok(VoxGrid { header, height, width, depth, dl, dt, origin, theta, data })
}

/// `nav_msgs/OccupancyGrid`: cell `(row, col)` at `data[col + width·row]`, 0–100 or −1.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    /// Header.
    pub header: Header,
    /// `info.map_load_time`.
    pub map_load_time: Stamp,
    /// Cell size, m.
    pub resolution: f32,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// The pose of cell (0, 0)'s corner in the header's frame.
    pub origin: Iso3,
    /// Occupancy, percent (−1 unknown).
    pub data: Vec<i8>,
}

/// Serializes an [`OccupancyGrid`].
pub fn occupancy_grid(g: &OccupancyGrid) -> Payload {
    let mut w = Writer::default();
    write_header(&mut w, &g.header);
    w.time(g.map_load_time).f32(g.resolution).u32(g.width).u32(g.height);
    write_pose(&mut w, &g.origin);
    w.u32(g.data.len() as u32);
    w.buf.extend(g.data.iter().map(|&v| v as u8));
    w.buf
}

/// Decodes a `nav_msgs/OccupancyGrid` payload.
pub fn decode_occupancy_grid(payload: &[u8]) -> Result<OccupancyGrid, WireError> {
    let mut r = Reader::new(payload);
    let header = header(&mut r)?;
    let map_load_time = r.time("info.map_load_time")?;
    let resolution = r.f32("info.resolution")?;
    let (width, height) = (r.u32("info.width")?, r.u32("info.height")?);
    let origin = raw_pose(&mut r, "info.origin.position", "info.origin.orientation")?
        .to_iso()
        .ok_or(WireError::Invalid { field: "info.origin", reason: "not a finite pose".into() })?;
    let data = r.byte_array("data")?.iter().map(|&b| b as i8).collect();
    r.finish()?;
    Ok(OccupancyGrid { header, map_load_time, resolution, width, height, origin, data })
}

/// `tf2_msgs/TFMessage` of `(header, child frame, parent ← child)`.
pub fn tf_message(transforms: &[(Header, &str, Iso3)]) -> Payload {
    let mut w = Writer::default();
    w.u32(transforms.len() as u32);
    for (h, child, t) in transforms {
        write_header(&mut w, h);
        w.string(child);
        write_pose(&mut w, t);
    }
    w.buf
}

/// `nav_msgs/Odometry` with a pose and a body-frame twist (linear xyz, angular xyz), zero
/// covariances.
pub fn odometry(h: &Header, child_frame: &str, pose: &Iso3, twist: [f64; 6]) -> Payload {
    let mut w = Writer::default();
    write_header(&mut w, h);
    w.string(child_frame);
    write_pose(&mut w, pose);
    w.raw(&[0u8; 36 * 8]);
    for v in twist {
        w.f64(v);
    }
    w.raw(&[0u8; 36 * 8]);
    w.buf
}

/// `rosgraph_msgs/Clock`.
pub fn clock(stamp: Stamp) -> Payload {
    let mut w = Writer::default();
    w.time(stamp);
    w.buf
}

/// `geometry_msgs/Twist`: `[vx, vy, vz, wx, wy, wz]`.
pub fn twist(v: [f64; 6]) -> Payload {
    let mut w = Writer::default();
    for x in v {
        w.f64(x);
    }
    w.buf
}

/// Decodes a `geometry_msgs/Twist` payload: `[vx, vy, vz, wx, wy, wz]`.
pub fn decode_twist(payload: &[u8]) -> Result<[f64; 6], WireError> {
    let mut r = Reader::new(payload);
    let v = r.f64s::<6>("twist")?;
    r.finish()?;
    Ok(v)
}

/// `geometry_msgs/PoseStamped`.
pub fn pose_stamped(h: &Header, pose: &Iso3) -> Payload {
    let mut w = Writer::default();
    write_header(&mut w, h);
    write_pose(&mut w, pose);
    w.buf
}

/// Decodes a `geometry_msgs/PoseStamped` payload.
pub fn decode_pose_stamped(payload: &[u8]) -> Result<(Header, RawPose), WireError> {
    let mut r = Reader::new(payload);
    let h = header(&mut r)?;
    let p = raw_pose(&mut r, "pose.position", "pose.orientation")?;
    r.finish()?;
    Ok((h, p))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{decode_odometry, decode_point_cloud2, decode_tf_message};
    use nalgebra::{Translation3, UnitQuaternion};

    fn h(frame: &str) -> Header {
        Header { seq: 7, stamp: Stamp(1_700_000_000_250_000_000), frame_id: frame.into() }
    }

    fn pose() -> Iso3 {
        Iso3::from_parts(Translation3::new(1.0, -2.0, 0.5), UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7))
    }

    #[test]
    fn clouds_read_back_with_the_import_decoder() {
        let pts = [([1.0f32, 2.0, 3.0, 40.0], 3u16, 0.01f32), ([-1.0, 0.5, 0.0, 7.0], 15, 0.09)];
        let payload = velodyne_cloud(&h("velodyne"), pts.iter().copied());
        let msg = decode_point_cloud2(&payload).unwrap();
        assert_eq!((msg.width, msg.point_step, msg.header.frame_id.as_str()), (2, 22, "velodyne"));
        let d = crate::cloud::decode_cloud(&msg, 0.0).unwrap();
        assert_eq!(d.layout, crate::Layout::Velodyne);
        assert_eq!(
            (d.cloud.x[1], d.cloud.ring.as_ref().unwrap()[1], d.cloud.time_s.as_ref().unwrap()[1]),
            (-1.0, 15, 0.09)
        );
        let payload = labelled_cloud(&h("map"), [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]].into_iter(), &[2, 4]);
        let msg = decode_point_cloud2(&payload).unwrap();
        assert_eq!((msg.width, msg.field("classif").unwrap().offset), (2, 12));
        assert_eq!(msg.data[16 + 12], 4);
    }

    #[test]
    fn grids_round_trip() {
        let v = VoxGrid {
            header: h("map"),
            height: 2,
            width: 3,
            depth: 2,
            dl: 0.12,
            dt: 0.1,
            origin: [-5.0, 3.0, 0.1],
            theta: 0.0,
            data: (0..12).collect(),
        };
        assert_eq!(decode_vox_grid(&vox_grid(&v)).unwrap(), v);
        let g = OccupancyGrid {
            header: h("map"),
            map_load_time: Stamp(5),
            resolution: 0.12,
            width: 2,
            height: 1,
            origin: Iso3::translation(1.0, 2.0, 0.0),
            data: vec![-1, 100],
        };
        assert_eq!(decode_occupancy_grid(&occupancy_grid(&g)).unwrap(), g);
    }

    #[test]
    fn poses_round_trip_through_tf_odometry_and_goals() {
        let tf = decode_tf_message(&tf_message(&[(h("odom"), "base_link", pose())])).unwrap();
        assert_eq!((tf[0].header.frame_id.as_str(), tf[0].child_frame_id.as_str()), ("odom", "base_link"));
        assert!((tf[0].transform.to_iso().unwrap().to_homogeneous() - pose().to_homogeneous()).abs().max() < 1e-12);
        let o = decode_odometry(&odometry(&h("odom"), "base_link", &pose(), [0.5, 0.0, 0.0, 0.0, 0.0, 0.2])).unwrap();
        assert!((o.pose.to_iso().unwrap().to_homogeneous() - pose().to_homogeneous()).abs().max() < 1e-12);
        let (gh, gp) = decode_pose_stamped(&pose_stamped(&h("map"), &pose())).unwrap();
        assert_eq!(gh.seq, 7);
        assert_eq!(gp.position, [1.0, -2.0, 0.5]);
        assert_eq!(decode_twist(&twist([1.0, 0.0, 0.0, 0.0, 0.0, -0.5])).unwrap(), [1.0, 0.0, 0.0, 0.0, 0.0, -0.5]);
        assert_eq!(clock(Stamp(1_000_000_001_500_000_000)), [0x01, 0xca, 0x9a, 0x3b, 0x00, 0x65, 0xcd, 0x1d]);
    }
}
