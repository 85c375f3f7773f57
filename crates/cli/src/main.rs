//! The `foresee` command line.

use anyhow::Result;
use clap::{Parser, Subcommand};

/// foresee: a robot learns, with no human labels, where people will be in the next four
/// seconds, and navigates with that knowledge (Thomas, Zhang, Barfoot, T-RO 2022).
#[derive(Debug, Parser)]
#[command(name = "foresee", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the whole pipeline on the built-in simulated world (not built yet).
    Demo,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Demo => {
            eprintln!("foresee demo: not built yet (see issue 8). Available now: foresee --help");
            std::process::exit(2);
        }
    }
}
