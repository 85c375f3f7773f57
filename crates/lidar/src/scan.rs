//! One turn of the spinning lidar against a moving world (see [`crate::lidar`] for the
//! frame, spin and time conventions).
//!
//! Each column fires from the sensor pose *at its own time* (exact, one
//! [`SceneAtTime::world_from_sensor`] call per column) against the static solids and the
//! dynamic solids. The dynamic solids are sampled once per time chunk
//! ([`LidarConfig::dynamic_chunks`], at the chunk's middle column time) and culled per
//! chunk: consecutive solids with the same `owner` form one body whose bounding sphere is
//! tested against the chunk's azimuth wedge (padded by the sensor's motion during the
//! chunk), and whose bounding box is tested per ray before its parts.
//!
//! Points come out column by column (in firing order), rings ascending within a column.
//! Chunks are cast in parallel with rayon; each ray's noise is a pure function of
//! (noise key, column, ring), so the cloud is bit-identical for any thread count.

mod chunk;

use crate::geom::{Aabb, Solid};
use crate::lidar::{LidarConfig, LidarConfigError};
use crate::raycast::RayCaster;
use chunk::{Chunk, ColumnPose};
use foresee_core::{Iso3, PointCloud, SimCategory};
use rayon::prelude::*;

/// The moving part of the world, as the lidar sees it.
pub trait SceneAtTime {
    /// Pose of the sensor in the world at time `t_s` (seconds, the clock of the frame
    /// stamps).
    fn world_from_sensor(&self, t_s: f64) -> Iso3;
    /// Dynamic solids (people; the robot excluded) at time `t_s`, appended to `out`.
    /// Consecutive solids with the same `owner` are culled together, so emit each body's
    /// solids contiguously (correctness does not depend on it, speed does).
    fn dynamic_solids(&self, t_s: f64, out: &mut Vec<Solid>);
}

/// What to scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRequest {
    /// Frame stamp = time of column 0 (start of the turn), seconds.
    pub start_s: f64,
    /// Noise key of this frame, e.g. [`crate::noise_key`]`(seed, frame_index)`.
    pub noise_key: u64,
}

/// Why a frame could not be scanned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] LidarConfigError),
    /// The scene gave a non-finite sensor pose.
    #[error("scene returned a non-finite sensor pose for column {column} (t = {time_s} s)")]
    NonFinitePose {
        /// Column index.
        column: u32,
        /// Query time, seconds.
        time_s: f64,
    },
    /// The scene gave an invalid dynamic solid (non-finite or negative size).
    #[error("scene returned invalid dynamic solid {index} (owner {owner}) at t = {time_s} s")]
    BadSolid {
        /// Index in the list of that time chunk.
        index: usize,
        /// Its owner.
        owner: u32,
        /// Query time, seconds.
        time_s: f64,
    },
}

/// Counters of one scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ScanStats {
    /// Rays cast (columns × beams).
    pub rays: u64,
    /// Points returned (hits within the range limits).
    pub returns: u64,
    /// Dynamic solids received, summed over chunks.
    pub dynamic_solids: u64,
    /// Dynamic bodies kept by the wedge culling, summed over chunks.
    pub dynamic_candidates: u64,
}

/// Buffers reused from frame to frame (no allocation in steady state).
#[derive(Debug, Default)]
pub struct ScanScratch {
    poses: Vec<ColumnPose>,
    chunks: Vec<Chunk>,
    beam_cos: Vec<f64>,
    beam_sin: Vec<f64>,
}

/// Read-only data shared by every chunk.
pub(crate) struct Shared<'a, C> {
    pub config: &'a LidarConfig,
    pub statics: &'a C,
    pub poses: &'a [ColumnPose],
    pub beam_cos: &'a [f64],
    pub beam_sin: &'a [f64],
    pub noise_key: u64,
}

/// Scans one turn into `out` (sensor frame at each point's firing time; fields x, y, z,
/// intensity, ring, time_s, category; the others are cleared).
pub fn scan_frame<C, S>(
    config: &LidarConfig,
    statics: &C,
    scene: &S,
    frame: FrameRequest,
    out: &mut PointCloud,
    scratch: &mut ScanScratch,
) -> Result<ScanStats, ScanError>
where
    C: RayCaster + Sync,
    S: SceneAtTime + ?Sized,
{
    config.validate()?;
    let ScanScratch { poses, chunks, beam_cos, beam_sin } = scratch;
    beam_cos.clear();
    beam_sin.clear();
    for e in &config.elevations_deg {
        let (s, c) = e.to_radians().sin_cos();
        beam_sin.push(s);
        beam_cos.push(c);
    }
    poses.clear();
    for c in 0..config.columns {
        let rel = config.column_time_s(c);
        let time_s = frame.start_s + rel;
        let pose = ColumnPose::new(&scene.world_from_sensor(time_s), config.column_azimuth_rad(c), rel);
        if !pose.is_finite() {
            return Err(ScanError::NonFinitePose { column: c, time_s });
        }
        poses.push(pose);
    }
    let m = config.dynamic_chunks as usize;
    if chunks.len() < m {
        chunks.resize_with(m, Chunk::default);
    }
    let mut stats = ScanStats { rays: config.columns as u64 * config.beams() as u64, ..Default::default() };
    for (k, chunk) in chunks[..m].iter_mut().enumerate() {
        let (c0, c1) = config.chunk_columns(k as u32);
        let time_s = frame.start_s + 0.5 * (config.column_time_s(c0) + config.column_time_s(c1 - 1));
        chunk.load(scene, time_s, c0, c1)?;
        stats.dynamic_solids += chunk.solids.len() as u64;
    }
    let shared = Shared { config, statics, poses, beam_cos, beam_sin, noise_key: frame.noise_key };
    chunks[..m].par_iter_mut().with_max_len(1).for_each(|chunk| chunk.cast(&shared));
    write_cloud(&chunks[..m], out);
    for chunk in &chunks[..m] {
        stats.dynamic_candidates += chunk.candidates.len() as u64;
    }
    stats.returns = out.len() as u64;
    Ok(stats)
}

/// Concatenates the chunks' points (chunk order = firing order) into `out`, reusing its
/// buffers.
fn write_cloud(chunks: &[Chunk], out: &mut PointCloud) {
    fn refill<T: Copy>(dst: &mut Vec<T>, chunks: &[Chunk], part: impl Fn(&Chunk) -> &[T]) {
        dst.clear();
        dst.reserve(chunks.iter().map(|c| part(c).len()).sum());
        for c in chunks {
            dst.extend_from_slice(part(c));
        }
    }
    refill(&mut out.x, chunks, |c| &c.points.x);
    refill(&mut out.y, chunks, |c| &c.points.y);
    refill(&mut out.z, chunks, |c| &c.points.z);
    refill(out.intensity.get_or_insert_with(Vec::new), chunks, |c| &c.points.intensity);
    refill(out.ring.get_or_insert_with(Vec::new), chunks, |c| &c.points.ring);
    refill(out.time_s.get_or_insert_with(Vec::new), chunks, |c| &c.points.time_s);
    refill(out.category.get_or_insert_with(Vec::new), chunks, |c| &c.points.category);
    out.label = None;
    out.normal = None;
    out.score = None;
}

/// Return intensity model, 0–255: `255 · ρ(category) · |cos θ| · exp(−r / 60 m)`, with
/// θ the incidence angle between the beam and the surface normal and ρ a nominal diffuse
/// reflectivity per category (ground 0.30, wall 0.55, door 0.45, table 0.40, chair 0.35,
/// people 0.25). A Lambertian surface seen by a range-compensated sensor (Velodyne
/// reports calibrated reflectivity), with a mild atmospheric/defocus loss; chosen for
/// plausibility, not fitted to data.
pub fn intensity(category: SimCategory, cos_incidence: f64, range_m: f64) -> f32 {
    let rho = match category {
        SimCategory::Ground => 0.30,
        SimCategory::Wall => 0.55,
        SimCategory::Door => 0.45,
        SimCategory::Table => 0.40,
        SimCategory::Chair => 0.35,
        SimCategory::MovingPerson | SimCategory::StillPerson => 0.25,
    };
    (255.0 * rho * cos_incidence.abs().min(1.0) * (-range_m / 60.0).exp()) as f32
}

/// The bounding box and sphere of one body (a run of same-owner dynamic solids).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Group {
    pub start: u32,
    pub end: u32,
    pub bounds: Aabb,
}
