//! Initial placement: floor(density·area) actors per room (ref §9.1.4) at random free
//! positions, each with a behaviour, a speed limit ~ N(0.9, 0.2) m/s, a height and a
//! first goal.

use super::state::{ActorState, Behaviour};
use super::{ActorExtra, Crowd, uniform};
use crate::config::CrowdConfig;
use crate::geom2::point_in_polygon;
use crate::world::WorldInstance;
use nalgebra::{Point2, Vector2};
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;
use std::f64::consts::TAU;
use std::sync::Arc;

/// Tries per actor before a room is declared full.
const TRIES_PER_ACTOR: usize = 2000;

impl Crowd {
    /// Spawns the crowd of `world` for `cfg`, keeping clear of `robot_start`. Rooms too
    /// cluttered for their count get fewer actors (the count actually placed is
    /// [`Crowd::len`]).
    pub fn spawn<R: Rng + ?Sized>(
        world: Arc<WorldInstance>,
        cfg: CrowdConfig,
        robot_start: Option<Point2<f64>>,
        rng: &mut R,
    ) -> Crowd {
        let mut actors: Vec<(ActorState, ActorExtra)> = Vec::new();
        for room in &world.rooms {
            let density = cfg.density_per_m2 + uniform(rng, [-cfg.density_jitter_per_m2, cfg.density_jitter_per_m2]);
            let count = (density.max(0.0) * room.density_scale * room.area_m2).floor() as usize;
            let (lo, hi) = room
                .polygon
                .iter()
                .fold((Point2::new(f64::MAX, f64::MAX), Point2::new(f64::MIN, f64::MIN)), |(lo, hi), p| {
                    (Point2::new(lo.x.min(p.x), lo.y.min(p.y)), Point2::new(hi.x.max(p.x), hi.y.max(p.y)))
                });
            let mut placed = 0;
            for _ in 0..count * TRIES_PER_ACTOR {
                if placed == count {
                    break;
                }
                let p = Point2::new(uniform(rng, [lo.x, hi.x]), uniform(rng, [lo.y, hi.y]));
                let ok = point_in_polygon(p, &room.polygon)
                    && world.is_free(p, cfg.obstacle_margin_m + 0.05)
                    && robot_start.is_none_or(|r| (p - r).norm() >= cfg.spawn_robot_clearance_m)
                    && actors.iter().all(|(a, _)| (a.position - p).norm() >= cfg.spawn_separation_m);
                let goals: Vec<u32> = (0..world.goals.len() as u32)
                    .filter(|&k| {
                        let v = world.goals[k as usize].field.value_at(p);
                        v.is_finite() && v >= cfg.goal_reached_m
                    })
                    .collect();
                if !ok || goals.is_empty() {
                    continue;
                }
                let id = actors.len() as u32;
                actors.push(new_actor(&cfg, id, p, goals[rng.random_range(0..goals.len())], rng));
                placed += 1;
            }
        }
        Crowd::from_actors(world, cfg, actors)
    }
}

fn new_actor<R: Rng + ?Sized>(
    cfg: &CrowdConfig,
    id: u32,
    p: Point2<f64>,
    goal: u32,
    rng: &mut R,
) -> (ActorState, ActorExtra) {
    let u: f64 = rng.random();
    let behaviour = if u < cfg.fraction_bouncers {
        Behaviour::Bouncer
    } else if u < cfg.fraction_bouncers + cfg.fraction_wanderers {
        Behaviour::Wanderer
    } else if u < cfg.fraction_bouncers + cfg.fraction_wanderers + cfg.fraction_standers {
        Behaviour::Stander
    } else {
        Behaviour::FlowFollower
    };
    let z: f64 = rng.sample(StandardNormal);
    let max_speed_mps = (cfg.max_speed_mean_mps + cfg.max_speed_std_mps * z)
        .clamp(cfg.max_speed_clamp_mps[0], cfg.max_speed_clamp_mps[1]);
    let heading_rad = uniform(rng, [-std::f64::consts::PI, std::f64::consts::PI]);
    let velocity = if matches!(behaviour, Behaviour::Bouncer | Behaviour::Wanderer) {
        Vector2::new(heading_rad.cos(), heading_rad.sin()) * max_speed_mps
    } else {
        Vector2::zeros()
    };
    let state = ActorState {
        id,
        position: p,
        velocity,
        heading_rad,
        speed_mps: velocity.norm(),
        height_m: uniform(rng, cfg.height_range_m),
        gait_phase_rad: uniform(rng, [0.0, TAU]),
        behaviour,
        goal,
        still: velocity.norm() < cfg.still_speed_mps,
    };
    let extra = ActorExtra {
        max_speed_mps,
        timer_s: uniform(rng, cfg.walk_duration_s),
        standing: false,
        wander_heading_rad: heading_rad,
    };
    (state, extra)
}
