//! A session as one coloured point cloud for 3D viewers (MeshLab,
//! CloudCompare, Blender, Open3D).
//!
//! The file is a binary little-endian PLY with coloured vertices and edges:
//! - the lidar points of every n-th frame in the map frame (motion-rectified), coloured by
//!   their automatic label (ground grey, permanent blue, movable orange, dynamic red,
//!   uncertain violet) when the session is annotated, by height otherwise;
//! - the sensor trajectory over the exported span, green, as a polyline (edges);
//! - with `--checkpoint`, the network's SOGM at the last exported frame as space-time points:
//!   each future step's cells with a dynamic probability ≥ `--sogm-threshold`, lifted to
//!   z = `--sogm-z-per-s` × t above the floor and coloured red (now) to yellow (4 s), the
//!   paper's picture in 3D.
//!
//! (A Rerun `.rrd` recording is not offered: the Rerun SDK brings a very large dependency
//! tree (Arrow and dozens of `re_*` crates) for one optional export; the PLY opens in every
//! point-cloud viewer.)

use std::io::Write;
use std::path::PathBuf;

use foresee_io::Dataset;
use foresee_io::ply::PlyReader;
use foresee_net::data::{SessionData, build_example};
use foresee_net::inference::{FastNet, data_config_of, load_trained};
use foresee_viz::Rgb;
use foresee_viz::color::{label_color, time_color, viridis_like};

use crate::error::{Result, Within};
use crate::refuse;

/// What to export.
#[derive(Clone, Debug)]
pub struct PlyExport {
    /// Dataset root.
    pub root: PathBuf,
    /// Session name.
    pub session: String,
    /// Output file (default ROOT/export/SESSION.ply).
    pub out: Option<PathBuf>,
    /// Export every n-th frame's points (at least 1).
    pub every: usize,
    /// Start of the span, s from the first frame.
    pub from: Option<f64>,
    /// End of the span, s from the first frame.
    pub to: Option<f64>,
    /// A trained network: adds its SOGM at the last exported frame as space-time points.
    pub checkpoint: Option<PathBuf>,
    /// Dynamic probability from which a SOGM cell is drawn.
    pub sogm_threshold: f32,
    /// Height of the SOGM points per second of future, m.
    pub sogm_z_per_s: f64,
}

/// What an export wrote.
#[derive(Clone, Debug)]
pub struct PlyExported {
    /// The file.
    pub out: PathBuf,
    /// Lidar points written.
    pub points: usize,
    /// Frames they come from.
    pub frames: usize,
    /// Coloured by label (else by height).
    pub labelled: bool,
    /// Poses of the trajectory polyline.
    pub poses: usize,
    /// SOGM cells drawn, with a checkpoint.
    pub sogm_cells: Option<usize>,
}

/// Coloured vertices and edges of a PLY file.
#[derive(Debug, Default)]
pub struct PlyScene {
    /// Vertex positions.
    pub points: Vec<[f32; 3]>,
    /// Vertex colours.
    pub colors: Vec<Rgb>,
    /// Edges as vertex index pairs.
    pub edges: Vec<[u32; 2]>,
}

impl PlyScene {
    pub fn push(&mut self, p: [f32; 3], c: Rgb) {
        self.points.push(p);
        self.colors.push(c);
    }

    /// The binary little-endian PLY bytes.
    pub fn to_bytes(&self, comment: &str) -> Vec<u8> {
        let mut out = Vec::with_capacity(64 + self.points.len() * 15 + self.edges.len() * 8);
        let _ = write!(
            out,
            "ply\nformat binary_little_endian 1.0\ncomment {comment}\nelement vertex {}\nproperty float x\n\
             property float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n\
             element edge {}\nproperty int vertex1\nproperty int vertex2\nend_header\n",
            self.points.len(),
            self.edges.len()
        );
        for (p, c) in self.points.iter().zip(&self.colors) {
            for v in p {
                out.extend_from_slice(&v.to_le_bytes());
            }
            out.extend_from_slice(&c.0);
        }
        for e in &self.edges {
            for v in e {
                out.extend_from_slice(&(*v as i32).to_le_bytes());
            }
        }
        out
    }
}

/// Writes the session as one coloured PLY ([`PlyScene`]) and says what it holds.
pub fn export_ply(a: &PlyExport) -> Result<PlyExported> {
    if let (Some(f), Some(t)) = (a.from, a.to)
        && f.partial_cmp(&t).is_none_or(|o| o == std::cmp::Ordering::Greater)
    {
        refuse!("--from {f} is after --to {t}");
    }
    if a.every == 0 {
        refuse!("--every must be at least 1");
    }
    let dataset = Dataset::open(&a.root)?;
    let sd = SessionData::open(&dataset, &a.session)?;
    if sd.frames.is_empty() {
        refuse!("session {} has no frames", a.session);
    }
    let t0 = sd.stamp(0);
    let in_span = |i: usize| {
        let t = sd.stamp(i).seconds_since(t0);
        a.from.is_none_or(|f| t >= f) && a.to.is_none_or(|e| t <= e)
    };
    let span: Vec<usize> = (0..sd.frames.len()).filter(|&i| in_span(i)).collect();
    let (Some(&first), Some(&last)) = (span.first(), span.last()) else {
        refuse!("no frame of {} in the span {:?}..{:?} s", a.session, a.from, a.to);
    };
    let labelled = sd.require_annotations().is_ok();
    let mut reader = PlyReader::new();
    let mut scene = PlyScene::default();
    let mut exported = Vec::new();
    for &i in span.iter().step_by(a.every) {
        let f = sd.load_frame(&mut reader, i, labelled)?;
        for (k, p) in f.points.iter().enumerate() {
            let c = if labelled { label_color(f.labels[k]) } else { viridis_like(((p.z + 0.2) / 2.5) as f32) };
            scene.push([p.x as f32, p.y as f32, p.z as f32], c);
        }
        exported.push(i);
    }
    let base = scene.points.len() as u32;
    for (n, i) in (first..=last).enumerate() {
        let t = sd.world_from_sensor(sd.stamp(i)).translation.vector;
        scene.push([t.x as f32, t.y as f32, t.z as f32], Rgb::GREEN);
        if n > 0 {
            scene.edges.push([base + n as u32 - 1, base + n as u32]);
        }
    }
    let mut sogm_cells = 0;
    if let Some(dir) = &a.checkpoint {
        let model = load_trained(dir)?;
        let data = data_config_of(dir)?;
        let f = *exported.last().unwrap_or(&last);
        let ex = build_example(&sd, f, &data, &model.config, None, false, &mut reader)
            .within_with(|| format!("the network's input at frame {f}"))?;
        let p = FastNet::new(&model).predict_clouds(std::slice::from_ref(&ex.cloud))?.remove(0);
        let g = &model.config.grid;
        let (n, cell) = (g.size_cells, f64::from(g.cell_m));
        let h = (n as f64 - 1.0) / 2.0;
        let steps = model.config.propagation.steps;
        let dt = f64::from(model.config.propagation.dt_s);
        for t in 0..steps {
            let plane = &p.future[(t * 3 + 2) * n * n..(t * 3 + 3) * n * n];
            let z = a.sogm_z_per_s * (t + 1) as f64 * dt;
            for (idx, &v) in plane.iter().enumerate() {
                if v >= a.sogm_threshold {
                    let (r, c) = ((idx / n) as f64, (idx % n) as f64);
                    let (x, y) = (ex.centre[0] + (c - h) * cell, ex.centre[1] + (r - h) * cell);
                    scene.push([x as f32, y as f32, z as f32], time_color(t as f32 / (steps - 1).max(1) as f32));
                    sogm_cells += 1;
                }
            }
        }
    }
    let out = a.out.clone().unwrap_or_else(|| a.root.join("export").join(format!("{}.ply", a.session)));
    let comment = format!("foresee export: session {}, frames {first}..={last} every {}", a.session, a.every);
    foresee_io::atomic::write_bytes_atomic(&out, &scene.to_bytes(&comment))
        .within_with(|| format!("cannot write {}", out.display()))?;
    Ok(PlyExported {
        out,
        points: base as usize,
        frames: exported.len(),
        labelled,
        poses: last - first + 1,
        sogm_cells: a.checkpoint.is_some().then_some(sogm_cells),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ply_bytes_have_the_declared_sizes() {
        let mut s = PlyScene::default();
        s.push([1.0, 2.0, 3.0], Rgb([1, 2, 3]));
        s.push([4.0, 5.0, 6.0], Rgb([4, 5, 6]));
        s.edges.push([0, 1]);
        let b = s.to_bytes("test");
        let text = String::from_utf8_lossy(&b);
        let end = text.find("end_header\n").unwrap() + "end_header\n".len();
        assert!(text.contains("element vertex 2\n") && text.contains("element edge 1\n"));
        assert_eq!(b.len() - end, 2 * 15 + 8);
        assert_eq!(&b[end..end + 4], &1.0f32.to_le_bytes());
        assert_eq!(&b[end + 12..end + 15], &[1, 2, 3]);
        assert_eq!(&b[b.len() - 4..], &1i32.to_le_bytes());
    }
}
