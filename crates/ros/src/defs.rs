//! The ROS 1 message definitions foresee publishes and reads, embedded from the `.msg` files
//! of `crates/ros/msg/` (kept byte for byte as published: see `msg/LICENCES.md`), with the
//! two things a connection needs from them: the definition with its dependencies as
//! `gendeps --cat` prints it ([`full_text`], the `message_definition` of a connection
//! header and of a bag's connection record) and the md5sum ROS computes from it ([`md5sum`]).
//!
//! The md5sum rule (genmsg): the definition without comments and blank lines, constants
//! first (`type NAME=value`), then the fields (`type name`), where the type of a field of
//! message type is replaced by that type's md5sum (arrays too: `Point[] p` → `<md5> p`),
//! lines joined by `\n`.

use std::collections::BTreeSet;

/// One message type: its full name and its `.msg` text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MsgDef {
    /// `package/Type`.
    pub name: &'static str,
    /// The `.msg` file's text.
    pub text: &'static str,
}

macro_rules! defs {
    ($($pkg:literal / $ty:literal),* $(,)?) => {
        /// Every embedded definition.
        pub const DEFS: &[MsgDef] = &[$(MsgDef {
            name: concat!($pkg, "/", $ty),
            text: include_str!(concat!("../msg/", $pkg, "/", $ty, ".msg")),
        }),*];
    };
}

defs!(
    "std_msgs" / "Header",
    "geometry_msgs" / "Point",
    "geometry_msgs" / "Quaternion",
    "geometry_msgs" / "Pose",
    "geometry_msgs" / "PoseStamped",
    "geometry_msgs" / "PoseWithCovariance",
    "geometry_msgs" / "Twist",
    "geometry_msgs" / "TwistWithCovariance",
    "geometry_msgs" / "Vector3",
    "geometry_msgs" / "Transform",
    "geometry_msgs" / "TransformStamped",
    "sensor_msgs" / "PointCloud2",
    "sensor_msgs" / "PointField",
    "nav_msgs" / "OccupancyGrid",
    "nav_msgs" / "MapMetaData",
    "nav_msgs" / "Odometry",
    "tf2_msgs" / "TFMessage",
    "rosgraph_msgs" / "Clock",
    "vox_msgs" / "VoxGrid",
);

/// The types foresee's nodes publish or subscribe to.
pub const TOPIC_TYPES: &[&str] = &[
    "sensor_msgs/PointCloud2",
    "nav_msgs/Odometry",
    "nav_msgs/OccupancyGrid",
    "tf2_msgs/TFMessage",
    "vox_msgs/VoxGrid",
    "rosgraph_msgs/Clock",
    "geometry_msgs/Twist",
    "geometry_msgs/PoseStamped",
];

/// A type with no definition here.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no message definition of '{0}' (foresee has: {list})", list = DEFS.iter().map(|d| d.name).collect::<Vec<_>>().join(", "))]
pub struct UnknownType(pub String);

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32",
    "float64", "string", "time", "duration",
];

/// The definition of `name` (`package/Type`).
pub fn def(name: &str) -> Result<&'static MsgDef, UnknownType> {
    DEFS.iter().find(|d| d.name == name).ok_or_else(|| UnknownType(name.into()))
}

/// A line of a definition without its comment, trimmed.
fn statement(line: &str) -> &str {
    line.split('#').next().unwrap_or("").trim()
}

/// The (type, rest) statements of a definition, comments and blank lines dropped.
fn statements(text: &str) -> impl Iterator<Item = (&str, &str)> {
    text.lines().map(statement).filter(|l| !l.is_empty()).filter_map(|l| l.split_once(char::is_whitespace))
}

/// The base type of a field type (`geometry_msgs/Point[3]` → `geometry_msgs/Point`).
fn base_type(ty: &str) -> &str {
    ty.split('[').next().unwrap_or(ty)
}

/// The full name of a field's message type as seen from package `pkg`, or `None` for a
/// primitive.
fn resolve(pkg: &str, ty: &str) -> Option<String> {
    let base = base_type(ty);
    if PRIMITIVES.contains(&base) {
        None
    } else if base == "Header" {
        Some("std_msgs/Header".into())
    } else if base.contains('/') {
        Some(base.into())
    } else {
        Some(format!("{pkg}/{base}"))
    }
}

fn package(name: &str) -> &str {
    name.split('/').next().unwrap_or(name)
}

/// The message types `name` uses, depth first in the order of its fields, each once.
pub fn dependencies(name: &str) -> Result<Vec<&'static str>, UnknownType> {
    fn walk(name: &str, seen: &mut BTreeSet<&'static str>, out: &mut Vec<&'static str>) -> Result<(), UnknownType> {
        let d = def(name)?;
        for (ty, rest) in statements(d.text) {
            if rest.contains('=') {
                continue; // a constant
            }
            if let Some(dep) = resolve(package(d.name), ty) {
                let dep = def(&dep)?;
                if seen.insert(dep.name) {
                    out.push(dep.name);
                    walk(dep.name, seen, out)?;
                }
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk(name, &mut BTreeSet::new(), &mut out)?;
    Ok(out)
}

/// The definition of `name` followed by those of its dependencies, as `gendeps --cat`
/// prints it (genmsg's `compute_full_text`).
pub fn full_text(name: &str) -> Result<String, UnknownType> {
    let mut s = String::from(def(name)?.text);
    s.push('\n');
    for dep in dependencies(name)? {
        s.push_str(&"=".repeat(80));
        s.push_str("\nMSG: ");
        s.push_str(dep);
        s.push('\n');
        s.push_str(def(dep)?.text);
        s.push('\n');
    }
    s.pop();
    Ok(s)
}

/// The text whose md5 is the type's md5sum (see the module's documentation).
pub fn md5_text(name: &str) -> Result<String, UnknownType> {
    let d = def(name)?;
    let mut constants = Vec::new();
    let mut fields = Vec::new();
    for (ty, rest) in statements(d.text) {
        let rest = rest.trim();
        if let Some((cname, value)) = rest.split_once('=') {
            constants.push(format!("{ty} {}={}", cname.trim(), value.trim()));
        } else if let Some(dep) = resolve(package(d.name), ty) {
            fields.push(format!("{} {rest}", md5sum(&dep)?));
        } else {
            fields.push(format!("{ty} {rest}"));
        }
    }
    constants.extend(fields);
    Ok(constants.join("\n"))
}

/// The md5sum of `name`, 32 hex digits.
pub fn md5sum(name: &str) -> Result<String, UnknownType> {
    Ok(format!("{:x}", md5::compute(md5_text(name)?.as_bytes())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_md5sums_the_decoders_check_and_the_original_voxgrid() {
        assert_eq!(md5sum("sensor_msgs/PointCloud2").unwrap(), crate::msg::POINT_CLOUD2_MD5);
        assert_eq!(md5sum("nav_msgs/Odometry").unwrap(), crate::msg::ODOMETRY_MD5);
        assert_eq!(md5sum("tf2_msgs/TFMessage").unwrap(), crate::msg::TF_MESSAGE_MD5);
        // the original system's vox_msgs/VoxGrid (the and the original's value)
        assert_eq!(md5sum("vox_msgs/VoxGrid").unwrap(), "1d25ba0a8468b05233fc2cee91e19528");
        assert_eq!(md5sum("std_msgs/Header").unwrap(), "2176decaecbce78abc3b96ef049fabed");
    }

    #[test]
    fn full_text_lists_each_dependency_once_depth_first() {
        assert_eq!(
            dependencies("nav_msgs/Odometry").unwrap(),
            [
                "std_msgs/Header",
                "geometry_msgs/PoseWithCovariance",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion",
                "geometry_msgs/TwistWithCovariance",
                "geometry_msgs/Twist",
                "geometry_msgs/Vector3"
            ]
        );
        let t = full_text("vox_msgs/VoxGrid").unwrap();
        assert!(t.starts_with(def("vox_msgs/VoxGrid").unwrap().text));
        assert_eq!(t.matches("\nMSG: ").count(), 2, "{t}");
        let e = full_text("std_msgs/String").unwrap_err();
        assert!(e.to_string().contains("std_msgs/String") && e.to_string().contains("vox_msgs/VoxGrid"), "{e}");
    }

    #[test]
    fn every_topic_type_resolves() {
        for t in TOPIC_TYPES {
            full_text(t).unwrap();
            assert_eq!(md5sum(t).unwrap().len(), 32);
        }
    }
}
