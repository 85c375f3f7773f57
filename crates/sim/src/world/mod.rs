//! Buildings: the TOML description ([`World`]), its validation, its random furniture
//! resolved into a [`WorldInstance`], the built-in worlds and the generators of random
//! rectangular halls and floor plans (offices, L and T shapes).

mod floorplan;
mod furniture;
mod generate;
mod instance;
mod spec;
mod validate;

pub use floorplan::{FloorKind, FloorParams, generate_floor, generated_world};
pub use furniture::BUILDING_OWNER;
pub use generate::{GeneratorParams, generate_world};
pub use instance::{GoalField, OBSTACLE_REACH_M, RoomArea, WorldInstance};
pub use spec::{BoxItem, CylinderItem, Goal, ItemCategory, Rect, RobotStart, Room, TableSlot, Tour, Wall, World};

use crate::error::WorldError;

/// Text of the built-in atrium (~25 × 20 m, tables, pillars, four entrances).
pub const ATRIUM_TOML: &str = include_str!("../../../../worlds/atrium.toml");
/// Text of the built-in hall (40 × 16 m open space, five entrances).
pub const HALL_TOML: &str = include_str!("../../../../worlds/hall.toml");

/// Names of the built-in worlds.
pub const BUILTIN_WORLDS: [&str; 2] = ["atrium", "hall"];

/// A built-in world by name (`atrium`, `hall`).
pub fn builtin_world(name: &str) -> Result<World, WorldError> {
    let text = match name {
        "atrium" => ATRIUM_TOML,
        "hall" => HALL_TOML,
        _ => {
            return Err(WorldError::Invalid {
                item: format!("world '{name}'"),
                reason: format!("no such built-in world; known: {}", BUILTIN_WORLDS.join(", ")),
            });
        }
    };
    World::from_toml(text, name)
}
