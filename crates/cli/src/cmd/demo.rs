//! `foresee demo`: the whole pipeline on the built-in Atrium, from nothing. Every stage
//! is skipped when its output exists, so a second run resumes where the first stopped.
//!
//! Built so far: recording the mapping, refinement and crowd sessions, the dataset table,
//! the pictures, the PointMap map of the mapping session (SLAM with loop closure) and a
//! crowd session localized on it, and a small navigation comparison (NoPreds, LinSOGM,
//! GtSOGM; skipped with `--quick`). Annotation, training and the DeepSOGM comparison are
//! announced as not built into the demo yet.

use crate::progress;
use anyhow::Result;
use clap::Args;
use foresee_io::Dataset;
use foresee_io::stats::{SessionStats, dataset_stats};
use foresee_record::render::{RenderOptions, SessionView};
use foresee_record::{RecordOptions, SessionKind, record_session};
use foresee_sim::builtin_world;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder (the dataset root and the report).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Smaller numbers (a few minutes on 2 cores; used by the CI smoke test).
    #[arg(long)]
    pub quick: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

struct Plan {
    mapping_s: f64,
    refine: Vec<(u64, f64)>,
    crowds: Vec<(u64, f64)>,
}

impl Plan {
    fn new(quick: bool) -> Plan {
        if quick {
            Plan { mapping_s: 20.0, refine: vec![(101, 10.0)], crowds: vec![(201, 10.0), (202, 10.0)] }
        } else {
            Plan {
                mapping_s: 120.0,
                refine: vec![(101, 60.0), (102, 60.0)],
                crowds: vec![(201, 120.0), (202, 120.0), (203, 120.0), (204, 120.0)],
            }
        }
    }
}

fn slam_args(
    root: &std::path::Path,
    session: &str,
    map: Option<PathBuf>,
    out: PathBuf,
    quiet: bool,
) -> super::slam::SlamArgs {
    use clap::Parser;
    #[derive(Debug, clap::Parser)]
    struct Wrap {
        #[command(flatten)]
        args: super::slam::SlamArgs,
    }
    let mut argv: Vec<String> = vec!["slam".into(), root.display().to_string(), session.into()];
    argv.extend(["--out".into(), out.display().to_string()]);
    if let Some(m) = map {
        argv.extend(["--map".into(), m.display().to_string()]);
    }
    if quiet {
        argv.push("--quiet".into());
    }
    Wrap::parse_from(argv).args
}

fn nav_comparison(dir: &std::path::Path, quiet: bool) -> Result<()> {
    use foresee_nav::experiment::ExperimentConfig;
    let methods = ["NoPreds", "LinSOGM", "GtSOGM"].iter().map(|m| m.parse()).collect::<Result<Vec<_>, _>>();
    let cfg =
        ExperimentConfig { methods: methods.map_err(anyhow::Error::msg)?, runs: 2, ..ExperimentConfig::default() };
    let bar = progress::bar(quiet, (cfg.runs * cfg.methods.len()) as u64, "  navigation runs", "runs");
    let results = foresee_nav::run_experiment(&cfg, Some(dir), &|p| bar.set_position(p.done as u64))?;
    bar.finish_and_clear();
    let md = foresee_nav::report::markdown_table(&results);
    foresee_io::atomic::write_bytes_atomic(&dir.join("summary.md"), md.as_bytes())?;
    foresee_nav::plot::write_box_plots(&results, dir)?;
    print!("{md}");
    Ok(())
}

/// Runs the demo.
pub fn run(a: DemoArgs) -> Result<()> {
    let start = Instant::now();
    let plan = Plan::new(a.quick);
    let root = a.out.join("data");
    let dataset = Dataset::create(&root)?;
    let world = builtin_world("atrium")?;
    let mut sessions: Vec<(SessionKind, u64, f64)> = vec![(SessionKind::Mapping, 1, plan.mapping_s)];
    sessions.extend(plan.refine.iter().map(|&(s, d)| (SessionKind::Refinement, s, d)));
    sessions.extend(plan.crowds.iter().map(|&(s, d)| (SessionKind::Crowd, s, d)));

    println!("foresee demo → {}", a.out.display());
    println!("[1/6] recording {} sessions in the Atrium (mapping, refinement, crowds)", sessions.len());
    let mut crowd_names = Vec::new();
    for (kind, seed, duration) in sessions {
        let mut opts = RecordOptions::new("atrium", world.clone(), kind, seed, duration);
        // The mapping session fixes the furniture of the map; the others move it.
        opts.furniture_seed = seed;
        let name = opts.session_name();
        let bar = progress::bar(a.quiet, 0, &format!("  {name} ({kind:?})"), "frames");
        let s = record_session(&dataset, &opts, &mut |done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        })?;
        bar.finish_and_clear();
        let what = if s.recorded { "recorded" } else { "exists, skipped" };
        println!("  {name} {kind:?}: {} frames, {} people ({what})", s.frames, s.actors);
        if kind == SessionKind::Crowd {
            crowd_names.push(name);
        }
    }

    println!("[2/6] dataset table (paper Tables II–III columns)");
    let stats = dataset_stats(&dataset)?;
    let total = SessionStats::total(&stats);
    let table = super::dataset::format_table(&stats, &total);
    print!("{table}");
    let report = a.out.join("report");
    foresee_io::atomic::write_bytes_atomic(&report.join("dataset.txt"), table.as_bytes())?;

    println!("[3/6] pictures");
    if let Some(name) = crowd_names.first() {
        let session = dataset.session(name)?;
        let view = SessionView::load(&session, RenderOptions::default())?;
        let mut reader = foresee_io::ply::PlyReader::new();
        let png = report.join(format!("{name}_top.png"));
        if !png.exists() {
            let idx = view.frames().len() / 2;
            foresee_viz::save_png(&png, &view.draw(idx, &mut reader)?)?;
        }
        let gif = report.join(format!("{name}_top.gif"));
        if !gif.exists() {
            let idx = view.span(0.0, 5.0, 2)?;
            let bar = progress::bar(a.quiet, idx.len() as u64, "  drawing", "frames");
            let mut frames = Vec::with_capacity(idx.len());
            for i in idx {
                frames.push(view.draw(i, &mut reader)?);
                bar.inc(1);
            }
            bar.finish_and_clear();
            foresee_viz::save_gif(&gif, &frames, 20)?;
        }
        println!("  {}\n  {}", png.display(), gif.display());
    }

    println!("[4/6] PointMap: SLAM with loop closure on the mapping session, then localization of a crowd session");
    let mapping = dataset.sessions()?.into_iter().next().unwrap_or_default();
    let map_dir = dataset.map_dir(&mapping);
    let map_ply = map_dir.join("map_update_0001.ply");
    if !map_ply.exists() {
        super::slam::slam(slam_args(&root, &mapping, None, map_dir.clone(), a.quiet))?;
    } else {
        println!("  {} exists, skipped", map_ply.display());
    }
    if let Some(name) = crowd_names.first() {
        let loc_dir = dataset.session(name)?.annotation_dir().join("demo_localization");
        if !loc_dir.join("traj_localize.ply").exists() && !loc_dir.join("traj_slam.ply").exists() {
            super::slam::slam(slam_args(&root, name, Some(map_ply.clone()), loc_dir, a.quiet))?;
        } else {
            println!("  localization of {name} exists, skipped");
        }
    }
    println!("[5/6] automatic annotation, SOGM training and evaluation: not in the demo yet (issues 5, 6, 8)");
    println!("[6/6] navigation comparison in the Atrium (NoPreds, LinSOGM, GtSOGM)");
    if a.quick {
        println!("  skipped with --quick (run `foresee nav experiment` or the demo without --quick)");
    } else {
        nav_comparison(&a.out.join("nav"), a.quiet)?;
    }
    println!("demo finished in {:.0} s; outputs in {}", start.elapsed().as_secs_f64(), a.out.display());
    Ok(())
}
