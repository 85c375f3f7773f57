//! SE(3) pose-graph optimization by Levenberg–Marquardt.
//!
//! Unknowns are right perturbations `X ⊞ δ = X · (Exp(δθ), δt)` of every pose but the first,
//! which is held fixed (the gauge). An edge `(i, j, Z)` measures `Xᵢ⁻¹ Xⱼ`; its residual is the
//! error pose `E = Z⁻¹ Xᵢ⁻¹ Xⱼ` written as `[t(E); Log(R(E))]` and whitened by the edge's
//! translation and rotation sigmas. Jacobians are central differences of that residual (12
//! evaluations per edge, exact to ~1e-9 at the step used). The normal equations are sparse:
//! block-tridiagonal from the odometry chain plus one block per loop edge, so they are
//! factorized by an envelope (profile) Cholesky in natural order, whose fill stays inside the
//! envelope: a loop edge `(i, j)` widens row block `j` back to block `i` and nothing else. A
//! session of thousands of poses with a few loops factorizes in milliseconds.

use foresee_core::Iso3;
use nalgebra::{Matrix6, Vector3, Vector6};

/// A relative-pose measurement between poses `i` and `j`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEdge {
    /// Index of the first pose.
    pub i: usize,
    /// Index of the second pose.
    pub j: usize,
    /// Measured `Xᵢ⁻¹ · Xⱼ`.
    pub i_from_j: Iso3,
    /// Standard deviation of the translation error, m.
    pub sigma_t_m: f64,
    /// Standard deviation of the rotation error, rad.
    pub sigma_r_rad: f64,
}

/// The optimized poses and how the optimizer got there.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseGraphSolution {
    /// Optimized poses (pose 0 unchanged).
    pub poses: Vec<Iso3>,
    /// Half the sum of the squared whitened residuals before optimization.
    pub initial_cost: f64,
    /// The same after optimization.
    pub final_cost: f64,
    /// Levenberg–Marquardt iterations (accepted and rejected steps).
    pub iterations: usize,
}

/// Why the graph cannot be optimized.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseGraphError {
    /// An edge names a pose that does not exist, or links a pose to itself.
    #[error("pose graph edge {edge} links poses {i} and {j} of {poses}")]
    BadEdge {
        /// Edge index.
        edge: usize,
        /// First pose.
        i: usize,
        /// Second pose.
        j: usize,
        /// Number of poses.
        poses: usize,
    },
    /// A sigma is not positive and finite.
    #[error("pose graph edge {edge}: sigmas must be positive (got {sigma_t} m, {sigma_r} rad)")]
    BadSigma {
        /// Edge index.
        edge: usize,
        /// Translation sigma.
        sigma_t: f64,
        /// Rotation sigma.
        sigma_r: f64,
    },
    /// The normal equations are singular: some pose is not connected to pose 0.
    #[error("pose graph is not connected: pose {pose} is not constrained relative to pose 0")]
    Unconstrained {
        /// The first pose without a constraint.
        pose: usize,
    },
    /// A pose or the cost became non-finite.
    #[error("pose graph optimization diverged (non-finite cost)")]
    Diverged,
}

/// `X ⊞ δ` with `δ = [δt; δθ]`: translation in the pose's own frame, then rotation.
fn retract(x: &Iso3, d: &[f64]) -> Iso3 {
    x * Iso3::new(Vector3::new(d[0], d[1], d[2]), Vector3::new(d[3], d[4], d[5]))
}

/// Whitened residual of an edge at poses `xi`, `xj`.
fn residual(e: &PoseEdge, xi: &Iso3, xj: &Iso3) -> Vector6<f64> {
    let err = e.i_from_j.inverse() * xi.inverse() * xj;
    let t = err.translation.vector / e.sigma_t_m;
    let r = err.rotation.scaled_axis() / e.sigma_r_rad;
    Vector6::new(t.x, t.y, t.z, r.x, r.y, r.z)
}

/// Step of the central differences, in metres and radians.
const JACOBIAN_STEP: f64 = 1e-6;

/// Residual and Jacobians (with respect to `δᵢ` and `δⱼ`) of an edge.
fn linearize(e: &PoseEdge, xi: &Iso3, xj: &Iso3) -> (Vector6<f64>, Matrix6<f64>, Matrix6<f64>) {
    let r = residual(e, xi, xj);
    let (mut ji, mut jj) = (Matrix6::zeros(), Matrix6::zeros());
    let mut d = [0.0; 6];
    for c in 0..6 {
        d[c] = JACOBIAN_STEP;
        let plus_i = residual(e, &retract(xi, &d), xj);
        let plus_j = residual(e, xi, &retract(xj, &d));
        d[c] = -JACOBIAN_STEP;
        let minus_i = residual(e, &retract(xi, &d), xj);
        let minus_j = residual(e, xi, &retract(xj, &d));
        d[c] = 0.0;
        ji.set_column(c, &((plus_i - minus_i) / (2.0 * JACOBIAN_STEP)));
        jj.set_column(c, &((plus_j - minus_j) / (2.0 * JACOBIAN_STEP)));
    }
    (r, ji, jj)
}

fn cost(poses: &[Iso3], edges: &[PoseEdge]) -> f64 {
    edges.iter().map(|e| 0.5 * residual(e, &poses[e.i], &poses[e.j]).norm_squared()).sum()
}

/// A symmetric matrix stored by rows from each row's first non-zero column to the diagonal
/// (the lower triangle's envelope). [`Envelope::factorize`] turns it into its Cholesky factor
/// in place.
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    /// First stored column of each row.
    first: Vec<usize>,
    /// Offset of each row's first stored entry in `values`; one more entry at the end.
    offset: Vec<usize>,
    values: Vec<f64>,
}

impl Envelope {
    /// A zero matrix whose row `r` stores columns `first[r] ..= r` (`first[r] ≤ r`).
    pub fn zeros(first: Vec<usize>) -> Self {
        let mut offset = Vec::with_capacity(first.len() + 1);
        let mut n = 0;
        for (r, &f) in first.iter().enumerate() {
            assert!(f <= r, "envelope row {r} starts after its diagonal");
            offset.push(n);
            n += r - f + 1;
        }
        offset.push(n);
        Envelope { first, offset, values: vec![0.0; n] }
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.first.len()
    }

    fn row(&self, r: usize) -> &[f64] {
        &self.values[self.offset[r]..self.offset[r + 1]]
    }

    /// Entry `(r, c)` of the lower triangle (`c ≤ r`); zero outside the envelope.
    pub fn get(&self, r: usize, c: usize) -> f64 {
        if c < self.first[r] { 0.0 } else { self.values[self.offset[r] + c - self.first[r]] }
    }

    /// Adds `v` to entry `(r, c)`, `first[r] ≤ c ≤ r`.
    pub fn add(&mut self, r: usize, c: usize, v: f64) {
        debug_assert!(c <= r && c >= self.first[r]);
        self.values[self.offset[r] + c - self.first[r]] += v;
    }

    /// Cholesky `A = L Lᵀ` in place. `Err(r)` names the first row whose pivot is not positive.
    pub fn factorize(&mut self) -> Result<(), usize> {
        for r in 0..self.dim() {
            let fr = self.first[r];
            for c in fr..=r {
                let fc = self.first[c];
                let k0 = fr.max(fc);
                let (row_r, row_c) = (self.row(r), self.row(c));
                let dot: f64 = row_r[k0 - fr..c - fr].iter().zip(&row_c[k0 - fc..c - fc]).map(|(a, b)| a * b).sum();
                let a = self.values[self.offset[r] + c - fr] - dot;
                let v = if c == r {
                    if !(a > 0.0 && a.is_finite()) {
                        return Err(r);
                    }
                    a.sqrt()
                } else {
                    a / self.values[self.offset[c + 1] - 1]
                };
                self.values[self.offset[r] + c - fr] = v;
            }
        }
        Ok(())
    }

    /// Solves `L Lᵀ x = b` in place after [`Envelope::factorize`].
    pub fn solve_factored(&self, b: &mut [f64]) {
        let n = self.dim();
        for r in 0..n {
            let (fr, row) = (self.first[r], self.row(r));
            let dot: f64 = row[..r - fr].iter().zip(&b[fr..r]).map(|(l, x)| l * x).sum();
            b[r] = (b[r] - dot) / row[r - fr];
        }
        for r in (0..n).rev() {
            let (fr, row) = (self.first[r], self.row(r));
            b[r] /= row[r - fr];
            let x = b[r];
            for (bc, l) in b[fr..r].iter_mut().zip(&row[..r - fr]) {
                *bc -= l * x;
            }
        }
    }
}

/// The first pose not linked to pose 0 by a chain of edges.
fn first_unconnected(n: usize, edges: &[PoseEdge]) -> Option<usize> {
    let mut adjacent = vec![Vec::new(); n];
    for e in edges {
        adjacent[e.i].push(e.j);
        adjacent[e.j].push(e.i);
    }
    let mut seen = vec![false; n];
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(p) = stack.pop() {
        for &q in &adjacent[p] {
            if !seen[q] {
                seen[q] = true;
                stack.push(q);
            }
        }
    }
    seen.iter().position(|s| !s)
}

/// Optimizes `poses` under `edges`, pose 0 held fixed, for at most `max_iterations`
/// Levenberg–Marquardt steps.
pub fn optimize_poses(
    poses: &[Iso3],
    edges: &[PoseEdge],
    max_iterations: usize,
) -> Result<PoseGraphSolution, PoseGraphError> {
    let n = poses.len();
    for (k, e) in edges.iter().enumerate() {
        if e.i >= n || e.j >= n || e.i == e.j {
            return Err(PoseGraphError::BadEdge { edge: k, i: e.i, j: e.j, poses: n });
        }
        let ok = |s: f64| s > 0.0 && s.is_finite();
        if !ok(e.sigma_t_m) || !ok(e.sigma_r_rad) {
            return Err(PoseGraphError::BadSigma { edge: k, sigma_t: e.sigma_t_m, sigma_r: e.sigma_r_rad });
        }
    }
    let mut x: Vec<Iso3> = poses.iter().map(foresee_core::pose::renormalized).collect();
    let initial_cost = cost(&x, edges);
    if n < 2 || edges.is_empty() {
        return Ok(PoseGraphSolution { poses: x, initial_cost, final_cost: initial_cost, iterations: 0 });
    }
    if let Some(pose) = first_unconnected(n, edges) {
        return Err(PoseGraphError::Unconstrained { pose });
    }
    // unknown block b = pose b + 1; row block b's envelope starts at its lowest linked block
    let nb = n - 1;
    let mut first_block: Vec<usize> = (0..nb).collect();
    for e in edges {
        let (lo, hi) = (e.i.min(e.j), e.i.max(e.j));
        if lo > 0 {
            first_block[hi - 1] = first_block[hi - 1].min(lo - 1);
        }
    }
    let first: Vec<usize> = (0..6 * nb).map(|r| 6 * first_block[r / 6]).collect();
    let mut h = Envelope::zeros(first.clone());
    let mut g = vec![0.0; 6 * nb];
    let mut step = vec![0.0; 6 * nb];
    let mut current = initial_cost;
    let mut lambda = 1e-4;
    let mut iterations = 0;
    let mut linearized = false;
    while iterations < max_iterations {
        if !linearized {
            h.values.iter_mut().for_each(|v| *v = 0.0);
            g.iter_mut().for_each(|v| *v = 0.0);
            for e in edges {
                let (r, ji, jj) = linearize(e, &x[e.i], &x[e.j]);
                let blocks = [(e.i, ji), (e.j, jj)];
                for &(p, jp) in &blocks {
                    if p == 0 {
                        continue;
                    }
                    let b = 6 * (p - 1);
                    let gp = jp.transpose() * r;
                    for a in 0..6 {
                        g[b + a] += gp[a];
                    }
                    for &(q, jq) in &blocks {
                        // lower triangle: row block p, column block q ≤ p
                        if q == 0 || q > p {
                            continue;
                        }
                        let bq = 6 * (q - 1);
                        let hpq = jp.transpose() * jq;
                        for a in 0..6 {
                            for c in 0..6 {
                                if bq + c <= b + a {
                                    h.add(b + a, bq + c, hpq[(a, c)]);
                                }
                            }
                        }
                    }
                }
            }
            linearized = true;
        }
        iterations += 1;
        let mut damped = h.clone();
        for r in 0..6 * nb {
            let d = h.get(r, r);
            damped.add(r, r, lambda * d.max(1e-12));
        }
        if damped.factorize().is_err() {
            // not positive definite at this damping (rounding on a nearly singular system)
            lambda *= 10.0;
            if lambda > 1e12 {
                return Err(PoseGraphError::Diverged);
            }
            continue;
        }
        step.iter_mut().zip(&g).for_each(|(s, gi)| *s = -gi);
        damped.solve_factored(&mut step);
        let candidate: Vec<Iso3> = x
            .iter()
            .enumerate()
            .map(|(p, xp)| if p == 0 { *xp } else { retract(xp, &step[6 * (p - 1)..6 * p]) })
            .collect();
        let next = cost(&candidate, edges);
        if !next.is_finite() {
            return Err(PoseGraphError::Diverged);
        }
        if next < current {
            let decrease = current - next;
            x = candidate;
            current = next;
            lambda = (lambda / 10.0).max(1e-12);
            linearized = false;
            let max_step = step.iter().fold(0.0f64, |m, s| m.max(s.abs()));
            if decrease <= 1e-12 * current.max(1e-300) || max_step < 1e-10 {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    Ok(PoseGraphSolution { poses: x, initial_cost, final_cost: current, iterations })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_pose(rng: &mut ChaCha8Rng, t: f64, r: f64) -> Iso3 {
        let mut v = || rng.random_range(-1.0..1.0);
        Iso3::new(Vector3::new(t * v(), t * v(), t * v()), Vector3::new(r * v(), r * v(), r * v()))
    }

    /// `n` poses from the identity, each a random step (`t` m, `r` rad) from the last.
    fn random_chain(rng: &mut ChaCha8Rng, n: usize, t: f64, r: f64) -> Vec<Iso3> {
        let mut poses = vec![Iso3::identity()];
        for _ in 1..n {
            let step = random_pose(rng, t, r);
            poses.push(poses.last().unwrap() * step);
        }
        poses
    }

    fn edge(poses: &[Iso3], i: usize, j: usize, st: f64, sr: f64) -> PoseEdge {
        PoseEdge { i, j, i_from_j: poses[i].inverse() * poses[j], sigma_t_m: st, sigma_r_rad: sr }
    }

    /// Poses whose quaternions drifted off the unit norm (as long products of them do) are
    /// optimized as the rotations they stand for: a drifted quaternion's conjugate is not its
    /// inverse, and fed as is it turned consistent loop edges into metres of pose moves.
    #[test]
    fn drifted_quaternions_are_optimized_as_their_rotations() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let truth = random_chain(&mut rng, 30, 0.5, 0.1);
        let mut edges: Vec<PoseEdge> = (1..30).map(|k| edge(&truth, k - 1, k, 0.05, 0.01)).collect();
        edges.push(edge(&truth, 0, 29, 0.05, 0.01));
        edges.push(edge(&truth, 5, 20, 0.05, 0.01));
        // the same poses with their quaternions scaled by 1 − 2 % … 1 + 2 %
        let drifted: Vec<Iso3> = truth
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let scale = 1.0 + 0.02 * ((k as f64) * 0.7).sin();
                let q = nalgebra::Unit::new_unchecked(p.rotation.into_inner() * scale);
                Iso3::from_parts(p.translation, q)
            })
            .collect();
        let sol = optimize_poses(&drifted, &edges, 20).unwrap();
        assert!(sol.initial_cost < 1e-12, "the edges agree with the rotations: {}", sol.initial_cost);
        for (p, t) in sol.poses.iter().zip(&truth) {
            assert!((p.rotation.norm() - 1.0).abs() < 1e-12);
            assert!((p.translation.vector - t.translation.vector).norm() < 1e-9);
            assert!(p.rotation.angle_to(&t.rotation) < 1e-9);
        }
    }

    #[test]
    fn envelope_cholesky_matches_a_dense_solve() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let n = 40;
        let first: Vec<usize> =
            (0..n).map(|r: usize| if r % 7 == 6 { rng.random_range(0..=r) } else { r.saturating_sub(2) }).collect();
        // A = B Bᵀ + n I with B inside the envelope, so A's lower triangle is too
        let mut dense = DMatrix::<f64>::zeros(n, n);
        for r in 0..n {
            for c in first[r]..=r {
                let v = rng.random_range(-1.0..1.0);
                dense[(r, c)] += v;
                dense[(c, r)] += v;
            }
            dense[(r, r)] += n as f64;
        }
        let mut env = Envelope::zeros(first.clone());
        for r in 0..n {
            for c in first[r]..=r {
                env.add(r, c, dense[(r, c)]);
            }
        }
        let b: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let expected = dense.clone().cholesky().unwrap().solve(&nalgebra::DVector::from_vec(b.clone()));
        env.factorize().unwrap();
        let mut x = b;
        env.solve_factored(&mut x);
        for r in 0..n {
            assert!((x[r] - expected[r]).abs() < 1e-10, "row {r}: {} vs {}", x[r], expected[r]);
        }
        let mut bad = Envelope::zeros(vec![0, 0]);
        bad.add(0, 0, 1.0);
        bad.add(1, 0, 2.0);
        bad.add(1, 1, 1.0);
        assert_eq!(bad.factorize(), Err(1));
    }

    #[test]
    fn consistent_measurements_leave_the_poses_unchanged() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let poses = random_chain(&mut rng, 30, 0.5, 0.2);
        let mut edges: Vec<PoseEdge> = (1..30).map(|k| edge(&poses, k - 1, k, 0.02, 0.005)).collect();
        edges.push(edge(&poses, 3, 27, 0.02, 0.002));
        let sol = optimize_poses(&poses, &edges, 20).unwrap();
        assert!(sol.initial_cost < 1e-18 && sol.final_cost < 1e-18);
        for (a, b) in sol.poses.iter().zip(&poses) {
            assert!((a.inverse() * b).translation.vector.norm() < 1e-9);
        }
    }

    /// A straight chain along x with a loop edge that disagrees by `d`: the least-squares
    /// answer spreads `d` over the odometry steps as `ε = d σo² / (σl² + m σo²)` each.
    #[test]
    fn a_loop_error_spreads_over_the_chain_as_least_squares_says() {
        let m = 10;
        let (so, sl, d) = (0.02, 0.05, 0.3);
        let poses: Vec<Iso3> = (0..=m).map(|k| Iso3::translation(k as f64, 0.0, 0.0)).collect();
        let mut edges: Vec<PoseEdge> = (1..=m).map(|k| edge(&poses, k - 1, k, so, 0.01)).collect();
        edges.push(PoseEdge {
            i: 0,
            j: m,
            i_from_j: Iso3::translation(m as f64 + d, 0.0, 0.0),
            sigma_t_m: sl,
            sigma_r_rad: 0.01,
        });
        let sol = optimize_poses(&poses, &edges, 20).unwrap();
        let eps = d * so * so / (sl * sl + m as f64 * so * so);
        for (k, p) in sol.poses.iter().enumerate() {
            let expected = k as f64 * (1.0 + eps);
            assert!((p.translation.vector.x - expected).abs() < 1e-8, "pose {k}: {} vs {expected}", p.translation.x);
            assert!(p.translation.vector.yz().norm() < 1e-9 && p.rotation.angle() < 1e-9);
        }
        let expected_cost = 0.5 * (m as f64 * (eps / so).powi(2) + ((d - m as f64 * eps) / sl).powi(2));
        assert!((sol.final_cost - expected_cost).abs() < 1e-8 * expected_cost, "{} vs {expected_cost}", sol.final_cost);
    }

    /// Noisy 3D odometry with loops: the optimum is a local minimum (no random small
    /// perturbation lowers the cost), the first pose does not move and the cost drops.
    #[test]
    fn noisy_graph_reaches_a_minimum() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let truth = random_chain(&mut rng, 60, 0.4, 0.15);
        let noisy =
            |rng: &mut ChaCha8Rng, e: PoseEdge| PoseEdge { i_from_j: e.i_from_j * random_pose(rng, 0.03, 0.01), ..e };
        let mut edges: Vec<PoseEdge> = (1..60).map(|k| noisy(&mut rng, edge(&truth, k - 1, k, 0.02, 0.005))).collect();
        for (i, j) in [(0, 40), (10, 55), (20, 59), (35, 50)] {
            edges.push(noisy(&mut rng, edge(&truth, i, j, 0.02, 0.002)));
        }
        // start from the dead-reckoned odometry
        let mut start = vec![Iso3::identity()];
        for e in &edges[..59] {
            start.push(start.last().unwrap() * e.i_from_j);
        }
        let sol = optimize_poses(&start, &edges, 50).unwrap();
        assert!(sol.final_cost < 0.1 * sol.initial_cost, "{} → {}", sol.initial_cost, sol.final_cost);
        assert_eq!(sol.poses[0], start[0]);
        for _ in 0..20 {
            let k = rng.random_range(1..60);
            let mut p = sol.poses.clone();
            p[k] *= random_pose(&mut rng, 1e-4, 1e-4);
            assert!(cost(&p, &edges) >= sol.final_cost - 1e-9, "perturbing pose {k} lowered the cost");
        }
    }

    #[test]
    fn bad_graphs_are_typed_errors() {
        let poses = vec![Iso3::identity(); 3];
        let e = edge(&poses, 0, 1, 0.02, 0.01);
        assert!(matches!(optimize_poses(&poses, &[PoseEdge { j: 5, ..e }], 5), Err(PoseGraphError::BadEdge { .. })));
        assert!(matches!(
            optimize_poses(&poses, &[PoseEdge { sigma_t_m: 0.0, ..e }], 5),
            Err(PoseGraphError::BadSigma { .. })
        ));
        assert!(matches!(optimize_poses(&poses, &[e], 5), Err(PoseGraphError::Unconstrained { pose: 2 })));
    }
}
