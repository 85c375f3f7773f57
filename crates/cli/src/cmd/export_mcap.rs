//! `foresee export mcap`: a session as one MCAP file for Foxglove and Rerun
//! ([`foresee_export::write_session_mcap`]), with the network's predictions when given a
//! checkpoint.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use foresee_io::Dataset;
use foresee_io::ply::PlyReader;
use foresee_net::data::SessionData;
use foresee_net::inference::{Engine, NetPredictor};
use foresee_sogm::{CentredSogm, Frame, Predictor};

/// Arguments of `export mcap`.
#[derive(Debug, Args)]
pub struct McapArgs {
    /// Dataset root.
    pub root: PathBuf,
    /// Session name.
    pub session: String,
    /// Output file (default ROOT/export/SESSION.mcap).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Export every n-th frame.
    #[arg(long, default_value_t = 1, value_parser = super::at_least_one::<usize>)]
    pub every: usize,
    /// Start of the span, s from the first frame (default: the first frame).
    #[arg(long)]
    pub from: Option<f64>,
    /// End of the span, s from the first frame (default: the last frame).
    #[arg(long)]
    pub to: Option<f64>,
    /// A trained network (`foresee train --out` folder, or `models/cpu`): adds its SOGM
    /// (`/sogm/dynamic`) at every `--sogm-every`-th exported frame.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Predict at every this many exported frames.
    #[arg(long, default_value_t = 5, value_parser = super::at_least_one::<usize>)]
    pub sogm_every: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `export mcap`.
pub fn run(a: McapArgs) -> Result<()> {
    super::check_span(a.from, a.to)?;
    let dataset = Dataset::open(&a.root)?;
    let sd = SessionData::open(&dataset, &a.session)?;
    if sd.frames.is_empty() {
        bail!("session {} has no frames", a.session);
    }
    let span_s = match (a.from, a.to) {
        (None, None) => None,
        (f, t) => Some([f.unwrap_or(0.0), t.unwrap_or(f64::INFINITY)]),
    };
    let predictions = match &a.checkpoint {
        Some(dir) => predictions(&sd, dir, &a, span_s)?,
        None => Vec::new(),
    };
    let out = a.out.clone().unwrap_or_else(|| a.root.join("export").join(format!("{}.mcap", a.session)));
    let opts = foresee_export::McapOptions { every: a.every, base_from_sensor: sd.base_from_sensor, span_s };
    let bar = crate::progress::bar(a.quiet, 0, "export mcap", "frames");
    let summary = foresee_export::write_session_mcap(&dataset, &a.session, &out, &opts, &predictions, &mut |d, t| {
        bar.set_length(t as u64);
        bar.set_position(d as u64);
    });
    bar.finish_and_clear();
    let s = summary?;
    println!("{}: {} frames, {} points, {:.1} MB", s.path.display(), s.frames, s.points, s.bytes as f64 / 1e6);
    for c in &s.channels {
        println!("  {:<16} {:<24} {} messages", c.topic, c.schema, c.messages);
    }
    Ok(())
}

/// The network's predictions at every `sogm_every`-th exported frame of the span, from that
/// frame and the ones before it (as the closed loop feeds the network).
fn predictions(
    sd: &SessionData,
    dir: &std::path::Path,
    a: &McapArgs,
    span_s: Option<[f64; 2]>,
) -> Result<Vec<CentredSogm>> {
    let mut predictor =
        NetPredictor::load(dir, Engine::Host).with_context(|| format!("loading the network of {}", dir.display()))?;
    let needed = predictor.frames_needed();
    let t0 = sd.stamp(0);
    let in_span = |i: usize| {
        span_s.is_none_or(|[f, t]| {
            let s = sd.stamp(i).seconds_since(t0);
            s >= f && s <= t
        })
    };
    let exported: Vec<usize> = (0..sd.frames.len()).filter(|&i| in_span(i)).step_by(a.every).collect();
    let chosen: Vec<usize> = exported.into_iter().step_by(a.sogm_every).filter(|&i| i + 1 >= needed).collect();
    let bar = crate::progress::bar(a.quiet, chosen.len() as u64, "predictions", "frames");
    let mut reader = PlyReader::new();
    let mut out = Vec::with_capacity(chosen.len());
    for i in chosen {
        let mut points = Vec::with_capacity(needed);
        for k in 0..needed {
            let f = sd.load_frame(&mut reader, i - k, false)?;
            points.push(f.points.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<[f64; 3]>>());
        }
        let frames: Vec<Frame<'_>> = (0..needed)
            .map(|k| {
                let stamp = sd.stamp(i - k);
                let t = sd.world_from_sensor(stamp).translation.vector;
                Frame { stamp, sensor_xyz: [t.x, t.y, t.z], points: &points[k] }
            })
            .collect();
        match predictor.predict(&frames) {
            Ok(p) => out.push(p),
            Err(e) => log::warn!("frame {}: no prediction: {e}", sd.stamp(i)),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}
