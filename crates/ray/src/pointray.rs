//! [`PointRay`]: one lidar frame at a time, hits and free-space frustums update an
//! [`Occupancy`] (paper §III-B, eq. 2; reference `slam-ray-teb.md` §2).

use crate::angles::{Spherical, fast_atan2};
use crate::frustum::SliceGrid;
use crate::map_index::MapIndex;
use crate::{MapSearch, MarginRule, Occupancy, PointRayConfig, RayError, RingModel};
use foresee_core::pose::pose_is_finite;
use foresee_core::{Iso3, PointCloud, interpolate_pose};
use nalgebra::Point3;
use rayon::prelude::*;

/// Points closer than this to the sensor are treated as no-returns and ignored, metres.
const MIN_FRAME_RANGE_M: f32 = 1e-3;

/// What one [`PointRay::update`] did (for logs and benchmarks).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// Frame points used (finite, away from the sensor origin).
    pub frame_points: usize,
    /// Map points hit (occupied) in this frame.
    pub hit_map_points: usize,
    /// Map points projected into at least one slice.
    pub tested_map_points: usize,
    /// Map points seen as free space in this frame.
    pub freed_map_points: usize,
    /// Tiles whose points were projected.
    pub tiles: usize,
}

/// PointRay on one map: the map index plus scratch buffers reused across frames. The counts
/// live in the caller's [`Occupancy`].
#[derive(Debug)]
pub struct PointRay {
    config: PointRayConfig,
    index: MapIndex,
    rings: Option<RingModel>,
    cos_alpha_max: f32,
    cos_beta_min: f32,
    paper_margin: f32,
    frame_counter: u32,
    hit_stamp: Vec<u32>,
    marks: Vec<u64>,
    touched: Vec<u32>,
    grids: Vec<SliceGrid>,
    order: Vec<u32>,
    slice_start: Vec<usize>,
    world: Vec<[f32; 3]>,
    sph: Vec<Spherical>,
    rows: Vec<Option<u16>>,
    voxels: Vec<[i32; 3]>,
    scratch_t: Vec<f32>,
}

/// A pose callback linearly interpolating (eq. 1) between `world_from_sensor_0` at frame time
/// `t0_s` and `world_from_sensor_1` at `t1_s` (extrapolating outside).
pub fn interpolated_poses(
    world_from_sensor_0: Iso3,
    t0_s: f32,
    world_from_sensor_1: Iso3,
    t1_s: f32,
) -> impl Fn(f32) -> Iso3 + Sync {
    move |t: f32| {
        let span = f64::from(t1_s) - f64::from(t0_s);
        if span.abs() < 1e-12 {
            world_from_sensor_1
        } else {
            interpolate_pose(&world_from_sensor_0, &world_from_sensor_1, (f64::from(t) - f64::from(t0_s)) / span)
        }
    }
}

impl PointRay {
    /// Indexes a map given as positions and normals (map frame) with voxel size `voxel_dl`
    /// (metres, e.g. 0.03, reference `map_dl`). Normals are normalised; a zero normal never
    /// passes cond_B (its point is never freed).
    pub fn new(
        config: PointRayConfig,
        map_points: &[[f32; 3]],
        map_normals: &[[f32; 3]],
        voxel_dl: f32,
    ) -> Result<PointRay, RayError> {
        config.validate()?;
        if map_points.is_empty() {
            return Err(RayError::EmptyMap);
        }
        if map_normals.len() != map_points.len() {
            return Err(RayError::Length { what: "map_normals", got: map_normals.len(), expected: map_points.len() });
        }
        if map_points.len() >= u32::MAX as usize {
            return Err(RayError::Length {
                what: "map_points",
                got: map_points.len(),
                expected: u32::MAX as usize - 1,
            });
        }
        if !(voxel_dl.is_finite() && voxel_dl > 0.0) {
            return Err(RayError::Config { field: "voxel_dl", value: voxel_dl.to_string(), reason: "must be > 0" });
        }
        let limit = voxel_dl * (1u32 << 29) as f32;
        if let Some(index) = map_points.iter().position(|p| p.iter().any(|v| !v.is_finite() || v.abs() > limit)) {
            return Err(RayError::NonFiniteMap { what: "point", index });
        }
        if let Some(index) = map_normals.iter().position(|n| n.iter().any(|v| !v.is_finite())) {
            return Err(RayError::NonFiniteMap { what: "normal", index });
        }
        let normals: Vec<[f32; 3]> = map_normals
            .iter()
            .map(|n| {
                let norm = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                if norm > 1e-12 { n.map(|v| v / norm) } else { [0.0; 3] }
            })
            .collect();
        let index = MapIndex::build(map_points, &normals, voxel_dl, config.tile_voxels)?;
        let n_tiles = index.n_tiles();
        let paper_margin = (config.theta_res_deg.max(config.phi_res_deg).to_radians() / 2.0) as f32;
        Ok(PointRay {
            cos_alpha_max: config.alpha_max_rad.cos() as f32,
            cos_beta_min: config.beta_min_rad.cos() as f32,
            paper_margin,
            grids: vec![SliceGrid::default(); config.n_slices],
            hit_stamp: vec![0; index.len()],
            marks: vec![0; n_tiles],
            index,
            config,
            rings: None,
            frame_counter: 0,
            touched: Vec::new(),
            order: Vec::new(),
            slice_start: Vec::new(),
            world: Vec::new(),
            sph: Vec::new(),
            rows: Vec::new(),
            voxels: Vec::new(),
            scratch_t: Vec::new(),
        })
    }

    /// Uses known ring elevations instead of deriving them from the first frame.
    pub fn with_rings(mut self, rings: RingModel) -> PointRay {
        self.rings = Some(rings);
        self
    }

    /// The ring model in use (`None` before the first frame unless given).
    pub fn rings(&self) -> Option<&RingModel> {
        self.rings.as_ref()
    }

    /// The configuration.
    pub fn config(&self) -> &PointRayConfig {
        &self.config
    }

    /// Number of map points.
    pub fn map_len(&self) -> usize {
        self.index.len()
    }

    /// Zero counts aligned with this map.
    pub fn new_occupancy(&self) -> Occupancy {
        Occupancy::new(self.index.len())
    }

    /// Processes one frame. `frame` is in the sensor frame, each point at its own time
    /// (`time_s`, seconds relative to the stamp; absent = 0); `world_from_sensor_at(t)` gives the
    /// sensor pose in the map frame at frame time `t` (see [`interpolated_poses`]).
    ///
    /// (a) Map points in voxels within `hit_adjacency_voxels` of a voxel holding a frame point:
    /// `n += 1, o += 1`. (b) The frame is cut into `n_slices` time slices (by azimuth when it has
    /// no time spread), each with the pose at its median time and a frustum grid; every other
    /// map point of the tiles the slice's frustums cross is projected, and `n += 1` once if it
    /// lies in free space of some slice: cond_A and cond_B of eq. 2.
    pub fn update(
        &mut self,
        occupancy: &mut Occupancy,
        frame: &PointCloud,
        world_from_sensor_at: &(dyn Fn(f32) -> Iso3 + Sync),
    ) -> Result<FrameStats, RayError> {
        if occupancy.seen.len() != self.index.len() || occupancy.occupied.len() != self.index.len() {
            let got = occupancy.seen.len().min(occupancy.occupied.len());
            return Err(RayError::Length { what: "occupancy", got, expected: self.index.len() });
        }
        validate_frame(frame)?;
        if frame.is_empty() {
            return Ok(FrameStats::default());
        }
        if self.rings.is_none() {
            let res = self.config.theta_res_deg.to_radians() as f32;
            self.rings = Some(RingModel::from_frame(frame, self.config.ring_gap_rad as f32, res)?);
        }
        self.slice_frame(frame);
        self.project_slices(frame, world_from_sensor_at)?;
        let frame_points = self.world.iter().filter(|w| w[0].is_finite()).count();
        let hit_map_points = self.update_hits(occupancy);
        self.mark_tiles();
        let (tested_map_points, freed_map_points) = self.update_free(occupancy);
        let stats =
            FrameStats { frame_points, hit_map_points, tested_map_points, freed_map_points, tiles: self.touched.len() };
        for &t in &self.touched {
            self.marks[t as usize] = 0;
        }
        self.touched.clear();
        Ok(stats)
    }

    /// Assigns points to slices and sorts them by slice (stable counting sort into `order`).
    fn slice_frame(&mut self, frame: &PointCloud) {
        let ns = self.config.n_slices;
        let n = frame.len();
        let times = frame.time_s.as_deref();
        let (tmin, tmax) =
            times.map_or((0.0, 0.0), |t| t.iter().fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v))));
        let by_time = tmax - tmin > 1e-6;
        let slice_of = |i: usize| -> usize {
            let u = match times {
                Some(t) if by_time => (t[i] - tmin) / (tmax - tmin),
                _ => (fast_atan2(frame.y[i], frame.x[i]) + std::f32::consts::PI) / std::f32::consts::TAU,
            };
            ((u * ns as f32).floor().max(0.0) as usize).min(ns - 1)
        };
        self.slice_start.clear();
        self.slice_start.resize(ns + 1, 0);
        for i in 0..n {
            self.slice_start[slice_of(i) + 1] += 1;
        }
        for s in 0..ns {
            self.slice_start[s + 1] += self.slice_start[s];
        }
        let mut next = self.slice_start.clone();
        self.order.clear();
        self.order.resize(n, 0);
        for i in 0..n {
            let s = slice_of(i);
            self.order[next[s]] = i as u32;
            next[s] += 1;
        }
    }

    /// Per slice (in parallel): the median-time pose, the map-frame points and the frustum grid.
    fn project_slices(&mut self, frame: &PointCloud, pose_at: &(dyn Fn(f32) -> Iso3 + Sync)) -> Result<(), RayError> {
        let n = frame.len();
        let ns = self.config.n_slices;
        let times = frame.time_s.as_deref();
        // Median pose of each slice (paper §III-B "the median pose of each slice").
        for s in 0..ns {
            let idx = &self.order[self.slice_start[s]..self.slice_start[s + 1]];
            let t_med = match times {
                Some(t) if !idx.is_empty() => {
                    self.scratch_t.clear();
                    self.scratch_t.extend(idx.iter().map(|&i| t[i as usize]));
                    let mid = self.scratch_t.len() / 2;
                    *self.scratch_t.select_nth_unstable_by(mid, f32::total_cmp).1
                }
                _ => 0.0,
            };
            let pose = pose_at(t_med);
            if !pose_is_finite(&pose) {
                return Err(RayError::NonFinitePose { time_s: t_med });
            }
            let r = pose.rotation.to_rotation_matrix();
            let grid = &mut self.grids[s];
            grid.rot_t = [0, 1, 2].map(|row| [0, 1, 2].map(|col| r[(col, row)] as f32));
            let o = pose.translation.vector;
            grid.origin = [o.x as f32, o.y as f32, o.z as f32];
        }
        self.world.clear();
        self.world.resize(n, [0.0; 3]);
        self.sph.clear();
        self.sph.resize(n, Spherical { range_m: 0.0, elevation: 0.0, azimuth: 0.0 });
        self.rows.clear();
        self.rows.resize(n, None);
        let rings = self.rings.as_ref().ok_or(RayError::Rings { reason: "no ring model" })?;
        let phi_res = self.config.phi_res_deg.to_radians() as f32;
        let bounds = &self.slice_start;
        let mut world = split_by(&mut self.world, bounds);
        let mut sph = split_by(&mut self.sph, bounds);
        let mut rows = split_by(&mut self.rows, bounds);
        let tasks: Vec<_> = self
            .grids
            .iter_mut()
            .zip(world.drain(..))
            .zip(sph.drain(..))
            .zip(rows.drain(..))
            .enumerate()
            .map(|(s, (((g, w), q), r))| (g, w, q, r, &self.order[bounds[s]..bounds[s + 1]]))
            .collect();
        let errors: Vec<Option<RayError>> = tasks
            .into_par_iter()
            .map(|(grid, world, sph, rows, idx)| {
                let mut last_t = f32::NAN;
                let mut pose = Iso3::identity();
                for (k, &i) in idx.iter().enumerate() {
                    let i = i as usize;
                    let t = times.map_or(0.0, |t| t[i]);
                    if t != last_t {
                        pose = pose_at(t);
                        if !pose_is_finite(&pose) {
                            return Some(RayError::NonFinitePose { time_s: t });
                        }
                        last_t = t;
                    }
                    let (x, y, z) = (frame.x[i], frame.y[i], frame.z[i]);
                    if x * x + y * y + z * z < MIN_FRAME_RANGE_M * MIN_FRAME_RANGE_M {
                        world[k] = [f32::NAN; 3];
                        continue;
                    }
                    let p = pose * Point3::new(f64::from(x), f64::from(y), f64::from(z));
                    world[k] = [p.x as f32, p.y as f32, p.z as f32];
                    let q = Spherical::of(grid.to_sensor(world[k]));
                    sph[k] = q;
                    rows[k] = rings.ring_of(q.elevation).map(|r| r as u16);
                }
                grid.fill(sph, rows, rings.len(), phi_res);
                None
            })
            .collect();
        match errors.into_iter().flatten().next() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Step (a): occupied voxels and their neighbours. Returns the number of map points hit.
    fn update_hits(&mut self, occupancy: &mut Occupancy) -> usize {
        self.voxels.clear();
        let index = &self.index;
        self.voxels.extend(self.world.iter().filter(|w| w[0].is_finite()).map(|&w| index.voxel_of(w)));
        self.voxels.sort_unstable();
        self.voxels.dedup();
        let k = self.config.hit_adjacency_voxels as i32;
        let hits: Vec<Vec<u32>> = self
            .voxels
            .par_chunks(2048)
            .map(|chunk| {
                let mut out = Vec::new();
                for &v in chunk {
                    index.for_each_near_voxel(v, k, |j| out.push(j as u32));
                }
                out
            })
            .collect();
        self.frame_counter = self.frame_counter.wrapping_add(1);
        if self.frame_counter == 0 {
            self.hit_stamp.iter_mut().for_each(|s| *s = 0);
            self.frame_counter = 1;
        }
        let fc = self.frame_counter;
        let mut count = 0;
        for &j in hits.iter().flatten() {
            let j = j as usize;
            if self.hit_stamp[j] != fc {
                self.hit_stamp[j] = fc;
                let o = index.orig[j] as usize;
                occupancy.seen[o] += 1;
                occupancy.occupied[o] += 1;
                count += 1;
            }
        }
        count
    }

    /// Marks, per tile, the slices whose frustums may reach it (`marks`, `touched`).
    fn mark_tiles(&mut self) {
        let ns = self.config.n_slices;
        if self.config.search == MapSearch::Exhaustive {
            let all = self.grids.iter().enumerate().filter(|(_, g)| g.n_cols > 0).fold(0u64, |m, (s, _)| m | (1 << s));
            for t in 0..self.index.n_tiles() {
                self.marks[t] = all;
                self.touched.push(t as u32);
            }
            return;
        }
        let side = self.index.dl * self.index.tile_voxels as f32;
        let pad = 2.0 * self.index.dl;
        let (marks, touched, index) = (&mut self.marks, &mut self.touched, &self.index);
        for (s, grid) in self.grids.iter().enumerate().take(ns) {
            if grid.n_cols == 0 {
                continue;
            }
            let bit = 1u64 << s;
            let mut mark = |t: u32| {
                let m = &mut marks[t as usize];
                if *m == 0 {
                    touched.push(t);
                }
                *m |= bit;
            };
            let o = [grid.origin[0], grid.origin[1]];
            // Map-frame xy direction of sensor azimuth `phi` (level part of the sensor ray).
            let dir = |phi: f32| {
                let d = [phi.cos(), phi.sin(), 0.0];
                let w = [0, 1].map(|a| grid.rot_t[0][a] * d[0] + grid.rot_t[1][a] * d[1]);
                let norm = (w[0] * w[0] + w[1] * w[1]).sqrt().max(1e-6);
                [w[0] / norm, w[1] / norm]
            };
            let reach = &grid.col_reach;
            let edge_phi = |e: f32| grid.phi_centre + grid.phi_lo + e * grid.phi_res;
            let mut prev_end: Option<[f32; 2]> = None;
            for e in 0..=grid.n_cols {
                let left = if e > 0 { reach[e - 1] } else { 0.0 };
                let right = if e < grid.n_cols { reach[e] } else { 0.0 };
                let len = left.max(right);
                if len <= 0.0 {
                    prev_end = None;
                    continue;
                }
                let d = dir(edge_phi(e as f32));
                let end = [o[0] + (len + pad) * d[0], o[1] + (len + pad) * d[1]];
                index.walk_segment(o, end, &mut mark);
                if let Some(pe) = prev_end {
                    index.walk_segment(pe, end, &mut mark);
                }
                prev_end = Some(end);
                // Far columns wider than half a tile: interior rays so no tile hides inside.
                if right > 0.0 {
                    let sub = ((right + pad) * grid.phi_res / (0.5 * side)).ceil() as usize;
                    for k in 1..sub {
                        let d = dir(edge_phi(e as f32 + k as f32 / sub as f32));
                        let end = [o[0] + (right + pad) * d[0], o[1] + (right + pad) * d[1]];
                        index.walk_segment(o, end, &mut mark);
                    }
                }
            }
        }
    }

    /// Step (b): free-space test of every non-hit map point of the marked tiles.
    /// Returns (tested, freed).
    fn update_free(&mut self, occupancy: &mut Occupancy) -> (usize, usize) {
        self.touched.sort_unstable();
        let fc = self.frame_counter;
        let ctx = FreeTest {
            index: &self.index,
            grids: &self.grids,
            rings: match self.rings.as_ref() {
                Some(r) => r,
                None => return (0, 0),
            },
            config: &self.config,
            cos_alpha_max: self.cos_alpha_max,
            cos_beta_min: self.cos_beta_min,
            paper_margin: self.paper_margin,
        };
        let (hit_stamp, marks) = (&self.hit_stamp, &self.marks);
        let results: Vec<(Vec<u32>, usize)> = self
            .touched
            .par_iter()
            .fold(
                || (Vec::new(), 0usize),
                |(mut freed, mut tested), &tile| {
                    let mask = marks[tile as usize];
                    for j in ctx.index.tile_range(tile) {
                        if hit_stamp[j] == fc {
                            continue;
                        }
                        tested += 1;
                        if ctx.is_free(j, mask) {
                            freed.push(j as u32);
                        }
                    }
                    (freed, tested)
                },
            )
            .collect();
        let mut tested = 0;
        let mut freed = 0;
        for (list, t) in &results {
            tested += t;
            freed += list.len();
            for &j in list {
                occupancy.seen[self.index.orig[j as usize] as usize] += 1;
            }
        }
        (tested, freed)
    }
}

/// Everything the free-space test reads.
struct FreeTest<'a> {
    index: &'a MapIndex,
    grids: &'a [SliceGrid],
    rings: &'a RingModel,
    config: &'a PointRayConfig,
    cos_alpha_max: f32,
    cos_beta_min: f32,
    paper_margin: f32,
}

impl FreeTest<'_> {
    /// True if map point `j` is in the free space of one of the slices of `mask`.
    #[inline]
    fn is_free(&self, j: usize, mut mask: u64) -> bool {
        let p = self.index.pos[j];
        let n = self.index.nrm[j];
        let min_r = self.config.min_free_range_voxels as f32 * self.index.dl;
        while mask != 0 {
            let s = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            let grid = &self.grids[s];
            let q = grid.to_sensor(p);
            let r2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
            if r2 >= grid.reach * grid.reach || r2 <= min_r * min_r || !grid.may_contain(q) {
                continue;
            }
            // Azimuth first: the column's reach rejects most points lying behind the scan.
            let Some(col) = grid.column_of(fast_atan2(q[1], q[0])) else { continue };
            let reach = grid.col_reach[col];
            if r2 >= reach * reach {
                continue;
            }
            let range = r2.sqrt();
            let Some(row) = self.rings.ring_of(fast_atan2(q[2], (q[0] * q[0] + q[1] * q[1]).sqrt())) else { continue };
            let r0 = grid.ranges[row * grid.n_cols + col];
            if r0.is_finite() && cond_a(range, r0, self.margin(r0, row)) && self.cond_b(p, n, grid, range) {
                return true;
            }
        }
        false
    }

    /// `margin(ρ0)` of cond_A ([`MarginRule`]).
    #[inline]
    fn margin(&self, r0: f32, row: usize) -> f32 {
        match self.config.margin {
            MarginRule::Paper => r0 * self.paper_margin,
            MarginRule::Cbn => 2.0 * self.index.dl.max(r0 * self.rings.d_theta(row)),
        }
    }

    /// cond_B of eq. 2 with the map-frame vertical and the ray from the slice origin.
    #[inline]
    fn cond_b(&self, p: [f32; 3], n: [f32; 3], grid: &SliceGrid, range: f32) -> bool {
        let ray = [p[0] - grid.origin[0], p[1] - grid.origin[1], p[2] - grid.origin[2]];
        let cos_incidence = (ray[0] * n[0] + ray[1] * n[1] + ray[2] * n[2]).abs() / range;
        cond_b(n[2], cos_incidence, self.cos_beta_min, self.cos_alpha_max)
    }
}

/// cond_A of eq. 2: the point is closer than the frustum range minus the margin.
#[inline]
pub fn cond_a(range_m: f32, frustum_range_m: f32, margin_m: f32) -> bool {
    range_m < frustum_range_m - margin_m
}

/// cond_B of eq. 2: `|n_z| > cos β_min` OR `α < α_max`, with `cos α = |ray·n|/ρ` given as
/// `cos_incidence` and the thresholds given by their cosines.
#[inline]
pub fn cond_b(normal_z: f32, cos_incidence: f32, cos_beta_min: f32, cos_alpha_max: f32) -> bool {
    normal_z.abs() > cos_beta_min || cos_incidence > cos_alpha_max
}

/// Checks a frame's field lengths and that coordinates and times are finite.
fn validate_frame(frame: &PointCloud) -> Result<(), RayError> {
    let n = frame.x.len();
    let check = |field: &'static str, got: usize| {
        if got == n { Ok(()) } else { Err(RayError::FrameField { field, got, expected: n }) }
    };
    check("y", frame.y.len())?;
    check("z", frame.z.len())?;
    if let Some(t) = &frame.time_s {
        check("time", t.len())?;
        if let Some(index) = t.iter().position(|v| !v.is_finite()) {
            return Err(RayError::NonFiniteFrame { what: "time", index });
        }
    }
    if let Some(r) = &frame.ring {
        check("ring", r.len())?;
    }
    if let Some(index) = (0..n).find(|&i| !(frame.x[i].is_finite() && frame.y[i].is_finite() && frame.z[i].is_finite()))
    {
        return Err(RayError::NonFiniteFrame { what: "coordinate", index });
    }
    Ok(())
}

/// Splits `v` into the consecutive chunks `bounds[s]..bounds[s+1]`.
fn split_by<'a, T>(mut v: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (head, tail) = v.split_at_mut(w[1] - w[0]);
        out.push(head);
        v = tail;
    }
    out
}
