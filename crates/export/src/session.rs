//! One session → one MCAP file.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use foresee_core::{Iso3, Label, Stamp};
use foresee_io::Dataset;
use foresee_io::ply::PlyReader;
use foresee_sogm::{CentredSogm, SogmClass};
use serde_json::Value;

use crate::foxglove::{self, Person, Schema};

/// The topics of the file, in channel order.
pub const TOPICS: [&str; 4] = ["/tf", "/lidar/points", "/people", "/sogm/dynamic"];

/// What to export.
#[derive(Debug, Clone)]
pub struct McapOptions {
    /// Every this many frames (1: all).
    pub every: usize,
    /// The lidar's mount on the robot (`base_link ← lidar`).
    pub base_from_sensor: Iso3,
    /// The frames' span, s after the first frame (`[from, to]`), or all.
    pub span_s: Option<[f64; 2]>,
}

impl Default for McapOptions {
    fn default() -> Self {
        McapOptions { every: 1, base_from_sensor: Iso3::identity(), span_s: None }
    }
}

/// Messages written on one topic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelCount {
    /// The topic.
    pub topic: String,
    /// Its schema name.
    pub schema: String,
    /// Messages on it.
    pub messages: u64,
}

/// What [`write_session_mcap`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct McapSummary {
    /// The file.
    pub path: PathBuf,
    /// Frames exported.
    pub frames: usize,
    /// Points in them.
    pub points: u64,
    /// Messages per topic, in [`TOPICS`] order (topics without messages left out).
    pub channels: Vec<ChannelCount>,
    /// Size of the file, bytes.
    pub bytes: u64,
}

/// Why a session could not be exported.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The dataset or the session cannot be read.
    #[error(transparent)]
    Store(#[from] foresee_io::StoreError),
    /// A frame or a label file cannot be read.
    #[error(transparent)]
    Ply(#[from] foresee_io::ply::PlyError),
    /// The pose file cannot be read.
    #[error(transparent)]
    Poses(#[from] foresee_io::poses::PoseFileError),
    /// `sim/actors.csv` cannot be read.
    #[error(transparent)]
    Actors(#[from] foresee_record::actors::ActorsError),
    /// The session has neither `loc_pose.ply` nor `gt_pose.ply`.
    #[error("session '{session}': no pose file ({loc} or {gt}): localize it first (`foresee slam`)")]
    NoPoses {
        /// The session.
        session: String,
        /// The localization's pose file.
        loc: PathBuf,
        /// The simulator's pose file.
        gt: PathBuf,
    },
    /// A frame outside the pose file's span.
    #[error("session '{session}': frame {stamp} is outside the poses of {poses}")]
    NoPose {
        /// The session.
        session: String,
        /// The frame.
        stamp: Stamp,
        /// The pose file.
        poses: PathBuf,
    },
    /// A label file with another point count than its frame.
    #[error("{path}: {labels} labels for a frame of {points} points")]
    LabelCount {
        /// The label file.
        path: PathBuf,
        /// Labels in it.
        labels: usize,
        /// Points in the frame.
        points: usize,
    },
    /// No frame in the span.
    #[error("session '{session}': no frame to export{span}")]
    NoFrames {
        /// The session.
        session: String,
        /// The span asked for, as text.
        span: String,
    },
    /// A frame stamped before 1970 (MCAP times are unsigned).
    #[error("session '{session}': frame {stamp} is before 1970: MCAP times are unsigned")]
    NegativeStamp {
        /// The session.
        session: String,
        /// The frame.
        stamp: Stamp,
    },
    /// Writing the MCAP file.
    #[error("{path}: {reason}")]
    Write {
        /// The destination.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
}

/// People of one stamp from `sim/actors.csv`, in file order.
type PeopleAt = BTreeMap<Stamp, Vec<Person>>;

fn people(dataset_session: &foresee_io::Session) -> Result<PeopleAt, ExportError> {
    let path = dataset_session.sim_dir().join("actors.csv");
    let mut out = PeopleAt::new();
    if !path.exists() {
        return Ok(out);
    }
    for r in foresee_record::actors::read_actors(&path)? {
        let s = &r.state;
        out.entry(r.stamp).or_default().push(Person {
            id: s.id,
            xy: [s.position.x, s.position.y],
            height_m: s.height_m,
            moving: !s.still,
        });
    }
    Ok(out)
}

/// The dynamic channel of `p` at 1, 2, 3 and 4 s (the nearest layers) and its maximum over
/// the horizon, as 0–255, with the field names.
fn sogm_fields(p: &CentredSogm) -> Vec<(String, Vec<u8>)> {
    let g = p.geometry;
    let byte = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    let mut fields = Vec::new();
    for s in 1..=4 {
        let t = ((s as f64 / g.dt_s).round() as usize).saturating_sub(1);
        if t < g.t_steps {
            fields.push((format!("dynamic_{s}s"), p.plane(t, SogmClass::Dynamic).iter().map(|&v| byte(v)).collect()));
        }
    }
    let n = g.cells * g.cells;
    let mut max = vec![0.0f32; n];
    for t in 0..g.t_steps {
        for (m, &v) in max.iter_mut().zip(p.plane(t, SogmClass::Dynamic)) {
            *m = m.max(v);
        }
    }
    fields.push(("dynamic_max".into(), max.into_iter().map(byte).collect()));
    fields
}

/// The `foxglove.Grid` of a prediction, in the map frame.
fn grid_message(p: &CentredSogm) -> Value {
    let g = p.geometry;
    let half = 0.5 * g.cells as f64 * g.cell_m;
    let origin = [p.centre_xy[0] - half, p.centre_xy[1] - half];
    foxglove::grid(p.stamp, "map", origin, g.cells, g.cell_m, &sogm_fields(p))
}

/// The channels of a file and the messages written on each.
pub(crate) struct Channels {
    ids: Vec<u16>,
    /// Topic and schema name of each channel.
    names: Vec<(String, &'static str)>,
    counts: Vec<u64>,
    sequence: u32,
}

impl Channels {
    /// One JSON channel per `(topic, schema)`, in this order.
    pub(crate) fn add<W: Write + Seek>(
        writer: &mut mcap::Writer<W>,
        channels: &[(&str, Schema)],
    ) -> mcap::McapResult<Channels> {
        let mut ids = Vec::with_capacity(channels.len());
        for (topic, s) in channels {
            let schema = writer.add_schema(s.name, "jsonschema", s.json_schema.as_bytes())?;
            ids.push(writer.add_channel(schema, topic, "json", &BTreeMap::new())?);
        }
        let names = channels.iter().map(|(topic, s)| ((*topic).to_string(), s.name)).collect();
        Ok(Channels { ids, names, counts: vec![0; channels.len()], sequence: 0 })
    }

    /// The messages written per channel, in channel order, channels without any left out.
    pub(crate) fn written(&self) -> Vec<ChannelCount> {
        self.names
            .iter()
            .zip(&self.counts)
            .filter(|(_, n)| **n > 0)
            .map(|((topic, schema), &messages)| ChannelCount {
                topic: topic.clone(),
                schema: (*schema).into(),
                messages,
            })
            .collect()
    }

    /// Writes `message` on channel `k` at `time_ns`.
    pub(crate) fn write<W: Write + Seek>(
        &mut self,
        writer: &mut mcap::Writer<W>,
        k: usize,
        time_ns: u64,
        message: &Value,
    ) -> mcap::McapResult<()> {
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: self.ids[k],
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        writer.write_to_known_channel(&header, message.to_string().as_bytes())?;
        self.counts[k] += 1;
        Ok(())
    }
}

/// The MCAP writer that [`write_mcap`] gives its body.
pub(crate) type McapWriter<'f> = mcap::Writer<&'f mut std::io::BufWriter<std::fs::File>>;

/// An `mcap` error while writing `out`.
pub(crate) fn mcap_error(out: &Path, e: mcap::McapError) -> ExportError {
    ExportError::Write { path: out.to_path_buf(), reason: e.to_string() }
}

/// Writes the MCAP file `out` as one atomic step: a JSON channel per `(topic, schema)`, in
/// this order, then the messages `body` writes on them. A failure anywhere leaves `out` as it
/// was (a partial file never replaces a good one) and is returned as it is. Gives the
/// messages written per channel and the file's size.
pub(crate) fn write_mcap(
    out: &Path,
    channels: &[(&str, Schema)],
    body: impl FnOnce(&mut McapWriter<'_>, &mut Channels) -> Result<(), ExportError>,
) -> Result<(Vec<ChannelCount>, u64), ExportError> {
    let mut outcome: Option<Result<Vec<ChannelCount>, ExportError>> = None;
    let written = foresee_io::atomic::write_atomic(out, |file| {
        let r = fill(file, out, channels, body);
        let failed = r.is_err();
        outcome = Some(r);
        if failed { Err(std::io::Error::other("export failed")) } else { Ok(()) }
    });
    // the body's own error first; then the file's (the temporary file not created, say)
    let counts = outcome.transpose()?;
    written.map_err(|e| ExportError::Write { path: out.to_path_buf(), reason: e.to_string() })?;
    let bytes = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    Ok((counts.unwrap_or_default(), bytes))
}

/// [`write_mcap`]'s writing, into the temporary file.
fn fill(
    file: &mut std::io::BufWriter<std::fs::File>,
    out: &Path,
    channels: &[(&str, Schema)],
    body: impl FnOnce(&mut McapWriter<'_>, &mut Channels) -> Result<(), ExportError>,
) -> Result<Vec<ChannelCount>, ExportError> {
    let options = mcap::WriteOptions::new().compression(None).profile("").library("foresee");
    let mut writer = options.create(file).map_err(|e| mcap_error(out, e))?;
    let mut ch = Channels::add(&mut writer, channels).map_err(|e| mcap_error(out, e))?;
    body(&mut writer, &mut ch)?;
    writer.finish().map_err(|e| mcap_error(out, e))?;
    Ok(ch.written())
}

/// Writes `session` of `dataset` to `out` as MCAP (see the crate documentation for the
/// topics), with `predictions` (any stamps; each is written at its own stamp) on
/// `/sogm/dynamic`. `progress(done, total)` is called after each frame.
pub fn write_session_mcap(
    dataset: &Dataset,
    session: &str,
    out: &Path,
    opts: &McapOptions,
    predictions: &[CentredSogm],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<McapSummary, ExportError> {
    let s = dataset.session(session)?;
    let all = s.frames()?;
    let first = all.first().map(|f| f.stamp);
    let in_span = |stamp: Stamp| match (opts.span_s, first) {
        (Some([a, b]), Some(f)) => {
            let t = stamp.seconds_since(f);
            t >= a && t <= b
        }
        _ => true,
    };
    let frames: Vec<_> = all.into_iter().filter(|f| in_span(f.stamp)).step_by(opts.every.max(1)).collect();
    if frames.is_empty() {
        let span = opts.span_s.map_or_else(String::new, |[a, b]| format!(" between {a} s and {b} s"));
        return Err(ExportError::NoFrames { session: session.into(), span });
    }
    let pose_path = [s.loc_pose_path(), s.gt_pose_path()].into_iter().find(|p| p.exists()).ok_or_else(|| {
        ExportError::NoPoses { session: session.into(), loc: s.loc_pose_path(), gt: s.gt_pose_path() }
    })?;
    let trajectory = foresee_io::poses::read_poses(&pose_path, first)?;
    let people = people(&s)?;
    let time_ns = |stamp: Stamp| {
        u64::try_from(stamp.0).map_err(|_| ExportError::NegativeStamp { session: session.into(), stamp })
    };
    let frame_dt_s = match frames.as_slice() {
        [a, b, ..] => b.stamp.seconds_since(a.stamp),
        _ => 0.1,
    };

    let mut summary = McapSummary { path: out.to_path_buf(), frames: 0, points: 0, channels: Vec::new(), bytes: 0 };
    let channels = [
        (TOPICS[0], foxglove::frame_transform_schema()),
        (TOPICS[1], foxglove::point_cloud_schema()),
        (TOPICS[2], foxglove::scene_update_schema()),
        (TOPICS[3], foxglove::grid_schema()),
    ];
    let mcap_err = |e: mcap::McapError| mcap_error(out, e);
    let (counts, bytes) = write_mcap(out, &channels, |writer, ch| {
        let t0 = time_ns(frames[0].stamp)?;
        let mount = foxglove::frame_transform(frames[0].stamp, "base_link", "lidar", &opts.base_from_sensor);
        ch.write(writer, 0, t0, &mount).map_err(mcap_err)?;
        let mut reader = PlyReader::new();
        let mut predictions: Vec<&CentredSogm> = predictions.iter().collect();
        predictions.sort_by_key(|p| p.stamp);
        let mut next_prediction = 0;
        for (i, f) in frames.iter().enumerate() {
            let t = time_ns(f.stamp)?;
            // predictions up to this frame go first, at their own stamps
            while next_prediction < predictions.len() && predictions[next_prediction].stamp <= f.stamp {
                let p = predictions[next_prediction];
                ch.write(writer, 3, time_ns(p.stamp)?, &grid_message(p)).map_err(mcap_err)?;
                next_prediction += 1;
            }
            let base = trajectory.at(f.stamp).ok_or_else(|| ExportError::NoPose {
                session: session.into(),
                stamp: f.stamp,
                poses: pose_path.clone(),
            })?;
            ch.write(writer, 0, t, &foxglove::frame_transform(f.stamp, "map", "base_link", &base)).map_err(mcap_err)?;
            let cloud = reader.read_cloud(&f.path)?;
            let xyz: Vec<[f32; 3]> =
                cloud.x.iter().zip(&cloud.y).zip(&cloud.z).map(|((&x, &y), &z)| [x, y, z]).collect();
            let label_path = s.annotated_frame_path(f.stamp);
            let labels: Option<Vec<u8>> = if label_path.exists() {
                let l = foresee_io::labels::read_labels(&mut reader, &label_path)?;
                if l.len() != xyz.len() {
                    return Err(ExportError::LabelCount { path: label_path, labels: l.len(), points: xyz.len() });
                }
                Some(l.into_iter().map(|l: Label| l as u8).collect())
            } else {
                None
            };
            let m = foxglove::point_cloud(f.stamp, "lidar", &xyz, labels.as_deref());
            ch.write(writer, 1, t, &m).map_err(mcap_err)?;
            if let Some(p) = people.get(&f.stamp) {
                let m = foxglove::scene_update(f.stamp, "map", p, frame_dt_s * opts.every.max(1) as f64);
                ch.write(writer, 2, t, &m).map_err(mcap_err)?;
            }
            summary.frames += 1;
            summary.points += xyz.len() as u64;
            progress(i + 1, frames.len());
        }
        for p in &predictions[next_prediction..] {
            ch.write(writer, 3, time_ns(p.stamp)?, &grid_message(p)).map_err(mcap_err)?;
        }
        Ok(())
    })?;
    summary.channels = counts;
    summary.bytes = bytes;
    Ok(summary)
}
