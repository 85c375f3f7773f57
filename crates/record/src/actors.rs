//! `runs/<s>/sim/actors.csv`: every actor at every frame stamp (the ground truth that
//! the LinSOGM and GtSOGM baselines and the navigation metrics need).
//!
//! Columns: `stamp,id,x,y,yaw,vx,vy,speed,height,gait_phase,behaviour,still`, stamps in
//! seconds with nine decimals, lengths in metres, angles in radians.

use foresee_core::Stamp;
use foresee_sim::{ActorState, Behaviour};
use nalgebra::{Point2, Vector2};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The header line.
pub const HEADER: &str = "stamp,id,x,y,yaw,vx,vy,speed,height,gait_phase,behaviour,still";

/// One actor at one stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActorRecord {
    /// Frame stamp.
    pub stamp: Stamp,
    /// The actor's state.
    pub state: ActorState,
}

fn behaviour_name(b: Behaviour) -> &'static str {
    match b {
        Behaviour::FlowFollower => "flow_follower",
        Behaviour::Stander => "stander",
        Behaviour::Bouncer => "bouncer",
        Behaviour::Wanderer => "wanderer",
    }
}

fn behaviour_from(name: &str) -> Option<Behaviour> {
    Some(match name {
        "flow_follower" => Behaviour::FlowFollower,
        "stander" => Behaviour::Stander,
        "bouncer" => Behaviour::Bouncer,
        "wanderer" => Behaviour::Wanderer,
        _ => return None,
    })
}

/// Appends the rows of the actors at `stamp` to `out`.
pub fn append_rows(out: &mut String, stamp: Stamp, actors: &[ActorState]) {
    let secs = stamp.0.div_euclid(1_000_000_000);
    let ns = stamp.0.rem_euclid(1_000_000_000);
    for a in actors {
        let _ = writeln!(
            out,
            "{secs}.{ns:09},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.4},{:.6},{},{}",
            a.id,
            a.position.x,
            a.position.y,
            a.heading_rad,
            a.velocity.x,
            a.velocity.y,
            a.speed_mps,
            a.height_m,
            a.gait_phase_rad,
            behaviour_name(a.behaviour),
            u8::from(a.still)
        );
    }
}

/// Why `actors.csv` cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ActorsError {
    /// File system error.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: std::io::Error,
    },
    /// A malformed line.
    #[error("{path}: line {line}: {reason}")]
    Line {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Reads `actors.csv`, rows in file order.
pub fn read_actors(path: &Path) -> Result<Vec<ActorRecord>, ActorsError> {
    let text = std::fs::read_to_string(path).map_err(|cause| ActorsError::Io { path: path.to_path_buf(), cause })?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let err = |reason: String| ActorsError::Line { path: path.to_path_buf(), line: i + 1, reason };
        if i == 0 {
            if line.trim() != HEADER {
                return Err(err(format!("header must be '{HEADER}'")));
            }
            continue;
        }
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 12 {
            return Err(err(format!("expected 12 fields, found {}", f.len())));
        }
        let stamp: Stamp = f[0].parse().map_err(|e: foresee_core::StampError| err(e.to_string()))?;
        let num = |k: usize| -> Result<f64, ActorsError> {
            let v: f64 = f[k].parse().map_err(|_| err(format!("field {} '{}' is not a number", k + 1, f[k])))?;
            if v.is_finite() { Ok(v) } else { Err(err(format!("field {} is not finite", k + 1))) }
        };
        let id: u32 = f[1].parse().map_err(|_| err(format!("id '{}' is not an integer", f[1])))?;
        let behaviour = behaviour_from(f[10]).ok_or_else(|| err(format!("unknown behaviour '{}'", f[10])))?;
        let state = ActorState {
            id,
            position: Point2::new(num(2)?, num(3)?),
            heading_rad: num(4)?,
            velocity: Vector2::new(num(5)?, num(6)?),
            speed_mps: num(7)?,
            height_m: num(8)?,
            gait_phase_rad: num(9)?,
            behaviour,
            goal: 0,
            still: f[11] == "1",
        };
        rows.push(ActorRecord { stamp, state });
    }
    Ok(rows)
}

/// Rows grouped by stamp (in time order).
pub fn by_stamp(rows: &[ActorRecord]) -> Vec<(Stamp, Vec<ActorState>)> {
    let mut out: Vec<(Stamp, Vec<ActorState>)> = Vec::new();
    for r in rows {
        match out.last_mut() {
            Some((s, v)) if *s == r.stamp => v.push(r.state),
            _ => out.push((r.stamp, vec![r.state])),
        }
    }
    out.sort_by_key(|(s, _)| *s);
    out
}
