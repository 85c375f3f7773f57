//! Ideal annotations of a simulated session from the simulator's ground truth, in the layout
//! the annotation pipeline writes: `annotated_frames/<s>/<stamp>.ply` (`classif` =
//! [`SimCategory::ideal_label`] of each raw point), `collisions/<s>/<stamp>_2D.ply` (the
//! frame's permanent, movable and dynamic points projected to 2D in the map frame, `t` = each
//! point's lidar time relative to the frame stamp, grid-subsampled in (x, y, t) at 3 cm ×
//! 0.03 s as ref §5.1 step 2) and `annotation/<s>/correct_traj.ply` (the true trajectory).
//!
//! Lets the training pipeline run (and be tested) without the annotation pipeline; training
//! on these labels measures the network alone, without annotation noise.

use std::collections::HashMap;

use foresee_core::{Label, SimCategory};
use foresee_io::Dataset;
use foresee_io::ply::{self, PlyFormat, PlyReader, TableRef};

use super::error::{DataError, DataResult, io_err};
use super::session::SessionData;

/// Voxel of the (x, y, t) subsampling, metres and seconds (ref §5.1 `dl_2D = 0.03`).
pub const COLLISION_DL: f64 = 0.03;

/// Writes the ideal annotations of session `name`; returns the number of frames written.
pub fn write_ideal_annotations(dataset: &Dataset, name: &str) -> DataResult<usize> {
    let session = dataset.session(name)?;
    let gt = session.gt_pose_path();
    if !gt.exists() {
        return Err(DataError::NotAnnotated {
            session: name.into(),
            what: "simulator ground truth (gt_pose.ply)",
            dir: gt,
        });
    }
    let sd = SessionData::open_with_poses(dataset, name, &gt)?;
    for dir in [session.annotated_frames_dir(), session.collisions_dir(), session.annotation_dir()] {
        std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
    }
    let mut reader = PlyReader::new();
    for i in 0..sd.frames.len() {
        let stamp = sd.stamp(i);
        let cpath = session.gt_frame_path(stamp);
        let cats: Vec<SimCategory> = foresee_io::labels::read_categories(&mut reader, &cpath)?;
        let labels: Vec<Label> = cats.iter().map(|c| c.ideal_label()).collect();
        let frame = sd.load_frame(&mut reader, i, false)?;
        if labels.len() != frame.points.len() {
            return Err(sd.frame_error(
                i,
                format!("{} has {} categories for {} points", cpath.display(), labels.len(), frame.points.len()),
            ));
        }
        foresee_io::labels::write_labels(&session.annotated_frame_path(stamp), &labels)?;
        let cloud = reader.read_cloud(&sd.frames[i].path)?;
        let times = cloud.time_s.unwrap_or_else(|| vec![0.0; labels.len()]);
        let mut cells: HashMap<[i64; 3], usize> = HashMap::new();
        let mut acc: Vec<([f64; 3], u32, [u32; 5])> = Vec::new();
        for ((p, l), &t) in frame.points.iter().zip(&labels).zip(&times) {
            let l = l.as_u8();
            if l < 2 {
                continue;
            }
            let q = [p.x, p.y, f64::from(t)];
            let key = q.map(|v| (v / COLLISION_DL).floor() as i64);
            let k = *cells.entry(key).or_insert_with(|| {
                acc.push(([0.0; 3], 0, [0; 5]));
                acc.len() - 1
            });
            let a = &mut acc[k];
            (0..3).for_each(|d| a.0[d] += q[d]);
            a.1 += 1;
            a.2[usize::from(l)] += 1;
        }
        let (mut x, mut y, mut tt, mut c) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (sum, n, votes) in &acc {
            let n = f64::from(*n);
            x.push((sum[0] / n) as f32);
            y.push((sum[1] / n) as f32);
            tt.push((sum[2] / n) as f32);
            let best = (2..5).max_by_key(|&l| (votes[l], std::cmp::Reverse(l))).unwrap_or(2);
            c.push(best as i32);
        }
        let table = TableRef::new("vertex", x.len())
            .column("x", &x[..])
            .column("y", &y[..])
            .column("t", &tt[..])
            .column("classif", &c[..]);
        ply::write_ply(&session.collisions_path(stamp), PlyFormat::BinaryLittleEndian, &[], &[table])?;
    }
    let traj = session.annotation_dir().join("correct_traj.ply");
    std::fs::copy(&gt, &traj).map_err(io_err(&traj))?;
    Ok(sd.frames.len())
}
