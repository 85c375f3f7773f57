//! foresee on a ROS 1 robot: the onboard system as a node that speaks TCPROS natively
//! (through `roslibrust`; no ROS installation is needed to build or run it, only a master to
//! talk to). Messages are (de)serialized by `foresee-ros` after the `.msg` definitions it
//! embeds, and announced with their full text, so ROS tools, rospy and roscpp nodes accept
//! them (their md5sums are checked against genmsg's in `foresee-ros`'s tests).
//!
//! - [`node`]: `foresee ros node` ([`node::run`], [`node::run_until_interrupted`]);
//! - [`sim_node`]: `foresee ros sim`, the simulator as a ROS robot ([`sim_node::run_sim`]);
//! - [`planner_node`]: `foresee ros planner`, the TEB on the risk map ([`planner_node::run_planner`]);
//! - [`names`]: topics, frames and ROS's `from:=to` remapping.

pub mod names;
pub mod node;
mod odom;
pub mod planner_node;
pub mod sim_node;
mod topic;

pub use names::{Frames, NameError, RosArgs, Topics, split_ros_args};
pub use node::{NodeError, NodeOptions, NodeSummary, run, run_until_interrupted, until_interrupted, wait_for_master};
pub use planner_node::{PlannerOptions, PlannerSummary, PlannerTopics, run_planner};
pub use sim_node::{SimNodeOptions, SimSummary, SimTopics, run_sim};
