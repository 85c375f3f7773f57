//! Global planner: A* on the inflated costmap, 8-connected, octile heuristic.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::{Costmap, PlanError};

/// Parameters of the global planner.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AstarConfig {
    /// Stop after this many expansions (`GoalUnreachable`). Default 1 000 000 cells.
    pub max_expansions: usize,
}

impl Default for AstarConfig {
    fn default() -> Self {
        AstarConfig { max_expansions: 1_000_000 }
    }
}

#[derive(Clone, Copy, PartialEq)]
struct Open {
    f: f64,
    cell: usize,
}

impl Eq for Open {}

impl Ord for Open {
    // Min-heap on f, ties broken by cell index (deterministic).
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.total_cmp(&self.f).then_with(|| other.cell.cmp(&self.cell))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The 8 neighbours of a cell with their step lengths in cells. A diagonal step needs both
/// orthogonal cells free (no corner cutting).
pub(crate) fn neighbours(map: &Costmap, cell: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
    let (r, c) = ((cell / map.w) as i64, (cell % map.w) as i64);
    let free = move |rr: i64, cc: i64| {
        rr >= 0 && cc >= 0 && rr < map.h as i64 && cc < map.w as i64 && map.is_free(rr as usize, cc as usize)
    };
    const STEPS: [(i64, i64); 8] = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)];
    STEPS.into_iter().filter_map(move |(dr, dc)| {
        let (rr, cc) = (r + dr, c + dc);
        let diagonal = dr != 0 && dc != 0;
        let ok = free(rr, cc) && (!diagonal || (free(r + dr, c) && free(r, c + dc)));
        ok.then(|| ((rr as usize) * map.w + cc as usize, if diagonal { std::f64::consts::SQRT_2 } else { 1.0 }))
    })
}

/// Locates a start or goal point: inside the map and free.
fn endpoint(map: &Costmap, p: [f64; 2], what: &'static str) -> Result<usize, PlanError> {
    let (r, c) = map.cell_of(p[0], p[1]).ok_or(PlanError::OutOfBounds { what, x: p[0], y: p[1] })?;
    if !map.is_free(r, c) {
        let (x, y) = (p[0], p[1]);
        return Err(if what == "start" {
            PlanError::StartInCollision { x, y }
        } else {
            PlanError::GoalInCollision { x, y }
        });
    }
    Ok(r * map.w + c)
}

/// The shortest 8-connected path from `start` to `goal` (world metres) through free cells:
/// the exact start, the centres of the intermediate cells, the exact goal.
pub fn astar(map: &Costmap, start: [f64; 2], goal: [f64; 2], cfg: &AstarConfig) -> Result<Vec<[f64; 2]>, PlanError> {
    let s = endpoint(map, start, "start")?;
    let g = endpoint(map, goal, "goal")?;
    let (gr, gc) = ((g / map.w) as f64, (g % map.w) as f64);
    let heuristic = |cell: usize| {
        let dr = ((cell / map.w) as f64 - gr).abs();
        let dc = ((cell % map.w) as f64 - gc).abs();
        dr.max(dc) + (std::f64::consts::SQRT_2 - 1.0) * dr.min(dc)
    };
    let mut cost = vec![f64::INFINITY; map.h * map.w];
    let mut parent = vec![usize::MAX; map.h * map.w];
    let mut closed = vec![false; map.h * map.w];
    let mut open = BinaryHeap::new();
    cost[s] = 0.0;
    open.push(Open { f: heuristic(s), cell: s });
    let mut expanded = 0;
    while let Some(Open { cell, .. }) = open.pop() {
        if closed[cell] {
            continue;
        }
        if cell == g {
            return Ok(reconstruct(map, &parent, s, g, start, goal));
        }
        closed[cell] = true;
        expanded += 1;
        if expanded > cfg.max_expansions {
            break;
        }
        for (next, step) in neighbours(map, cell) {
            let candidate = cost[cell] + step;
            if candidate < cost[next] {
                cost[next] = candidate;
                parent[next] = cell;
                open.push(Open { f: candidate + heuristic(next), cell: next });
            }
        }
    }
    Err(PlanError::GoalUnreachable { expanded })
}

fn reconstruct(map: &Costmap, parent: &[usize], s: usize, g: usize, start: [f64; 2], goal: [f64; 2]) -> Vec<[f64; 2]> {
    let mut cells = vec![g];
    while let Some(&last) = cells.last() {
        if last == s {
            break;
        }
        cells.push(parent[last]);
    }
    cells.reverse();
    let n = cells.len();
    cells
        .iter()
        .enumerate()
        .map(|(i, &cell)| match i {
            0 => start,
            _ if i == n - 1 => goal,
            _ => map.cell_center(cell / map.w, cell % map.w),
        })
        .collect()
}

/// Length of a polyline, metres.
pub fn path_length(path: &[[f64; 2]]) -> f64 {
    path.windows(2).map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1])).sum()
}
