//! The usable frames of a dataset root: which frames can make an example (enough earlier
//! frames, enough following ones for the label horizon) and which are "dynamic" (ref §4.3).

use std::path::PathBuf;

use foresee_io::Dataset;

use super::error::{DataError, DataResult};
use super::example::{DataConfig, label_frames};
use super::session::SessionData;
use crate::config::NetConfig;

/// A usable frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IndexedFrame {
    /// Index into [`RootIndex::sessions`].
    pub session: usize,
    /// Frame index in the session.
    pub frame: usize,
    /// Whether the sampler's dynamic class holds it.
    pub dynamic: bool,
}

/// The sessions and usable frames of one root.
#[derive(Clone, Debug)]
pub struct RootIndex {
    /// The root.
    pub root: PathBuf,
    /// Its sessions, opened.
    pub sessions: Vec<SessionData>,
    /// Usable frames, in session then frame order.
    pub frames: Vec<IndexedFrame>,
}

/// Those of `names` that have annotated frames in `dataset` (the default selection of
/// `train` and `eval sogm`), in the given order.
pub fn annotated_sessions<'a>(
    dataset: &Dataset,
    names: impl IntoIterator<Item = &'a String>,
) -> DataResult<Vec<String>> {
    let mut out = Vec::new();
    for n in names {
        let session = dataset.session(n)?;
        // a session whose annotation is being replaced is not annotated until the commit ends
        if !session.annotation_commit_path().exists()
            && !foresee_io::Session::list_stamped(&session.annotated_frames_dir(), "")?.is_empty()
        {
            out.push(n.clone());
        }
    }
    Ok(out)
}

impl RootIndex {
    /// Indexes `root`: the sessions named in `only` (all when empty) minus those in `exclude`.
    /// Every selected session must be annotated; a session without any usable frame is an
    /// error naming it and the reason.
    pub fn build(
        root: PathBuf,
        only: &[String],
        exclude: &[String],
        cfg: &DataConfig,
        net: &NetConfig,
    ) -> DataResult<Self> {
        let dataset = Dataset::open(&root)?;
        let names: Vec<String> = if only.is_empty() { dataset.sessions()? } else { only.to_vec() };
        let mut out = Self { root: root.clone(), sessions: Vec::new(), frames: Vec::new() };
        let horizon = DataConfig::horizon_s(net);
        let half = net.grid.size_cells as f64 * f64::from(net.grid.cell_m) / 2.0;
        for name in names.iter().filter(|n| !exclude.contains(n)) {
            let sd = SessionData::open(&dataset, name)?;
            sd.require_annotations()?;
            let s = out.sessions.len();
            let n = sd.frames.len();
            let usable: Vec<usize> =
                (cfg.merged_frames - 1..n).filter(|&f| label_frames(&sd, f, horizon).is_some()).collect();
            if usable.is_empty() {
                return Err(DataError::NoFrames {
                    what: format!("session `{name}` ({n} frames)"),
                    reason: format!(
                        "every frame lacks {} earlier frames or {horizon:.1} s of following frames for its label",
                        cfg.merged_frames - 1
                    ),
                });
            }
            let mut flags = vec![false; n];
            for (f, flag) in flags.iter_mut().enumerate() {
                let c = sd.world_from_sensor(sd.stamp(f)).translation.vector;
                let count = sd
                    .load_collisions(f)?
                    .iter()
                    .filter(|p| p.label == 4 && (p.xy[0] - c.x).abs() < half && (p.xy[1] - c.y).abs() < half)
                    .count();
                *flag = count > cfg.min_dynamic_points;
            }
            if cfg.reference_dynamic_selection {
                flags = reference_selection(&flags);
            }
            out.frames.extend(usable.into_iter().map(|frame| IndexedFrame {
                session: s,
                frame,
                dynamic: flags[frame],
            }));
            out.sessions.push(sd);
        }
        if out.sessions.is_empty() {
            return Err(DataError::NoFrames { what: root.display().to_string(), reason: "no session selected".into() });
        }
        Ok(out)
    }

    /// Keeps only the first `n` usable frames of each session (in frame order).
    pub fn keep_first_frames(&mut self, n: usize) {
        let sessions = self.frames.iter().map(|f| f.session + 1).max().unwrap_or(0);
        let mut seen = vec![0usize; sessions];
        self.frames.retain(|f| {
            seen[f.session] += 1;
            seen[f.session] <= n
        });
    }

    /// Number of usable frames in the dynamic class.
    pub fn dynamic_count(&self) -> usize {
        self.frames.iter().filter(|f| f.dynamic).count()
    }
}

/// The reference's manual selection of dynamic frames (ref §4.3): a binary opening with a
/// 1×31 window, then frame i is kept only when frames i−2 … i+15 are all still flagged.
/// Outside the sequence counts as unflagged (scipy's default border).
pub fn reference_selection(flags: &[bool]) -> Vec<bool> {
    let n = flags.len() as i64;
    let at = |v: &[bool], i: i64| i >= 0 && i < n && v[i as usize];
    let eroded: Vec<bool> = (0..n).map(|i| (i - 15..=i + 15).all(|j| at(flags, j))).collect();
    let opened: Vec<bool> = (0..n).map(|i| (i - 15..=i + 15).any(|j| at(&eroded, j))).collect();
    (0..n).map(|i| (i - 2..=i + 15).all(|j| at(&opened, j))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keep_first_frames_cuts_each_session() {
        let frame = |session, frame| IndexedFrame { session, frame, dynamic: frame % 2 == 0 };
        let mut r = RootIndex { root: PathBuf::new(), sessions: Vec::new(), frames: Vec::new() };
        r.frames = (2..10).map(|f| frame(0, f)).chain((2..4).map(|f| frame(1, f))).collect();
        r.keep_first_frames(3);
        let kept: Vec<(usize, usize)> = r.frames.iter().map(|f| (f.session, f.frame)).collect();
        assert_eq!(kept, [(0, 2), (0, 3), (0, 4), (1, 2), (1, 3)]);
        assert_eq!(r.dynamic_count(), 3);
        r.keep_first_frames(1);
        assert_eq!(r.frames, [frame(0, 2), frame(1, 2)]);
    }

    #[test]
    fn reference_selection_needs_long_runs() {
        let mut flags = vec![false; 100];
        flags[10..80].iter_mut().for_each(|f| *f = true);
        let kept = reference_selection(&flags);
        let first = kept.iter().position(|&k| k);
        let last = kept.iter().rposition(|&k| k);
        assert_eq!((first, last), (Some(12), Some(64))); // i−2 ≥ 10 and i+15 ≤ 79
        let short: Vec<bool> = (0..100).map(|i| (10..30).contains(&i)).collect();
        assert!(reference_selection(&short).iter().all(|&k| !k), "20 frames < 31-wide opening");
    }
}
