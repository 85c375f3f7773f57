//! Typed failures of the simulator; each names the world item or field at fault.

/// Why a world description is not usable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// The TOML text does not parse or does not match the format.
    #[error("cannot parse world '{file}': {message}")]
    Parse {
        /// File or built-in name.
        file: String,
        /// The parser's message (line, column, unknown field…).
        message: String,
    },
    /// A number is NaN or infinite.
    #[error("{item}: field '{field}' is not a finite number")]
    NonFinite {
        /// The item (e.g. `walls[3] 'north'`).
        item: String,
        /// The field.
        field: &'static str,
    },
    /// A size that must be positive is zero or negative.
    #[error("{item}: field '{field}' must be positive, got {value}")]
    NegativeSize {
        /// The item.
        item: String,
        /// The field.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// Any other malformed item.
    #[error("{item}: {reason}")]
    Invalid {
        /// The item.
        item: String,
        /// What is wrong.
        reason: String,
    },
    /// Two items share a name.
    #[error("the name '{name}' is used twice")]
    DuplicateName {
        /// The name.
        name: String,
    },
    /// Two walls (or doors) lie on one line and overlap.
    #[error("walls '{a}' and '{b}' overlap along a common line")]
    OverlappingWalls {
        /// First wall.
        a: String,
        /// Second wall.
        b: String,
    },
    /// A goal lies inside (the inflated footprint of) an obstacle.
    #[error("goal '{goal}' lies inside obstacle '{obstacle}'")]
    GoalInObstacle {
        /// The goal.
        goal: String,
        /// The obstacle.
        obstacle: String,
    },
    /// A goal is not connected to the free region of the robot's start.
    #[error("goal '{goal}' cannot be reached from the robot's start (walls or obstacles separate them)")]
    GoalUnreachable {
        /// The goal.
        goal: String,
    },
    /// The robot's start disc overlaps an obstacle.
    #[error("robot start overlaps obstacle '{obstacle}'")]
    RobotStartInObstacle {
        /// The obstacle.
        obstacle: String,
    },
    /// A tour waypoint is where the robot cannot be.
    #[error("tour waypoint {index} overlaps obstacle '{obstacle}'")]
    WaypointInObstacle {
        /// Index in `tour.waypoints`.
        index: usize,
        /// The obstacle.
        obstacle: String,
    },
    /// Flow Followers need at least two goals.
    #[error("a world needs at least 2 goals, this one has {count}")]
    TooFewGoals {
        /// Goals given.
        count: usize,
    },
}

/// Why a simulation cannot be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The world is invalid.
    #[error(transparent)]
    World(#[from] WorldError),
    /// No collision-free path between two tour waypoints.
    #[error("no collision-free robot path from tour point {from} to tour point {to}")]
    NoTourPath {
        /// Index of the start point (0 = robot start).
        from: usize,
        /// Index of the end point.
        to: usize,
    },
    /// A configuration value is out of range.
    #[error("config field '{field}': {reason}")]
    Config {
        /// The field.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
}
