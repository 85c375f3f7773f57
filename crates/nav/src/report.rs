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

/// The whole results as pretty JSON.
pub fn results_json(results: &ExperimentResults) -> Result<String, serde_json::Error> {
    serde_json::to_string_pretty(results)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_match_numpy() {
        let s = MetricStats::of(&[1.0, 2.0, 3.0, 4.0]);
        assert!((s.mean - 2.5).abs() < 1e-12);
        assert!((s.std - 1.118_033_988_749_895).abs() < 1e-12);
        assert!((s.median - 2.5).abs() < 1e-12 && (s.q1 - 1.75).abs() < 1e-12 && (s.q3 - 3.25).abs() < 1e-12);
        assert!(MetricStats::of(&[]).mean.is_nan());
    }
}
