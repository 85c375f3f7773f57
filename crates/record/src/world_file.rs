//! `runs/<s>/sim/world.json`: the world instance a session was recorded in (its solids,
//! bounds and seeds), so that it can be drawn and compared against later.

use foresee_core::SimCategory;
use foresee_lidar::{Shape, Solid};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A solid, in a stable serialized form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum SolidRecord {
    /// Upright box rotated about z.
    Box {
        /// Centre, m.
        center: [f64; 3],
        /// Half extents, m.
        half_extents: [f64; 3],
        /// Yaw, rad.
        yaw_rad: f64,
        /// Category value.
        category: u8,
        /// Owner id.
        owner: u32,
    },
    /// Vertical cylinder.
    Cylinder {
        /// Axis position, m.
        center_xy: [f64; 2],
        /// Radius, m.
        radius: f64,
        /// Bottom, m.
        z_min: f64,
        /// Top, m.
        z_max: f64,
        /// Category value.
        category: u8,
        /// Owner id.
        owner: u32,
    },
    /// Capsule.
    Capsule {
        /// One end, m.
        a: [f64; 3],
        /// Other end, m.
        b: [f64; 3],
        /// Radius, m.
        radius: f64,
        /// Category value.
        category: u8,
        /// Owner id.
        owner: u32,
    },
    /// Sphere.
    Sphere {
        /// Centre, m.
        center: [f64; 3],
        /// Radius, m.
        radius: f64,
        /// Category value.
        category: u8,
        /// Owner id.
        owner: u32,
    },
}

impl SolidRecord {
    /// The serialized form of a solid.
    pub fn from_solid(s: &Solid) -> SolidRecord {
        let category = s.category.as_u8();
        let owner = s.owner;
        match s.shape {
            Shape::Box { center, half_extents, yaw_rad } => SolidRecord::Box {
                center: center.coords.into(),
                half_extents: half_extents.into(),
                yaw_rad,
                category,
                owner,
            },
            Shape::Cylinder { center_xy, radius, z_min, z_max } => {
                SolidRecord::Cylinder { center_xy, radius, z_min, z_max, category, owner }
            }
            Shape::Capsule { a, b, radius } => {
                SolidRecord::Capsule { a: a.coords.into(), b: b.coords.into(), radius, category, owner }
            }
            Shape::Sphere { center, radius } => {
                SolidRecord::Sphere { center: center.coords.into(), radius, category, owner }
            }
        }
    }

    /// Back to a solid; `None` for an unknown category value.
    pub fn to_solid(&self) -> Option<Solid> {
        let (shape, category, owner) = match *self {
            SolidRecord::Box { center, half_extents, yaw_rad, category, owner } => (
                Shape::Box { center: Point3::from(center), half_extents: Vector3::from(half_extents), yaw_rad },
                category,
                owner,
            ),
            SolidRecord::Cylinder { center_xy, radius, z_min, z_max, category, owner } => {
                (Shape::Cylinder { center_xy, radius, z_min, z_max }, category, owner)
            }
            SolidRecord::Capsule { a, b, radius, category, owner } => {
                (Shape::Capsule { a: Point3::from(a), b: Point3::from(b), radius }, category, owner)
            }
            SolidRecord::Sphere { center, radius, category, owner } => {
                (Shape::Sphere { center: Point3::from(center), radius }, category, owner)
            }
        };
        Some(Solid { shape, category: SimCategory::from_u8(category)?, owner })
    }
}

/// The world instance of a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldRecord {
    /// World name.
    pub name: String,
    /// Seed of the furniture draw.
    pub furniture_seed: u64,
    /// Lower-left corner of the bounds, m.
    pub bounds_min: [f64; 2],
    /// Upper-right corner of the bounds, m.
    pub bounds_max: [f64; 2],
    /// Every static solid.
    pub solids: Vec<SolidRecord>,
}

/// Why `world.json` cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum WorldFileError {
    /// File system error.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: std::io::Error,
    },
    /// Invalid JSON or content.
    #[error("{path}: {reason}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// Reads `world.json`.
pub fn read_world(path: &Path) -> Result<(WorldRecord, Vec<Solid>), WorldFileError> {
    let text = std::fs::read_to_string(path).map_err(|cause| WorldFileError::Io { path: path.to_path_buf(), cause })?;
    let rec: WorldRecord = serde_json::from_str(&text)
        .map_err(|e| WorldFileError::Invalid { path: path.to_path_buf(), reason: e.to_string() })?;
    let solids = rec
        .solids
        .iter()
        .enumerate()
        .map(|(i, s)| {
            s.to_solid().ok_or_else(|| WorldFileError::Invalid {
                path: path.to_path_buf(),
                reason: format!("solid {i}: unknown category"),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((rec, solids))
}
