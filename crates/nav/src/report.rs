//! Per-method statistics of an experiment and its writers (Markdown, CSV, JSON).

use crate::config::Method;
use crate::experiment::{ExperimentResults, RunRecord};
use crate::metrics::NavMetrics;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// A metric of the paper's figures: short name, axis label, extractor.
#[derive(Debug, Clone, Copy)]
pub struct MetricDef {
    /// Column name (`T_f`, `%C`, …).
    pub name: &'static str,
    /// Axis label with unit.
    pub label: &'static str,
    /// The value of a run.
    pub get: fn(&NavMetrics) -> f64,
}

/// The seven metrics of paper Figs. 10–11, in the figures' order.
pub const METRICS: [MetricDef; 7] = [
    MetricDef { name: "T_f", label: "TIME TO FINISH (S)", get: |m| m.time_to_finish_s },
    MetricDef { name: "%C", label: "COLLISION RATIO (%)", get: |m| m.collision_pct },
    MetricDef { name: "%R", label: "RISK RATIO (%)", get: |m| m.risk_pct },
    MetricDef { name: "AAS", label: "AVG ABS SPEED (M/S)", get: |m| m.aas_mps },
    MetricDef { name: "%S", label: "TIME STOPPED (%)", get: |m| m.stopped_pct },
    MetricDef { name: "ALS", label: "AVG LIN SPEED (M/S)", get: |m| m.als_mps },
    MetricDef { name: "%B", label: "TIME BACKWARDS (%)", get: |m| m.backwards_pct },
];

/// Statistics of one metric over a method's runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MetricStats {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (population, ddof = 0 as numpy's default).
    pub std: f64,
    /// Median.
    pub median: f64,
    /// First quartile.
    pub q1: f64,
    /// Third quartile.
    pub q3: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
}

impl MetricStats {
    /// Statistics of `values` (NaN for an empty slice; non-finite values are skipped).
    pub fn of(values: &[f64]) -> MetricStats {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            let nan = f64::NAN;
            return MetricStats { mean: nan, std: nan, median: nan, q1: nan, q3: nan, min: nan, max: nan };
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let std = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        MetricStats {
            mean,
            std,
            median: quantile(&v, 0.5),
            q1: quantile(&v, 0.25),
            q3: quantile(&v, 0.75),
            min: v[0],
            max: v[v.len() - 1],
        }
    }
}

/// Linear-interpolation quantile of sorted values (numpy's default).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + (sorted[j] - sorted[i]) * f
}

/// One method's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodSummary {
    /// Method.
    pub method: Method,
    /// Runs.
    pub runs: usize,
    /// Runs that reached the final goal.
    pub reached: usize,
    /// Statistics per metric, in [`METRICS`] order.
    pub stats: Vec<MetricStats>,
}

/// Summaries per method (in `methods` order).
pub fn summarize(methods: &[Method], runs: &[RunRecord]) -> Vec<MethodSummary> {
    methods
        .iter()
        .map(|&method| {
            let mine: Vec<&RunRecord> = runs.iter().filter(|r| r.method == method).collect();
            let stats = METRICS
                .iter()
                .map(|d| MetricStats::of(&mine.iter().map(|r| (d.get)(&r.metrics)).collect::<Vec<_>>()))
                .collect();
            MethodSummary {
                method,
                runs: mine.len(),
                reached: mine.iter().filter(|r| r.metrics.reached_goal).count(),
                stats,
            }
        })
        .collect()
}

/// The values of metric `k` per method (for box plots), in summary order.
pub fn metric_values(results: &ExperimentResults, k: usize) -> Vec<(String, Vec<f64>)> {
    results
        .summaries
        .iter()
        .map(|s| {
            let v = results.runs.iter().filter(|r| r.method == s.method).map(|r| (METRICS[k].get)(&r.metrics));
            (s.method.to_string(), v.collect())
        })
        .collect()
}

/// A Markdown table: one row per method, mean ± std of each metric.
pub fn markdown_table(results: &ExperimentResults) -> String {
    let mut s = String::from("| Method | Runs | Reached |");
    for d in &METRICS {
        let _ = write!(s, " {} |", d.name);
    }
    s.push_str("\n|---|---|---|");
    s.push_str(&"---|".repeat(METRICS.len()));
    s.push('\n');
    for m in &results.summaries {
        let _ = write!(s, "| {} | {} | {} |", m.method, m.runs, m.reached);
        for (d, st) in METRICS.iter().zip(&m.stats) {
            let digits = if d.name.starts_with('%') || d.name == "T_f" { 1 } else { 3 };
            let _ = write!(s, " {:.p$} ± {:.p$} |", st.mean, st.std, p = digits);
        }
        s.push('\n');
    }
    s
}

/// CSV of every run: method, run, seed, reached, the metrics, counters.
pub fn runs_csv(results: &ExperimentResults) -> String {
    let mut s = String::from("method,run,seed,reached");
    for d in &METRICS {
        let _ = write!(s, ",{}", d.name);
    }
    s.push_str(",min_actor_distance_m,sim_time_s,planner_failures,contacts,replans,wall_s\n");
    for r in &results.runs {
        let _ = write!(s, "{},{},{},{}", r.method, r.run, r.seed, r.metrics.reached_goal);
        for d in &METRICS {
            let _ = write!(s, ",{}", (d.get)(&r.metrics));
        }
        let _ = writeln!(
            s,
            ",{},{},{},{},{},{:.2}",
            r.metrics.min_actor_distance_m, r.sim_time_s, r.planner_failures, r.contacts, r.replans, r.timings.total_s
        );
    }
    s
}

/// CSV of the summaries: method, metric, mean, std, median, q1, q3, min, max.
pub fn summary_csv(results: &ExperimentResults) -> String {
    let mut s = String::from("method,metric,mean,std,median,q1,q3,min,max\n");
    for m in &results.summaries {
        for (d, st) in METRICS.iter().zip(&m.stats) {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{}",
                m.method, d.name, st.mean, st.std, st.median, st.q1, st.q3, st.min, st.max
            );
        }
    }
    s
}

/// The difference of one metric between two methods over the seeds both ran (`a − b`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairedDiff {
    /// Seeds both methods ran.
    pub n: usize,
    /// Mean of the per-seed differences.
    pub mean: f64,
    /// Sample standard deviation of the differences (ddof = 1).
    pub sd: f64,
    /// Half-width of the 95 % confidence interval of the mean (Student's t, n − 1 degrees).
    pub ci95: f64,
    /// Seeds where `a` is below `b`.
    pub below: usize,
    /// Seeds where `a` is above `b`.
    pub above: usize,
}

impl PairedDiff {
    /// Whether the 95 % interval excludes zero.
    pub fn significant(&self) -> bool {
        self.n > 1 && self.mean.abs() > self.ci95
    }
}

/// Student's t quantile at 0.975 for `dof` degrees of freedom (tabulated to 30, then the
/// normal's 1.960 approached as 1.960 + 2.4/dof, within 0.003 of the exact value).
pub fn t975(dof: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
        2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::NAN,
        d if d <= 30 => T[d - 1],
        d => 1.960 + 2.4 / d as f64,
    }
}

/// `a − b` for metric `k` ([`METRICS`] index), paired by seed.
pub fn paired(results: &ExperimentResults, a: Method, b: Method, k: usize) -> PairedDiff {
    let get = |m: Method| -> Vec<(u64, f64)> {
        results.runs.iter().filter(|r| r.method == m).map(|r| (r.seed, (METRICS[k].get)(&r.metrics))).collect()
    };
    paired_diff(&get(a), &get(b))
}

/// `a − b` over the seeds present in both `(seed, value)` lists (non-finite differences skipped).
pub fn paired_diff(a: &[(u64, f64)], b: &[(u64, f64)]) -> PairedDiff {
    let vb: std::collections::BTreeMap<u64, f64> = b.iter().copied().collect();
    let d: Vec<f64> = a.iter().filter_map(|(s, x)| vb.get(s).map(|y| x - y)).filter(|d| d.is_finite()).collect();
    let n = d.len();
    let mean = d.iter().sum::<f64>() / n as f64;
    let sd = if n > 1 { (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { f64::NAN };
    PairedDiff {
        n,
        mean,
        sd,
        ci95: t975(n.saturating_sub(1)) * sd / (n as f64).sqrt(),
        below: d.iter().filter(|x| **x < 0.0).count(),
        above: d.iter().filter(|x| **x > 0.0).count(),
    }
}

/// A Markdown table of `focus − other` for T_f, %C and %R against every other method, paired by
/// seed: mean ± 95 % half-width, and how many seeds went each way. Empty without `focus`.
pub fn paired_markdown(results: &ExperimentResults, focus: Method) -> String {
    if !results.summaries.iter().any(|m| m.method == focus) {
        return String::new();
    }
    let mut s = format!(
        "Paired by seed, {focus} − method (mean ± 95 % interval; seeds below / above; * the interval excludes 0):\n\n| Method | Seeds | ΔT_f (s) | Δ%C | Δ%R |\n|---|---|---|---|---|\n"
    );
    for m in results.summaries.iter().map(|m| m.method).filter(|m| *m != focus) {
        let cols: Vec<PairedDiff> = (0..3).map(|k| paired(results, focus, m, k)).collect();
        let _ = write!(s, "| {m} | {} |", cols[0].n);
        for (k, d) in cols.iter().enumerate() {
            let p = if k == 0 { 1 } else { 2 };
            let star = if d.significant() { "*" } else { "" };
            let _ = write!(s, " {:+.p$} ± {:.p$}{star} ({}/{}) |", d.mean, d.ci95, d.below, d.above, p = p);
        }
        s.push('\n');
    }
    s
}

/// The whole results as pretty JSON.
pub fn results_json(results: &ExperimentResults) -> Result<String, serde_json::Error> {
    serde_json::to_string_pretty(results)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_the_tables() {
        // scipy.stats.t.ppf(0.975, dof)
        for (dof, t) in [(1, 12.706), (19, 2.093), (30, 2.042), (60, 2.000), (120, 1.980), (1000, 1.962)] {
            assert!((t975(dof) - t).abs() < 0.003, "{dof}: {} vs {t}", t975(dof));
        }
        assert!(t975(0).is_nan());
    }

    #[test]
    fn paired_differences_by_seed() {
        // a constant shift on the common seeds; seed 9 has no partner
        let a: Vec<(u64, f64)> = (0..10).map(|s| (s, s as f64)).collect();
        let b: Vec<(u64, f64)> = (0..9).map(|s| (s, s as f64 + 2.0)).collect();
        let d = paired_diff(&a, &b);
        assert_eq!((d.n, d.below, d.above), (9, 9, 0));
        assert!((d.mean + 2.0).abs() < 1e-12 && d.sd.abs() < 1e-12 && d.significant());
        // differences 1, 2, 3, 4 (b listed in another order): mean 2.5, sd 1.290994, half-width
        // t(3) · sd / 2 = 2.054 (scipy: 2.0541)
        let a = [(1, 1.0), (2, 2.0), (3, 3.0), (4, 4.0)];
        let b = [(4, 0.0), (3, 0.0), (1, 0.0), (2, 0.0)];
        let d = paired_diff(&a, &b);
        assert!((d.mean - 2.5).abs() < 1e-12 && (d.sd - 1.290_994_448_7).abs() < 1e-9, "{d:?}");
        assert!((d.ci95 - 2.0541).abs() < 1e-3 && d.significant(), "{d:?}");
        assert!(!paired_diff(&[(1, 1.0), (2, -1.0)], &[(1, 0.0), (2, 0.0)]).significant());
    }

    #[test]
    fn stats_match_numpy() {
        let s = MetricStats::of(&[1.0, 2.0, 3.0, 4.0]);
        assert!((s.mean - 2.5).abs() < 1e-12);
        assert!((s.std - 1.118_033_988_749_895).abs() < 1e-12);
        assert!((s.median - 2.5).abs() < 1e-12 && (s.q1 - 1.75).abs() < 1e-12 && (s.q3 - 3.25).abs() < 1e-12);
        assert!(MetricStats::of(&[]).mean.is_nan());
    }
}
