//! The dataset store: the UTIn3D directory layout (slam-ray-teb.md §5,
//! network-annotation-sim.md §2), shared by the real dataset and our simulator.
//!
//! ```text
//! <root>/runs/<session>/velodyne_frames/<stamp>.ply   x y z intensity ring time (sensor frame)
//! <root>/runs/<session>/loc_pose.ply                   pos_x … rot_w time (map ← base_link)
//! <root>/runs/<session>/gt_pose.ply                    simulator only: true poses
//! <root>/runs/<session>/gt_frames/<stamp>.ply          simulator only: `cat` per raw point
//! <root>/runs/<session>/sim/                           simulator only: actors, world instance
//! <root>/annotated_frames/<session>/<stamp>.ply        classif per raw point
//! <root>/annotation/<session>/…                        per-session annotation products
//! <root>/collisions/<session>/<stamp>_2D.ply           x y t classif (SOGM points)
//! <root>/slam_offline/<map>/map_update_XXXX.ply        x y z nx ny nz scores classif
//! <root>/calibration/map_limits.txt                    3×2: rows x, y, z; columns min, max
//! ```

use foresee_core::Stamp;
use std::path::{Path, PathBuf};

/// Why the store cannot be read as asked.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The root has no `runs/` folder.
    #[error("{root}: not a dataset root (no 'runs/' folder inside; expected <root>/runs/<session>/velodyne_frames/)")]
    NoRuns {
        /// The root given.
        root: PathBuf,
    },
    /// No such session.
    #[error("{root}: no session named '{session}' in runs/ (available: {available})")]
    NoSession {
        /// The root.
        root: PathBuf,
        /// The session asked for.
        session: String,
        /// Comma-separated list of sessions present.
        available: String,
    },
    /// A frame's file name is not `<stamp>.ply`.
    #[error("{path}: frame file name is not a timestamp: {reason}")]
    BadStamp {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Two frame files with the same stamp.
    #[error("{path}: duplicate frame stamp {stamp} (also {other})")]
    DuplicateStamp {
        /// One file.
        path: PathBuf,
        /// The other file.
        other: PathBuf,
        /// The stamp.
        stamp: Stamp,
    },
    /// A text file is malformed.
    #[error("{path}: {reason}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// An I/O error on a path.
    #[error("{path}: {cause}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: std::io::Error,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |cause| StoreError::Io { path: path.to_path_buf(), cause }
}

/// A dataset root in the UTIn3D layout.
#[derive(Debug, Clone)]
pub struct Dataset {
    root: PathBuf,
}

/// One lidar frame file of a session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameEntry {
    /// The frame stamp, parsed from the file name.
    pub stamp: Stamp,
    /// The raw frame file.
    pub path: PathBuf,
}

impl Dataset {
    /// Opens an existing root; it must contain `runs/`.
    pub fn open(root: impl Into<PathBuf>) -> Result<Self, StoreError> {
        let root = root.into();
        if !root.join("runs").is_dir() {
            return Err(StoreError::NoRuns { root });
        }
        Ok(Dataset { root })
    }

    /// Opens a root, creating it and its `runs/` folder if needed.
    pub fn create(root: impl Into<PathBuf>) -> Result<Self, StoreError> {
        let root = root.into();
        let runs = root.join("runs");
        std::fs::create_dir_all(&runs).map_err(io_err(&runs))?;
        Ok(Dataset { root })
    }

    /// The root folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Names of the sessions in `runs/`, sorted.
    pub fn sessions(&self) -> Result<Vec<String>, StoreError> {
        let runs = self.root.join("runs");
        let mut names = Vec::new();
        for entry in std::fs::read_dir(&runs).map_err(io_err(&runs))? {
            let entry = entry.map_err(io_err(&runs))?;
            if entry.file_type().map_err(io_err(&entry.path()))?.is_dir()
                && let Some(name) = entry.file_name().to_str()
                && !name.starts_with('.')
            {
                names.push(name.to_string());
            }
        }
        names.sort();
        Ok(names)
    }

    /// A session of this dataset; it must exist.
    pub fn session(&self, name: &str) -> Result<Session, StoreError> {
        let s = self.session_unchecked(name);
        if !s.run_dir().is_dir() {
            let available = self.sessions()?.join(", ");
            return Err(StoreError::NoSession { root: self.root.clone(), session: name.to_string(), available });
        }
        Ok(s)
    }

    /// A session handle, whether or not it exists yet (for writers).
    pub fn session_unchecked(&self, name: &str) -> Session {
        Session { root: self.root.clone(), name: name.to_string() }
    }

    /// `slam_offline/<map>/`.
    pub fn map_dir(&self, map: &str) -> PathBuf {
        self.root.join("slam_offline").join(map)
    }

    /// `slam_offline/<map>/map_update_XXXX.ply`.
    pub fn map_update_path(&self, map: &str, index: u32) -> PathBuf {
        self.map_dir(map).join(format!("map_update_{index:04}.ply"))
    }

    /// The latest `map_update_XXXX.ply` of a map, if any.
    pub fn latest_map_update(&self, map: &str) -> Result<Option<PathBuf>, StoreError> {
        let dir = self.map_dir(map);
        if !dir.is_dir() {
            return Ok(None);
        }
        let mut best: Option<(u32, PathBuf)> = None;
        for entry in std::fs::read_dir(&dir).map_err(io_err(&dir))? {
            let path = entry.map_err(io_err(&dir))?.path();
            let index = path
                .file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.strip_prefix("map_update_"))
                .and_then(|n| n.strip_suffix(".ply"))
                .and_then(|n| n.parse::<u32>().ok());
            if let Some(i) = index
                && best.as_ref().is_none_or(|(b, _)| i > *b)
            {
                best = Some((i, path));
            }
        }
        Ok(best.map(|(_, p)| p))
    }

    /// `calibration/map_limits.txt`.
    pub fn map_limits_path(&self) -> PathBuf {
        self.root.join("calibration").join("map_limits.txt")
    }

    /// The optional split file `splits.toml` (validation sessions).
    pub fn splits_path(&self) -> PathBuf {
        self.root.join("splits.toml")
    }
}

/// One session of a dataset.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Session {
    root: PathBuf,
    name: String,
}

impl Session {
    /// The session name (`YYYY-MM-DD_HH-MM-SS` by convention).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// `runs/<session>/`.
    pub fn run_dir(&self) -> PathBuf {
        self.root.join("runs").join(&self.name)
    }

    /// `runs/<session>/velodyne_frames/`.
    pub fn frames_dir(&self) -> PathBuf {
        self.run_dir().join("velodyne_frames")
    }

    /// The raw frame file of a stamp.
    pub fn frame_path(&self, stamp: Stamp) -> PathBuf {
        self.frames_dir().join(format!("{stamp}.ply"))
    }

    /// `runs/<session>/loc_pose.ply`.
    pub fn loc_pose_path(&self) -> PathBuf {
        self.run_dir().join("loc_pose.ply")
    }

    /// `runs/<session>/gt_pose.ply` (simulator only).
    pub fn gt_pose_path(&self) -> PathBuf {
        self.run_dir().join("gt_pose.ply")
    }

    /// `runs/<session>/gt_frames/`: ground-truth categories per raw point (simulator only).
    pub fn gt_frames_dir(&self) -> PathBuf {
        self.run_dir().join("gt_frames")
    }

    /// The ground-truth category file of a stamp.
    pub fn gt_frame_path(&self, stamp: Stamp) -> PathBuf {
        self.gt_frames_dir().join(format!("{stamp}.ply"))
    }

    /// `runs/<session>/sim/`: the simulator's other ground truth.
    pub fn sim_dir(&self) -> PathBuf {
        self.run_dir().join("sim")
    }

    /// `annotated_frames/<session>/`.
    pub fn annotated_frames_dir(&self) -> PathBuf {
        self.root.join("annotated_frames").join(&self.name)
    }

    /// The label file of a stamp.
    pub fn annotated_frame_path(&self, stamp: Stamp) -> PathBuf {
        self.annotated_frames_dir().join(format!("{stamp}.ply"))
    }

    /// `annotation/<session>/`.
    pub fn annotation_dir(&self) -> PathBuf {
        self.root.join("annotation").join(&self.name)
    }

    /// `collisions/<session>/`.
    pub fn collisions_dir(&self) -> PathBuf {
        self.root.join("collisions").join(&self.name)
    }

    /// `annotation/<session>.commit`: present while the annotation's three folders are being
    /// replaced (written before the first rename, removed after the last). A session with this
    /// file is half committed: readers treat it as not annotated, and the next `annotate` run
    /// finishes the commit.
    pub fn annotation_commit_path(&self) -> PathBuf {
        self.root.join("annotation").join(format!("{}.commit", self.name))
    }

    /// The SOGM points file of a stamp.
    pub fn collisions_path(&self, stamp: Stamp) -> PathBuf {
        self.collisions_dir().join(format!("{stamp}_2D.ply"))
    }

    /// The raw frames, sorted by stamp. Files not ending in `.ply` are ignored; a `.ply`
    /// whose name is not a stamp is an error naming it.
    pub fn frames(&self) -> Result<Vec<FrameEntry>, StoreError> {
        list_stamped(&self.frames_dir(), "")
    }

    /// Stamped files of a folder such as `annotated_frames/<s>/` (suffix "") or
    /// `collisions/<s>/` (suffix "_2D"); empty if the folder does not exist.
    pub fn list_stamped(dir: &Path, suffix: &str) -> Result<Vec<FrameEntry>, StoreError> {
        if !dir.is_dir() {
            return Ok(Vec::new());
        }
        list_stamped(dir, suffix)
    }

    /// Calendar date and time of the session from its name, if it follows the
    /// `YYYY-MM-DD_HH-MM-SS` convention.
    pub fn date(&self) -> Option<String> {
        parse_session_date(&self.name)
    }
}

/// The session name (`YYYY-MM-DD_HH-MM-SS`, UTC, the UTIn3D naming) of a Unix time in seconds.
pub fn session_name_of_epoch(epoch_s: i64) -> String {
    let days = epoch_s.div_euclid(86_400);
    let secs = epoch_s.rem_euclid(86_400);
    // civil date from days since 1970-01-01 (proleptic Gregorian, 400-year eras of 146 097 days)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}_{:02}-{:02}-{:02}", secs / 3600, secs / 60 % 60, secs % 60)
}

/// `2021-12-10_12-53-37` → `2021-12-10 12:53:37`.
pub fn parse_session_date(name: &str) -> Option<String> {
    let b = name.as_bytes();
    if b.len() < 19 {
        return None;
    }
    let digit_at = |i: usize| b[i].is_ascii_digit();
    let pattern_ok = (0..19).all(|i| match i {
        4 | 7 => b[i] == b'-',
        10 => b[i] == b'_',
        13 | 16 => b[i] == b'-',
        _ => digit_at(i),
    });
    if !pattern_ok {
        return None;
    }
    Some(format!("{} {}:{}:{}", &name[0..10], &name[11..13], &name[14..16], &name[17..19]))
}

fn list_stamped(dir: &Path, suffix: &str) -> Result<Vec<FrameEntry>, StoreError> {
    let mut frames: Vec<FrameEntry> = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let path = entry.map_err(io_err(dir))?.path();
        let Some(name) = path.file_name().and_then(|n| n.to_str()) else { continue };
        let Some(stem) = name.strip_suffix(".ply") else { continue };
        let Some(stem) = stem.strip_suffix(suffix) else { continue };
        if name.contains(".tmp") {
            continue; // an interrupted atomic write
        }
        let stamp: Stamp = stem.parse().map_err(|e: foresee_core::StampError| StoreError::BadStamp {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        frames.push(FrameEntry { stamp, path });
    }
    frames.sort_by(|a, b| a.stamp.cmp(&b.stamp).then_with(|| a.path.cmp(&b.path)));
    if let Some(w) = frames.windows(2).find(|w| w[0].stamp == w[1].stamp) {
        return Err(StoreError::DuplicateStamp {
            path: w[1].path.clone(),
            other: w[0].path.clone(),
            stamp: w[0].stamp,
        });
    }
    Ok(frames)
}

/// Axis-aligned map limits (`calibration/map_limits.txt`): `[[xmin, xmax], [ymin, ymax], [zmin, zmax]]`.
pub type MapLimits = [[f64; 2]; 3];

/// Reads `map_limits.txt`: three lines of two numbers (whitespace or comma separated).
pub fn read_map_limits(path: &Path) -> Result<MapLimits, StoreError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let malformed = |reason: String| StoreError::Malformed { path: path.to_path_buf(), reason };
    let rows: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')).collect();
    if rows.len() != 3 {
        return Err(malformed(format!("expected 3 rows (x, y, z) of 'min max', found {}", rows.len())));
    }
    let mut limits = [[0.0; 2]; 3];
    for (r, line) in rows.iter().enumerate() {
        let values: Vec<&str> = line.split(|c: char| c.is_whitespace() || c == ',').filter(|s| !s.is_empty()).collect();
        if values.len() != 2 {
            return Err(malformed(format!("row {} has {} values, expected 2 (min max)", r + 1, values.len())));
        }
        for (c, v) in values.iter().enumerate() {
            let x: f64 = v.parse().map_err(|_| malformed(format!("row {}: '{v}' is not a number", r + 1)))?;
            if !x.is_finite() {
                return Err(malformed(format!("row {}: '{v}' is not finite", r + 1)));
            }
            limits[r][c] = x;
        }
        if limits[r][0] > limits[r][1] {
            return Err(malformed(format!("row {}: min {} > max {}", r + 1, limits[r][0], limits[r][1])));
        }
    }
    Ok(limits)
}

/// Writes `map_limits.txt` atomically.
pub fn write_map_limits(path: &Path, limits: &MapLimits) -> Result<(), StoreError> {
    let text: String = limits.iter().map(|[a, b]| format!("{a:.6} {b:.6}\n")).collect();
    crate::atomic::write_bytes_atomic(path, text.as_bytes()).map_err(io_err(path))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn session_dates() {
        assert_eq!(parse_session_date("2021-12-10_12-53-37").as_deref(), Some("2021-12-10 12:53:37"));
        assert_eq!(parse_session_date("2021-12-10-12-53-37"), None);
        assert_eq!(parse_session_date("short"), None);
    }

    #[test]
    fn frames_sorted_and_bad_names_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let ds = Dataset::create(dir.path()).unwrap();
        let s = ds.session_unchecked("2021-12-10_12-53-37");
        std::fs::create_dir_all(s.frames_dir()).unwrap();
        for name in ["10.200000.ply", "9.100000.ply", "10.100000.ply", "notes.txt", "10.3.ply.tmp-1"] {
            std::fs::write(s.frames_dir().join(name), b"").unwrap();
        }
        let frames = s.frames().unwrap();
        let stamps: Vec<String> = frames.iter().map(|f| f.stamp.to_string()).collect();
        assert_eq!(stamps, ["9.100000", "10.100000", "10.200000"]);
        std::fs::write(s.frames_dir().join("frame_12.ply"), b"").unwrap();
        let err = s.frames().unwrap_err();
        assert!(matches!(err, StoreError::BadStamp { .. }), "{err}");
        assert!(err.to_string().contains("frame_12.ply"));
    }

    #[test]
    fn duplicate_stamps_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let ds = Dataset::create(dir.path()).unwrap();
        let s = ds.session_unchecked("a");
        std::fs::create_dir_all(s.frames_dir()).unwrap();
        std::fs::write(s.frames_dir().join("1.5.ply"), b"").unwrap();
        std::fs::write(s.frames_dir().join("1.500000.ply"), b"").unwrap();
        assert!(matches!(s.frames(), Err(StoreError::DuplicateStamp { .. })));
    }

    #[test]
    fn open_requires_runs() {
        let dir = tempfile::tempdir().unwrap();
        let err = Dataset::open(dir.path()).unwrap_err();
        assert!(err.to_string().contains("no 'runs/' folder"), "{err}");
        let ds = Dataset::create(dir.path()).unwrap();
        std::fs::create_dir_all(ds.session_unchecked("b").run_dir()).unwrap();
        std::fs::create_dir_all(ds.session_unchecked("a").run_dir()).unwrap();
        assert_eq!(ds.sessions().unwrap(), ["a", "b"]);
        let err = ds.session("c").unwrap_err();
        assert!(err.to_string().contains("available: a, b"), "{err}");
    }

    #[test]
    fn map_limits_round_trip_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("map_limits.txt");
        let limits = [[-10.0, 20.5], [-3.0, 4.0], [-0.5, 3.0]];
        write_map_limits(&p, &limits).unwrap();
        assert_eq!(read_map_limits(&p).unwrap(), limits);
        std::fs::write(&p, "1 2\n3 4\n").unwrap();
        assert!(read_map_limits(&p).unwrap_err().to_string().contains("expected 3 rows"));
        std::fs::write(&p, "1 2\n3 x\n5 6\n").unwrap();
        assert!(read_map_limits(&p).unwrap_err().to_string().contains("'x' is not a number"));
        std::fs::write(&p, "1 2\n4 3\n5 6\n").unwrap();
        assert!(read_map_limits(&p).unwrap_err().to_string().contains("min 4 > max 3"));
    }

    #[test]
    fn latest_map_update() {
        let dir = tempfile::tempdir().unwrap();
        let ds = Dataset::create(dir.path()).unwrap();
        assert_eq!(ds.latest_map_update("m").unwrap(), None);
        std::fs::create_dir_all(ds.map_dir("m")).unwrap();
        for i in [1, 12, 3] {
            std::fs::write(ds.map_update_path("m", i), b"").unwrap();
        }
        assert_eq!(ds.latest_map_update("m").unwrap(), Some(ds.map_update_path("m", 12)));
    }
}
