//! One module per command group.

pub mod annotate;
pub mod config;
pub mod dataset;
pub mod demo;
pub mod export;
pub mod lifelong;
pub mod nav;
pub mod net;
pub mod sim;
pub mod slam;
