//! `foresee import rosbag`: a ROS 1 bag (PointCloud2 + Odometry or tf) as a session of a
//! dataset root, ready for `slam`, `annotate` and `dataset stats` (see `foresee_ros::import`).

use crate::progress;
use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use foresee_io::Dataset;
use foresee_ros::{ImportOptions, OdometrySource, import_rosbag};
use std::path::PathBuf;

/// `import` subcommands.
#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// A ROS 1 bag (format 2.0; uncompressed, lz4 or bz2 chunks) with sensor_msgs/PointCloud2
    /// and nav_msgs/Odometry (or tf) as a new session: runs/SESSION/velodyne_frames/ and
    /// loc_pose.ply (odometry interpolated at each frame stamp).
    Rosbag(RosbagArgs),
}

/// Arguments of `import rosbag`.
#[derive(Debug, Args)]
pub struct RosbagArgs {
    /// The bag file.
    pub bag: PathBuf,
    /// Dataset root (created when missing).
    #[arg(long)]
    pub out: PathBuf,
    /// The sensor_msgs/PointCloud2 topic (Velodyne or Ouster field layout).
    #[arg(long, default_value = "/velodyne_points")]
    pub points_topic: String,
    /// The nav_msgs/Odometry topic [default: /odom].
    #[arg(long, conflicts_with = "tf")]
    pub odom_topic: Option<String>,
    /// Odometry from tf instead, as PARENT:CHILD (e.g. odom:base_link), read on /tf and
    /// /tf_static.
    #[arg(long, value_name = "PARENT:CHILD")]
    pub tf: Option<String>,
    /// Session name [default: the first frame's UTC time, YYYY-MM-DD_HH-MM-SS].
    #[arg(long)]
    pub session: Option<String>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Print a JSON summary on stdout (no progress bar).
    #[arg(long)]
    pub json: bool,
}

/// Runs an `import` subcommand.
pub fn run(c: ImportCommand) -> Result<()> {
    match c {
        ImportCommand::Rosbag(a) => rosbag(a),
    }
}

fn odometry_source(a: &RosbagArgs) -> Result<OdometrySource> {
    Ok(match (&a.tf, &a.odom_topic) {
        (Some(tf), _) => match tf.split_once(':') {
            Some((parent, child)) if !parent.is_empty() && !child.is_empty() && !child.contains(':') => {
                OdometrySource::Tf { parent: parent.into(), child: child.into() }
            }
            _ => bail!("--tf {tf}: expected PARENT:CHILD, e.g. odom:base_link"),
        },
        (None, topic) => OdometrySource::Topic(topic.clone().unwrap_or_else(|| "/odom".into())),
    })
}

fn rosbag(a: RosbagArgs) -> Result<()> {
    let opts = ImportOptions {
        points_topic: a.points_topic.clone(),
        odometry: odometry_source(&a)?,
        session: a.session.clone(),
    };
    let new_root = super::NewFolder::note(&a.out);
    let _lock = super::lock_writer(&a.out)?;
    let dataset = Dataset::create(&a.out)?;
    let bar = progress::bar(a.quiet || a.json, 0, &format!("importing {}", a.bag.display()), "frames");
    let summary = import_rosbag(&dataset, &a.bag, &opts, &mut |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    new_root.keep();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        let fields = match (summary.ring, summary.time) {
            (true, true) => "ring and time",
            (true, false) => "ring, no time",
            (false, true) => "time, no ring",
            (false, false) => "no ring, no time",
        };
        println!(
            "imported {} into {}: {} frames ({} layout, {fields}), {} points ({} NaN skipped), {:.1} s, {} odometry samples",
            summary.session,
            a.out.display(),
            summary.frames,
            summary.layout.name(),
            summary.points,
            summary.skipped_points,
            summary.duration_s,
            summary.odometry_samples
        );
    }
    Ok(())
}
