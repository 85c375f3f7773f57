//! `runs/<s>/sim/world.json`: the world instance a session was recorded in (its solids,
//! bounds and seeds), so that it can be drawn and compared against later.

use foresee_core::SimCategory;
use foresee_lidar::{Aabb, Shape, Solid};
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

/// Where the movable objects (tables, chairs) of several recorded worlds stood, as the
/// evaluation of the labels needs it: a movable point that lies on one of them in every
/// session a map was built from was never seen absent, so no method could call it movable.
#[derive(Debug, Clone)]
pub struct MovablePresence {
    /// Each world's movable shapes with their bounding boxes padded by the tolerance.
    worlds: Vec<Vec<(Shape, Aabb)>>,
    tolerance_m: f64,
}

impl MovablePresence {
    /// The tolerance the evaluations use, m: the lidar's range noise, the trajectory's
    /// alignment on the truth and the map's voxel are each a few centimetres.
    pub const TOLERANCE_M: f64 = 0.10;

    /// The movable solids of each `world.json` in `paths`; a point counts as on a solid within
    /// `tolerance_m` of its surface or inside it.
    pub fn read(paths: &[PathBuf], tolerance_m: f64) -> Result<MovablePresence, WorldFileError> {
        let mut worlds = Vec::with_capacity(paths.len());
        for p in paths {
            let (_, solids) = read_world(p)?;
            worlds.push(movable_shapes(&solids, tolerance_m));
        }
        Ok(MovablePresence { worlds, tolerance_m })
    }

    /// From solids already in memory, one list per world.
    pub fn from_solids(worlds: &[Vec<Solid>], tolerance_m: f64) -> MovablePresence {
        MovablePresence { worlds: worlds.iter().map(|s| movable_shapes(s, tolerance_m)).collect(), tolerance_m }
    }

    /// Whether every world has a movable solid within the tolerance of `p` (false without worlds).
    pub fn in_every_world(&self, p: [f64; 3]) -> bool {
        !self.worlds.is_empty()
            && self.worlds.iter().all(|w| {
                w.iter().any(|(shape, b)| {
                    (0..3).all(|k| p[k] >= b.min[k] && p[k] <= b.max[k])
                        && shape.signed_distance(Point3::from(p)) <= self.tolerance_m
                })
            })
    }
}

fn movable_shapes(solids: &[Solid], tolerance_m: f64) -> Vec<(Shape, Aabb)> {
    solids
        .iter()
        .filter(|s| s.category.ideal_label() == foresee_core::Label::Movable)
        .map(|s| (s.shape, s.shape.aabb().padded(tolerance_m)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(x: f64, y: f64) -> Solid {
        Solid {
            shape: Shape::Box {
                center: Point3::new(x, y, 0.4),
                half_extents: Vector3::new(0.6, 0.4, 0.4),
                yaw_rad: 0.3,
            },
            category: SimCategory::Table,
            owner: 1,
        }
    }

    #[test]
    fn a_point_is_never_absent_only_when_every_world_has_furniture_there() {
        let wall = Solid {
            shape: Shape::Box {
                center: Point3::new(0.0, 3.0, 1.5),
                half_extents: Vector3::new(5.0, 0.1, 1.5),
                yaw_rad: 0.0,
            },
            category: SimCategory::Wall,
            owner: u32::MAX,
        };
        let same = vec![table(0.0, 0.0), wall];
        let moved = vec![table(2.0, 0.0), wall];
        let top = [0.0, 0.0, 0.8];
        let t = MovablePresence::TOLERANCE_M;
        assert!(MovablePresence::from_solids(&[same.clone(), same.clone()], t).in_every_world(top));
        assert!(!MovablePresence::from_solids(&[same.clone(), moved.clone()], t).in_every_world(top));
        // the tolerance: 5 cm above the top is on it, 20 cm is not
        let p = MovablePresence::from_solids(std::slice::from_ref(&same), t);
        assert!(p.in_every_world([0.0, 0.0, 0.85]) && !p.in_every_world([0.0, 0.0, 1.0]));
        // walls are not movable; no world is no evidence
        assert!(!p.in_every_world([0.0, 3.0, 1.0]));
        assert!(!MovablePresence::from_solids(&[], t).in_every_world(top));
    }
}
