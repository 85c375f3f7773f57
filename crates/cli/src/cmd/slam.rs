//! `foresee slam …` and `foresee register …`: PointMap on sessions
//! ([`foresee_pipeline::slam_run`]) and cloud pairs.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use foresee_core::{Iso3, PointCloud};
use foresee_pipeline::slam_run::{SlamMode, SlamRun, run_slam};
use foresee_slam::{IcpStatus, NormalMethod, PointMapConfig, register_pair};
use nalgebra::{Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use serde_json::json;
use std::path::{Path, PathBuf};

/// What `slam` does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Localize + map update + loop closure, from an empty map.
    Slam,
    /// Localize on the prior map given with --map (the prior map is not modified; the map
    /// written is built from the aligned frames).
    Localize,
    /// No registration: build the map from the session's poses (gt_pose.ply, else loc_pose.ply).
    Map,
}

/// Named PointMap parameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    /// Table I: 3 cm map, 12 cm frame grid, 600 samples, 100 iterations, averaging of the last 5
    /// steps (the offline runs); the default of slam and map modes.
    Paper,
    /// Table I as the online localization node (no final averaging) with the approximate far
    /// neighbour search; the default of localize mode.
    Localize,
    /// The online ROS node: 6 cm map, 500 samples, 50 iterations.
    Online,
    /// The offline annotation run: 9 cm frame grid.
    Offline,
    /// Table I with a 0.3 m pairing distance instead of 2 m (faster; ours).
    Fast,
}

impl PresetArg {
    fn config(self) -> PointMapConfig {
        match self {
            PresetArg::Paper => PointMapConfig::paper(),
            PresetArg::Localize => PointMapConfig::localize(),
            PresetArg::Online => PointMapConfig::online(),
            PresetArg::Offline => PointMapConfig::offline_annotation(),
            PresetArg::Fast => PointMapConfig::fast(),
        }
    }
}

/// Arguments of `slam`.
#[derive(Debug, Args)]
pub struct SlamArgs {
    /// Dataset root.
    pub root: PathBuf,
    /// Session name.
    pub session: String,
    /// Prior map (PLY with x, y, z, nx, ny, nz and optionally scores) for localization.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Mode (default: localize with --map, slam without).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Output folder (default `<root>/slam_offline/<session>/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Initial base_link pose in the map frame for localization, `x,y,yaw` (m, m, rad).
    /// Default: the first loc_pose, else the first gt pose.
    #[arg(long, allow_hyphen_values = true)]
    pub init: Option<String>,
    /// Lidar height above base_link, m, when the session has no `sim/session.toml`
    /// (default: the Jackal's base_link → velodyne).
    #[arg(long, default_value_t = 0.5767)]
    pub mount_height: f64,
    /// Localize mode: do not build and write the map of the aligned frames (the secondary map;
    /// saves its update time per frame).
    #[arg(long)]
    pub no_map: bool,
    /// Parameter preset (default: `localize` in localize mode, `paper` otherwise).
    #[arg(long, value_enum)]
    pub preset: Option<PresetArg>,
    /// A TOML file with PointMap parameters (sections `preprocess`, `map`, `icp`,
    /// `loop_closure`), applied over the defaults; overrides --preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Do not use loc_pose.ply as odometry for the initial guess (constant velocity instead).
    #[arg(long)]
    pub no_odometry: bool,
    /// Disable loop closure in slam mode.
    #[arg(long)]
    pub no_loop_closure: bool,
    /// Process only the first N frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    #[command(flatten)]
    pub run: super::RunFlags,
}

/// Arguments of `register`.
#[derive(Debug, Args)]
#[command(long_about = "Registers SOURCE on TARGET with PointMap's point-to-plane ICP and prints the 4x4 transform \
                  target_from_source (it maps source points into the target's frame), its fitness and RMSE.\n\n\
                  Fitness = the fraction of the source's preprocessed points (12 cm grid subsample with a valid \
                  normal) whose nearest target point lies within --inlier-dist after the transform (1 = all \
                  source points overlap the target). RMSE = the RMS distance of those inlier points to their \
                  nearest target point, m.\n\n\
                  Normals: a target with nx, ny, nz (e.g. a map) keeps them; otherwise they are estimated on \
                  lidar rings (polar neighbourhoods) when the cloud has a ring or time field, else by k nearest \
                  neighbours. ICP starts from --init (default identity) and needs a start within about a metre \
                  and a few tens of degrees.")]
pub struct RegisterArgs {
    /// The cloud to move.
    pub source: PathBuf,
    /// The cloud to align it to.
    pub target: PathBuf,
    /// Initial target_from_source: 16 numbers row-major (spaces or commas), or a file holding them.
    #[arg(long, allow_hyphen_values = true)]
    pub init: Option<String>,
    /// Inlier distance for the fitness, m.
    #[arg(long, default_value_t = 0.1)]
    pub inlier_dist: f64,
    /// Force k-NN normals (for clouds with ring/time fields that are no longer in their sensor frame).
    #[arg(long)]
    pub knn: bool,
    /// Seed of the ICP sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print JSON: {"transform": [[4 rows of 4]], "fitness": …, "rmse": …, …}.
    #[arg(long)]
    pub json: bool,
}

pub(crate) fn parse_xy_yaw(s: &str) -> Result<Iso3> {
    let [x, y, yaw] = super::finite_numbers::<3>("--init", s, "x,y,yaw")?;
    Ok(Iso3::new(Vector3::new(x, y, 0.0), Vector3::new(0.0, 0.0, yaw)))
}

/// Runs `slam`.
pub fn slam(a: SlamArgs) -> Result<()> {
    let config = match (&a.config, a.preset) {
        (Some(p), _) => Some(foresee_io::config::load_toml::<PointMapConfig>(p)?),
        (None, Some(preset)) => Some(preset.config()),
        (None, None) => None,
    };
    let run = SlamRun {
        root: a.root,
        session: a.session,
        mode: a.mode.map(|m| match m {
            ModeArg::Slam => SlamMode::Slam,
            ModeArg::Localize => SlamMode::Localize,
            ModeArg::Map => SlamMode::Map,
        }),
        map: a.map,
        out: a.out,
        init: a.init.as_deref().map(parse_xy_yaw).transpose()?,
        mount_height_m: a.mount_height,
        no_map: a.no_map,
        config,
        no_odometry: a.no_odometry,
        no_loop_closure: a.no_loop_closure,
        max_frames: a.max_frames,
        seed: a.run.seed,
    };
    let quiet = a.run.hide_bars();
    let outcome = run_slam(&run, &crate::progress::Bars::new(quiet))?;
    if a.run.json {
        println!("{}", serde_json::to_string_pretty(&outcome.json())?);
    } else {
        for f in &outcome.flagged {
            println!("flagged {:.6}: {}", f.stamp.as_secs_f64(), f.reasons.join(", "));
        }
        println!("{}", outcome.summary_line());
        if !quiet {
            println!("lidar mount from {}; outputs in {}", outcome.mount.1, outcome.out_dir.display());
        }
    }
    Ok(())
}

/// Runs `register`.
pub fn register(a: RegisterArgs) -> Result<()> {
    let read = |p: &Path, what: &str| -> Result<PointCloud> {
        let c = foresee_io::ply::read_cloud(p).with_context(|| format!("reading {what} {}", p.display()))?;
        if c.is_empty() {
            bail!("{what} {} has no points", p.display());
        }
        Ok(c)
    };
    let source = read(&a.source, "source")?;
    let target = read(&a.target, "target")?;
    let init = match &a.init {
        Some(s) => parse_matrix(s)?,
        None => Iso3::identity(),
    };
    if !a.inlier_dist.is_finite() || a.inlier_dist <= 0.0 {
        bail!("--inlier-dist must be > 0");
    }
    let mut cfg = PointMapConfig::paper();
    if a.knn {
        cfg.preprocess.normals = NormalMethod::Knn;
    }
    // a pair of clouds may be far apart from the initial guess: no divergence limit
    cfg.icp.divergence_translation_m = f64::MAX;
    cfg.icp.divergence_rotation_rad = f64::MAX;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a.seed);
    let r = register_pair(&cfg, &target, &source, init, a.inlier_dist, &mut rng).map_err(|e| {
        let file = match &e {
            foresee_slam::SlamError::TooFewPoints { frame_index: 0, .. }
            | foresee_slam::SlamError::NoNormals { frame_index: 0 }
            | foresee_slam::SlamError::InvalidCloud { frame_index: 0, .. }
            | foresee_slam::SlamError::EmptyMap => format!("target {}", a.target.display()),
            _ => format!("source {}", a.source.display()),
        };
        anyhow::anyhow!("{file}: {e}")
    })?;
    if let IcpStatus::Failed(why) = r.icp.status {
        bail!("registration of {} on {} failed: {why:?}", a.source.display(), a.target.display());
    }
    let m = r.icp.world_from_end.to_homogeneous();
    let rows: Vec<Vec<f64>> = (0..4).map(|i| (0..4).map(|j| m[(i, j)]).collect()).collect();
    if a.json {
        let v = json!({
            "transform": rows,
            "fitness": r.fitness,
            "rmse": r.inlier_rmse_m,
            "converged": r.icp.converged(),
            "iterations": r.icp.iterations,
            "pt2pl_rms_m": r.icp.rms_pt2pl_m,
            "source_points": r.source_points,
            "target_points": r.reference_points,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("target_from_source:");
        for row in &rows {
            println!("  {:>12.6} {:>12.6} {:>12.6} {:>12.6}", row[0], row[1], row[2], row[3]);
        }
        let (roll, pitch, yaw) = r.icp.world_from_end.rotation.euler_angles();
        let t = r.icp.world_from_end.translation.vector;
        println!(
            "translation {:.4} {:.4} {:.4} m, roll/pitch/yaw {:.3}/{:.3}/{:.3}°",
            t.x,
            t.y,
            t.z,
            roll.to_degrees(),
            pitch.to_degrees(),
            yaw.to_degrees()
        );
        println!(
            "fitness {:.4} (inliers within {} m), rmse {:.4} m, {} ({} iterations)",
            r.fitness,
            a.inlier_dist,
            r.inlier_rmse_m,
            if r.icp.converged() { "converged" } else { "not converged" },
            r.icp.iterations
        );
    }
    Ok(())
}

/// 16 numbers row-major (or a file holding them) → a rigid transform.
fn parse_matrix(s: &str) -> Result<Iso3> {
    let parse = |text: &str| -> Option<Vec<f64>> {
        text.split(|c: char| c.is_whitespace() || c == ',' || c == '[' || c == ']')
            .filter(|t| !t.is_empty())
            .map(|t| t.parse::<f64>().ok())
            .collect()
    };
    let values = match parse(s) {
        Some(v) if v.len() == 16 => v,
        _ => {
            let path = Path::new(s);
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("--init '{s}': neither 16 numbers nor a readable file"))?;
            match parse(&text) {
                Some(v) if v.len() == 16 => v,
                _ => bail!("--init file {}: expected 16 numbers (a 4x4 matrix, row-major)", path.display()),
            }
        }
    };
    if values.iter().any(|v| !v.is_finite()) {
        bail!("--init: non-finite value");
    }
    let m = Matrix4::from_row_slice(&values);
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into();
    if (r.transpose() * r - Matrix3::identity()).norm() > 1e-3 || r.determinant() < 0.0 {
        bail!("--init: the upper-left 3x3 block is not a rotation");
    }
    if (m.fixed_view::<1, 4>(3, 0) - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0)).norm() > 1e-9 {
        bail!("--init: the last row must be 0 0 0 1");
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r));
    Ok(Iso3::from_parts(Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]), rot))
}
