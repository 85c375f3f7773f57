//! foresee on a ROS 1 robot: the onboard system as a node that speaks TCPROS natively
//! (through `roslibrust`; no ROS installation is needed to build or run it, only a master to
//! talk to). Messages are (de)serialized by `foresee-ros` after the `.msg` definitions it
//! embeds, and announced with their full text, so ROS tools, rospy and roscpp nodes accept
//! them (their md5sums are checked against genmsg's in `foresee-ros`'s tests).
//!
//! - [`node`]: `foresee ros node` ([`node::run`], [`node::run_until_interrupted`]);
//! - [`names`]: topics, frames and ROS's `from:=to` remapping.

pub mod names;
pub mod node;
mod odom;

pub use names::{Frames, NameError, RosArgs, Topics, split_ros_args};
pub use node::{NodeError, NodeOptions, NodeSummary, run, run_until_interrupted, wait_for_master};
