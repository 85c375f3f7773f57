//! Per-session statistics: the columns of the paper's Tables II–III (date, duration,
//! number of frames, millions of points, DynF, DynP).

use crate::store::{Dataset, Session, StoreError};
use foresee_core::{Label, SimCategory};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Where the per-point labels used for DynF/DynP came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelSource {
    /// `annotated_frames/` (the automatic annotation, classif = 4 is dynamic).
    Annotated,
    /// `runs/<s>/gt_frames/` (simulator ground truth, cat = moving person is dynamic).
    GroundTruth,
    /// No labels.
    None,
}

/// Training or validation session, from the optional `splits.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// A training session.
    Train,
    /// A validation session.
    Val,
}

/// The optional `<root>/splits.toml`: `val = ["2021-12-10_13-06-09", …]`. Sessions not
/// listed as val are training sessions.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Splits {
    /// Validation sessions.
    #[serde(default)]
    pub val: Vec<String>,
}

/// Statistics of one session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionStats {
    /// Session name.
    pub session: String,
    /// Date and time parsed from the name, if it follows `YYYY-MM-DD_HH-MM-SS`.
    pub date: Option<String>,
    /// Train or val, if the dataset has a `splits.toml`.
    pub split: Option<Split>,
    /// Last frame stamp minus first, seconds.
    pub duration_s: f64,
    /// Number of frames.
    pub frames: usize,
    /// Number of points in all frames.
    pub points: u64,
    /// Where labels came from.
    pub labels: LabelSource,
    /// Frames with labels.
    pub labelled_frames: usize,
    /// Labelled frames that contain at least one dynamic point.
    pub dynamic_frames: usize,
    /// Labelled points.
    pub labelled_points: u64,
    /// Dynamic points.
    pub dynamic_points: u64,
}

impl SessionStats {
    /// DynF: percentage of labelled frames containing dynamic points.
    pub fn dyn_frames_pct(&self) -> Option<f64> {
        (self.labelled_frames > 0).then(|| 100.0 * self.dynamic_frames as f64 / self.labelled_frames as f64)
    }

    /// DynP: percentage of dynamic points among labelled points.
    pub fn dyn_points_pct(&self) -> Option<f64> {
        (self.labelled_points > 0).then(|| 100.0 * self.dynamic_points as f64 / self.labelled_points as f64)
    }

    /// Sums of several sessions (name "total").
    pub fn total<'a>(all: impl IntoIterator<Item = &'a SessionStats>) -> SessionStats {
        let mut t = SessionStats {
            session: "total".into(),
            date: None,
            split: None,
            duration_s: 0.0,
            frames: 0,
            points: 0,
            labels: LabelSource::None,
            labelled_frames: 0,
            dynamic_frames: 0,
            labelled_points: 0,
            dynamic_points: 0,
        };
        for s in all {
            t.duration_s += s.duration_s;
            t.frames += s.frames;
            t.points += s.points;
            t.labelled_frames += s.labelled_frames;
            t.dynamic_frames += s.dynamic_frames;
            t.labelled_points += s.labelled_points;
            t.dynamic_points += s.dynamic_points;
            if t.labels == LabelSource::None {
                t.labels = s.labels;
            }
        }
        t
    }
}

/// Errors of the statistics: the store's or a PLY file's.
#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    /// Layout problem.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A PLY file cannot be read.
    #[error(transparent)]
    Ply(#[from] crate::ply::PlyError),
    /// `splits.toml` is invalid.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// A label file does not match its frame.
    #[error("{path}: {got} labels for a frame of {expected} points ({frame})")]
    LabelCount {
        /// The label file.
        path: std::path::PathBuf,
        /// The frame file.
        frame: std::path::PathBuf,
        /// Labels found.
        got: usize,
        /// Points in the frame.
        expected: usize,
    },
}

/// Reads the dataset's `splits.toml` if present.
pub fn read_splits(dataset: &Dataset) -> Result<Option<Splits>, StatsError> {
    let path = dataset.splits_path();
    if !path.exists() {
        return Ok(None);
    }
    Ok(Some(crate::config::load_toml(&path)?))
}

/// Computes the statistics of one session. Reads only PLY headers for counts (checking each
/// binary frame's size against its header) and the label column for DynF/DynP.
pub fn session_stats(session: &Session, splits: Option<&Splits>) -> Result<SessionStats, StatsError> {
    let frames = session.frames()?;
    let duration_s = match (frames.first(), frames.last()) {
        (Some(a), Some(b)) => b.stamp.seconds_since(a.stamp),
        _ => 0.0,
    };
    let mut points = 0u64;
    let mut counts = Vec::with_capacity(frames.len());
    for f in &frames {
        let n = vertex_count(&f.path)?;
        counts.push(n);
        points += n as u64;
    }
    let annotated = session.annotated_frames_dir().is_dir();
    let labels = if annotated {
        LabelSource::Annotated
    } else if session.gt_frames_dir().is_dir() {
        LabelSource::GroundTruth
    } else {
        LabelSource::None
    };
    let mut st = SessionStats {
        session: session.name().to_string(),
        date: session.date(),
        split: splits.map(|s| if s.val.iter().any(|v| v == session.name()) { Split::Val } else { Split::Train }),
        duration_s,
        frames: frames.len(),
        points,
        labels,
        labelled_frames: 0,
        dynamic_frames: 0,
        labelled_points: 0,
        dynamic_points: 0,
    };
    let mut reader = crate::ply::PlyReader::new();
    for (f, &n) in frames.iter().zip(&counts) {
        let dynamic = match labels {
            LabelSource::Annotated => {
                let path = session.annotated_frame_path(f.stamp);
                if !path.exists() {
                    continue;
                }
                let l = crate::labels::read_labels(&mut reader, &path)?;
                check_count(&path, &f.path, l.len(), n)?;
                l.iter().filter(|&&l| l == Label::Dynamic).count()
            }
            LabelSource::GroundTruth => {
                let path = session.gt_frame_path(f.stamp);
                if !path.exists() {
                    continue;
                }
                let c = crate::labels::read_categories(&mut reader, &path)?;
                check_count(&path, &f.path, c.len(), n)?;
                c.iter().filter(|&&c| c == SimCategory::MovingPerson).count()
            }
            LabelSource::None => break,
        };
        st.labelled_frames += 1;
        st.labelled_points += n as u64;
        st.dynamic_points += dynamic as u64;
        if dynamic > 0 {
            st.dynamic_frames += 1;
        }
    }
    Ok(st)
}

/// Statistics of every session of a dataset, in name order.
pub fn dataset_stats(dataset: &Dataset) -> Result<Vec<SessionStats>, StatsError> {
    let splits = read_splits(dataset)?;
    dataset.sessions()?.iter().map(|name| session_stats(&dataset.session(name)?, splits.as_ref())).collect()
}

fn vertex_count(path: &Path) -> Result<usize, StatsError> {
    let header = crate::ply::read_header_checked(path)?;
    Ok(header.element("vertex").map_or(0, |e| e.count as usize))
}

/// How thoroughly [`check_files`] reads each file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileCheck {
    /// The header, and the file's size against it for binary files
    /// ([`crate::ply::read_header_checked`]): cheap, no row is read.
    Size,
    /// Every element and property decoded.
    Full,
}

/// A PLY file that fails a check.
#[derive(Debug, thiserror::Error)]
#[error("{error}")]
pub struct BadFile {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it (the message names the file too).
    pub error: crate::ply::PlyError,
}

/// Every PLY file of every session, in name order: frames, poses and ground truth under
/// `runs/<s>/`, and the session's `annotated_frames/<s>/`, `annotation/<s>/` and
/// `collisions/<s>/`. Folders whose name starts with `.` (uncommitted work) are left out.
pub fn session_ply_files(dataset: &Dataset) -> Result<Vec<PathBuf>, StatsError> {
    let mut out = Vec::new();
    for name in dataset.sessions()? {
        let s = dataset.session_unchecked(&name);
        for dir in [s.run_dir(), s.annotated_frames_dir(), s.annotation_dir(), s.collisions_dir()] {
            collect_ply(&dir, &mut out)?;
        }
    }
    Ok(out)
}

fn collect_ply(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), StatsError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |cause| StoreError::Io { path, cause }
    };
    if !dir.is_dir() {
        return Ok(());
    }
    let mut entries = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io(dir))? {
        let e = e.map_err(io(dir))?;
        if !e.file_name().to_string_lossy().starts_with('.') {
            entries.push(e.path());
        }
    }
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect_ply(&p, out)?;
        } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("ply")) {
            out.push(p);
        }
    }
    Ok(())
}

/// Checks each file of `paths` and returns those that fail, in the order given;
/// `progress(done)` is called after each file.
pub fn check_files(paths: &[PathBuf], check: FileCheck, progress: &mut dyn FnMut(usize)) -> Vec<BadFile> {
    let mut reader = crate::ply::PlyReader::new();
    let mut bad = Vec::new();
    for (k, path) in paths.iter().enumerate() {
        let r = match check {
            FileCheck::Size => crate::ply::read_header_checked(path).map(drop),
            FileCheck::Full => reader.open(path).and_then(|v| v.read_all()).map(drop),
        };
        if let Err(error) = r {
            bad.push(BadFile { path: path.clone(), error });
        }
        progress(k + 1);
    }
    bad
}

fn check_count(path: &Path, frame: &Path, got: usize, expected: usize) -> Result<(), StatsError> {
    if got == expected {
        Ok(())
    } else {
        Err(StatsError::LabelCount { path: path.to_path_buf(), frame: frame.to_path_buf(), got, expected })
    }
}

// ---------------------------------------------------------------------------------------
// Tables

fn hms(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}

fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |p| format!("{p:.1}%"))
}

/// The text table, one row per session and a total row.
pub fn text_table(sessions: &[SessionStats], total: &SessionStats) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<22} {:<19} {:<5} {:>8} {:>7} {:>8} {:>7} {:>6} {:<6}",
        "session", "date", "split", "time", "Nf", "Mpts", "DynF", "DynP", "labels"
    );
    let row = |out: &mut String, s: &SessionStats| {
        let split = match s.split {
            Some(Split::Train) => "train",
            Some(Split::Val) => "val",
            None => "-",
        };
        let labels = match s.labels {
            LabelSource::Annotated => "annot",
            LabelSource::GroundTruth => "gt",
            LabelSource::None => "-",
        };
        let _ = writeln!(
            out,
            "{:<22} {:<19} {:<5} {:>8} {:>7} {:>8.2} {:>7} {:>6} {:<6}",
            s.session,
            s.date.as_deref().unwrap_or("-"),
            split,
            hms(s.duration_s),
            s.frames,
            s.points as f64 / 1e6,
            pct(s.dyn_frames_pct()),
            pct(s.dyn_points_pct()),
            labels
        );
    };
    for s in sessions {
        row(&mut out, s);
    }
    let _ = writeln!(out, "{}", "-".repeat(96));
    row(&mut out, total);
    out
}

fn pct_spaced(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |p| format!("{p:.1} %"))
}

/// The dataset table as Markdown (paper Tables II–III columns), with a total row.
pub fn markdown_table(stats: &[SessionStats], total: &SessionStats) -> String {
    let mut md = String::from(
        "| Session | Date | Split | Duration | Nf | Mpts | DynF | DynP | Labels |\n|---|---|---|---:|---:|---:|---:|---:|---|\n",
    );
    for (i, s) in stats.iter().chain(std::iter::once(total)).enumerate() {
        let split = match s.split {
            Some(Split::Train) => "train",
            Some(Split::Val) => "val",
            None => "-",
        };
        let labels = match s.labels {
            LabelSource::Annotated => "annotated",
            LabelSource::GroundTruth => "ground truth",
            LabelSource::None => "-",
        };
        let d = s.duration_s.max(0.0).round() as u64;
        let name = if i == stats.len() { format!("**{}**", s.session) } else { s.session.clone() };
        md += &format!(
            "| {name} | {} | {split} | {}:{:02}:{:02} | {} | {:.2} | {} | {} | {labels} |\n",
            s.date.as_deref().unwrap_or("-"),
            d / 3600,
            (d / 60) % 60,
            d % 60,
            s.frames,
            s.points as f64 / 1e6,
            pct_spaced(s.dyn_frames_pct()),
            pct_spaced(s.dyn_points_pct()),
        );
    }
    md
}
