//! Typed planning failures.

/// Why no plan or command could be produced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The start cell is occupied (inside the inflated obstacles).
    #[error("start ({x:.2}, {y:.2}) is in collision")]
    StartInCollision {
        /// World x, metres.
        x: f64,
        /// World y, metres.
        y: f64,
    },
    /// The goal cell is occupied.
    #[error("goal ({x:.2}, {y:.2}) is in collision")]
    GoalInCollision {
        /// World x, metres.
        x: f64,
        /// World y, metres.
        y: f64,
    },
    /// A point lies outside the costmap.
    #[error("{what} ({x:.2}, {y:.2}) is outside the costmap")]
    OutOfBounds {
        /// Which point ("start", "goal").
        what: &'static str,
        /// World x, metres.
        x: f64,
        /// World y, metres.
        y: f64,
    },
    /// No collision-free path connects start and goal.
    #[error("goal unreachable: no collision-free path after expanding {expanded} cells")]
    GoalUnreachable {
        /// Cells expanded before giving up.
        expanded: usize,
    },
    /// The local planner was given no global path to follow.
    #[error("no global path to follow")]
    NoPath,
    /// Every band's optimisation produced non-finite values (NaN guard).
    #[error("optimizer diverged on all {candidates} candidate bands")]
    OptimizerDiverged {
        /// Number of candidates tried.
        candidates: usize,
    },
    /// Every candidate trajectory collides within the feasibility horizon.
    #[error("no feasible trajectory: all {candidates} candidates collide in their first poses")]
    Infeasible {
        /// Number of candidates tried.
        candidates: usize,
    },
    /// The risk map is older than the configured limit: stop safely.
    #[error("predictions are {age_s:.2} s old (limit {limit_s:.2} s): safe stop")]
    StalePredictions {
        /// Age of the risk map, seconds.
        age_s: f64,
        /// Configured limit, seconds.
        limit_s: f64,
    },
    /// An input value is not finite or out of range.
    #[error("invalid input: {what}")]
    InvalidInput {
        /// What was wrong.
        what: String,
    },
}
