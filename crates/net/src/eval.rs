//! `eval sogm`: AP of the dynamic channel per time step for the network and the baselines on
//! the frames of some sessions (ref §7.1, paper §VII-C).

use foresee_io::ply::PlyReader;
use serde::Serialize;

use crate::baselines::{ActorTrack, gt_sogm, lin_sogm, seen};
use crate::config::NetConfig;
use crate::data::{DataConfig, DataResult, Example, SessionData, build_example};
use crate::fast::FastNet;
use crate::grid2d::Grid2d;
use crate::model::SogmNet;
use foresee_sogm::metrics::PrCounts;

/// The scores of one method.
#[derive(Clone, Debug, Serialize)]
pub struct MethodScores {
    /// Method name.
    pub name: String,
    /// Standard AP per future step.
    pub ap: Vec<f64>,
    /// The original code's AP per step (ref §7.1).
    pub ap_original: Vec<f64>,
    /// MSE per step.
    pub mse: Vec<f64>,
    /// (threshold, precision, recall) per step.
    pub curves: Vec<Vec<(f32, f64, f64)>>,
}

/// The evaluation table.
#[derive(Clone, Debug, Serialize)]
pub struct SogmReport {
    /// Time of each future step, seconds.
    pub times_s: Vec<f32>,
    /// Frames evaluated.
    pub frames: usize,
    /// Frames without actors' ground truth (baselines skipped there).
    pub frames_without_actors: usize,
    /// One entry per method.
    pub methods: Vec<MethodScores>,
}

/// Summary columns of one method: AP at 1, 2, 3 s, Total (mean over all steps but the last:
/// 0.1–3.9 s), mean MSE.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Summary {
    /// AP at 1 s (NaN when beyond the horizon).
    pub ap_1s: f64,
    /// AP at 2 s.
    pub ap_2s: f64,
    /// AP at 3 s.
    pub ap_3s: f64,
    /// Mean AP over 0.1 s … horizon − dt.
    pub total: f64,
    /// Mean MSE over the steps.
    pub mse: f64,
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.filter(|x| x.is_finite()).collect();
    if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 }
}

impl SogmReport {
    /// The summary of `m` from `aps` (standard or original).
    pub fn summary(&self, m: &MethodScores, original: bool) -> Summary {
        let aps = if original { &m.ap_original } else { &m.ap };
        let at = |t: f32| self.times_s.iter().position(|&s| (s - t).abs() < 1e-3).map_or(f64::NAN, |i| aps[i]);
        let n = self.times_s.len().saturating_sub(1).max(1);
        Summary {
            ap_1s: at(1.0),
            ap_2s: at(2.0),
            ap_3s: at(3.0),
            total: mean(aps.iter().take(n).copied()),
            mse: mean(m.mse.iter().copied()),
        }
    }

    /// Recall of `m` at time `t_s` for the first threshold at or below `p` (NaN when `t_s` is
    /// not a step or the step had no positive).
    pub fn recall_at(&self, m: &MethodScores, t_s: f32, p: f32) -> f64 {
        let Some(i) = self.times_s.iter().position(|&s| (s - t_s).abs() < 1e-3) else { return f64::NAN };
        if !m.ap[i].is_finite() {
            return f64::NAN;
        }
        m.curves[i].iter().find(|c| c.0 <= p + 1e-6).map_or(f64::NAN, |c| c.2)
    }

    /// The table as Markdown: APs in percent (standard, then the original code's variant),
    /// MSE × 1000, one row per method.
    pub fn markdown(&self) -> String {
        let f = |v: f64| if v.is_finite() { format!("{:.2}", 100.0 * v) } else { "-".into() };
        let mut s = String::from(
            "| Method | AP@1s | AP@2s | AP@3s | Total | MSE×1e3 | orig. AP@1s | orig. AP@2s | orig. AP@3s | orig. Total |\n\
             |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        );
        for m in &self.methods {
            let [a1, a2, a3, at, mse, o1, o2, o3, ot] = self.cells(m, &f);
            s += &format!("| {} | {a1} | {a2} | {a3} | **{at}** | {mse} | {o1} | {o2} | {o3} | {ot} |\n", m.name);
        }
        s
    }

    /// One method's cells, in table order: AP at 1, 2, 3 s and Total (standard), MSE × 1000,
    /// then the four APs of the original code's variant; APs formatted by `f`.
    fn cells(&self, m: &MethodScores, f: &dyn Fn(f64) -> String) -> [String; 9] {
        let (a, o) = (self.summary(m, false), self.summary(m, true));
        [
            f(a.ap_1s),
            f(a.ap_2s),
            f(a.ap_3s),
            f(a.total),
            format!("{:.3}", 1000.0 * a.mse),
            f(o.ap_1s),
            f(o.ap_2s),
            f(o.ap_3s),
            f(o.total),
        ]
    }

    /// The table as text, APs in percent, MSE × 1000.
    pub fn table(&self) -> String {
        let f = |v: f64| if v.is_finite() { format!("{:7.2}", 100.0 * v) } else { "      -".into() };
        let mut s = format!(
            "{} frames, {} future steps ({:.1}–{:.1} s)\n{:<10} | {:>7} {:>7} {:>7} {:>7} | {:>8} | original code's AP: {:>7} {:>7} {:>7} {:>7}\n",
            self.frames,
            self.times_s.len(),
            self.times_s.first().copied().unwrap_or(0.0),
            self.times_s.last().copied().unwrap_or(0.0),
            "method",
            "AP@1s",
            "AP@2s",
            "AP@3s",
            "Total",
            "MSE×1e3",
            "AP@1s",
            "AP@2s",
            "AP@3s",
            "Total"
        );
        for m in &self.methods {
            let [a1, a2, a3, at, mse, o1, o2, o3, ot] = self.cells(m, &f);
            s += &format!("{:<10} | {a1} {a2} {a3} {at} | {mse:>8} |                    {o1} {o2} {o3} {ot}\n", m.name);
        }
        if self.frames_without_actors > 0 {
            s += &format!(
                "({} frames without sim/actors.csv: LinSOGM/GtSOGM skipped there)\n",
                self.frames_without_actors
            );
        }
        s
    }
}

/// Accumulates the counts of one method.
#[derive(Clone, Debug)]
struct Acc {
    name: String,
    steps: Vec<PrCounts>,
}

impl Acc {
    fn new(name: &str, steps: usize) -> Self {
        Self { name: name.into(), steps: vec![PrCounts::default(); steps] }
    }

    fn add(&mut self, pred: &[f32], labels: &[Vec<f32>]) {
        let plane = pred.len() / self.steps.len();
        for (k, c) in self.steps.iter_mut().enumerate() {
            c.add(&pred[k * plane..(k + 1) * plane], &labels[k]);
        }
    }

    fn finish(self) -> MethodScores {
        MethodScores {
            name: self.name,
            ap: self.steps.iter().map(PrCounts::ap).collect(),
            ap_original: self.steps.iter().map(PrCounts::ap_original).collect(),
            mse: self.steps.iter().map(PrCounts::mse).collect(),
            curves: self.steps.iter().map(PrCounts::curve).collect(),
        }
    }
}

/// The dynamic channel of steps `from..from+count` of a `[T, 3, H, W]` tensor.
fn dynamic_planes(t: &[f32], plane: usize, from: usize, count: usize) -> Vec<Vec<f32>> {
    (from..from + count).map(|k| t[(k * 3 + 2) * plane..(k * 3 + 3) * plane].to_vec()).collect()
}

/// Evaluates the network (when given; in inference mode) and the baselines on `frames`
/// (`(session index, frame index)`), without augmentation. `tick` is called after each frame.
pub fn evaluate(
    model: Option<&SogmNet>,
    sessions: &[SessionData],
    frames: &[(usize, usize)],
    data: &DataConfig,
    net: &NetConfig,
    tick: &mut dyn FnMut(),
) -> DataResult<SogmReport> {
    let steps = net.propagation.steps;
    let dt = f64::from(net.propagation.dt_s);
    let n_past = data.merged_frames - 1;
    let grid = Grid2d::from_config(&net.grid);
    let plane = grid.size * grid.size;
    // the actors in the frame of the labels: the session's trajectory is in its map's frame,
    // which a SLAM map chooses itself (measured: 14 cm from the simulator's on an Atrium map)
    let tracks: Vec<Option<ActorTrack>> = sessions
        .iter()
        .map(|s| {
            let p = s.session.sim_dir().join("actors.csv");
            if !p.exists() {
                return Ok(None);
            }
            Ok(Some(ActorTrack::read(&p)?.in_frame(&sim_to_map(s)?)))
        })
        .collect::<DataResult<_>>()?;
    let mut accs = vec![
        Acc::new("SOGM-net", steps),
        Acc::new("Static", steps),
        Acc::new("LinSOGM", steps),
        Acc::new("GtSOGM", steps),
    ];
    if model.is_none() {
        accs.remove(0);
    }
    let fast = model.map(FastNet::new);
    let mut reader = PlyReader::new();
    let mut without = 0;
    for &(s, f) in frames {
        let sd = &sessions[s];
        let ex: Example = build_example(sd, f, data, net, None, true, &mut reader)?;
        let labels = dynamic_planes(&ex.sogm, plane, n_past + 1, steps);
        let mut i = 0;
        if let Some(m) = &fast {
            let p = m.predict_clouds(std::slice::from_ref(&ex.cloud))?;
            let dynp: Vec<f32> = dynamic_planes(&p[0].future, plane, 0, steps).concat();
            accs[0].add(&dynp, &labels);
            i = 1;
        }
        let now = dynamic_planes(&ex.sogm, plane, n_past, 1).concat();
        let held: Vec<f32> = (0..steps).flat_map(|_| now.iter().copied()).collect();
        accs[i].add(&held, &labels);
        let origin = [ex.centre[0], ex.centre[1]];
        let stamp = sd.stamp(f);
        let lin_gt = tracks[s].as_ref().and_then(|t| {
            let now = t.at(stamp)?;
            let lin = lin_sogm(&grid, origin, &now, steps, dt, |a| seen(&grid, origin, &held[..plane], a.xy));
            let gt = gt_sogm(&grid, origin, t, stamp, steps, dt, |k, a| seen(&grid, origin, &labels[k], a.xy))?;
            Some((lin, gt))
        });
        match lin_gt {
            Some((lin, gt)) => {
                accs[i + 1].add(&lin, &labels);
                accs[i + 2].add(&gt, &labels);
            }
            None => without += 1,
        }
        tick();
    }
    if without == frames.len() {
        accs.truncate(accs.len() - 2);
    }
    Ok(SogmReport {
        times_s: (1..=steps).map(|k| k as f32 * net.propagation.dt_s).collect(),
        frames: frames.len(),
        frames_without_actors: without,
        methods: accs.into_iter().map(Acc::finish).collect(),
    })
}

/// Evenly spaced usable frames of `sessions`: every `every`-th usable frame, at most `max`
/// (0 = all), in session order.
pub fn eval_frames(
    sessions: &[SessionData],
    data: &DataConfig,
    net: &NetConfig,
    every: usize,
    max: usize,
) -> Vec<(usize, usize)> {
    let h = DataConfig::horizon_s(net);
    let mut all = Vec::new();
    for (s, sd) in sessions.iter().enumerate() {
        for f in data.merged_frames - 1..sd.frames.len() {
            if crate::data::label_frames(sd, f, h).is_some() {
                all.push((s, f));
            }
        }
    }
    let mut picked: Vec<(usize, usize)> = all.iter().copied().step_by(every.max(1)).collect();
    if max > 0 && picked.len() > max {
        let n = picked.len();
        picked = (0..max).map(|i| picked[i * n / max]).collect();
    }
    picked
}

/// The transform from the simulator's frame to the frame of `s`'s trajectory, from the
/// true poses (`gt_pose.ply`) at its frames; identity without them.
fn sim_to_map(s: &SessionData) -> DataResult<foresee_core::Iso3> {
    let path = s.session.gt_pose_path();
    if !path.exists() {
        return Ok(foresee_core::Iso3::identity());
    }
    let truth = foresee_io::poses::read_poses(&path, s.frames.first().map(|f| f.stamp))?;
    let pairs: Vec<_> = s.frames.iter().filter_map(|f| Some((truth.at(f.stamp)?, s.trajectory.at(f.stamp)?))).collect();
    Ok(foresee_core::align_2d(&pairs))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recall_at_reads_the_curve_at_the_threshold() {
        // one positive pixel scored 0.55, one negative scored 0.35: at τ = 0.4 recall is 1,
        // at τ = 0.6 it is 0; a step without positives gives NaN
        let mut c = PrCounts::default();
        c.add(&[0.55, 0.35], &[1.0, 0.0]);
        let empty = PrCounts::default();
        let m = MethodScores {
            name: "net".into(),
            ap: vec![c.ap(), empty.ap()],
            ap_original: vec![c.ap_original(), empty.ap_original()],
            mse: vec![0.0, 0.0],
            curves: vec![c.curve(), empty.curve()],
        };
        let r = SogmReport { times_s: vec![1.0, 2.0], frames: 1, frames_without_actors: 0, methods: vec![] };
        assert_eq!(r.recall_at(&m, 1.0, 0.4), 1.0);
        assert_eq!(r.recall_at(&m, 1.0, 0.6), 0.0);
        assert!(r.recall_at(&m, 2.0, 0.4).is_nan());
        assert!(r.recall_at(&m, 3.0, 0.4).is_nan());
    }
}
