//! Levenberg–Marquardt over the band: `outer_iterations` × (resize, rebuild the edges,
//! `inner_iterations` LM steps), as TEB's `optimizeTEB` (reference slam-ray-teb.md §4.5).

use foresee_risk::RiskMap;

use super::band::Band;
use super::edges::{Edge, build_edges, edge_vars, residual};
use super::solver::Hessian;
use crate::{LinearSolver, TebConfig, VelocityCommand, normalize_angle};

/// The risk map and how old it is when the band starts.
#[derive(Clone, Copy, Debug)]
pub struct RiskContext<'a> {
    /// The spatiotemporal risk map.
    pub map: &'a RiskMap,
    /// Seconds from the map's stamp to the time of pose 0 (now).
    pub age_s: f64,
}

/// Everything the cost of a band depends on besides the band.
#[derive(Clone, Copy, Debug)]
pub struct TebProblem<'a> {
    /// Parameters.
    pub config: &'a TebConfig,
    /// Measured robot velocity (start of the band).
    pub start_velocity: VelocityCommand,
    /// Via points from the global path, in path order.
    pub via_points: &'a [[f64; 2]],
    /// Point obstacles with a distance cost (the NoPreds baseline's lidar points).
    pub obstacles: &'a [[f64; 2]],
    /// Risk map for the static and dynamic risk costs.
    pub risk: Option<RiskContext<'a>>,
}

/// Step for the forward-difference Jacobians.
const JACOBIAN_STEP: f64 = 1e-7;
/// Smallest interval kept after a step, seconds.
const MIN_DT_S: f64 = 1e-3;

/// Optimises `band` in place and returns its final cost (Σ χ² of all edges), or `None` if
/// the result is not finite (the band is then restored to its input: the NaN guard).
pub fn optimize_band(band: &mut Band, problem: &TebProblem<'_>) -> Option<f64> {
    let input = band.clone();
    let cfg = problem.config;
    let mut edges = Vec::new();
    for _ in 0..cfg.outer_iterations {
        band.auto_resize(cfg);
        build_edges(band, problem, &mut edges);
        let mut lm = Lm { lambda: None };
        for _ in 0..cfg.inner_iterations {
            if !lm.step(band, problem, &edges) {
                break;
            }
        }
    }
    build_edges(band, problem, &mut edges);
    let cost = total_cost(band, problem, &edges);
    if cost.is_finite() && band.is_finite() {
        Some(cost)
    } else {
        *band = input;
        None
    }
}

/// Σ rᵀr over `edges`.
pub(crate) fn total_cost(band: &Band, problem: &TebProblem<'_>, edges: &[Edge]) -> f64 {
    edges
        .iter()
        .map(|e| {
            let (r, m) = residual(e, band, problem);
            r[..m].iter().map(|v| v * v).sum::<f64>()
        })
        .sum()
}

struct Lm {
    lambda: Option<f64>,
}

impl Lm {
    /// One LM iteration; false when no decreasing step was found (converged or stuck).
    fn step(&mut self, band: &mut Band, problem: &TebProblem<'_>, edges: &[Edge]) -> bool {
        let Some((hessian, gradient, cost)) = linearize(band, problem, edges) else { return false };
        let lambda = self.lambda.get_or_insert_with(|| 1e-5 * hessian.max_diagonal().max(1e-9));
        let rhs: Vec<f64> = gradient.iter().map(|g| -g).collect();
        for _ in 0..8 {
            if let Some(delta) = hessian.solve_damped(*lambda, &rhs) {
                let mut trial = band.clone();
                apply(&mut trial, &delta);
                let new_cost = total_cost(&trial, problem, edges);
                if new_cost.is_finite() && new_cost < cost {
                    *band = trial;
                    *lambda = (*lambda / 3.0).max(1e-12);
                    return true;
                }
            }
            *lambda *= 4.0;
        }
        false
    }
}

/// `band += delta`, headings wrapped, intervals kept positive.
fn apply(band: &mut Band, delta: &[f64]) {
    for (k, d) in delta.iter().enumerate() {
        let v = band.var(k) + d;
        band.set_var(k, v);
    }
    for p in &mut band.poses {
        p.theta = normalize_angle(p.theta);
    }
    for dt in &mut band.dts {
        *dt = dt.max(MIN_DT_S);
    }
}

/// `JᵀJ`, `Jᵀr` and `rᵀr` at the current band, with forward-difference Jacobians per edge.
fn linearize(band: &mut Band, problem: &TebProblem<'_>, edges: &[Edge]) -> Option<(Hessian, Vec<f64>, f64)> {
    let n_vars = band.var_count();
    let n = band.len();
    let mut vars = Vec::with_capacity(11);
    let mut kd = 0;
    for e in edges {
        edge_vars(e, n, &mut vars);
        if let (Some(lo), Some(hi)) = (vars.iter().min(), vars.iter().max()) {
            kd = kd.max(hi - lo);
        }
    }
    let dense = problem.config.linear_solver == LinearSolver::Dense;
    let mut hessian = Hessian::zeros(n_vars, kd, dense);
    let mut gradient = vec![0.0; n_vars];
    let mut cost = 0.0;
    let mut jac = [[0.0f64; 11]; 2];
    for e in edges {
        edge_vars(e, n, &mut vars);
        let (r, m) = residual(e, band, problem);
        cost += r[..m].iter().map(|v| v * v).sum::<f64>();
        for (col, &k) in vars.iter().enumerate() {
            // Forward differences: one evaluation per variable (the residuals are piecewise
            // smooth, the step is far below any scale of the problem).
            let x = band.var(k);
            band.set_var(k, x + JACOBIAN_STEP);
            let (rp, _) = residual(e, band, problem);
            band.set_var(k, x);
            for row in 0..m {
                jac[row][col] = (rp[row] - r[row]) / JACOBIAN_STEP;
            }
        }
        for row in 0..m {
            for (a, &ka) in vars.iter().enumerate() {
                gradient[ka] += jac[row][a] * r[row];
                for (b, &kb) in vars.iter().enumerate().take(a + 1) {
                    let (i, j) = if ka >= kb { (ka, kb) } else { (kb, ka) };
                    hessian.add_lower(i, j, jac[row][a] * jac[row][b]);
                }
            }
        }
    }
    (cost.is_finite() && gradient.iter().all(|g| g.is_finite())).then_some((hessian, gradient, cost))
}
