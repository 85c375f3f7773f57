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

/// The flags the long pipeline commands (`slam`, `map build`, `annotate`) share.
#[derive(Clone, Copy, Debug, clap::Args)]
pub struct RunFlags {
    /// Seed of the random sampling (ICP point sampling, RANSAC): the same seed gives the same
    /// output, whatever the number of threads.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Print a JSON summary on stdout (no progress bars).
    #[arg(long)]
    pub json: bool,
}

impl RunFlags {
    /// Whether progress bars are hidden (`--quiet` or `--json`).
    pub fn hide_bars(self) -> bool {
        self.quiet || self.json
    }
}
