//! Tour controller and the simulation loop: reaching waypoints, waiting behind an actor,
//! determinism, interpolation.
#![allow(clippy::unwrap_used)]

mod common;

use foresee_sim::crowd::{ActorState, Behaviour};
use foresee_sim::robot::{DiffDrive, Pose2};
use foresee_sim::{
    CrowdConfig, RobotConfig, SimConfig, Simulation, TourConfig, TourController, TourStatus, World, builtin_world,
};
use nalgebra::{Point2, Vector2};
use std::sync::Arc;

fn no_crowd() -> SimConfig {
    SimConfig {
        crowd: CrowdConfig { density_per_m2: 0.0, density_jitter_per_m2: 0.0, ..Default::default() },
        ..SimConfig::paper()
    }
}

#[test]
fn tour_reaches_its_waypoints_in_an_empty_world() {
    let w =
        World::from_toml(&common::empty_room("[[15.0, 10.0], [15.0, 15.0], [5.0, 15.0], [5.0, 5.0]]"), "e").unwrap();
    let mut sim = Simulation::new(&w, no_crowd(), 1).unwrap();
    let mut visited = vec![false; 4];
    let targets = [Point2::new(15.0, 10.0), Point2::new(15.0, 15.0), Point2::new(5.0, 15.0), Point2::new(5.0, 5.0)];
    while sim.time_s() < 120.0 && sim.tour().unwrap().status() != TourStatus::Finished {
        sim.step();
        let p = sim.robot_state().pose.position;
        for (k, t) in targets.iter().enumerate() {
            visited[k] |= (p - t).norm() < 0.3;
        }
        assert!(sim.last_contact().is_none());
    }
    assert_eq!(sim.tour().unwrap().status(), TourStatus::Finished, "t = {}", sim.time_s());
    assert_eq!(visited, vec![true; 4]);
    assert_eq!(sim.tour().unwrap().reached(), 4);
}

#[test]
fn tour_in_the_atrium_avoids_furniture() {
    let w = builtin_world("atrium").unwrap();
    let mut sim = Simulation::new(&w, no_crowd(), 3).unwrap();
    sim.run_until(300.0);
    assert_eq!(sim.contact_count(), 0);
    assert_eq!(sim.tour().unwrap().status(), TourStatus::Finished, "t = {}", sim.time_s());
}

#[test]
fn tour_waits_behind_an_actor() {
    let w = World::from_toml(&common::empty_room("[]"), "e").unwrap();
    let inst = Arc::new(w.instantiate(0).unwrap());
    let start = Point2::new(3.0, 10.0);
    let mut tour = TourController::plan(
        &inst,
        &RobotConfig::default(),
        TourConfig::default(),
        start,
        &[Point2::new(17.0, 10.0)],
        false,
    )
    .unwrap();
    let mut robot = DiffDrive::new(RobotConfig::default(), Pose2 { position: start, yaw_rad: 0.0 });
    let person = ActorState {
        id: 0,
        position: Point2::new(8.0, 10.1),
        velocity: Vector2::zeros(),
        heading_rad: 0.0,
        speed_mps: 0.0,
        height_m: 1.7,
        gait_phase_rad: 0.0,
        behaviour: Behaviour::Stander,
        goal: 0,
        still: true,
    };
    let mut actors = vec![person];
    for k in 0..2700 {
        if k == 1200 {
            actors.clear();
        }
        let (v, om) = tour.command(robot.state(), &actors);
        robot.set_command(v, om);
        robot.step(1.0 / 60.0, &inst.obstacles, inst.bounds_min, inst.bounds_max);
        let x = robot.state().pose.position.x;
        if k > 600 && k < 1200 {
            assert!(matches!(tour.status(), TourStatus::Waiting { .. }));
            assert!(x < 8.0 - 0.35 - 0.2 && x > 6.0, "x = {x}");
            assert!(robot.state().v_mps.abs() < 1e-9);
        }
    }
    assert_eq!(tour.status(), TourStatus::Finished);
}

fn trace(seed: u64, threads: usize) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let w = builtin_world("atrium").unwrap();
        let cfg =
            SimConfig { crowd: CrowdConfig { parallel_min_actors: 1, ..Default::default() }, ..SimConfig::paper() };
        let mut sim = Simulation::new(&w, cfg, seed).unwrap();
        sim.run_until(20.0);
        let mut bits: Vec<u64> = sim
            .actor_states()
            .iter()
            .flat_map(|s| [s.position.x, s.position.y, s.heading_rad].map(f64::to_bits))
            .collect();
        let t = sim.world_from_base().translation.vector;
        let o = sim.odom_world_from_base().translation.vector;
        bits.extend([t.x, t.y, o.x, o.y].map(f64::to_bits));
        bits
    })
}

#[test]
fn same_seed_same_bits_with_one_and_two_threads() {
    let a = trace(5, 1);
    assert_eq!(a, trace(5, 2));
    assert_ne!(a, trace(6, 1));
}

#[test]
fn interpolation_within_the_last_step() {
    let w = builtin_world("hall").unwrap();
    let mut sim = Simulation::new(&w, SimConfig::paper(), 2).unwrap();
    sim.run_until(10.0);
    let (t0, t1) = (sim.previous_time_s(), sim.time_s());
    let mut out = Vec::new();
    sim.actor_states_at(t0, &mut out);
    assert!(out == sim.previous_actor_states());
    sim.actor_states_at(t1, &mut out);
    assert!(out == sim.actor_states());
    sim.actor_states_at(0.5 * (t0 + t1), &mut out);
    for ((m, a), b) in out.iter().zip(sim.previous_actor_states()).zip(sim.actor_states()) {
        assert!((m.position - nalgebra::center(&a.position, &b.position)).norm() < 1e-12);
    }
    let end = sim.world_from_base_at(t1).translation.vector - sim.world_from_base().translation.vector;
    assert!(end.norm() < 1e-9);
    let (v, _) = sim.robot_velocity();
    let mid = sim.world_from_base_at(0.5 * (t0 + t1)).translation.vector;
    let start = sim.world_from_base_at(t0).translation.vector;
    assert!(((mid - start).xy().norm() - 0.5 * v.norm() * sim.dt_s()).abs() < 1e-6);
}
