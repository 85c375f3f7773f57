//! Timing helpers of the benchmarks (`examples/*_bench.rs`, `*_cost.rs`): the median of
//! repeated runs, robust to the odd slow run of a shared machine.

use std::time::Instant;

/// The median of `values` (the upper one of an even count); NaN when empty.
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs `f` once to warm up, then `reps` times, and returns the median wall time in
/// milliseconds.
pub fn median_ms<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    let _ = f();
    let times: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            let _ = std::hint::black_box(f());
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    median(&times)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_even_and_empty_lists() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 3.0);
        assert_eq!(median(&[5.0]), 5.0);
        assert!(median(&[]).is_nan());
        // one slow outlier does not move it
        assert_eq!(median(&[1.0, 1.1, 0.9, 1000.0, 1.0]), 1.0);
    }

    #[test]
    fn median_ms_runs_the_warm_up_and_every_repetition() {
        let mut calls = 0;
        let ms = median_ms(5, || calls += 1);
        assert_eq!(calls, 6);
        assert!(ms >= 0.0);
    }
}
