//! A* against a brute-force Dijkstra on random grids; typed errors.
#![allow(clippy::unwrap_used)]

use foresee_plan::{AstarConfig, Costmap, PlanError, astar};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Dijkstra by repeated linear scans (no heap), same 8-connectivity and corner rule.
fn dijkstra(map: &Costmap, s: usize, g: usize) -> Option<f64> {
    let n = map.h * map.w;
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    dist[s] = 0.0;
    loop {
        let u = (0..n).filter(|&i| !done[i] && dist[i].is_finite()).min_by(|&a, &b| dist[a].total_cmp(&dist[b]))?;
        if u == g {
            return Some(dist[g]);
        }
        done[u] = true;
        let (r, c) = ((u / map.w) as i64, (u % map.w) as i64);
        let free = |rr: i64, cc: i64| {
            rr >= 0 && cc >= 0 && rr < map.h as i64 && cc < map.w as i64 && map.is_free(rr as usize, cc as usize)
        };
        for dr in -1..=1i64 {
            for dc in -1..=1i64 {
                if (dr, dc) == (0, 0) || !free(r + dr, c + dc) {
                    continue;
                }
                if dr != 0 && dc != 0 && !(free(r + dr, c) && free(r, c + dc)) {
                    continue;
                }
                let v = ((r + dr) as usize) * map.w + (c + dc) as usize;
                let step = if dr != 0 && dc != 0 { std::f64::consts::SQRT_2 } else { 1.0 };
                dist[v] = dist[v].min(dist[u] + step);
            }
        }
    }
}

/// Length in cells of an A* path, checking that each step is a legal move between free cells.
fn path_cells_cost(map: &Costmap, path: &[[f64; 2]]) -> f64 {
    let cells: Vec<(usize, usize)> = path.iter().map(|p| map.cell_of(p[0], p[1]).unwrap()).collect();
    cells
        .windows(2)
        .map(|w| {
            let (dr, dc) = (w[1].0.abs_diff(w[0].0), w[1].1.abs_diff(w[0].1));
            assert!(dr <= 1 && dc <= 1 && dr + dc > 0, "illegal step {w:?}");
            assert!(map.is_free(w[1].0, w[1].1));
            if dr + dc == 2 { std::f64::consts::SQRT_2 } else { 1.0 }
        })
        .sum()
}

#[test]
fn astar_matches_brute_force_dijkstra() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut solved, mut unreachable) = (0, 0);
    for _ in 0..120 {
        let pts: Vec<[f64; 2]> =
            (0..rng.random_range(5..120)).map(|_| [rng.random_range(0.0..3.0), rng.random_range(0.0..2.0)]).collect();
        let map = Costmap::from_points(&pts, 0.1, [0.0, 0.0], [3.0, 2.0], 0.15).unwrap();
        let start = [rng.random_range(0.0..3.0), rng.random_range(0.0..2.0)];
        let goal = [rng.random_range(0.0..3.0), rng.random_range(0.0..2.0)];
        let (Some(sc), Some(gc)) = (map.cell_of(start[0], start[1]), map.cell_of(goal[0], goal[1])) else { continue };
        if !map.is_free(sc.0, sc.1) || !map.is_free(gc.0, gc.1) {
            assert!(astar(&map, start, goal, &AstarConfig::default()).is_err());
            continue;
        }
        let reference = dijkstra(&map, sc.0 * map.w + sc.1, gc.0 * map.w + gc.1);
        match (astar(&map, start, goal, &AstarConfig::default()), reference) {
            (Ok(path), Some(d)) => {
                assert_eq!(path[0], start);
                assert_eq!(*path.last().unwrap(), goal);
                assert!((path_cells_cost(&map, &path) - d).abs() < 1e-9);
                solved += 1;
            }
            (Err(PlanError::GoalUnreachable { .. }), None) => unreachable += 1,
            (a, b) => panic!("A* {a:?} vs Dijkstra {b:?}"),
        }
    }
    assert!(solved > 10 && unreachable > 0, "solved {solved}, unreachable {unreachable}");
}

#[test]
fn astar_errors_are_typed() {
    let map = Costmap::from_points(&[[1.0, 1.0]], 0.1, [0.0, 0.0], [2.0, 2.0], 0.35).unwrap();
    let cfg = AstarConfig::default();
    assert!(matches!(astar(&map, [1.05, 1.0], [0.1, 0.1], &cfg), Err(PlanError::StartInCollision { .. })));
    assert!(matches!(astar(&map, [0.1, 0.1], [1.0, 1.1], &cfg), Err(PlanError::GoalInCollision { .. })));
    assert!(matches!(astar(&map, [-1.0, 0.1], [0.1, 0.1], &cfg), Err(PlanError::OutOfBounds { .. })));
    // A wall across the map.
    let wall: Vec<[f64; 2]> = (0..40).map(|i| [1.0, i as f64 * 0.05]).collect();
    let map = Costmap::from_points(&wall, 0.1, [0.0, 0.0], [2.0, 2.0], 0.2).unwrap();
    assert!(matches!(astar(&map, [0.2, 1.0], [1.8, 1.0], &cfg), Err(PlanError::GoalUnreachable { .. })));
}
