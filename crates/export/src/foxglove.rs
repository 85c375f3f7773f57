//! Foxglove's well-known message types (`foxglove.PointCloud`, `foxglove.FrameTransform`,
//! `foxglove.SceneUpdate`, `foxglove.Grid`) as JSON messages, with JSON Schemas of the fields
//! we write. Foxglove recognises a channel by its schema name; binary fields (`data`) are
//! base64 strings in the JSON encoding.

use base64::Engine as _;
use foresee_core::{Iso3, Stamp};
use serde_json::{Value, json};

/// Field types of `foxglove.PackedElementField`.
pub mod numeric {
    /// `UINT8`.
    pub const UINT8: u32 = 1;
    /// `UINT16`.
    pub const UINT16: u32 = 3;
    /// `FLOAT32`.
    pub const FLOAT32: u32 = 7;
}

/// A schema: its registered name and its JSON Schema text.
#[derive(Debug, Clone)]
pub struct Schema {
    /// The name Foxglove knows (`foxglove.PointCloud`, …).
    pub name: &'static str,
    /// The JSON Schema of the message.
    pub json_schema: String,
}

fn time_schema() -> Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}}})
}

fn vector3_schema() -> Value {
    json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}})
}

fn quaternion_schema() -> Value {
    json!({"type": "object", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}})
}

fn pose_schema() -> Value {
    json!({"type": "object", "properties": {"position": vector3_schema(), "orientation": quaternion_schema()}})
}

fn fields_schema() -> Value {
    json!({"type": "array", "items": {"type": "object", "properties": {
        "name": {"type": "string"}, "offset": {"type": "integer"}, "type": {"type": "integer"}}}})
}

fn schema(name: &'static str, title: &str, properties: Value) -> Schema {
    let s = json!({"title": name, "description": title, "type": "object", "properties": properties});
    Schema { name, json_schema: s.to_string() }
}

/// `foxglove.PointCloud`.
pub fn point_cloud_schema() -> Schema {
    schema(
        "foxglove.PointCloud",
        "A collection of N-dimensional points",
        json!({
            "timestamp": time_schema(), "frame_id": {"type": "string"}, "pose": pose_schema(),
            "point_stride": {"type": "integer"}, "fields": fields_schema(),
            "data": {"type": "string", "contentEncoding": "base64"}
        }),
    )
}

/// `foxglove.FrameTransform`.
pub fn frame_transform_schema() -> Schema {
    schema(
        "foxglove.FrameTransform",
        "A transform between two reference frames in 3D space",
        json!({
            "timestamp": time_schema(), "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
            "translation": vector3_schema(), "rotation": quaternion_schema()
        }),
    )
}

/// `foxglove.SceneUpdate` (cylinder entities only).
pub fn scene_update_schema() -> Schema {
    let color = json!({"type": "object", "properties": {
        "r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}});
    let cylinder = json!({"type": "object", "properties": {
        "pose": pose_schema(), "size": vector3_schema(), "bottom_scale": {"type": "number"},
        "top_scale": {"type": "number"}, "color": color}});
    let entity = json!({"type": "object", "properties": {
        "timestamp": time_schema(), "frame_id": {"type": "string"}, "id": {"type": "string"},
        "lifetime": time_schema(), "frame_locked": {"type": "boolean"},
        "cylinders": {"type": "array", "items": cylinder}}});
    schema(
        "foxglove.SceneUpdate",
        "An update to the entities displayed in a 3D scene",
        json!({"deletions": {"type": "array"}, "entities": {"type": "array", "items": entity}}),
    )
}

/// `foxglove.Grid`.
pub fn grid_schema() -> Schema {
    schema(
        "foxglove.Grid",
        "A 2D grid of data",
        json!({
            "timestamp": time_schema(), "frame_id": {"type": "string"}, "pose": pose_schema(),
            "column_count": {"type": "integer"}, "cell_size": {"type": "object", "properties": {
                "x": {"type": "number"}, "y": {"type": "number"}}},
            "row_stride": {"type": "integer"}, "cell_stride": {"type": "integer"}, "fields": fields_schema(),
            "data": {"type": "string", "contentEncoding": "base64"}
        }),
    )
}

/// `{sec, nsec}` of a stamp (nanoseconds since the epoch, not negative).
pub fn time(stamp: Stamp) -> Value {
    let ns = stamp.0.max(0);
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn vector3(v: [f64; 3]) -> Value {
    json!({"x": v[0], "y": v[1], "z": v[2]})
}

fn quaternion(pose: &Iso3) -> Value {
    let q = pose.rotation.quaternion();
    json!({"x": q.i, "y": q.j, "z": q.k, "w": q.w})
}

/// `foxglove.Pose` of an isometry.
pub fn pose(p: &Iso3) -> Value {
    let t = p.translation.vector;
    json!({"position": vector3([t.x, t.y, t.z]), "orientation": quaternion(p)})
}

fn base64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// Bytes of one point of [`point_cloud`]: x, y, z as f32, then the label as u8 when given.
pub fn point_stride(with_labels: bool) -> usize {
    12 + usize::from(with_labels)
}

/// A `foxglove.PointCloud` of `xyz` in `frame_id`, with a `label` field (0 uncertain, 1 ground,
/// 2 permanent, 3 movable, 4 dynamic) when `labels` is given (one per point).
pub fn point_cloud(stamp: Stamp, frame_id: &str, xyz: &[[f32; 3]], labels: Option<&[u8]>) -> Value {
    let stride = point_stride(labels.is_some());
    let mut data = Vec::with_capacity(stride * xyz.len());
    for (i, p) in xyz.iter().enumerate() {
        for v in p {
            data.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(l) = labels {
            data.push(l[i]);
        }
    }
    let mut fields = vec![
        json!({"name": "x", "offset": 0, "type": numeric::FLOAT32}),
        json!({"name": "y", "offset": 4, "type": numeric::FLOAT32}),
        json!({"name": "z", "offset": 8, "type": numeric::FLOAT32}),
    ];
    if labels.is_some() {
        fields.push(json!({"name": "label", "offset": 12, "type": numeric::UINT8}));
    }
    json!({
        "timestamp": time(stamp), "frame_id": frame_id, "pose": pose(&Iso3::identity()),
        "point_stride": stride, "fields": fields, "data": base64(&data)
    })
}

/// A `foxglove.FrameTransform`: `parent_from_child`.
pub fn frame_transform(stamp: Stamp, parent: &str, child: &str, parent_from_child: &Iso3) -> Value {
    let t = parent_from_child.translation.vector;
    json!({
        "timestamp": time(stamp), "parent_frame_id": parent, "child_frame_id": child,
        "translation": vector3([t.x, t.y, t.z]), "rotation": quaternion(parent_from_child)
    })
}

/// One person of a [`scene_update`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Person {
    /// Actor id.
    pub id: u32,
    /// Position on the floor, map frame, m.
    pub xy: [f64; 2],
    /// Height, m.
    pub height_m: f64,
    /// Walking (red) or standing (orange).
    pub moving: bool,
}

/// Body diameter of the cylinders of [`scene_update`], m.
pub const PERSON_DIAMETER_M: f64 = 0.5;

/// A `foxglove.SceneUpdate` with one cylinder per person (entity id `person/<id>`, lasting
/// `lifetime_s`), standing on the floor of `frame_id`.
pub fn scene_update(stamp: Stamp, frame_id: &str, people: &[Person], lifetime_s: f64) -> Value {
    let lifetime = Stamp::from_secs_f64(lifetime_s);
    let entities: Vec<Value> = people
        .iter()
        .map(|p| {
            let centre = Iso3::translation(p.xy[0], p.xy[1], 0.5 * p.height_m);
            let color = if p.moving { json!({"r": 0.9, "g": 0.1, "b": 0.1, "a": 0.8}) } else { json!({"r": 1.0, "g": 0.6, "b": 0.1, "a": 0.8}) };
            json!({
                "timestamp": time(stamp), "frame_id": frame_id, "id": format!("person/{}", p.id),
                "lifetime": time(lifetime), "frame_locked": false,
                "cylinders": [{"pose": pose(&centre), "size": vector3([PERSON_DIAMETER_M, PERSON_DIAMETER_M, p.height_m]),
                    "bottom_scale": 1.0, "top_scale": 1.0, "color": color}]
            })
        })
        .collect();
    json!({"deletions": [], "entities": entities})
}

/// A `foxglove.Grid` of `cells × cells` cells of `cell_m` with the corner of cell (0, 0) at
/// `origin_xy` of `frame_id`, one u8 field per `(name, values)` (row-major, row along +y).
pub fn grid(
    stamp: Stamp,
    frame_id: &str,
    origin_xy: [f64; 2],
    cells: usize,
    cell_m: f64,
    fields: &[(String, Vec<u8>)],
) -> Value {
    let k = fields.len();
    let mut data = vec![0u8; cells * cells * k];
    for (f, (_, values)) in fields.iter().enumerate() {
        for (i, v) in values.iter().enumerate().take(cells * cells) {
            data[i * k + f] = *v;
        }
    }
    let field_list: Vec<Value> = fields
        .iter()
        .enumerate()
        .map(|(f, (name, _))| json!({"name": name, "offset": f, "type": numeric::UINT8}))
        .collect();
    json!({
        "timestamp": time(stamp), "frame_id": frame_id,
        "pose": pose(&Iso3::translation(origin_xy[0], origin_xy[1], 0.0)),
        "column_count": cells, "cell_size": {"x": cell_m, "y": cell_m},
        "row_stride": cells * k, "cell_stride": k, "fields": field_list, "data": base64(&data)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(v: &Value) -> Vec<u8> {
        base64::engine::general_purpose::STANDARD.decode(v["data"].as_str().unwrap()).unwrap()
    }

    #[test]
    fn point_cloud_packs_points_and_labels() {
        let xyz = [[1.0f32, -2.0, 0.5], [3.25, 0.0, -1.0]];
        let m = point_cloud(Stamp(1_500_000_000), "lidar", &xyz, Some(&[4, 1]));
        assert_eq!(m["timestamp"], json!({"sec": 1, "nsec": 500_000_000}));
        assert_eq!(m["point_stride"], 13);
        let d = decode(&m);
        assert_eq!(d.len(), 26);
        assert_eq!(f32::from_le_bytes(d[13 + 4..13 + 8].try_into().unwrap()), 0.0);
        assert_eq!(f32::from_le_bytes(d[0..4].try_into().unwrap()), 1.0);
        assert_eq!(f32::from_le_bytes(d[13..17].try_into().unwrap()), 3.25);
        assert_eq!((d[12], d[25]), (4, 1));
        let plain = point_cloud(Stamp(0), "lidar", &xyz, None);
        assert_eq!((plain["point_stride"].as_u64(), decode(&plain).len()), (Some(12), 24));
        assert_eq!(plain["fields"].as_array().unwrap().len(), 3);
    }

    #[test]
    fn grid_interleaves_fields_per_cell() {
        let m = grid(
            Stamp(0),
            "map",
            [1.0, 2.0],
            2,
            0.12,
            &[("a".into(), vec![1, 2, 3, 4]), ("b".into(), vec![10, 20, 30, 40])],
        );
        assert_eq!(decode(&m), vec![1, 10, 2, 20, 3, 30, 4, 40]);
        assert_eq!((m["row_stride"].as_u64(), m["cell_stride"].as_u64()), (Some(4), Some(2)));
        assert_eq!(m["pose"]["position"], json!({"x": 1.0, "y": 2.0, "z": 0.0}));
    }

    #[test]
    fn schemas_are_json_and_named() {
        for s in [point_cloud_schema(), frame_transform_schema(), scene_update_schema(), grid_schema()] {
            let v: Value = serde_json::from_str(&s.json_schema).unwrap();
            assert_eq!(v["title"], s.name);
            assert!(s.name.starts_with("foxglove."));
        }
    }
}
