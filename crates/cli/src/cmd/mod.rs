//! One module per command group.

pub mod annotate;
pub mod config;
pub mod dataset;
pub mod demo;
pub mod export;
pub mod export_mcap;
pub mod import;
pub mod lifelong;
pub mod nav;
pub mod net;
pub mod report;
pub mod ros;
pub mod sim;
pub mod slam;

/// The flags the long pipeline commands (`slam`, `map build`, `annotate`) share.
#[derive(Clone, Copy, Debug, clap::Args)]
pub struct RunFlags {
    /// Seed of the random sampling (ICP point sampling, RANSAC): the same seed gives the same
    /// output, whatever the number of threads.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Print a JSON summary on stdout (no progress bars).
    #[arg(long)]
    pub json: bool,
}

impl RunFlags {
    /// Whether progress bars are hidden (`--quiet` or `--json`).
    pub fn hide_bars(self) -> bool {
        self.quiet || self.json
    }
}

/// Takes the writer lock on `dir` for this command (a second writer is refused, naming this
/// process), held until the returned guard drops.
pub(crate) fn lock_writer(dir: &std::path::Path) -> anyhow::Result<foresee_io::lock::WriterLock> {
    Ok(foresee_io::lock::WriterLock::acquire(dir, &foresee_io::lock::this_command())?)
}

/// The output folder of a command that creates it: removed again, with what the command
/// put in it, when the command fails before [`NewFolder::keep`], so that a failed command
/// leaves no empty folder behind. A folder that existed before is never removed.
#[must_use = "the folder is removed when this is dropped without keep()"]
pub(crate) struct NewFolder {
    /// The topmost folder of the path that did not exist when the command started.
    created: Option<std::path::PathBuf>,
}

impl NewFolder {
    /// Notes which part of `dir` is missing, before the command creates it.
    pub(crate) fn note(dir: &std::path::Path) -> NewFolder {
        let mut created = None;
        let mut d = Some(dir);
        while let Some(p) = d.filter(|p| !p.as_os_str().is_empty() && !p.exists()) {
            created = Some(p.to_path_buf());
            d = p.parent();
        }
        NewFolder { created }
    }

    /// The command succeeded: the folder stays.
    pub(crate) fn keep(mut self) {
        self.created = None;
    }
}

impl Drop for NewFolder {
    fn drop(&mut self) {
        if let Some(dir) = self.created.take() {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

/// `N` comma-separated finite numbers given to `flag` (e.g. `--init x,y,yaw`); `names` is
/// how the error spells them.
pub(crate) fn finite_numbers<const N: usize>(flag: &str, s: &str, names: &str) -> anyhow::Result<[f64; N]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("{flag} '{s}': expected {names}"))?;
    match <[f64; N]>::try_from(v) {
        Ok(a) if a.iter().all(|x| x.is_finite()) => Ok(a),
        _ => anyhow::bail!("{flag} '{s}': expected {N} finite numbers {names}"),
    }
}

/// A clap value parser for counts that must be at least 1 (`--every`, `--size`, …).
pub(crate) fn at_least_one<T: std::str::FromStr + PartialOrd + From<u8>>(s: &str) -> Result<T, String>
where
    T::Err: std::fmt::Display,
{
    let v: T = s.parse().map_err(|e: T::Err| e.to_string())?;
    if v < T::from(1) { Err("must be at least 1".into()) } else { Ok(v) }
}

/// A clap value parser for a crowd density, people per m², in `[0, 2]` (as `sim record`
/// accepts).
pub(crate) fn crowd_density(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e: std::num::ParseFloatError| e.to_string())?;
    if v.is_finite() && (0.0..=2.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be in [0, 2] people per m², got {v}"))
    }
}

/// Refuses a time span whose start is after its end.
pub(crate) fn check_span(from: Option<f64>, to: Option<f64>) -> anyhow::Result<()> {
    if let (Some(f), Some(t)) = (from, to)
        && f.partial_cmp(&t).is_none_or(|o| o == std::cmp::Ordering::Greater)
    {
        anyhow::bail!("--from {f} is after --to {t}");
    }
    Ok(())
}
