//! Flow fields: Dijkstra values against Euclidean distance, the field points to the goal,
//! and following it around a wall decreases V monotonically.
#![allow(clippy::unwrap_used)]

use foresee_sim::flow::{FlowConfig, FlowField, cost_map};
use foresee_sim::grid::Grid;
use nalgebra::{Point2, Vector2};

fn field(occ: &Grid<bool>, goal: Point2<f64>) -> FlowField {
    let cost = cost_map(occ, &occ.distance_transform(), &FlowConfig::default());
    FlowField::new(&cost, goal).unwrap()
}

#[test]
fn open_grid_value_is_euclidean_distance() {
    let occ = Grid::covering(Point2::origin(), Point2::new(10.0, 10.0), 0.1, false);
    let goal = Point2::new(5.05, 5.05);
    let f = field(&occ, goal);
    for j in 0..occ.ny {
        for i in 0..occ.nx {
            let e = (occ.center(i, j) - goal).norm();
            let v = f.value.data[occ.idx(i, j)];
            // 8-neighbour paths overestimate by at most 8.2 % (octile vs Euclidean).
            assert!(v >= e - 1e-9 && v <= e * 1.083 + 1e-9, "cell ({i},{j}): V {v} vs {e}");
        }
    }
}

#[test]
fn open_grid_field_points_to_goal() {
    let occ = Grid::covering(Point2::origin(), Point2::new(10.0, 10.0), 0.1, false);
    let goal = Point2::new(5.05, 5.05);
    let f = field(&occ, goal);
    for k in 0..200 {
        let p = Point2::new(0.5 + (k % 20) as f64 * 0.45, 0.5 + (k / 20) as f64 * 0.9);
        let to_goal = goal - p;
        if to_goal.norm() < 0.6 {
            continue;
        }
        let fl = f.flow_at(p);
        let cos = fl.dot(&to_goal) / (fl.norm() * to_goal.norm());
        // 8-neighbour distances have octagonal level sets: up to 22.5° off the line.
        assert!(cos > 0.92, "at {p}: cos {cos}");
        assert!((0.9..1.15).contains(&fl.norm()), "at {p}: |flow| {}", fl.norm());
    }
}

#[test]
fn following_the_field_around_a_wall_decreases_value() {
    let mut occ = Grid::covering(Point2::origin(), Point2::new(10.0, 10.0), 0.1, false);
    for j in 0..80 {
        for i in 48..52 {
            let k = occ.idx(i, j);
            occ.data[k] = true;
        }
    }
    let goal = Point2::new(8.0, 2.0);
    let f = field(&occ, goal);
    let mut p = Point2::new(2.0, 2.0);
    let mut v = f.value_at(p);
    assert!(v > 14.0, "the path must go around the wall: V {v}");
    let mut steps = 0;
    while v > 0.3 {
        let fl = f.flow_at(p);
        p += fl / fl.norm().max(1e-9) * 0.05;
        let nv = f.value_at(p);
        assert!(nv < v + 1e-3, "V rose from {v} to {nv} at {p}");
        let (i, j) = occ.cell_of(p).unwrap();
        assert!(!occ.data[occ.idx(i, j)], "walked into the wall at {p}");
        v = nv;
        steps += 1;
        assert!(steps < 1000, "did not reach the goal, stuck at {p}");
    }
    assert!((p - goal).norm() < 0.5);
    // Next to the wall the field has no component into it.
    let near = Point2::new(4.6, 4.0);
    assert!(f.flow_at(near).dot(&Vector2::x()) < 0.5);
}

#[test]
fn obstacle_cost_is_physical() {
    // One occupied cell: cost right next to it is res·(1 + 0.25·exp(−d²/(0.25·0.8²)))
    // with d in metres, and far away exactly res.
    let mut occ = Grid::covering(Point2::origin(), Point2::new(5.0, 5.0), 0.1, false);
    let k = occ.idx(25, 25);
    occ.data[k] = true;
    let cost = cost_map(&occ, &occ.distance_transform(), &FlowConfig::default());
    let d: f64 = 0.4;
    let expect = 0.1 * (1.0 + 0.25 * (-d * d / (0.25 * 0.64)).exp());
    assert!((cost.data[occ.idx(29, 25)] - expect).abs() < 1e-12);
    assert!((cost.data[occ.idx(0, 0)] - 0.1).abs() < 1e-6);
    assert!(cost.data[k].is_infinite());
}
