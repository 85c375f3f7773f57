//! One module per command group.

pub mod config;
pub mod dataset;
pub mod sim;
pub mod slam;
