//! The `foresee` command line.

mod cmd;
mod config;
mod progress;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// foresee: a robot learns, with no human labels, where people will be in the next four
/// seconds, and navigates with that knowledge (Thomas, Zhang, Barfoot, T-RO 2022).
#[derive(Debug, Parser)]
#[command(name = "foresee", version, propagate_version = true)]
struct Cli {
    /// More diagnostics on stderr: -v the library's notes, -vv its debugging details (e.g.
    /// each SLAM loop closure), -vvv everything.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

/// The sink of the libraries' `log` records: stderr, at the level `-v` chooses.
struct StderrLog;

impl log::Log for StderrLog {
    fn enabled(&self, metadata: &log::Metadata<'_>) -> bool {
        metadata.level() <= log::max_level()
    }

    fn log(&self, record: &log::Record<'_>) {
        if self.enabled(record.metadata()) {
            eprintln!("[{} {}] {}", record.level(), record.target(), record.args());
        }
    }

    fn flush(&self) {}
}

static LOGGER: StderrLog = StderrLog;

fn init_logging(verbose: u8) {
    let level = match verbose {
        0 => log::LevelFilter::Warn,
        1 => log::LevelFilter::Info,
        2 => log::LevelFilter::Debug,
        _ => log::LevelFilter::Trace,
    };
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(level);
    }
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the whole pipeline on the built-in simulated world (resumable; `--quick` for a
    /// few minutes).
    Demo(cmd::demo::DemoArgs),
    /// Inspect a dataset root (UTIn3D layout).
    #[command(subcommand)]
    Dataset(cmd::dataset::DatasetCommand),
    /// Record and look at simulated sessions.
    #[command(subcommand)]
    Sim(cmd::sim::SimCommand),
    /// Localize, map or run SLAM (PointMap) on a session.
    Slam(cmd::slam::SlamArgs),
    /// Register two point clouds of the same place (point-to-plane ICP).
    Register(cmd::slam::RegisterArgs),
    /// Build the map of a building (mapping + refinement sessions).
    #[command(subcommand)]
    Map(cmd::annotate::MapCommand),
    /// Label every lidar point of sessions automatically (ground, permanent, movable,
    /// dynamic) and write the 2D+time SOGM points.
    Annotate(cmd::annotate::AnnotateArgs),
    /// The SOGM network: layer table and parameter count.
    #[command(subcommand)]
    Net(cmd::net::NetCommand),
    /// Train the SOGM network on annotated sessions.
    Train(cmd::net::TrainArgs),
    /// Predict SOGMs and 3D labels for the frames of a session.
    Predict(cmd::net::PredictArgs),
    /// Evaluate predictions against labels and baselines.
    #[command(subcommand)]
    Eval(cmd::net::EvalCommand),
    /// Navigation experiments in the simulator, replays and encounter metrics.
    #[command(subcommand)]
    Nav(cmd::nav::NavCommand),
    /// Export a session for 3D viewers (PLY: labelled points, trajectory, SOGM in space-time) or
    /// for Foxglove and Rerun (MCAP, over time).
    #[command(subcommand)]
    Export(cmd::export::ExportCommand),
    /// Import recordings from other tools as sessions (ROS 1 bags).
    #[command(subcommand)]
    Import(cmd::import::ImportCommand),
    /// foresee on a ROS 1 robot (`ros node`: the onboard system as a node).
    #[command(subcommand)]
    Ros(cmd::ros::RosCommand),
    /// The paper's studies that train several networks (lifelong learning, Table IV).
    #[command(subcommand)]
    Experiment(cmd::lifelong::ExperimentCommand),
    /// Rebuild the demo's report (DIR/report/index.html and report.md) from a demo folder.
    Report(cmd::report::ReportArgs),
    /// Show the resolved configuration.
    #[command(subcommand)]
    Config(cmd::config::ConfigCommand),
}

/// The exit status of a process killed by SIGPIPE (128 + 13), which a shell reports for a
/// writer whose reader went away (`foresee … | head`).
const BROKEN_PIPE_STATUS: i32 = 141;

fn main() {
    quiet_on_broken_pipe();
    foresee_core::memory::retain_freed_memory();
    let cli = Cli::parse();
    init_logging(cli.verbose);
    if let Err(err) = run(cli) {
        let broken_pipe = err
            .chain()
            .any(|e| e.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe));
        if broken_pipe {
            std::process::exit(BROKEN_PIPE_STATUS);
        }
        eprintln!("error: {err:#}");
        std::process::exit(1);
    }
}

/// Rust ignores SIGPIPE, so `println!` to a closed pipe panics ("failed printing to stdout:
/// Broken pipe"); a Unix tool stops quietly instead. The hook recognises that panic and exits
/// with SIGPIPE's status, leaving every other panic to the default hook.
fn quiet_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let text = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if text.starts_with("failed printing to std") && text.contains("Broken pipe") {
            std::process::exit(BROKEN_PIPE_STATUS);
        }
        default(info);
    }));
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo(a) => cmd::demo::run(a),
        Command::Dataset(c) => cmd::dataset::run(c),
        Command::Config(c) => cmd::config::run(c),
        Command::Sim(c) => cmd::sim::run(c),
        Command::Map(c) => cmd::annotate::map(c),
        Command::Annotate(a) => cmd::annotate::annotate(a),
        Command::Net(c) => cmd::net::net(c),
        Command::Train(a) => cmd::net::train(a),
        Command::Predict(a) => cmd::net::predict(a),
        Command::Eval(c) => cmd::net::eval(c),
        Command::Nav(c) => cmd::nav::run(c),
        Command::Slam(a) => cmd::slam::slam(a),
        Command::Register(a) => cmd::slam::register(a),
        Command::Report(a) => cmd::report::run(a),
        Command::Experiment(c) => cmd::lifelong::run(c),
        Command::Export(c) => cmd::export::run(c),
        Command::Import(c) => cmd::import::run(c),
        Command::Ros(c) => cmd::ros::run(c),
    }
}
