//! The human-editable world description (TOML, see `worlds/README.md`). Plain data with
//! serde; [`super::World::validate`] checks it and [`super::World::instantiate`] turns it
//! into solids and flow fields.

use foresee_core::SimCategory;
use serde::{Deserialize, Serialize};

/// A building: bounds, walls, rooms, furniture, goals, robot start and tour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// Name of the world.
    pub name: String,
    /// Rectangle containing everything.
    pub bounds: Rect,
    /// Wall segments. Doorways are gaps between segments.
    #[serde(default)]
    pub walls: Vec<Wall>,
    /// Closed doors: wall-like segments labelled `Door`.
    #[serde(default)]
    pub doors: Vec<Wall>,
    /// Named rooms where actors are spawned (density per room area).
    #[serde(default)]
    pub rooms: Vec<Room>,
    /// Fixed box-shaped furniture or structure.
    #[serde(default)]
    pub boxes: Vec<BoxItem>,
    /// Fixed cylinders (pillars, round tables…).
    #[serde(default)]
    pub cylinders: Vec<CylinderItem>,
    /// Positions where a table (with chairs) is placed at random.
    #[serde(default)]
    pub table_slots: Vec<TableSlot>,
    /// Probability that a table slot gets a table. Default 0.5 (reference §9.1.4).
    #[serde(default = "half")]
    pub table_probability: f64,
    /// Goals of the flow fields.
    pub goals: Vec<Goal>,
    /// Robot start pose.
    pub robot: RobotStart,
    /// The robot's default tour.
    #[serde(default)]
    pub tour: Tour,
}

/// An axis-aligned rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    /// Lower-left corner `[x, y]`, m.
    pub min: [f64; 2],
    /// Upper-right corner `[x, y]`, m.
    pub max: [f64; 2],
}

/// A straight wall (or door) segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    /// Name (used in error messages).
    pub name: String,
    /// Start `[x, y]` of the centre line, m.
    pub from: [f64; 2],
    /// End `[x, y]` of the centre line, m.
    pub to: [f64; 2],
    /// Thickness, m. Default 0.2.
    #[serde(default = "wall_thickness")]
    pub thickness: f64,
    /// Height, m. Default 3.0 (2.1 is usual for doors).
    #[serde(default = "wall_height")]
    pub height: f64,
}

/// A room: a rectangle or a polygon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Room {
    /// Name.
    pub name: String,
    /// Axis-aligned extent (give this or `polygon`).
    #[serde(default)]
    pub rect: Option<Rect>,
    /// Simple polygon `[[x, y], …]` (give this or `rect`).
    #[serde(default)]
    pub polygon: Option<Vec<[f64; 2]>>,
    /// Multiplier of the crowd density in this room. Default 1 (the reference's project
    /// room used 3).
    #[serde(default = "one")]
    pub density_scale: f64,
}

/// What a furniture item is, for the lidar labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ItemCategory {
    /// Permanent structure (pillars, counters).
    Wall,
    /// A door.
    Door,
    /// A table.
    Table,
    /// A chair.
    Chair,
}

impl ItemCategory {
    /// The lidar category.
    pub fn sim_category(self) -> SimCategory {
        match self {
            ItemCategory::Wall => SimCategory::Wall,
            ItemCategory::Door => SimCategory::Door,
            ItemCategory::Table => SimCategory::Table,
            ItemCategory::Chair => SimCategory::Chair,
        }
    }
}

/// A box standing on the floor (or raised by `z_min`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxItem {
    /// Name.
    pub name: String,
    /// Category.
    pub category: ItemCategory,
    /// Centre `[x, y]`, m.
    pub center: [f64; 2],
    /// Full size `[x, y, z]` in its own frame, m.
    pub size: [f64; 3],
    /// Rotation about z, degrees. Default 0.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Bottom height, m. Default 0.
    #[serde(default)]
    pub z_min: f64,
}

/// A vertical cylinder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderItem {
    /// Name.
    pub name: String,
    /// Category.
    pub category: ItemCategory,
    /// Centre `[x, y]`, m.
    pub center: [f64; 2],
    /// Radius, m.
    pub radius: f64,
    /// Height, m.
    pub height: f64,
    /// Bottom height, m. Default 0.
    #[serde(default)]
    pub z_min: f64,
}

/// A place where a table may stand, with chairs around it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSlot {
    /// Name.
    pub name: String,
    /// Centre `[x, y]`, m.
    pub center: [f64; 2],
    /// Rotation about z, degrees. Default 0.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Table top size `[x, y]`, m. Default `[1.2, 0.8]`.
    #[serde(default = "table_size")]
    pub size: [f64; 2],
    /// Table height, m. Default 0.75.
    #[serde(default = "table_height")]
    pub height: f64,
    /// Chair positions around the table (split over the two long sides). Default 4.
    #[serde(default = "four")]
    pub chairs: u32,
    /// Probability that each chair is there. Default 0.85.
    #[serde(default = "chair_probability")]
    pub chair_probability: f64,
}

/// A named goal of the flow fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Goal {
    /// Name.
    pub name: String,
    /// Position `[x, y]`, m.
    pub position: [f64; 2],
}

/// The robot's start pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotStart {
    /// Position `[x, y]`, m.
    pub position: [f64; 2],
    /// Heading, degrees. Default 0.
    #[serde(default)]
    pub yaw_deg: f64,
}

/// The robot's scripted tour.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tour {
    /// Waypoints `[[x, y], …]` visited in order after the start.
    #[serde(default)]
    pub waypoints: Vec<[f64; 2]>,
    /// Start over at the first waypoint after the last. Default false.
    #[serde(default, rename = "loop")]
    pub repeat: bool,
}

fn half() -> f64 {
    0.5
}
fn one() -> f64 {
    1.0
}
fn four() -> u32 {
    4
}
fn wall_thickness() -> f64 {
    0.2
}
fn wall_height() -> f64 {
    3.0
}
fn table_size() -> [f64; 2] {
    [1.2, 0.8]
}
fn table_height() -> f64 {
    0.75
}
fn chair_probability() -> f64 {
    0.85
}
