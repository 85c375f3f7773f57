//! `foresee ros node | sim | planner`: the onboard system, the simulator and the local planner
//! as ROS 1 nodes (see `foresee_rosnode`).

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use foresee_core::Iso3;
use foresee_pipeline::onboard::OnboardOptions;
use foresee_rosnode::{Frames, NodeOptions, Topics, split_ros_args};
use std::path::PathBuf;

/// `ros` subcommands.
#[derive(Debug, Subcommand)]
pub enum RosCommand {
    /// The onboard system as a ROS 1 node: PointMap localization on a prior map, the network
    /// on the last three frames and the SRM. In: /velodyne_points (sensor_msgs/PointCloud2,
    /// Velodyne or Ouster fields) and tf odom → base_link (or --odom-topic). Out: tf map →
    /// odom, /sub_points, /classified_points, /plan_costmap_3D (vox_msgs/VoxGrid, the
    /// original's), /static_visu and /dynamic_visu (nav_msgs/OccupancyGrid). Topics are
    /// remapped as in ROS: `velodyne_points:=/os_cloud_node/points`; `__name:=`, `__master:=`.
    /// Stops on Ctrl-C.
    Node(NodeArgs),
    /// The simulator as a ROS robot: publishes /velodyne_points (Velodyne fields), /odom and
    /// tf odom → base_link, /clock (simulated time: set use_sim_time); drives the base with
    /// /cmd_vel (geometry_msgs/Twist). Stops on Ctrl-C or after --duration.
    Sim(SimArgs),
    /// foresee's local planner (TEB on the risk map) as a node: /plan_costmap_3D +
    /// /static_visu + the goal (/move_base_simple/goal, or --goal) + tf in, /cmd_vel out.
    Planner(PlannerArgs),
}

/// What every ROS command takes.
#[derive(Debug, Args)]
pub struct RosCommon {
    /// The ROS master [default: $ROS_MASTER_URI, else http://localhost:11311].
    #[arg(long)]
    pub master: Option<String>,
    /// ROS remappings (`from:=to`, `__name:=`, `__master:=`).
    #[arg(value_name = "REMAP")]
    pub remaps: Vec<String>,
}

/// `from:=to` pairs.
type Remaps = Vec<(String, String)>;

impl RosCommon {
    /// The master URI, the node name and the topic remappings.
    fn resolve(&self, default_name: &str) -> Result<(String, String, Remaps)> {
        let (rest, ros) = split_ros_args(&self.remaps)?;
        if let Some(x) = rest.first() {
            bail!("'{x}' is not a remapping (from:=to)");
        }
        let master = ros
            .master
            .or_else(|| self.master.clone())
            .or_else(|| std::env::var("ROS_MASTER_URI").ok())
            .unwrap_or_else(|| "http://localhost:11311".into());
        let name = foresee_rosnode::names::global(ros.name.as_deref().unwrap_or(default_name));
        Ok((master, name, ros.remaps))
    }
}

/// Arguments of `ros sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// The world: atrium, hall, random:<seed>, random:<kind>:<seed> or a TOML file.
    #[arg(long, default_value = "atrium")]
    pub world: String,
    /// Seed of the world's furniture, the crowd and the lidar noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Crowd density, people per m² (0: nobody).
    #[arg(long, default_value_t = 0.10)]
    pub density: f64,
    /// Simulated seconds per real second.
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// Stop after this much simulated time, s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// The node's name.
    #[arg(long, default_value = "/foresee_sim")]
    pub name: String,
    #[command(flatten)]
    pub ros: RosCommon,
}

/// Arguments of `ros planner`.
#[derive(Debug, Args)]
pub struct PlannerArgs {
    /// A goal in the map frame, x,y (m), instead of waiting for /move_base_simple/goal.
    #[arg(long, allow_hyphen_values = true)]
    pub goal: Option<String>,
    /// Stop once the goal is reached.
    #[arg(long)]
    pub exit_at_goal: bool,
    /// The goal is reached within this distance, m.
    #[arg(long, default_value_t = 0.5)]
    pub goal_tolerance: f64,
    /// The node's name.
    #[arg(long, default_value = "/foresee_planner")]
    pub name: String,
    #[command(flatten)]
    pub ros: RosCommon,
}

/// Arguments of `ros node`.
#[derive(Debug, Args)]
pub struct NodeArgs {
    /// The prior map: a PLY with normals (e.g. `map_update_*.ply` of `foresee slam`, or the
    /// map of `foresee map build`).
    #[arg(long)]
    pub map: PathBuf,
    /// A training folder (model.bpk, config.json) [default: the shipped weights, models/cpu].
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// The node's name.
    #[arg(long, default_value = "/foresee")]
    pub name: String,
    /// The base's pose in the map at the start, x,y,yaw (m, m, rad).
    #[arg(long, default_value = "0,0,0", allow_hyphen_values = true)]
    pub init: String,
    /// The lidar's height above base_link, m.
    #[arg(long, default_value_t = 0.5767)]
    pub lidar_height: f64,
    /// Read the odometry from nav_msgs/Odometry on /odom instead of tf.
    #[arg(long)]
    pub odom_topic: bool,
    /// tf frame of the map.
    #[arg(long, default_value = "map")]
    pub map_frame: String,
    /// tf frame of the odometry.
    #[arg(long, default_value = "odom")]
    pub odom_frame: String,
    /// tf frame of the robot's base.
    #[arg(long, default_value = "base_link")]
    pub base_frame: String,
    /// Warn when a frame's outputs leave later than this after it arrived, ms.
    #[arg(long, default_value_t = 250.0)]
    pub deadline_ms: f64,
    /// Stop after N frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Seed of the ICP sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    pub ros: RosCommon,
}

/// Runs a `ros` subcommand.
pub fn run(c: RosCommand) -> Result<()> {
    match c {
        RosCommand::Node(a) => node(a),
        RosCommand::Sim(a) => sim(a),
        RosCommand::Planner(a) => planner(a),
    }
}

fn sim(a: SimArgs) -> Result<()> {
    let (master_uri, name, remaps) = a.ros.resolve(&a.name)?;
    let mut topics = foresee_rosnode::SimTopics::default();
    topics.remap(&remaps)?;
    if !(a.density.is_finite() && a.density >= 0.0) {
        bail!("--density must be ≥ 0");
    }
    let (_, world) = super::sim::load_world(&a.world)?;
    let nav = foresee_nav::NavConfig::default();
    let mut sim = nav.sim;
    sim.crowd.density_per_m2 = a.density;
    let world = std::sync::Arc::new(world.instantiate_with(a.seed, &sim.flow)?);
    let options = foresee_rosnode::SimNodeOptions {
        master_uri,
        name,
        world,
        sim,
        lidar: nav.lidar,
        seed: a.seed,
        rate: a.rate,
        duration_s: a.duration,
        command_timeout_s: 0.5,
        topics,
        frames: Frames::default(),
        sensor_frame: "velodyne".into(),
    };
    let s = foresee_rosnode::until_interrupted(|stop| foresee_rosnode::run_sim(options, stop))?;
    let p = s.world_from_base.translation.vector;
    println!(
        "ros sim: {} frames, {:.1} s simulated, {} commands, {} contacts, robot at ({:.2}, {:.2})",
        s.frames, s.sim_time_s, s.commands, s.contacts, p.x, p.y
    );
    Ok(())
}

fn planner(a: PlannerArgs) -> Result<()> {
    let (master_uri, name, remaps) = a.ros.resolve(&a.name)?;
    let mut topics = foresee_rosnode::PlannerTopics::default();
    topics.remap(&remaps)?;
    let goal = a.goal.as_deref().map(|g| super::finite_numbers::<2>("--goal", g, "x,y")).transpose()?;
    if !(a.goal_tolerance.is_finite() && a.goal_tolerance > 0.0) {
        bail!("--goal-tolerance must be positive");
    }
    let options = foresee_rosnode::PlannerOptions {
        master_uri,
        name,
        topics,
        frames: Frames::default(),
        planner: foresee_nav::NavConfig::default().planner,
        goal_tolerance_m: a.goal_tolerance,
        goal,
        exit_at_goal: a.exit_at_goal,
    };
    let s = foresee_rosnode::until_interrupted(|stop| foresee_rosnode::run_planner(options, stop))?;
    match s.reached_at_s {
        Some(t) => println!("ros planner: goal reached at {t:.1} s ({} cycles, {} braking)", s.cycles, s.braked),
        None => println!("ros planner: {} cycles, {} braking, goal not reached", s.cycles, s.braked),
    }
    Ok(())
}

fn node(a: NodeArgs) -> Result<()> {
    let (master_uri, name, remaps) = a.ros.resolve(&a.name)?;
    let mut topics = Topics::default();
    topics.remap(&remaps)?;
    let checkpoint = match a.checkpoint {
        Some(c) => c,
        None => foresee_pipeline::demo::shipped_weights()
            .context("no --checkpoint and no shipped weights (models/cpu) here: give a training folder")?,
    };
    if !a.map.is_file() {
        bail!("--map {}: no such file", a.map.display());
    }
    if !(a.deadline_ms.is_finite() && a.deadline_ms > 0.0) {
        bail!("--deadline-ms must be positive");
    }
    let init = super::slam::parse_xy_yaw(&a.init)?;
    let mut onboard = OnboardOptions::new(a.map, checkpoint, init, Iso3::translation(0.0, 0.0, a.lidar_height));
    onboard.seed = a.seed;
    let options = NodeOptions {
        master_uri,
        name,
        topics,
        frames: Frames { map: a.map_frame, odom: a.odom_frame, base: a.base_frame },
        odom_topic: a.odom_topic,
        onboard,
        deadline_s: a.deadline_ms / 1e3,
        max_frames: a.max_frames,
    };
    let summary = foresee_rosnode::run_until_interrupted(options)?;
    println!(
        "ros node: {} frames, {} predictions, {} dropped, {} failed, {} late",
        summary.frames, summary.predictions, summary.dropped, summary.failed, summary.late
    );
    Ok(())
}
