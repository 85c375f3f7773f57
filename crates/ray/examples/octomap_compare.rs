//! PointRay throughput on a recorded session, the Rust half of the side-by-side with OctoMap
//! (`scripts/octomap_bench/run.sh`, which also runs the C++ harness on the same frames).
//!
//! `cargo run --release -p foresee-ray --example octomap_compare -- <run_dir> <map.ply>
//!  [--frames N] [--threads 1,2] [--repeats R] [--export FILE]`
//!
//! `<run_dir>` is a recorded session (`runs/<name>`: `velodyne_frames/*.ply` in the sensor frame,
//! `gt_pose.ply` = `map_from_base_link`, `sim/session.toml` with `[lidar] mount_height_m`);
//! `<map.ply>` a point map with normals (`foresee slam ... --mode map`). The frames are loaded
//! once; only `PointRay::update` is timed (best of `R` passes over the frames, each pass from
//! zero counts). `--export` writes the same points, in the world frame at each point's time, and
//! one sensor origin per frame (the pose at the middle of the sweep) for the OctoMap harness:
//!
//! ```text
//! b"FSRAYOB1", u32 frames, then per frame: f64 origin[3], u32 n, f32 xyz[n][3]   (little-endian)
//! ```
//!
//! Every output line starting with `RESULT` is parsed by the script.

use foresee_core::{Iso3, PointCloud, Stamp, Trajectory, interpolate_pose};
use foresee_ray::{PointRay, PointRayConfig, interpolated_poses};
use nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion};
use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Same threshold as PointRay's no-return filter, metres.
const MIN_RANGE_M: f32 = 1e-3;

/// The Jackal's base_link → velodyne height when the session has no `mount_height_m`, metres.
const DEFAULT_MOUNT_HEIGHT_M: f64 = 0.5767;

type AnyError = Box<dyn std::error::Error + Send + Sync>;

/// One element of a PLY file, every scalar property as an `f64` column.
struct Element {
    name: String,
    count: usize,
    columns: Vec<(String, Vec<f64>)>,
}

impl Element {
    fn column(&self, name: &str) -> Result<&[f64], AnyError> {
        self.columns
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, c)| c.as_slice())
            .ok_or_else(|| format!("PLY element '{}' has no property '{name}'", self.name).into())
    }
}

/// Size in bytes of a PLY scalar type.
fn ply_type_size(ty: &str) -> Option<usize> {
    Some(match ty {
        "char" | "int8" | "uchar" | "uint8" => 1,
        "short" | "int16" | "ushort" | "uint16" => 2,
        "int" | "int32" | "uint" | "uint32" | "float" | "float32" => 4,
        "double" | "float64" => 8,
        _ => return None,
    })
}

fn ply_value(ty: &str, b: &[u8]) -> f64 {
    match ty {
        "char" | "int8" => f64::from(b[0] as i8),
        "uchar" | "uint8" => f64::from(b[0]),
        "short" | "int16" => f64::from(i16::from_le_bytes([b[0], b[1]])),
        "ushort" | "uint16" => f64::from(u16::from_le_bytes([b[0], b[1]])),
        "int" | "int32" => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        "uint" | "uint32" => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        "float" | "float32" => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        _ => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
    }
}

/// Reads a binary little-endian PLY with scalar properties only.
fn read_ply(path: &Path) -> Result<Vec<Element>, AnyError> {
    let mut bytes = Vec::new();
    File::open(path).and_then(|mut f| f.read_to_end(&mut bytes)).map_err(|e| format!("{}: {e}", path.display()))?;
    let marker = b"end_header\n";
    let end = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .ok_or_else(|| format!("{}: no end_header", path.display()))?
        + marker.len();
    let header = std::str::from_utf8(&bytes[..end])?;
    // (name, count, [(type, property)]) per element.
    type Header = (String, usize, Vec<(String, String)>);
    let mut elements: Vec<Header> = Vec::new();
    for line in header.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["format", fmt, _] if *fmt != "binary_little_endian" => {
                return Err(format!("{}: format {fmt} is not supported", path.display()).into());
            }
            ["element", name, count] => elements.push((name.to_string(), count.parse()?, Vec::new())),
            ["property", "list", ..] => return Err(format!("{}: list properties unsupported", path.display()).into()),
            ["property", ty, name] => {
                ply_type_size(ty).ok_or_else(|| format!("{}: unknown type {ty}", path.display()))?;
                let e = elements.last_mut().ok_or_else(|| format!("{}: property before element", path.display()))?;
                e.2.push((ty.to_string(), name.to_string()));
            }
            _ => {}
        }
    }
    let mut offset = end;
    let mut out = Vec::with_capacity(elements.len());
    for (name, count, props) in elements {
        let sizes: Vec<usize> = props.iter().filter_map(|(ty, _)| ply_type_size(ty)).collect();
        let stride: usize = sizes.iter().sum();
        let data = bytes
            .get(offset..offset + stride * count)
            .ok_or_else(|| format!("{}: element {name} is truncated", path.display()))?;
        offset += stride * count;
        let mut columns: Vec<(String, Vec<f64>)> =
            props.iter().map(|(_, n)| (n.clone(), Vec::with_capacity(count))).collect();
        for row in data.chunks_exact(stride.max(1)).take(count) {
            let mut at = 0;
            for (k, (ty, _)) in props.iter().enumerate() {
                columns[k].1.push(ply_value(ty, &row[at..at + sizes[k]]));
                at += sizes[k];
            }
        }
        out.push(Element { name, count, columns });
    }
    Ok(out)
}

fn first_element(path: &Path) -> Result<Element, AnyError> {
    read_ply(path)?.into_iter().next().ok_or_else(|| format!("{}: no element", path.display()).into())
}

/// `[lidar] mount_height_m` of `sim/session.toml` (a line scan, enough for the recorder's file).
fn mount_height(run_dir: &Path) -> f64 {
    let text = std::fs::read_to_string(run_dir.join("sim/session.toml")).unwrap_or_default();
    let mut in_lidar = false;
    for line in text.lines().map(str::trim) {
        if line.starts_with('[') {
            in_lidar = line == "[lidar]";
        } else if in_lidar
            && let Some(v) = line.strip_prefix("mount_height_m")
            && let Some(Ok(h)) = v.trim().strip_prefix('=').map(|s| s.trim().parse::<f64>())
        {
            return h;
        }
    }
    DEFAULT_MOUNT_HEIGHT_M
}

/// `world_from_sensor` at the ground-truth stamps.
fn sensor_trajectory(run_dir: &Path) -> Result<Trajectory, AnyError> {
    let e = first_element(&run_dir.join("gt_pose.ply"))?;
    let base_from_sensor =
        Iso3::from_parts(Translation3::new(0.0, 0.0, mount_height(run_dir)), UnitQuaternion::identity());
    let c = |n: &str| e.column(n);
    let (px, py, pz, qx, qy, qz, qw, t) =
        (c("pos_x")?, c("pos_y")?, c("pos_z")?, c("rot_x")?, c("rot_y")?, c("rot_z")?, c("rot_w")?, c("time")?);
    let poses = (0..e.count)
        .map(|i| {
            let q = UnitQuaternion::from_quaternion(Quaternion::new(qw[i], qx[i], qy[i], qz[i]));
            Iso3::from_parts(Translation3::new(px[i], py[i], pz[i]), q) * base_from_sensor
        })
        .collect();
    Ok(Trajectory::new(t.iter().map(|&s| Stamp::from_secs_f64(s)).collect(), poses)?)
}

/// The trajectory at `s`, extrapolated from the two end samples outside its span.
fn pose_at(traj: &Trajectory, s: Stamp) -> Option<Iso3> {
    traj.at(s).or_else(|| {
        let (st, n) = (traj.stamps(), traj.len());
        if n < 2 {
            return traj.poses().last().copied();
        }
        let (a, b) = if s < st[0] { (0, 1) } else { (n - 2, n - 1) };
        Some(interpolate_pose(&traj.poses()[a], &traj.poses()[b], s.seconds_since(st[a]) / st[b].seconds_since(st[a])))
    })
}

/// A frame with its poses at the earliest and latest point times.
struct Frame {
    cloud: PointCloud,
    t_min: f32,
    t_max: f32,
    start: Iso3,
    end: Iso3,
}

fn load_frames(run_dir: &Path, traj: &Trajectory, limit: usize) -> Result<Vec<Frame>, AnyError> {
    let dir = run_dir.join("velodyne_frames");
    let mut files: Vec<(Stamp, PathBuf)> = std::fs::read_dir(&dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ply"))
        .filter_map(|p| p.file_stem().and_then(|s| s.to_str()?.parse::<Stamp>().ok()).map(|s| (s, p)))
        .collect();
    files.sort_by_key(|(s, _)| *s);
    files.truncate(limit);
    let mut frames = Vec::with_capacity(files.len());
    for (stamp, path) in files {
        let e = first_element(&path)?;
        let f32s = |n: &str| e.column(n).map(|c| c.iter().map(|&v| v as f32).collect::<Vec<f32>>());
        let mut cloud = PointCloud { x: f32s("x")?, y: f32s("y")?, z: f32s("z")?, ..Default::default() };
        cloud.time_s = f32s("time").ok();
        cloud.ring = e.column("ring").ok().map(|r| r.iter().map(|&v| v as u16).collect());
        let (t_min, t_max) = match cloud.time_s.as_deref() {
            Some(t) if !t.is_empty() => t.iter().fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v))),
            _ => (0.0, 0.0),
        };
        let at =
            |dt: f32| pose_at(traj, stamp.offset(f64::from(dt))).ok_or_else(|| format!("{}: no pose", path.display()));
        frames.push(Frame { start: at(t_min)?, end: at(t_max)?, t_min, t_max, cloud });
    }
    Ok(frames)
}

/// Writes the frames in the world frame (see the module doc); returns the number of points.
fn export(frames: &[Frame], path: &Path) -> Result<usize, AnyError> {
    let mut w = BufWriter::new(File::create(path).map_err(|e| format!("{}: {e}", path.display()))?);
    w.write_all(b"FSRAYOB1")?;
    w.write_all(&(frames.len() as u32).to_le_bytes())?;
    let mut total = 0;
    for f in frames {
        let pose = interpolated_poses(f.start, f.t_min, f.end, f.t_max);
        let c = &f.cloud;
        let mut pts = Vec::with_capacity(c.len());
        for i in 0..c.len() {
            let (x, y, z) = (c.x[i], c.y[i], c.z[i]);
            if !(x.is_finite() && y.is_finite() && z.is_finite()) || x * x + y * y + z * z < MIN_RANGE_M * MIN_RANGE_M {
                continue;
            }
            let t = c.time_s.as_deref().map_or(0.0, |t| t[i]);
            let p = pose(t) * Point3::new(f64::from(x), f64::from(y), f64::from(z));
            pts.push([p.x as f32, p.y as f32, p.z as f32]);
        }
        let origin = pose(0.5 * (f.t_min + f.t_max)).translation.vector;
        for v in [origin.x, origin.y, origin.z] {
            w.write_all(&v.to_le_bytes())?;
        }
        w.write_all(&(pts.len() as u32).to_le_bytes())?;
        for p in &pts {
            for v in p {
                w.write_all(&v.to_le_bytes())?;
            }
        }
        total += pts.len();
    }
    w.flush()?;
    Ok(total)
}

fn main() -> Result<(), AnyError> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let positional: Vec<&String> = args
        .iter()
        .enumerate()
        .filter(|(i, a)| !a.starts_with("--") && (*i == 0 || !args[*i - 1].starts_with("--")))
        .map(|(_, a)| a)
        .collect();
    let [run_dir, map_path] = positional[..] else {
        return Err(
            "usage: octomap_compare <run_dir> <map.ply> [--frames N] [--threads 1,2] [--repeats R] [--export FILE]"
                .into(),
        );
    };
    let (run_dir, map_path) = (Path::new(run_dir), Path::new(map_path));
    let limit = flag("--frames").map_or(Ok(usize::MAX), |s| s.parse())?;
    let repeats: usize = flag("--repeats").map_or(Ok(3), |s| s.parse())?;
    let threads: Vec<usize> =
        flag("--threads").unwrap_or_else(|| "1,2".into()).split(',').map(str::parse).collect::<Result<_, _>>()?;
    let dl: f32 = flag("--dl").map_or(Ok(0.03), |s| s.parse())?;

    let map = first_element(map_path)?;
    let xyz = |a: &str, b: &str, c: &str| -> Result<Vec<[f32; 3]>, AnyError> {
        let (a, b, c) = (map.column(a)?, map.column(b)?, map.column(c)?);
        Ok((0..map.count).map(|i| [a[i] as f32, b[i] as f32, c[i] as f32]).collect())
    };
    let (points, normals) = (xyz("x", "y", "z")?, xyz("nx", "ny", "nz")?);
    let traj = sensor_trajectory(run_dir)?;
    let frames = load_frames(run_dir, &traj, limit)?;
    let raw: usize = frames.iter().map(|f| f.cloud.len()).sum();
    println!(
        "session {}: {} frames, {raw} points ({:.0} per frame); map {}: {} points, voxel {dl} m",
        run_dir.display(),
        frames.len(),
        raw as f64 / frames.len().max(1) as f64,
        map_path.display(),
        points.len()
    );
    if let Some(out) = flag("--export") {
        let n = export(&frames, Path::new(&out))?;
        println!("RESULT export frames={} points={n} file={out}", frames.len());
    }
    for &k in &threads {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(k).build()?;
        let (best, used, build_s, hits, freed) =
            pool.install(|| -> Result<(f64, usize, f64, usize, usize), AnyError> {
                let (mut best, mut used, mut build_s, mut hits, mut freed) = (f64::INFINITY, 0, 0.0, 0, 0);
                for _ in 0..repeats.max(1) {
                    // A fresh PointRay per pass (index not timed; rings derived from the first frame).
                    let t_build = Instant::now();
                    let mut ray = PointRay::new(PointRayConfig::paper(), &points, &normals, dl)?;
                    build_s = t_build.elapsed().as_secs_f64();
                    let mut occ = ray.new_occupancy();
                    let (mut secs, mut n) = (0.0, 0);
                    (hits, freed) = (0, 0);
                    for f in &frames {
                        let pose = interpolated_poses(f.start, f.t_min, f.end, f.t_max);
                        let t = Instant::now();
                        let stats = ray.update(&mut occ, &f.cloud, &pose)?;
                        secs += t.elapsed().as_secs_f64();
                        n += stats.frame_points;
                        hits += stats.hit_map_points;
                        freed += stats.freed_map_points;
                    }
                    best = best.min(secs);
                    used = n;
                }
                Ok((best, used, build_s, hits, freed))
            })?;
        println!(
            "RESULT pointray threads={k} frames={} points={used} seconds={best:.4} pps={:.0} index_build_s={build_s:.3} \
             hit_map_points_per_frame={} freed_map_points_per_frame={}",
            frames.len(),
            used as f64 / best,
            hits / frames.len().max(1),
            freed / frames.len().max(1)
        );
    }
    Ok(())
}
