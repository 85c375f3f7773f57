//! Crowd: actors stay out of obstacles, reach goals and switch, behaviours, determinism
//! across thread counts and neighbour searches.
#![allow(clippy::unwrap_used)]

use foresee_sim::crowd::{ActorState, Behaviour, Crowd, NeighbourSearch};
use foresee_sim::{CrowdConfig, WorldInstance, builtin_world};
use nalgebra::{Point2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

fn atrium(seed: u64) -> Arc<WorldInstance> {
    Arc::new(builtin_world("atrium").unwrap().instantiate(seed).unwrap())
}

fn bits(states: &[ActorState]) -> Vec<u64> {
    states
        .iter()
        .flat_map(|s| {
            [s.position.x, s.position.y, s.velocity.x, s.velocity.y, s.heading_rad, s.gait_phase_rad].map(f64::to_bits)
        })
        .collect()
}

#[test]
fn seventy_actors_stay_out_of_obstacles_and_switch_goals() {
    let world = atrium(1);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut crowd = Crowd::spawn(world.clone(), CrowdConfig::flow2(), Some(world.robot_start), &mut rng);
    // floor((0.14 ± 0.001) · 500 m²), the reference jitters the density.
    assert!((69..=70).contains(&crowd.len()), "{}", crowd.len());
    let mut min_d = f64::INFINITY;
    let robot = Some((Point2::new(12.5, 8.0), Vector2::zeros()));
    let start: Vec<Point2<f64>> = crowd.states().iter().map(|s| s.position).collect();
    for _ in 0..3600 {
        crowd.step(1.0 / 60.0, robot, &mut rng);
        for s in crowd.states() {
            min_d = min_d.min(world.distance_to_obstacles(s.position));
            assert!(s.position.x.is_finite() && s.speed_mps <= 1.5 + 1e-9);
        }
    }
    assert!(min_d >= 0.25 - 1e-6, "closest approach to a solid {min_d}");
    assert!(crowd.goal_switches() >= 35, "switches {}", crowd.goal_switches());
    let moved = crowd.states().iter().zip(&start).filter(|(s, p)| (s.position - **p).norm() > 3.0).count();
    assert!(moved >= 60, "{moved} actors moved more than 3 m");
}

#[test]
fn actors_keep_away_from_the_robot() {
    let world = atrium(2);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut crowd = Crowd::spawn(world.clone(), CrowdConfig::flow3(), None, &mut rng);
    let r = Point2::new(12.5, 10.0);
    let mut close = 0;
    for _ in 0..1800 {
        crowd.step(1.0 / 60.0, Some((r, Vector2::zeros())), &mut rng);
        close += crowd.states().iter().filter(|s| (s.position - r).norm() < 0.3).count();
    }
    assert!(close < 60, "{close} actor-steps within 0.3 m of the robot");
}

#[test]
fn bouncers_wanderers_and_standers() {
    let world = atrium(3);
    let cfg = CrowdConfig {
        fraction_bouncers: 0.3,
        fraction_wanderers: 0.3,
        fraction_standers: 0.4,
        walk_duration_s: [1.0, 3.0],
        stand_duration_s: [2.0, 4.0],
        ..CrowdConfig::flow1()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut crowd = Crowd::spawn(world.clone(), cfg, None, &mut rng);
    let count = |b| crowd.states().iter().filter(|s| s.behaviour == b).count();
    assert!(count(Behaviour::Bouncer) > 0 && count(Behaviour::Wanderer) > 0 && count(Behaviour::Stander) > 0);
    let mut still_seen = 0;
    for _ in 0..1800 {
        crowd.step(1.0 / 60.0, None, &mut rng);
        for s in crowd.states() {
            assert!(world.distance_to_obstacles(s.position) >= 0.25 - 1e-6, "{s:?}");
            if s.still {
                assert_eq!(s.behaviour, Behaviour::Stander);
                assert_eq!(s.category(), foresee_core::SimCategory::StillPerson);
                still_seen += 1;
            }
        }
    }
    assert!(still_seen > 100);
}

fn run(threads: usize, search: NeighbourSearch) -> Vec<u64> {
    let world = atrium(4);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let cfg = CrowdConfig {
            parallel_min_actors: 1,
            fraction_standers: 0.2,
            fraction_wanderers: 0.1,
            ..CrowdConfig::flow3()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut crowd = Crowd::spawn(world.clone(), cfg, None, &mut rng);
        crowd.set_neighbour_search(search);
        for k in 0..600 {
            let r = Point2::new(5.0 + k as f64 * 0.02, 10.0);
            crowd.step(1.0 / 60.0, Some((r, Vector2::new(1.2, 0.0))), &mut rng);
        }
        bits(crowd.states())
    })
}

#[test]
fn identical_bits_for_any_thread_count_and_neighbour_search() {
    let one = run(1, NeighbourSearch::Grid);
    assert_eq!(one, run(2, NeighbourSearch::Grid));
    assert_eq!(one, run(2, NeighbourSearch::BruteForce));
}
