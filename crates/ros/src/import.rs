//! A ROS 1 bag as a session of the UTIn3D layout:
//!
//! ```text
//! runs/<s>/velodyne_frames/<stamp>.ply   one per PointCloud2: x y z [intensity] [ring] [time]
//! runs/<s>/loc_pose.ply                  odometry (base_link in the odometry frame) at each frame stamp
//! ```
//!
//! written as the recorder writes them (`foresee_io::ply::write_cloud`, binary little-endian;
//! `foresee_io::poses::write_poses`). A frame's stamp is its header stamp rounded to the
//! microsecond (a file name holds six decimals); per-point times are seconds after that
//! stamp, the rounding added back. Odometry (a `nav_msgs/Odometry` topic, or tf
//! `parent → child` on `/tf` and `/tf_static`) is interpolated at each frame stamp by eq. 1
//! (`Trajectory::at`); a frame outside the odometry's span is an error. The session is
//! written under `runs/.<s>.partial` and renamed when complete.

use crate::bag::{Bag, BagError, Message};
use crate::cloud::{Layout, LayoutError, decode_cloud};
use crate::msg::{self, frame_name};
use crate::wire::WireError;
use foresee_core::{Iso3, Stamp, Trajectory};
use foresee_io::Dataset;
use foresee_io::ply::{PlyError, PlyFormat};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Where the odometry comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OdometrySource {
    /// A `nav_msgs/Odometry` topic.
    Topic(String),
    /// tf transforms `parent ← child` on `/tf` and `/tf_static`.
    Tf {
        /// The odometry frame (`odom`).
        parent: String,
        /// The robot's frame (`base_link`).
        child: String,
    },
}

impl std::fmt::Display for OdometrySource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OdometrySource::Topic(t) => write!(f, "topic '{t}'"),
            OdometrySource::Tf { parent, child } => write!(f, "tf {parent} → {child}"),
        }
    }
}

/// What to import.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImportOptions {
    /// The `sensor_msgs/PointCloud2` topic.
    pub points_topic: String,
    /// The odometry.
    pub odometry: OdometrySource,
    /// The session name; by default the first frame's UTC time, `YYYY-MM-DD_HH-MM-SS`.
    pub session: Option<String>,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            points_topic: "/velodyne_points".into(),
            odometry: OdometrySource::Topic("/odom".into()),
            session: None,
        }
    }
}

/// What an import wrote.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ImportSummary {
    /// The session's name.
    pub session: String,
    /// Frames written.
    pub frames: usize,
    /// Points written.
    pub points: u64,
    /// Points skipped for a non-finite coordinate.
    pub skipped_points: u64,
    /// The point layout (of the first frame).
    pub layout: Layout,
    /// Whether the frames have `ring`.
    pub ring: bool,
    /// Whether the frames have per-point `time`.
    pub time: bool,
    /// Odometry samples read.
    pub odometry_samples: usize,
    /// First frame stamp (file-name form).
    pub first_stamp: String,
    /// Last frame stamp.
    pub last_stamp: String,
    /// Seconds from the first to the last frame.
    pub duration_s: f64,
}

/// Why a bag cannot be imported.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The container.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// A topic is not in the bag.
    #[error("{bag}: no topic '{topic}' ({what}) in the bag; its topics: {topics}")]
    TopicAbsent {
        /// The bag.
        bag: PathBuf,
        /// The topic asked for.
        topic: String,
        /// What it was to give.
        what: &'static str,
        /// The bag's topics with types and counts.
        topics: String,
    },
    /// A topic carries messages of another type.
    #[error("{bag}: topic '{topic}' carries {found} ({}), expected {expected}", crate::bag::messages(*.count))]
    WrongType {
        /// The bag.
        bag: PathBuf,
        /// The topic.
        topic: String,
        /// The type found.
        found: String,
        /// Messages of that type.
        count: u64,
        /// The type expected.
        expected: &'static str,
    },
    /// A payload does not decode as its type.
    #[error("{bag}: topic '{topic}' message {index} (received at {received}): not a valid {msg_type}: {cause}")]
    Decode {
        /// The bag.
        bag: PathBuf,
        /// The topic.
        topic: String,
        /// The message's index on the topic (0-based, file order).
        index: usize,
        /// The time the recorder received it.
        received: Stamp,
        /// The type.
        msg_type: &'static str,
        /// What is wrong.
        cause: Box<WireError>,
    },
    /// A cloud's fields cannot be read.
    #[error("{bag}: topic '{topic}' message {index} (stamp {stamp}): {cause}")]
    Layout {
        /// The bag.
        bag: PathBuf,
        /// The topic.
        topic: String,
        /// The message's index on the topic.
        index: usize,
        /// Its header stamp.
        stamp: Stamp,
        /// What is wrong.
        cause: Box<LayoutError>,
    },
    /// Two clouds with the same stamp.
    #[error("{bag}: topic '{topic}' message {index}: stamp {stamp} already seen in message {first}")]
    DuplicateStamp {
        /// The bag.
        bag: PathBuf,
        /// The topic.
        topic: String,
        /// The message.
        index: usize,
        /// The earlier message.
        first: usize,
        /// The stamp (rounded to the microsecond).
        stamp: Stamp,
    },
    /// An odometry pose is not a rigid transform.
    #[error("{bag}: {odometry} message {index} (stamp {stamp}): pose is not finite or its quaternion is zero")]
    BadPose {
        /// The bag.
        bag: PathBuf,
        /// The odometry source.
        odometry: String,
        /// The message's index.
        index: usize,
        /// Its stamp.
        stamp: Stamp,
    },
    /// No cloud on the topic.
    #[error("{bag}: topic '{topic}' has no message")]
    NoFrames {
        /// The bag.
        bag: PathBuf,
        /// The topic.
        topic: String,
    },
    /// The odometry does not cover a frame.
    #[error("{bag}: no odometry covers frame {stamp}: {odometry} {covers}")]
    NoOdometry {
        /// The bag.
        bag: PathBuf,
        /// The odometry source.
        odometry: String,
        /// The frame stamp.
        stamp: Stamp,
        /// The span it covers.
        covers: String,
    },
    /// The session exists already.
    #[error("{path}: session exists already (remove it or choose another name with --session)")]
    SessionExists {
        /// Its folder.
        path: PathBuf,
    },
    /// The session name cannot be a folder name.
    #[error("session name '{name}': {reason}")]
    SessionName {
        /// The name.
        name: String,
        /// Why not.
        reason: &'static str,
    },
    /// Writing a PLY file.
    #[error(transparent)]
    Ply(#[from] PlyError),
    /// Another I/O error.
    #[error("{path}: {cause}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        cause: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ImportError + '_ {
    move |cause| ImportError::Io { path: path.to_path_buf(), cause }
}

/// `YYYY-MM-DD_HH-MM-SS` of a Unix time (UTC), the UTIn3D session naming.
pub fn session_name_of(stamp: Stamp) -> String {
    foresee_io::store::session_name_of_epoch(stamp.0.div_euclid(1_000_000_000))
}

/// The stamp rounded to the microsecond, as a frame file name holds it.
pub fn microsecond_stamp(stamp: Stamp) -> Stamp {
    let us = stamp.0.div_euclid(1000) + i64::from(stamp.0.rem_euclid(1000) >= 500);
    Stamp(us * 1000)
}

fn check_session_name(name: &str) -> Result<(), ImportError> {
    let bad = |reason| Err(ImportError::SessionName { name: name.into(), reason });
    if name.is_empty() {
        return bad("empty");
    }
    if name.starts_with('.') {
        return bad("starts with '.' (such folders are unfinished work)");
    }
    if name.contains(['/', '\\']) || name.chars().any(char::is_control) {
        return bad("contains a path separator or a control character");
    }
    Ok(())
}

/// The connections of `topic`, all of type `expected`.
fn connections_of(bag: &Bag, topic: &str, expected: &'static str) -> Result<Option<Vec<u32>>, ImportError> {
    let conns = bag.topic(topic);
    if conns.is_empty() {
        return Ok(None);
    }
    if let Some(c) = conns.iter().find(|c| c.msg_type != expected) {
        let count = conns.iter().filter(|d| d.msg_type == c.msg_type).map(|d| bag.message_count(d.id)).sum();
        return Err(ImportError::WrongType {
            bag: bag.path().into(),
            topic: topic.into(),
            found: c.msg_type.clone(),
            count,
            expected,
        });
    }
    Ok(Some(conns.iter().map(|c| c.id).collect()))
}

fn absent(bag: &Bag, topic: &str, what: &'static str) -> ImportError {
    ImportError::TopicAbsent { bag: bag.path().into(), topic: topic.into(), what, topics: bag.topics_summary() }
}

/// The odometry connections and the topic name of each.
struct OdomInput {
    conns: Vec<(u32, String)>,
    tf: Option<(String, String)>,
}

fn odometry_input(bag: &Bag, source: &OdometrySource) -> Result<OdomInput, ImportError> {
    match source {
        OdometrySource::Topic(t) => {
            let ids = connections_of(bag, t, msg::ODOMETRY)?.ok_or_else(|| absent(bag, t, "odometry"))?;
            Ok(OdomInput { conns: ids.into_iter().map(|id| (id, t.clone())).collect(), tf: None })
        }
        OdometrySource::Tf { parent, child } => {
            let mut conns = Vec::new();
            for t in ["/tf", "/tf_static"] {
                if let Some(ids) = connections_of(bag, t, msg::TF_MESSAGE)? {
                    conns.extend(ids.into_iter().map(|id| (id, t.to_string())));
                }
            }
            if conns.is_empty() {
                return Err(absent(bag, "/tf", "tf"));
            }
            Ok(OdomInput { conns, tf: Some((frame_name(parent).to_string(), frame_name(child).to_string())) })
        }
    }
}

/// Imports the bag at `bag_path` as a new session of `dataset`. `progress` gets (frames
/// written, frames in the bag).
pub fn import_rosbag(
    dataset: &Dataset,
    bag_path: &Path,
    opts: &ImportOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ImportSummary, ImportError> {
    if let Some(name) = &opts.session {
        check_session_name(name)?;
    }
    let bag = Bag::open(bag_path)?;
    let points_topic = opts.points_topic.as_str();
    let cloud_conns =
        connections_of(&bag, points_topic, msg::POINT_CLOUD2)?.ok_or_else(|| absent(&bag, points_topic, "points"))?;
    let odom = odometry_input(&bag, &opts.odometry)?;
    let total = cloud_conns.iter().map(|&c| bag.message_count(c)).sum::<u64>() as usize;
    if total == 0 {
        return Err(ImportError::NoFrames { bag: bag_path.into(), topic: points_topic.into() });
    }

    // the first cloud of the bag names the session
    let first = bag
        .first_message(&cloud_conns)?
        .ok_or_else(|| ImportError::NoFrames { bag: bag_path.into(), topic: points_topic.into() })?;
    let first_stamp = msg::decode_point_cloud2(&first.data)
        .map_err(|cause| ImportError::Decode {
            bag: bag_path.into(),
            topic: points_topic.into(),
            index: 0,
            received: Stamp(first.time_ns as i64),
            msg_type: msg::POINT_CLOUD2,
            cause: Box::new(cause),
        })?
        .header
        .stamp;
    let name = opts.session.clone().unwrap_or_else(|| session_name_of(first_stamp));
    let final_session = dataset.session_unchecked(&name);
    if final_session.run_dir().exists() {
        return Err(ImportError::SessionExists { path: final_session.run_dir() });
    }
    let partial = dataset.session_unchecked(&format!(".{name}.partial"));
    if partial.run_dir().exists() {
        std::fs::remove_dir_all(partial.run_dir()).map_err(io(&partial.run_dir()))?;
    }
    let result = write_session(&bag, opts, &odom, &cloud_conns, &partial, total, progress).and_then(|mut summary| {
        std::fs::rename(partial.run_dir(), final_session.run_dir()).map_err(io(&final_session.run_dir()))?;
        summary.session = name.clone();
        Ok(summary)
    });
    if result.is_err() {
        let _ = std::fs::remove_dir_all(partial.run_dir());
    }
    result
}

fn write_session(
    bag: &Bag,
    opts: &ImportOptions,
    odom: &OdomInput,
    cloud_conns: &[u32],
    session: &foresee_io::Session,
    total: usize,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ImportSummary, ImportError> {
    let bag_path = bag.path();
    let topic = opts.points_topic.as_str();
    std::fs::create_dir_all(session.frames_dir()).map_err(io(&session.frames_dir()))?;
    let mut wanted: Vec<u32> = cloud_conns.to_vec();
    wanted.extend(odom.conns.iter().map(|c| c.0));

    let mut frames: Vec<(Stamp, usize)> = Vec::with_capacity(total);
    let mut odometry: Vec<(Stamp, Iso3)> = Vec::new();
    let mut tf_pairs: BTreeSet<String> = BTreeSet::new();
    let mut summary = ImportSummary {
        session: String::new(),
        frames: 0,
        points: 0,
        skipped_points: 0,
        layout: Layout::Other,
        ring: false,
        time: false,
        odometry_samples: 0,
        first_stamp: String::new(),
        last_stamp: String::new(),
        duration_s: 0.0,
    };
    let (mut cloud_index, mut odom_index) = (0usize, 0usize);
    bag.for_each_message(&wanted, |m: Message<'_>| -> Result<(), ImportError> {
        let received = Stamp(m.time_ns as i64);
        if cloud_conns.contains(&m.conn) {
            let index = cloud_index;
            cloud_index += 1;
            let c = msg::decode_point_cloud2(m.data).map_err(|cause| ImportError::Decode {
                bag: bag_path.into(),
                topic: topic.into(),
                index,
                received,
                msg_type: msg::POINT_CLOUD2,
                cause: Box::new(cause),
            })?;
            let stamp = microsecond_stamp(c.header.stamp);
            let offset_s = c.header.stamp.seconds_since(stamp);
            let d = decode_cloud(&c, offset_s).map_err(|cause| ImportError::Layout {
                bag: bag_path.into(),
                topic: topic.into(),
                index,
                stamp: c.header.stamp,
                cause: Box::new(cause),
            })?;
            if let Some(&(_, first)) = frames.iter().find(|f| f.0 == stamp) {
                return Err(ImportError::DuplicateStamp {
                    bag: bag_path.into(),
                    topic: topic.into(),
                    index,
                    first,
                    stamp,
                });
            }
            if frames.is_empty() {
                summary.layout = d.layout;
                summary.ring = d.cloud.ring.is_some();
                summary.time = d.cloud.time_s.is_some();
            }
            foresee_io::ply::write_cloud(&session.frame_path(stamp), &d.cloud, PlyFormat::BinaryLittleEndian)?;
            frames.push((stamp, index));
            summary.points += d.cloud.len() as u64;
            summary.skipped_points += d.skipped as u64;
            progress(frames.len(), total);
            return Ok(());
        }
        let Some((_, odom_topic)) = odom.conns.iter().find(|c| c.0 == m.conn) else { return Ok(()) };
        let index = odom_index;
        odom_index += 1;
        let decode_err = |msg_type, cause| ImportError::Decode {
            bag: bag_path.into(),
            topic: odom_topic.clone(),
            index,
            received,
            msg_type,
            cause: Box::new(cause),
        };
        let bad_pose =
            |stamp| ImportError::BadPose { bag: bag_path.into(), odometry: opts.odometry.to_string(), index, stamp };
        match &odom.tf {
            None => {
                let o = msg::decode_odometry(m.data).map_err(|e| decode_err(msg::ODOMETRY, e))?;
                let pose = o.pose.to_iso().ok_or_else(|| bad_pose(o.header.stamp))?;
                odometry.push((o.header.stamp, pose));
            }
            Some((parent, child)) => {
                for t in msg::decode_tf_message(m.data).map_err(|e| decode_err(msg::TF_MESSAGE, e))? {
                    let (p, c) = (frame_name(&t.header.frame_id), frame_name(&t.child_frame_id));
                    if p == parent && c == child {
                        let pose = t.transform.to_iso().ok_or_else(|| bad_pose(t.header.stamp))?;
                        odometry.push((t.header.stamp, pose));
                    } else if tf_pairs.len() < 20 {
                        tf_pairs.insert(format!("{p} → {c}"));
                    }
                }
            }
        }
        Ok(())
    })?;

    frames.sort();
    let (Some(&(first, _)), Some(&(last, _))) = (frames.first(), frames.last()) else {
        return Err(ImportError::NoFrames { bag: bag_path.into(), topic: topic.into() });
    };
    odometry.sort_by_key(|o| o.0);
    odometry.dedup_by_key(|o| o.0);
    summary.odometry_samples = odometry.len();
    let covers = match (odometry.first(), odometry.last()) {
        (Some(a), Some(b)) => format!("covers {} to {} ({} samples)", a.0, b.0, odometry.len()),
        _ if tf_pairs.is_empty() => "has no sample".to_string(),
        _ => format!(
            "has no sample (transforms in the bag: {})",
            tf_pairs.iter().cloned().collect::<Vec<_>>().join(", ")
        ),
    };
    let (stamps, poses): (Vec<Stamp>, Vec<Iso3>) = odometry.into_iter().unzip();
    let traj = Trajectory::new(stamps, poses)
        .map_err(|e| ImportError::Io { path: bag_path.into(), cause: std::io::Error::other(e.to_string()) })?;
    let mut at_frames = Vec::with_capacity(frames.len());
    for &(stamp, _) in &frames {
        let pose = traj.at(stamp).ok_or_else(|| ImportError::NoOdometry {
            bag: bag_path.into(),
            odometry: opts.odometry.to_string(),
            stamp,
            covers: covers.clone(),
        })?;
        at_frames.push(pose);
    }
    let loc = Trajectory::new(frames.iter().map(|f| f.0).collect(), at_frames)
        .map_err(|e| ImportError::Io { path: session.loc_pose_path(), cause: std::io::Error::other(e.to_string()) })?;
    foresee_io::poses::write_poses(&session.loc_pose_path(), &loc)?;
    summary.frames = frames.len();
    summary.first_stamp = first.to_string();
    summary.last_stamp = last.to_string();
    summary.duration_s = last.seconds_since(first);
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn session_names_are_utc_dates() {
        assert_eq!(session_name_of(Stamp(1_638_806_400_100_000_000)), "2021-12-06_16-00-00");
        assert_eq!(session_name_of(Stamp(0)), "1970-01-01_00-00-00");
        assert_eq!(session_name_of(Stamp(951_782_400 * 1_000_000_000 + 5)), "2000-02-29_00-00-00");
        assert!(foresee_io::store::parse_session_date(&session_name_of(Stamp(1_700_000_000_000_000_000))).is_some());
    }

    #[test]
    fn stamps_round_to_the_microsecond() {
        assert_eq!(microsecond_stamp(Stamp(1_000_000_400)), Stamp(1_000_000_000));
        assert_eq!(microsecond_stamp(Stamp(1_000_000_500)), Stamp(1_000_001_000));
        assert_eq!(microsecond_stamp(Stamp(-1_500)), Stamp(-1_000));
        let s = microsecond_stamp(Stamp(1_638_806_500_000_000_400));
        assert_eq!(s.to_string().parse::<Stamp>().unwrap(), s);
    }

    #[test]
    fn session_names_must_be_folder_names() {
        for bad in ["", ".hidden", "a/b", "a\\b", "x\ny"] {
            assert!(check_session_name(bad).is_err(), "{bad:?}");
        }
        check_session_name("2021-12-06_16-00-00").unwrap();
    }
}
