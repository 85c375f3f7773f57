//! Measures of the automatic labels and SOGM points against the simulator's ground truth.
//!
//! Labels: every raw point's `classif` against its `cat` mapped with
//! [`SimCategory::ideal_label`]. IoU, precision and recall per class are computed over the
//! points the annotator labelled (not uncertain); uncertain points are counted apart (their
//! fraction of all points).
//!
//! SOGM points: a moving person (`actors.csv`, `still = 0`) at a frame stamp that the lidar
//! saw (at least [`OBSERVED_MIN_POINTS`] moving-person points of the frame within 0.5 m) is
//! covered when a dynamic SOGM point of that frame lies within 0.3 m; the false dynamic area is
//! the area of the dynamic SOGM cells (at the SOGM grid) farther than 0.5 m from every moving
//! person, per frame. Positions are compared in the simulator's frame: the corrected trajectory
//! is aligned on `gt_pose.ply` in 2D (x, y, yaw) first.
//!
//! What the pipeline can know: by its definition, an object that never moved is permanent.
//! Given where the movable objects stood in the sessions the map was built from
//! ([`NeverAbsent`]), a movable truth point at a place a movable object occupied in every one
//! of them is one no method could call movable; [`EvalReport::knowable`] is the confusion
//! matrix without those points.

use crate::AnnotateError;
use crate::inputs::{SessionInputs, frame_pose_from_trajectory, time_span};
use foresee_core::{Iso3, Label, SimCategory};
use foresee_io::Dataset;
use foresee_io::ply::PlyReader;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// Moving-person points of a frame near an actor for it to count as observed.
pub const OBSERVED_MIN_POINTS: usize = 10;
/// An observed actor is covered by a dynamic SOGM point within this distance, m.
pub const COVER_DIST_M: f32 = 0.3;
/// A dynamic SOGM cell farther than this from every moving person is a false one, m.
pub const FALSE_DIST_M: f32 = 0.5;

/// Whether a point (simulator frame, m) lies where a movable object stood in every session of
/// the map: a movable truth point there was never absent, so no method could call it movable.
pub type NeverAbsent<'a> = &'a (dyn Fn([f64; 3]) -> bool + Sync);

/// Point counts `[truth][predicted]` over the five labels.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Confusion {
    /// `counts[t][p]`: points of ideal label `t` labelled `p`.
    pub counts: [[u64; 5]; 5],
}

impl Confusion {
    /// Adds a frame.
    pub fn add(&mut self, truth: &[Label], predicted: &[Label]) {
        for (t, p) in truth.iter().zip(predicted) {
            self.counts[t.as_u8() as usize][p.as_u8() as usize] += 1;
        }
    }

    /// Adds another matrix.
    pub fn merge(&mut self, o: &Confusion) {
        for t in 0..5 {
            for p in 0..5 {
                self.counts[t][p] += o.counts[t][p];
            }
        }
    }

    /// All points.
    pub fn total(&self) -> u64 {
        self.counts.iter().flatten().sum()
    }

    /// Fraction of points labelled uncertain.
    pub fn uncertain_fraction(&self) -> f64 {
        let u: u64 = (0..5).map(|t| self.counts[t][0]).sum();
        u as f64 / self.total().max(1) as f64
    }

    /// IoU, precision and recall of `label` over the points labelled (not uncertain).
    pub fn class(&self, label: Label) -> ClassMetrics {
        let c = label.as_u8() as usize;
        let tp = self.counts[c][c];
        let fp: u64 = (1..5).filter(|&t| t != c).map(|t| self.counts[t][c]).sum();
        let fn_: u64 = (1..5).filter(|&p| p != c).map(|p| self.counts[c][p]).sum();
        let ratio = |a: u64, b: u64| if b == 0 { None } else { Some(a as f64 / b as f64) };
        ClassMetrics {
            label: label.name(),
            iou: ratio(tp, tp + fp + fn_),
            precision: ratio(tp, tp + fp),
            recall: ratio(tp, tp + fn_),
            truth_points: self.counts[c].iter().sum(),
            uncertain_points: self.counts[c][0],
        }
    }

    /// The four classes.
    pub fn classes(&self) -> Vec<ClassMetrics> {
        [Label::Ground, Label::Permanent, Label::Movable, Label::Dynamic].iter().map(|&l| self.class(l)).collect()
    }
}

/// Metrics of one class (`None` when undefined: no such point).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassMetrics {
    /// Class name.
    pub label: &'static str,
    /// TP / (TP + FP + FN) over labelled points.
    pub iou: Option<f64>,
    /// TP / (TP + FP).
    pub precision: Option<f64>,
    /// TP / (TP + FN), FN = true points labelled another certain class.
    pub recall: Option<f64>,
    /// Points of this true class.
    pub truth_points: u64,
    /// Of which labelled uncertain.
    pub uncertain_points: u64,
}

/// SOGM-point measures.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct SogmMetrics {
    /// Frames measured.
    pub frames: usize,
    /// Moving-person positions at frame stamps (all).
    pub moving_positions: usize,
    /// Of which observed by the lidar.
    pub observed_positions: usize,
    /// Of which covered by a dynamic SOGM point.
    pub covered_positions: usize,
    /// Dynamic SOGM cells farther than 0.5 m from every moving person, m², summed over frames.
    pub false_dynamic_area_m2: f64,
}

impl SogmMetrics {
    /// Fraction of the observed moving-person positions covered.
    pub fn coverage(&self) -> Option<f64> {
        (self.observed_positions > 0).then(|| self.covered_positions as f64 / self.observed_positions as f64)
    }

    /// False dynamic area per frame, m².
    pub fn false_area_per_frame_m2(&self) -> f64 {
        self.false_dynamic_area_m2 / self.frames.max(1) as f64
    }

    /// Adds another session.
    pub fn merge(&mut self, o: &SogmMetrics) {
        self.frames += o.frames;
        self.moving_positions += o.moving_positions;
        self.observed_positions += o.observed_positions;
        self.covered_positions += o.covered_positions;
        self.false_dynamic_area_m2 += o.false_dynamic_area_m2;
    }
}

/// The measures of a session.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    /// Session.
    pub session: String,
    /// Frames measured.
    pub frames: usize,
    /// The confusion matrix.
    pub confusion: Confusion,
    /// The confusion matrix without the movable truth points that were never absent from the
    /// map's sessions (equal to `confusion` without a [`NeverAbsent`] test).
    pub knowable: Confusion,
    /// Movable truth points left out of `knowable`.
    pub never_absent_movable: u64,
    /// SOGM measures (`None` without `actors.csv`).
    pub sogm: Option<SogmMetrics>,
}

/// One actor row.
#[derive(Debug, Clone, Copy)]
struct Actor {
    x: f32,
    y: f32,
    moving: bool,
}

/// `actors.csv`: stamp (ns) → actors.
fn read_actors(path: &std::path::Path) -> Result<BTreeMap<i64, Vec<Actor>>, AnnotateError> {
    let text = std::fs::read_to_string(path).map_err(crate::error::io_err(path))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').map(str::trim).collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let bad = |reason: String| AnnotateError::BadFrame { session: String::new(), frame: path.to_path_buf(), reason };
    let (Some(cs), Some(cx), Some(cy), Some(cst)) = (col("stamp"), col("x"), col("y"), col("still")) else {
        return Err(bad("actors.csv needs columns stamp, x, y, still".into()));
    };
    let mut out: BTreeMap<i64, Vec<Actor>> = BTreeMap::new();
    for (row, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let get = |k: usize| f.get(k).copied().unwrap_or("");
        let num =
            |k: usize| get(k).parse::<f64>().map_err(|_| bad(format!("row {}: '{}' is not a number", row + 2, get(k))));
        let stamp: foresee_core::Stamp = get(cs).parse().map_err(|_| bad(format!("row {}: bad stamp", row + 2)))?;
        let still = matches!(get(cst), "1" | "true" | "True");
        out.entry(stamp.0).or_default().push(Actor { x: num(cx)? as f32, y: num(cy)? as f32, moving: !still });
    }
    Ok(out)
}

/// Measures a session annotated by [`crate::annotate_session`] (needs `gt_frames/`).
pub fn evaluate_session(dataset: &Dataset, name: &str) -> Result<EvalReport, AnnotateError> {
    evaluate_session_with(dataset, name, None)
}

/// As [`evaluate_session`], and with `never_absent`, the [`EvalReport::knowable`] matrix.
pub fn evaluate_session_with(
    dataset: &Dataset,
    name: &str,
    never_absent: Option<NeverAbsent<'_>>,
) -> Result<EvalReport, AnnotateError> {
    let session = dataset.session(name)?;
    let inputs = SessionInputs::load(session.clone())?;
    let traj_path = session.annotation_dir().join("correct_traj.ply");
    let est = foresee_io::poses::read_poses(&traj_path, None)?;
    let gt_to = inputs.truth.as_ref().map(|gt| {
        let pairs: Vec<(Iso3, Iso3)> = est.iter().filter_map(|(s, e)| gt.at(s).map(|g| (*e, g))).collect();
        foresee_core::align_2d(&pairs)
    });
    let est_sensor = inputs.to_sensor(&est);
    let actors_path = session.sim_dir().join("actors.csv");
    let actors = if actors_path.exists() { Some(read_actors(&actors_path)?) } else { None };
    type FrameMeasures = (Confusion, Confusion, u64, Option<SogmMetrics>);
    let results: Vec<Result<FrameMeasures, AnnotateError>> = (0..inputs.frames.len())
        .into_par_iter()
        .map_init(PlyReader::new, |reader, i| {
            let entry = &inputs.frames[i];
            let pred = foresee_io::labels::read_labels(reader, &session.annotated_frame_path(entry.stamp))?;
            let cats = foresee_io::labels::read_categories(reader, &session.gt_frame_path(entry.stamp))?;
            if pred.len() != cats.len() {
                return Err(AnnotateError::BadFrame {
                    session: name.to_string(),
                    frame: session.annotated_frame_path(entry.stamp),
                    reason: format!("{} labels but {} ground-truth categories", pred.len(), cats.len()),
                });
            }
            let truth: Vec<Label> = cats.iter().map(|c| c.ideal_label()).collect();
            let mut conf = Confusion::default();
            conf.add(&truth, &pred);
            let wants_knowable = never_absent.is_some() && truth.contains(&Label::Movable);
            let sim = match gt_to {
                Some(to_gt) if actors.is_some() || wants_knowable => {
                    frame_in_sim(reader, &inputs, i, &est_sensor, to_gt)?
                }
                _ => None,
            };
            let (knowable, left_out) = match never_absent {
                Some(test) if wants_knowable => {
                    let keep: Vec<bool> = truth
                        .iter()
                        .enumerate()
                        .map(|(k, &t)| {
                            t != Label::Movable || !sim.as_ref().and_then(|pts| pts.get(k)).is_some_and(|p| test(*p))
                        })
                        .collect();
                    let pick = |v: &[Label]| -> Vec<Label> {
                        v.iter().zip(&keep).filter(|(_, k)| **k).map(|(l, _)| *l).collect()
                    };
                    let mut c = Confusion::default();
                    c.add(&pick(&truth), &pick(&pred));
                    (c, keep.iter().filter(|k| !**k).count() as u64)
                }
                _ => (conf, 0),
            };
            let sogm = match (&actors, gt_to) {
                (Some(a), Some(to_gt)) => {
                    let at = a.get(&entry.stamp.0).map(Vec::as_slice).unwrap_or(&[]);
                    Some(frame_sogm_metrics(reader, &session, entry.stamp, sim.as_deref(), to_gt, &cats, at)?)
                }
                _ => None,
            };
            Ok((conf, knowable, left_out, sogm))
        })
        .collect();
    let mut confusion = Confusion::default();
    let mut knowable = Confusion::default();
    let mut never_absent_movable = 0;
    let mut sogm: Option<SogmMetrics> = None;
    for r in results {
        let (c, k, n, s) = r?;
        confusion.merge(&c);
        knowable.merge(&k);
        never_absent_movable += n;
        if let Some(s) = s {
            sogm.get_or_insert_default().merge(&s);
        }
    }
    Ok(EvalReport {
        session: name.to_string(),
        frames: inputs.frames.len(),
        confusion,
        knowable,
        never_absent_movable,
        sogm,
    })
}

/// The raw points of frame `i` in the simulator frame (the corrected trajectory aligned by
/// `to_gt`), or `None` when the trajectory does not cover the frame.
fn frame_in_sim(
    reader: &mut PlyReader,
    inputs: &SessionInputs,
    i: usize,
    est_sensor: &foresee_core::Trajectory,
    to_gt: Iso3,
) -> Result<Option<Vec<[f64; 3]>>, AnnotateError> {
    let cloud = inputs.read_frame(reader, i)?;
    let (a, b) = time_span(&cloud);
    let Some(pose) = frame_pose_from_trajectory(est_sensor, inputs.frames[i].stamp, a, b) else {
        return Ok(None);
    };
    let sim = pose
        .to_world(&cloud)
        .iter()
        .map(|p| {
            let q = to_gt * nalgebra::Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            [q.x, q.y, q.z]
        })
        .collect();
    Ok(Some(sim))
}

/// The SOGM measures of one frame; `sim` are its raw points in the simulator frame.
fn frame_sogm_metrics(
    reader: &mut PlyReader,
    session: &foresee_io::Session,
    stamp: foresee_core::Stamp,
    sim: Option<&[[f64; 3]]>,
    to_gt: Iso3,
    cats: &[SimCategory],
    actors: &[Actor],
) -> Result<SogmMetrics, AnnotateError> {
    let moving: Vec<[f32; 2]> = actors.iter().filter(|a| a.moving).map(|a| [a.x, a.y]).collect();
    let mut m = SogmMetrics { frames: 1, moving_positions: moving.len(), ..Default::default() };
    // Moving-person raw points in the simulator frame: which actors the lidar saw.
    let person_pts: Vec<[f32; 2]> = sim
        .unwrap_or(&[])
        .iter()
        .zip(cats)
        .filter(|(_, c)| **c == SimCategory::MovingPerson)
        .map(|(q, _)| [q[0] as f32, q[1] as f32])
        .collect();
    // Dynamic SOGM points in the simulator frame.
    let table = reader.read_element(&session.collisions_path(stamp), "vertex", &["x", "y", "classif"])?;
    let col = |n: &str| table.get(n).map(|c| c.to_f64_vec()).unwrap_or_default();
    let (xs, ys, cs) = (col("x"), col("y"), col("classif"));
    let dynamic: Vec<[f32; 2]> = (0..xs.len())
        .filter(|&k| cs[k] as i64 == i64::from(Label::Dynamic.as_u8()))
        .map(|k| {
            let q = to_gt * nalgebra::Point3::new(xs[k], ys[k], 0.0);
            [q.x as f32, q.y as f32]
        })
        .collect();
    let tree = |pts: &[[f32; 2]]| -> Option<ImmutableKdTree<f32, 2>> {
        if pts.is_empty() { None } else { ImmutableKdTree::new_from_slice(pts).ok() }
    };
    let near = |t: &Option<ImmutableKdTree<f32, 2>>, q: &[f32; 2], r: f32| {
        t.as_ref().is_some_and(|t| t.query(q).nearest_one::<SquaredEuclidean<f32>>().execute().distance <= r * r)
    };
    let person_tree = tree(&person_pts);
    let dyn_tree = tree(&dynamic);
    for a in &moving {
        let seen = person_tree.as_ref().is_some_and(|t| {
            let k = std::num::NonZeroUsize::new(OBSERVED_MIN_POINTS).unwrap_or(std::num::NonZeroUsize::MIN);
            t.query(a).nearest_n::<SquaredEuclidean<f32>>(k).within(FALSE_DIST_M * FALSE_DIST_M).execute().len()
                >= OBSERVED_MIN_POINTS
        });
        if seen {
            m.observed_positions += 1;
            if near(&dyn_tree, a, COVER_DIST_M) {
                m.covered_positions += 1;
            }
        }
    }
    let moving_tree = tree(&moving);
    let dl = 0.03f32;
    let cells: BTreeSet<(i32, i32)> = dynamic
        .iter()
        .filter(|p| !near(&moving_tree, p, FALSE_DIST_M))
        .map(|p| ((p[0] / dl).floor() as i32, (p[1] / dl).floor() as i32))
        .collect();
    m.false_dynamic_area_m2 = cells.len() as f64 * f64::from(dl * dl);
    Ok(m)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn confusion_metrics() {
        let mut c = Confusion::default();
        let t = [Label::Dynamic, Label::Dynamic, Label::Movable, Label::Ground];
        let p = [Label::Dynamic, Label::Uncertain, Label::Dynamic, Label::Ground];
        c.add(&t, &p);
        let d = c.class(Label::Dynamic);
        assert_eq!(d.iou, Some(0.5));
        assert_eq!(d.precision, Some(0.5));
        assert_eq!(d.recall, Some(1.0));
        assert_eq!(c.uncertain_fraction(), 0.25);
        assert_eq!(c.class(Label::Permanent).iou, None);
    }
}
