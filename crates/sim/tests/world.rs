//! World files parse and validate; every bad world fails with an error naming the item.
#![allow(clippy::unwrap_used)]

mod common;

use foresee_core::SimCategory;
use foresee_sim::world::{ATRIUM_TOML, BUILTIN_WORLDS, GeneratorParams};
use foresee_sim::{World, WorldError, builtin_world, generate_world};

#[test]
fn builtin_worlds_parse_validate_and_instantiate() {
    for name in BUILTIN_WORLDS {
        let w = builtin_world(name).unwrap();
        let inst = w.instantiate(7).unwrap();
        assert!(inst.goals.len() >= 5, "{name}");
        assert!(inst.solids.iter().any(|s| s.category == SimCategory::Wall));
        // The format round-trips through TOML.
        assert_eq!(World::from_toml(&w.to_toml(), name).unwrap(), w);
    }
    let atrium = World::from_toml(ATRIUM_TOML, "atrium").unwrap();
    let area: f64 = atrium.instantiate(0).unwrap().rooms.iter().map(|r| r.area_m2).sum();
    assert_eq!(area, 500.0);
}

#[test]
fn tables_are_drawn_by_seed() {
    let w = builtin_world("atrium").unwrap();
    let count = |seed| w.instantiate(seed).unwrap().solids.iter().filter(|s| s.category == SimCategory::Table).count();
    assert_eq!(count(3), count(3));
    let counts: Vec<usize> = (0..8).map(count).collect();
    assert!(counts.iter().any(|&c| c != counts[0]), "{counts:?}");
    // 14 slots at 50 %, 5 solids per table: on average 35 table solids.
    let mean = counts.iter().sum::<usize>() as f64 / 8.0;
    assert!(mean > 15.0 && mean < 55.0, "{mean}");
    let inst = w.instantiate(3).unwrap();
    assert!(inst.solids.iter().any(|s| s.category == SimCategory::Chair));
}

#[test]
fn generated_worlds_are_valid() {
    for seed in 0..10 {
        let w = generate_world(seed, &GeneratorParams::default()).unwrap();
        w.validate().unwrap();
        assert!(w.instantiate(seed).unwrap().goals.len() >= 3);
        assert_eq!(generate_world(seed, &GeneratorParams::default()).unwrap(), w);
    }
}

fn err(text: &str) -> WorldError {
    World::from_toml(text, "test").unwrap_err()
}

#[test]
fn unknown_field_is_a_parse_error() {
    let e = err(&common::room_with("colour = \"red\""));
    assert!(matches!(&e, WorldError::Parse { message, .. } if message.contains("colour")), "{e}");
}

#[test]
fn overlapping_walls_are_named() {
    let e = err(&common::room_with("[[walls]]\nname = \"dup\"\nfrom = [5.0, 0.0]\nto = [8.0, 0.0]"));
    assert_eq!(e, WorldError::OverlappingWalls { a: "s".into(), b: "dup".into() });
    // Touching end to end is fine.
    World::from_toml(&common::room_with("[[walls]]\nname = \"ext\"\nfrom = [20.0, 0.0]\nto = [25.0, 0.0]"), "t")
        .unwrap();
}

#[test]
fn goal_inside_obstacle_is_named() {
    let e = err(&common::room_with(
        "[[boxes]]\nname = \"crate\"\ncategory = \"wall\"\ncenter = [2.0, 2.0]\nsize = [1.0, 1.0, 1.0]",
    ));
    assert_eq!(e, WorldError::GoalInObstacle { goal: "a".into(), obstacle: "crate".into() });
}

#[test]
fn goal_inside_a_possible_table_is_rejected() {
    let e = err(&common::room_with("[[table_slots]]\nname = \"t\"\ncenter = [18.0, 18.0]"));
    assert_eq!(e, WorldError::GoalInObstacle { goal: "b".into(), obstacle: "t".into() });
}

#[test]
fn unreachable_goal_is_named() {
    let enclosure = "[[walls]]\nname = \"c1\"\nfrom = [16.0, 16.0]\nto = [19.9, 16.0]\n[[walls]]\nname = \"c2\"\nfrom = [16.0, 16.0]\nto = [16.0, 19.9]";
    assert_eq!(err(&common::room_with(enclosure)), WorldError::GoalUnreachable { goal: "b".into() });
}

#[test]
fn robot_start_in_furniture_is_named() {
    let e = err(&common::room_with(
        "[[cylinders]]\nname = \"pillar\"\ncategory = \"wall\"\ncenter = [10.3, 10.0]\nradius = 0.2\nheight = 3.0",
    ));
    assert_eq!(e, WorldError::RobotStartInObstacle { obstacle: "pillar".into() });
}

#[test]
fn non_finite_and_negative_sizes_are_named() {
    let e = err(&common::room_with(
        "[[cylinders]]\nname = \"p\"\ncategory = \"wall\"\ncenter = [5.0, nan]\nradius = 0.2\nheight = 3.0",
    ));
    assert_eq!(e, WorldError::NonFinite { item: "cylinders[0] 'p'".into(), field: "center" });
    let e = err(&common::room_with(
        "[[boxes]]\nname = \"b\"\ncategory = \"table\"\ncenter = [5.0, 5.0]\nsize = [1.0, -1.0, 1.0]",
    ));
    assert_eq!(e, WorldError::NegativeSize { item: "boxes[0] 'b'".into(), field: "size", value: -1.0 });
    let e = err(&common::room_with("[[walls]]\nname = \"thin\"\nfrom = [5.0, 5.0]\nto = [6.0, 6.0]\nthickness = 0.0"));
    assert!(matches!(e, WorldError::NegativeSize { ref item, field: "thickness", .. } if item.contains("thin")), "{e}");
    let e = err(&common::room_with("[[walls]]\nname = \"inf\"\nfrom = [5.0, inf]\nto = [6.0, 6.0]"));
    assert!(matches!(e, WorldError::NonFinite { ref item, field: "from" } if item.contains("inf")), "{e}");
}

#[test]
fn other_bad_items() {
    let e = err(&common::room_with("[[rooms]]\nname = \"r2\""));
    assert!(matches!(e, WorldError::Invalid { ref item, .. } if item.contains("r2")), "{e}");
    let e = err(&common::room_with("[[goals]]\nname = \"a\"\nposition = [5.0, 5.0]"));
    assert_eq!(e, WorldError::DuplicateName { name: "a".into() });
    let text = common::empty_room("[[10.0, 10.0], [30.0, 30.0]]");
    assert!(matches!(err(&text), WorldError::Invalid { ref item, .. } if item == "tour.waypoints[1]"));
    let text = common::empty_room("[[10.0, 10.0], [19.8, 10.0]]");
    assert_eq!(err(&text), WorldError::WaypointInObstacle { index: 1, obstacle: "e".into() });
}

/// An L-shaped building in a 20 × 20 m bounding box: two 6 m wide wings. The free space
/// outside the L (and around the bounds) is larger than the building's.
fn l_shaped(goal_b: [f64; 2]) -> String {
    let mut s = String::from(
        "name = \"ell\"\nbounds = { min = [0.0, 0.0], max = [20.0, 20.0] }\nrobot = { position = [3.0, 3.0], yaw_deg = 0.0 }\ntour = { waypoints = [[17.0, 3.0], [3.0, 17.0]] }\n",
    );
    let corners = [[0, 0], [20, 0], [20, 6], [6, 6], [6, 20], [0, 20]];
    for k in 0..corners.len() {
        let (a, b) = (corners[k], corners[(k + 1) % corners.len()]);
        s += &format!("[[walls]]\nname = \"w{k}\"\nfrom = [{}.0, {}.0]\nto = [{}.0, {}.0]\n", a[0], a[1], b[0], b[1]);
    }
    s += "[[rooms]]\nname = \"ell\"\npolygon = [[0.0, 0.0], [20.0, 0.0], [20.0, 6.0], [6.0, 6.0], [6.0, 20.0], [0.0, 20.0]]\n";
    s += &format!(
        "[[goals]]\nname = \"east\"\nposition = [18.0, 3.0]\n[[goals]]\nname = \"b\"\nposition = [{:.1}, {:.1}]\n",
        goal_b[0], goal_b[1]
    );
    s
}

#[test]
fn an_l_shaped_building_is_judged_from_the_robots_start() {
    let w = World::from_toml(&l_shaped([3.0, 18.0]), "ell.toml").unwrap();
    assert!(w.instantiate(1).unwrap().goals.len() >= 2);
    // a goal outdoors (in the corner the L leaves free) cannot be reached from the start
    let e = err(&l_shaped([14.0, 14.0]));
    assert_eq!(e, WorldError::GoalUnreachable { goal: "b".into() });
    assert!(e.to_string().contains("from the robot's start"), "{e}");
}
