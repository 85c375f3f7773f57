//! `foresee demo`: the whole pipeline on the built-in Atrium, from nothing. Every stage
//! is skipped when its output exists, so a second run resumes where the first stopped.
//!
//! Built so far: recording the mapping, refinement and crowd sessions, the dataset table
//! and the pictures. Map building, annotation, training, evaluation and navigation are
//! announced as not built yet.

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

    println!("[4/6] map building and automatic annotation: not built yet (issues 4–5)");
    println!("[5/6] SOGM network training and evaluation: not built yet (issue 6)");
    println!("[6/6] navigation comparison: not built yet (issue 7)");
    println!("demo finished in {:.0} s; outputs in {}", start.elapsed().as_secs_f64(), a.out.display());
    Ok(())
}
