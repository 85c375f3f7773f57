//! `foresee ros planner`: foresee's local planner (the TEB with the spatiotemporal risk,
//! paper §V) as a node. In: `/plan_costmap_3D` (`vox_msgs/VoxGrid`, the dynamic risk) and
//! `/static_visu` (the static risk of the same frame), the goal (`/move_base_simple/goal`,
//! `geometry_msgs/PoseStamped` in the map frame), tf `map → odom` and `odom → base_link`, and
//! `/clock` (without it, the wall clock is ROS time). Out: `/cmd_vel` at the control rate.
//!
//! The global path is the straight segment to the goal (the TEB bends it around the risk);
//! a map-based global planner is the robot's own business. Until the first risk map
//! arrives, or when the newest is older than the planner's age limit, the robot brakes, as
//! the closed loop does when predictions are late.

use crate::names::{Frames, global};
use crate::node::NodeError;
use crate::topic::{advertise, body, publish, ros_error as ros};
use foresee_core::{Iso3, Stamp};
use foresee_plan::{LocalPlanner, PlanInput, PlannerConfig, Pose2, VelocityCommand};
use foresee_risk::RiskMap;
use foresee_ros::encode::{self, VoxGrid};
use foresee_ros::msg::{decode_tf_message, frame_name};
use roslibrust::ros1::{NodeHandle, PublisherAny};
use std::future::Future;
use std::time::Duration;

/// The planner's topics.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlannerTopics {
    /// In: the dynamic risk.
    pub costmap: String,
    /// In: the static risk.
    pub static_visu: String,
    /// In: the goal.
    pub goal: String,
    /// In: tf.
    pub tf: String,
    /// In: the clock.
    pub clock: String,
    /// Out: the command.
    pub cmd_vel: String,
}

impl Default for PlannerTopics {
    fn default() -> Self {
        PlannerTopics {
            costmap: "/plan_costmap_3D".into(),
            static_visu: "/static_visu".into(),
            goal: "/move_base_simple/goal".into(),
            tf: "/tf".into(),
            clock: "/clock".into(),
            cmd_vel: "/cmd_vel".into(),
        }
    }
}

impl PlannerTopics {
    /// Applies `from:=to` remappings.
    pub fn remap(&mut self, remaps: &[(String, String)]) -> Result<(), crate::NameError> {
        let PlannerTopics { costmap, static_visu, goal, tf, clock, cmd_vel } = self;
        crate::names::remap_slots(vec![costmap, static_visu, goal, tf, clock, cmd_vel], remaps)
    }
}

/// What the planner runs with.
#[derive(Debug, Clone)]
pub struct PlannerOptions {
    /// The ROS master.
    pub master_uri: String,
    /// The node's name.
    pub name: String,
    /// Topics.
    pub topics: PlannerTopics,
    /// Frames.
    pub frames: Frames,
    /// The planner (default: the navigation experiments').
    pub planner: PlannerConfig,
    /// The goal is reached within this distance, m.
    pub goal_tolerance_m: f64,
    /// A goal given on the command line (map frame x, y), instead of waiting for one.
    pub goal: Option<[f64; 2]>,
    /// Stop the node once the goal is reached.
    pub exit_at_goal: bool,
}

/// What a run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlannerSummary {
    /// Control cycles.
    pub cycles: usize,
    /// Cycles that braked (no risk map yet, a stale one, or a planner failure).
    pub braked: usize,
    /// Simulated (or robot) time at which the goal was reached.
    pub reached_at_s: Option<f64>,
}

/// The risk map of a VoxGrid (dynamic layers, bytes / 255) and the static grid of the same
/// frame (percent / 100) when it matches.
pub fn risk_of(v: &VoxGrid, static_percent: Option<&[i8]>) -> Result<RiskMap, String> {
    let (h, w, d) = (v.height as usize, v.width as usize, v.depth as usize);
    if h * w * d != v.data.len() || h * w == 0 || !(v.dl > 0.0 && v.dt > 0.0) {
        return Err(format!("VoxGrid {w}×{h}×{d} with {} bytes, dl {} dt {}", v.data.len(), v.dl, v.dt));
    }
    let mut data = Vec::with_capacity((d + 1) * h * w);
    match static_percent.filter(|s| s.len() == h * w) {
        Some(s) => data.extend(s.iter().map(|&p| f32::from(p.max(0)) / 100.0)),
        None => data.resize(h * w, 0.0),
    }
    data.extend(v.data.iter().map(|&b| f32::from(b) / 255.0));
    Ok(RiskMap {
        stamp: v.header.stamp,
        h,
        w,
        cell_m: f64::from(v.dl),
        origin_xy: [v.origin[0], v.origin[1]],
        dt_s: f64::from(v.dt),
        dyn_t0_s: v.origin[2],
        data,
    })
}

/// The straight path from `from` to `to`, a point every 0.2 m.
pub fn straight_path(from: [f64; 2], to: [f64; 2]) -> Vec<[f64; 2]> {
    let d = (to[0] - from[0]).hypot(to[1] - from[1]);
    let n = (d / 0.2).ceil().max(1.0) as usize;
    (0..=n)
        .map(|i| i as f64 / n as f64)
        .map(|a| [from[0] + a * (to[0] - from[0]), from[1] + a * (to[1] - from[1])])
        .collect()
}

fn pose2(p: &Iso3) -> Pose2 {
    Pose2::new(p.translation.x, p.translation.y, p.rotation.euler_angles().2)
}

/// Runs the planner until `shutdown`, or the goal with `exit_at_goal`.
pub async fn run_planner(
    options: PlannerOptions,
    shutdown: impl Future<Output = ()>,
) -> Result<PlannerSummary, NodeError> {
    let mut planner = LocalPlanner::new(options.planner.clone()).map_err(|e| ros("the planner parameters", e))?;
    let period = options.planner.cycle.control_period_s;
    let nh = NodeHandle::new(&options.master_uri, &global(&options.name))
        .await
        .map_err(|e| ros(format!("connecting to the master at {}", options.master_uri), e))?;
    let t = &options.topics;
    let sub = |topic: String, q: usize| {
        let nh = nh.clone();
        async move { nh.subscribe_any(&topic, q).await.map_err(|e| ros(format!("subscribing to {topic}"), e)) }
    };
    let mut costmap = sub(t.costmap.clone(), 2).await?;
    let mut statics = sub(t.static_visu.clone(), 2).await?;
    let mut goal_sub = sub(t.goal.clone(), 2).await?;
    let mut tf = sub(t.tf.clone(), 200).await?;
    let mut clock = sub(t.clock.clone(), 10).await?;
    let cmd = advertise(&nh, &t.cmd_vel, "geometry_msgs/Twist", 4).await?;
    log::info!("{}: {} + {} → {}", options.name, t.costmap, t.goal, t.cmd_vel);

    let f = &options.frames;
    let mut goal = options.goal;
    let (mut map_from_odom, mut odom_from_base): (Option<Iso3>, Option<Iso3>) = (None, None);
    let mut risk: Option<RiskMap> = None;
    let mut static_grid: Option<(u32, Vec<i8>)> = None;
    // ROS time: the /clock of a simulation, else the wall clock (a robot without sim time)
    let mut clock_time: Option<Stamp> = None;
    let mut velocity = VelocityCommand::STOP;
    let mut summary = PlannerSummary::default();
    let mut tick = tokio::time::interval(Duration::from_secs_f64(period));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            Some(Ok(b)) = clock.next() => {
                if let Ok(s) = foresee_ros::wire::Reader::new(body(&b)).time("clock") { clock_time = Some(s); }
            }
            Some(Ok(b)) = tf.next() => {
                for tr in decode_tf_message(body(&b)).unwrap_or_default() {
                    let (p, c) = (frame_name(&tr.header.frame_id), frame_name(&tr.child_frame_id));
                    if p == f.map && c == f.odom { map_from_odom = tr.transform.to_iso(); }
                    if p == f.odom && c == f.base { odom_from_base = tr.transform.to_iso(); }
                }
            }
            Some(Ok(b)) = goal_sub.next() => match encode::decode_pose_stamped(body(&b)) {
                Ok((_, p)) => {
                    goal = Some([p.position[0], p.position[1]]);
                    summary.reached_at_s = None;
                    log::info!("new goal ({:.2}, {:.2})", p.position[0], p.position[1]);
                }
                Err(e) => log::warn!("{}: {e}", t.goal),
            },
            Some(Ok(b)) = statics.next() => if let Ok(g) = encode::decode_occupancy_grid(body(&b)) {
                static_grid = Some((g.header.seq, g.data));
            },
            Some(Ok(b)) = costmap.next() => match encode::decode_vox_grid(body(&b)) {
                Ok(v) => {
                    let s = static_grid.as_ref().filter(|(seq, _)| *seq == v.header.seq).map(|(_, d)| d.as_slice());
                    match risk_of(&v, s) {
                        Ok(r) => risk = Some(r),
                        Err(e) => log::warn!("{}: {e}", t.costmap),
                    }
                }
                Err(e) => log::warn!("{}: {e}", t.costmap),
            },
            _ = tick.tick() => {
                let (Some(g), Some(mo), Some(ob)) = (goal, map_from_odom, odom_from_base) else { continue };
                let now = clock_time.unwrap_or_else(wall_clock);
                let robot = pose2(&(mo * ob));
                summary.cycles += 1;
                let to_goal = (g[0] - robot.x).hypot(g[1] - robot.y);
                if to_goal < options.goal_tolerance_m {
                    if summary.reached_at_s.is_none() {
                        summary.reached_at_s = Some(now.as_secs_f64());
                        log::info!("goal reached at {:.1} s", now.as_secs_f64());
                    }
                    velocity = VelocityCommand::STOP;
                    send(&cmd, velocity).await;
                    if options.exit_at_goal { break; }
                    continue;
                }
                let path = straight_path([robot.x, robot.y], g);
                let input = PlanInput {
                    now,
                    robot,
                    velocity,
                    global_path: &path,
                    risk: risk.as_ref(),
                    obstacles: &[],
                    costmap: None,
                };
                velocity = match (risk.is_some(), planner.plan(&input)) {
                    (true, Ok(out)) => out.command,
                    (_, r) => {
                        if let Err(e) = r { log::debug!("planner: {e}"); }
                        summary.braked += 1;
                        planner.safe_stop(velocity)
                    }
                };
                send(&cmd, velocity).await;
            }
        }
    }
    Ok(summary)
}

/// The wall clock as a ROS stamp.
fn wall_clock() -> Stamp {
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    Stamp(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

async fn send(p: &PublisherAny, v: VelocityCommand) {
    publish(p, encode::twist([v.v_mps, 0.0, 0.0, 0.0, 0.0, v.omega_radps])).await;
}
