//! `foresee ros sim`: the simulator as a ROS robot. It publishes what a robot's drivers
//! publish — the lidar (`/velodyne_points`, Velodyne fields, one message per turn, stamped at
//! the turn's first column, per-point `time` after it), the odometry (`/odom` and tf
//! `odom → base_link`, with the simulator's odometry errors), and the simulated time
//! (`/clock`) — and drives the base with `/cmd_vel` (`geometry_msgs/Twist`: linear.x,
//! angular.z). A command older than `command_timeout_s` of simulated time stops the robot,
//! as a base controller does.
//!
//! Time runs at `rate` × real time (1: real time) and is the simulator's own, from 0 s;
//! nodes that read it set `use_sim_time`.

use crate::names::{Frames, global};
use crate::node::NodeError;
use crate::topic::{advertise, body, publish, ros_error as ros};
use foresee_core::{Iso3, PointCloud, Stamp};
use foresee_lidar::{Bvh, FrameRequest, LidarConfig, ScanScratch, noise_key, scan_frame};
use foresee_record::scene::{HistoryScene, Snapshot};
use foresee_ros::encode;
use foresee_ros::msg::Header;
use foresee_sim::{SimConfig, Simulation, WorldInstance};
use roslibrust::ros1::NodeHandle;
use std::future::Future;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The topics of the simulated robot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SimTopics {
    /// Out: the lidar.
    pub points: String,
    /// Out: nav_msgs/Odometry.
    pub odom: String,
    /// Out: tf odom → base_link.
    pub tf: String,
    /// Out: rosgraph_msgs/Clock.
    pub clock: String,
    /// In: geometry_msgs/Twist.
    pub cmd_vel: String,
}

impl Default for SimTopics {
    fn default() -> Self {
        SimTopics {
            points: "/velodyne_points".into(),
            odom: "/odom".into(),
            tf: "/tf".into(),
            clock: "/clock".into(),
            cmd_vel: "/cmd_vel".into(),
        }
    }
}

impl SimTopics {
    /// Applies `from:=to` remappings.
    pub fn remap(&mut self, remaps: &[(String, String)]) -> Result<(), crate::NameError> {
        let SimTopics { points, odom, tf, clock, cmd_vel } = self;
        crate::names::remap_slots(vec![points, odom, tf, clock, cmd_vel], remaps)
    }
}

/// What the simulated robot runs with.
#[derive(Debug, Clone)]
pub struct SimNodeOptions {
    /// The ROS master.
    pub master_uri: String,
    /// The node's name.
    pub name: String,
    /// The world, instantiated.
    pub world: Arc<WorldInstance>,
    /// The simulator (its tour driving is turned off: `/cmd_vel` drives).
    pub sim: SimConfig,
    /// The lidar.
    pub lidar: LidarConfig,
    /// Seed of the crowd and the lidar noise.
    pub seed: u64,
    /// Simulated seconds per real second.
    pub rate: f64,
    /// Stop after this much simulated time, s.
    pub duration_s: Option<f64>,
    /// A command older than this (simulated time) stops the base, s.
    pub command_timeout_s: f64,
    /// Topic names.
    pub topics: SimTopics,
    /// Frame names (map unused); the lidar's frame is `sensor_frame`.
    pub frames: Frames,
    /// The lidar's tf frame.
    pub sensor_frame: String,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSummary {
    /// Lidar frames published.
    pub frames: usize,
    /// Simulated time at the end, s.
    pub sim_time_s: f64,
    /// The base's true pose at the end.
    pub world_from_base: Iso3,
    /// Contacts with people or obstacles.
    pub contacts: u64,
    /// `/cmd_vel` messages received.
    pub commands: usize,
}

/// The simulator's time as a ROS stamp.
pub fn sim_stamp(t_s: f64) -> Stamp {
    Stamp::from_secs_f64(t_s)
}

/// Runs the simulated robot until `shutdown` completes or `duration_s` of simulated time.
pub async fn run_sim(options: SimNodeOptions, shutdown: impl Future<Output = ()>) -> Result<SimSummary, NodeError> {
    if !(options.rate.is_finite() && options.rate > 0.0) {
        return Err(ros("the simulation rate", format!("must be positive, got {}", options.rate)));
    }
    let period = options.lidar.period_s();
    let steps = period * options.sim.rate_hz;
    if (steps - steps.round()).abs() > 1e-6 || steps.round() < 1.0 {
        return Err(ros("the lidar period", format!("{period} s is not a whole number of simulator steps")));
    }
    let steps = steps.round() as usize;
    let sim_cfg = SimConfig { drive_tour: false, ..options.sim };
    let mut sim = Simulation::from_instance(options.world.clone(), sim_cfg, options.seed)
        .map_err(|e| ros("starting the simulator", e))?;
    let nh = NodeHandle::new(&options.master_uri, &global(&options.name))
        .await
        .map_err(|e| ros(format!("connecting to the master at {}", options.master_uri), e))?;
    let t = &options.topics;
    let points = advertise(&nh, &t.points, "sensor_msgs/PointCloud2", 100).await?;
    let odom = advertise(&nh, &t.odom, "nav_msgs/Odometry", 100).await?;
    let tf = advertise(&nh, &t.tf, "tf2_msgs/TFMessage", 100).await?;
    let clock = advertise(&nh, &t.clock, "rosgraph_msgs/Clock", 100).await?;
    let mut cmd =
        nh.subscribe_any(&t.cmd_vel, 10).await.map_err(|e| ros(format!("subscribing to {}", t.cmd_vel), e))?;
    log::info!("{}: world {}, {} → {}, {}, {}", options.name, options.world.name, t.cmd_vel, t.points, t.odom, t.clock);

    let bvh = Bvh::new(options.world.solids.clone());
    let base_from_sensor = options.lidar.base_from_sensor();
    let f = &options.frames;
    let (mut cloud, mut scratch) = (PointCloud::default(), ScanScratch::default());
    let mut snapshots =
        vec![Snapshot { t_s: 0.0, world_from_base: sim.world_from_base(), actors: sim.actor_states().to_vec() }];
    let mut command: Option<((f64, f64), f64)> = None;
    let mut summary =
        SimSummary { frames: 0, sim_time_s: 0.0, world_from_base: sim.world_from_base(), contacts: 0, commands: 0 };
    let started = Instant::now();
    tokio::pin!(shutdown);
    'run: for k in 0u64.. {
        let t0 = sim.time_s();
        if options.duration_s.is_some_and(|d| t0 >= d) {
            break;
        }
        for _ in 0..steps {
            // commands that arrived, up to the pacing point of this step
            let due = started + Duration::from_secs_f64(sim.time_s() / options.rate);
            loop {
                tokio::select! {
                    _ = &mut shutdown => break 'run,
                    m = cmd.next() => match m {
                        Some(Ok(bytes)) => match encode::decode_twist(body(&bytes)) {
                            Ok(v) => {
                                command = Some(((v[0], v[5]), sim.time_s()));
                                summary.commands += 1;
                            }
                            Err(e) => log::warn!("{}: {e}", t.cmd_vel),
                        },
                        Some(Err(e)) => log::warn!("{}: {e}", t.cmd_vel),
                        None => break 'run,
                    },
                    _ = tokio::time::sleep_until(due.into()) => break,
                }
            }
            let fresh = command.filter(|(_, at)| sim.time_s() - at <= options.command_timeout_s);
            sim.set_velocity_command(Some(fresh.map_or((0.0, 0.0), |(c, _)| c)));
            sim.step();
            let now = sim.time_s();
            snapshots.push(Snapshot {
                t_s: now,
                world_from_base: sim.world_from_base(),
                actors: sim.actor_states().to_vec(),
            });
            let stamp = sim_stamp(now);
            let h = |frame: &str| Header { seq: sim.steps() as u32, stamp, frame_id: frame.into() };
            let o = sim.odom_world_from_base();
            let (v, w) = sim.robot_velocity();
            let heading = o.rotation.euler_angles().2;
            let v_body = v.x * heading.cos() + v.y * heading.sin();
            publish(&clock, encode::clock(stamp)).await;
            publish(&tf, encode::tf_message(&[(h(&f.odom), &f.base, o)])).await;
            publish(&odom, encode::odometry(&h(&f.odom), &f.base, &o, [v_body, 0.0, 0.0, 0.0, 0.0, w])).await;
        }
        let scene = HistoryScene { snapshots: &snapshots, base_from_sensor };
        scan_frame(
            &options.lidar,
            &bvh,
            &scene,
            FrameRequest { start_s: t0, noise_key: noise_key(options.seed, k) },
            &mut cloud,
            &mut scratch,
        )
        .map_err(|e| ros(format!("scanning frame {k}"), e))?;
        let header = Header { seq: k as u32, stamp: sim_stamp(t0), frame_id: options.sensor_frame.clone() };
        let c = &cloud;
        let pts = (0..c.len()).map(|i| {
            let intensity = c.intensity.as_ref().map_or(0.0, |v| v[i]);
            let ring = c.ring.as_ref().map_or(0, |v| v[i]);
            let time = c.time_s.as_ref().map_or(0.0, |v| v[i]);
            ([c.x[i], c.y[i], c.z[i], intensity], ring, time)
        });
        publish(&points, encode::velodyne_cloud(&header, pts)).await;
        summary.frames += 1;
        snapshots.drain(..snapshots.len() - 1);
    }
    summary.sim_time_s = sim.time_s();
    summary.world_from_base = sim.world_from_base();
    summary.contacts = sim.contact_count();
    log::info!(
        "{}: {} frames, {:.1} s simulated, {} commands, {} contacts",
        options.name,
        summary.frames,
        summary.sim_time_s,
        summary.commands,
        summary.contacts
    );
    Ok(summary)
}
