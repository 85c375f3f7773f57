//! `foresee ros node`: the onboard system as a ROS 1 node (see `foresee_rosnode`).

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
    /// The ROS master [default: $ROS_MASTER_URI, else http://localhost:11311].
    #[arg(long)]
    pub master: Option<String>,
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
    /// ROS remappings (`from:=to`, `__name:=`, `__master:=`).
    #[arg(value_name = "REMAP")]
    pub remaps: Vec<String>,
}

/// Runs a `ros` subcommand.
pub fn run(c: RosCommand) -> Result<()> {
    match c {
        RosCommand::Node(a) => node(a),
    }
}

fn node(a: NodeArgs) -> Result<()> {
    let (rest, ros) = split_ros_args(&a.remaps)?;
    if let Some(x) = rest.first() {
        bail!("'{x}' is not a remapping (from:=to)");
    }
    let mut topics = Topics::default();
    topics.remap(&ros.remaps)?;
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
    let master_uri = ros
        .master
        .or(a.master)
        .or_else(|| std::env::var("ROS_MASTER_URI").ok())
        .unwrap_or_else(|| "http://localhost:11311".into());
    let mut onboard = OnboardOptions::new(a.map, checkpoint, init, Iso3::translation(0.0, 0.0, a.lidar_height));
    onboard.seed = a.seed;
    let options = NodeOptions {
        master_uri,
        name: foresee_rosnode::names::global(&ros.name.unwrap_or(a.name)),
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
