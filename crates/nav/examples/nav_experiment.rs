//! A small experiment: methods × runs in a world, resumable in a directory, with the
//! Markdown table, CSVs, JSON and box plots written there.
//!
//! `cargo run --release -p foresee-nav --example nav_experiment -- <dir> [runs] [methods] [world] [density] [nav.json] [threads]`
//!
//! `nav.json` (optional, `-` for none) holds a partial [`foresee_nav::NavConfig`] in JSON
//! (missing fields keep their defaults), e.g. `{"planner": {"teb": {"weight_optimaltime": 2}}}`.

use foresee_nav::experiment::ExperimentConfig;
use foresee_nav::{Method, plot, report, run_experiment};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let dir = PathBuf::from(arg(0, "nav_experiment"));
    let cfg = ExperimentConfig {
        runs: arg(1, "3").parse()?,
        methods: arg(2, "NoPreds,IgnoreDyn,LinSOGM,GtSOGM")
            .split(',')
            .map(str::parse)
            .collect::<Result<Vec<Method>, _>>()?,
        world: arg(3, "atrium"),
        density_per_m2: arg(4, "0.14").parse()?,
        nav: match arg(5, "-").as_str() {
            "-" => foresee_nav::NavConfig::default(),
            path => serde_json::from_str(&std::fs::read_to_string(path)?)?,
        },
        threads: arg(6, "0").parse()?,
        ..ExperimentConfig::default()
    };
    let start = std::time::Instant::now();
    let results = run_experiment(&cfg, Some(&dir), &|p| {
        eprintln!("[{:>3}/{}] {} run {} {}", p.done, p.total, p.method, p.run, if p.loaded { "(loaded)" } else { "" });
    })?;
    let md = report::markdown_table(&results);
    println!("{md}");
    std::fs::write(dir.join("summary.md"), &md)?;
    std::fs::write(dir.join("runs.csv"), report::runs_csv(&results))?;
    std::fs::write(dir.join("summary.csv"), report::summary_csv(&results))?;
    std::fs::write(dir.join("results.json"), report::results_json(&results)?)?;
    for p in plot::write_box_plots(&results, &dir)? {
        println!("wrote {}", p.display());
    }
    println!("wall {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}
