//! Generated floor plans: valid by construction, deterministic, and shaped as their kind
//! says (rooms behind doorways, corridors, columns, desks against walls, closed doors).
#![allow(clippy::unwrap_used)]

use foresee_core::SimCategory;
use foresee_sim::world::{FloorKind, FloorParams, generated_world};
use foresee_sim::{World, generate_floor};

/// Distance from `p` to the nearest wall centre line, m.
fn wall_distance(w: &World, p: [f64; 2]) -> f64 {
    w.walls
        .iter()
        .map(|s| {
            let (a, b) = (s.from, s.to);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)).sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn every_kind_is_valid_deterministic_and_shaped_as_named() {
    let p = FloorParams::default();
    for kind in [FloorKind::Offices, FloorKind::L, FloorKind::T] {
        for seed in 0..12 {
            let w = generate_floor(seed, Some(kind), &p).unwrap_or_else(|e| panic!("{kind:?} seed {seed}: {e}"));
            w.validate().unwrap();
            assert_eq!(generate_floor(seed, Some(kind), &p).unwrap(), w, "deterministic");
            let corridors = w.rooms.iter().filter(|r| r.name.starts_with("corridor")).count();
            assert_eq!(corridors, if kind == FloorKind::Offices { 1 } else { 2 }, "{kind:?} {seed}");
            let rooms: Vec<_> = w.rooms.iter().filter(|r| r.name.starts_with("room")).collect();
            assert!(rooms.len() >= 3, "{kind:?} {seed}: {} rooms", rooms.len());
            // every room has a doorway (at least 1 m of its boundary with no wall) and a goal,
            // reachable (validate) from the robot's start
            for r in &rooms {
                let rect = r.rect.unwrap();
                let (lo, hi) = (rect.min, rect.max);
                let mut open = 0;
                for k in 1..100 {
                    let t = f64::from(k) / 100.0;
                    let (x, y) = (lo[0] + t * (hi[0] - lo[0]), lo[1] + t * (hi[1] - lo[1]));
                    for p in [[x, lo[1]], [x, hi[1]], [lo[0], y], [hi[0], y]] {
                        if wall_distance(&w, p) > 0.15 {
                            open += 1;
                        }
                    }
                }
                assert!(open >= 5, "{kind:?} {seed}: {} has no doorway", r.name);
                assert!(
                    w.goals.iter().any(|g| g.name == format!("{}_inside", r.name)),
                    "{kind:?} {seed}: no goal in {}",
                    r.name
                );
            }
            assert!(w.cylinders.len() >= 2, "columns in the lobby");
            assert!(!w.doors.is_empty(), "{kind:?} {seed}: a closed door");
            // desks stand against walls: their centre within a metre of a wall
            let desks: Vec<_> = w.table_slots.iter().filter(|t| t.name.contains("_desk")).collect();
            assert!(!desks.is_empty(), "{kind:?} {seed}");
            for d in &desks {
                let dist = wall_distance(&w, d.center);
                assert!(dist < 1.0 && dist > 0.4, "{kind:?} {seed}: {} at {dist:.2} m from a wall", d.name);
            }
            let inst = w.instantiate(seed).unwrap();
            assert!(inst.solids.iter().any(|s| s.category == SimCategory::Door));
            assert!(inst.goals.len() >= 5);
            // the format round-trips through TOML
            assert_eq!(World::from_toml(&w.to_toml(), "generated").unwrap(), w);
        }
    }
}

#[test]
fn specs_name_their_kind_and_refuse_bad_ones() {
    let (name, w) = generated_world("random:l:3").unwrap().unwrap();
    assert_eq!(name, "random-l-3");
    assert!(w.name.starts_with("l_3_"), "{}", w.name);
    let (name, _) = generated_world("random:7").unwrap().unwrap();
    assert_eq!(name, format!("random-{}-7", FloorKind::drawn(7).name()));
    let drawn: std::collections::BTreeSet<&str> = (0..40).map(|s| FloorKind::drawn(s).name()).collect();
    assert_eq!(drawn.len(), 4, "every kind is drawn: {drawn:?}");
    let (_, hall) = generated_world("random:hall:2").unwrap().unwrap();
    assert!(hall.doors.is_empty() && hall.rooms.len() == 1, "the rectangular hall");
    assert!(generated_world("atrium").is_none());
    let e = generated_world("random:maze:1").unwrap().unwrap_err().to_string();
    assert!(e.contains("maze") && e.contains("offices"), "{e}");
    let e = generated_world("random:x").unwrap().unwrap_err().to_string();
    assert!(e.contains("'x'") && e.contains("integer"), "{e}");
}
