//! Shared fixtures: a small room with a table and a short tour.
#![allow(dead_code)]

use foresee_nav::NavConfig;
use foresee_sim::World;

/// A 12 × 8 m room, one table slot in the middle, two crowd goals; the robot goes from
/// (1.5, 4) to (10.5, 4) (or to `tour`).
pub fn small_world(tour: &str) -> World {
    World::from_toml(&small_world_toml(tour), "small.toml").unwrap()
}

/// The TOML text of [`small_world`].
pub fn small_world_toml(tour: &str) -> String {
    format!(
        r#"
name = "small"
table_probability = 1.0
bounds = {{ min = [-1.0, -1.0], max = [13.0, 9.0] }}
robot = {{ position = [1.5, 4.0], yaw_deg = 0.0 }}
tour = {{ waypoints = {tour} }}

[[walls]]
name = "s"
from = [0.0, 0.0]
to = [12.0, 0.0]
[[walls]]
name = "n"
from = [0.0, 8.0]
to = [12.0, 8.0]
[[walls]]
name = "w"
from = [0.0, 0.0]
to = [0.0, 8.0]
[[walls]]
name = "e"
from = [12.0, 0.0]
to = [12.0, 8.0]

[[rooms]]
name = "room"
rect = {{ min = [0.0, 0.0], max = [12.0, 8.0] }}

[[table_slots]]
name = "t"
center = [7.0, 6.2]

[[goals]]
name = "a"
position = [6.0, 1.0]
[[goals]]
name = "b"
position = [2.0, 7.0]
[[goals]]
name = "c"
position = [11.0, 1.5]
"#
    )
}

/// The paper's closed loop with a sparse crowd (3 actors in the 96 m² room).
pub fn sparse_config() -> NavConfig {
    let mut nav = NavConfig::default();
    nav.sim.crowd.density_per_m2 = 0.035;
    nav.sim.crowd.density_jitter_per_m2 = 0.0;
    nav
}
