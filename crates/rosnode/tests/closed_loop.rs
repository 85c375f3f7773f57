//! The whole loop over ROS: `ros sim` (the simulated robot) + `ros node` (localization on a
//! map made by `foresee slam`, the network, the SRM) + `ros planner` (the TEB), three nodes
//! talking only through a real master (Debian's `roscore`, on a free port of 127.0.0.1),
//! drive the robot to a goal 5 m away. Skipped, saying so, without `roscore`.
#![allow(clippy::unwrap_used)]

use foresee_core::Iso3;
use foresee_pipeline::onboard::OnboardOptions;
use foresee_pipeline::slam_run::{SlamRun, run_slam};
use foresee_pipeline::{Silent, stages::record_sessions};
use foresee_record::{PlannedSession, SessionKind};
use foresee_rosnode::{Frames, NodeOptions, PlannerOptions, PlannerTopics, SimNodeOptions, SimTopics, Topics};
use std::sync::Arc;
use std::time::Duration;

mod common;

#[test]
fn sim_node_and_planner_reach_a_goal_over_ros() {
    if !common::have_roscore() {
        eprintln!("skipped: no roscore on the PATH (Debian's ros-core)");
        return;
    }
    common::log_to_stderr(log::LevelFilter::Info);
    let checkpoint = foresee_pipeline::demo::shipped_weights().expect("the shipped weights (models/cpu)");
    let dir = tempfile::tempdir().unwrap();

    // the prior map: a short mapping session and `foresee slam`
    let root = dir.path().join("data");
    let dataset = foresee_io::Dataset::create(&root).unwrap();
    let world = foresee_sim::builtin_world("atrium").unwrap();
    let plan = [PlannedSession { kind: SessionKind::Mapping, seed: 3, duration_s: 3.0 }];
    let session = record_sessions(&dataset, "atrium", &world, &plan, &|_| {}, "", &Silent).unwrap()[0].session.clone();
    let run = SlamRun { out: Some(dir.path().join("slam")), ..SlamRun::new(&root, &session) };
    let mount = run.mount_height_m;
    let map = run_slam(&run, &Silent).unwrap().outputs.2.unwrap();

    let nav = foresee_nav::NavConfig::default();
    let mut sim = nav.sim;
    sim.crowd.density_per_m2 = 0.0;
    sim.crowd.density_jitter_per_m2 = 0.0;
    let instance = Arc::new(world.instantiate_with(3, &sim.flow).unwrap());
    let (s0, yaw0) = (instance.robot_start, instance.robot_start_yaw_rad);
    let goal = [s0.x + 5.0 * yaw0.cos(), s0.y + 5.0 * yaw0.sin()];
    let start = Iso3::new(nalgebra::Vector3::new(s0.x, s0.y, 0.0), nalgebra::Vector3::new(0.0, 0.0, yaw0));
    assert!(nav.lidar.base_from_sensor().translation.z - mount < 1e-9, "the mount of the recorder and the sim");

    let (_core, uri) = common::roscore(&dir.path().join("ros_home"));

    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let (planned, simulated) = rt.block_on(async {
        assert!(foresee_rosnode::wait_for_master(&uri, Duration::from_secs(30)).await, "roscore did not answer");
        let node = NodeOptions {
            master_uri: uri.clone(),
            name: "/foresee".into(),
            topics: Topics::default(),
            frames: Frames::default(),
            odom_topic: false,
            onboard: OnboardOptions::new(map.clone(), checkpoint, start, Iso3::translation(0.0, 0.0, mount)),
            deadline_s: 0.25,
            max_frames: None,
        };
        let (stop_node, node_stopped) = tokio::sync::oneshot::channel::<()>();
        let node = tokio::spawn(foresee_rosnode::run(node, async {
            let _ = node_stopped.await;
        }));
        let planner = PlannerOptions {
            master_uri: uri.clone(),
            name: "/foresee_planner".into(),
            topics: PlannerTopics::default(),
            frames: Frames::default(),
            planner: nav.planner.clone(),
            goal_tolerance_m: 0.5,
            goal: Some(goal),
            exit_at_goal: true,
        };
        let planner = tokio::spawn(foresee_rosnode::run_planner(planner, std::future::pending()));
        // the robot starts once the others listen
        tokio::time::sleep(Duration::from_secs(2)).await;
        let simulated = SimNodeOptions {
            master_uri: uri.clone(),
            name: "/foresee_sim".into(),
            world: instance.clone(),
            sim,
            lidar: nav.lidar.clone(),
            seed: 3,
            rate: 1.0,
            duration_s: Some(120.0),
            command_timeout_s: 0.5,
            topics: SimTopics::default(),
            frames: Frames::default(),
            sensor_frame: "velodyne".into(),
        };
        let (stop_sim, sim_stopped) = tokio::sync::oneshot::channel::<()>();
        let simulated = tokio::spawn(foresee_rosnode::run_sim(simulated, async {
            let _ = sim_stopped.await;
        }));
        let planned = tokio::time::timeout(Duration::from_secs(150), planner).await;
        // let the robot settle, then stop the others
        tokio::time::sleep(Duration::from_millis(500)).await;
        let _ = stop_sim.send(());
        let _ = stop_node.send(());
        let simulated = simulated.await.unwrap().unwrap();
        let node = node.await.unwrap().unwrap();
        eprintln!("node: {node:?}");
        (planned.expect("the planner did not reach the goal in time").unwrap().unwrap(), simulated)
    });
    eprintln!("planner: {planned:?}\nsim: {simulated:?}");
    let reached = planned.reached_at_s.expect("goal reached");
    let p = simulated.world_from_base.translation.vector;
    let miss = (p.x - goal[0]).hypot(p.y - goal[1]);
    assert!(miss < 0.8, "the robot stopped {miss:.2} m from the goal (true pose)");
    assert!(reached > 3.0 && reached < 100.0, "reached at {reached} s");
    assert_eq!(simulated.contacts, 0);
}
