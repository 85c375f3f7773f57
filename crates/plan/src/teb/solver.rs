//! Linear solvers for the LM normal equations `(JᵀJ + λI) δ = -Jᵀr`.
//!
//! Interleaving the variables along the band (`dt0, pose1, dt1, pose2, …`) makes every
//! edge touch a window of at most 11 consecutive variables (the acceleration edge: three
//! poses and two intervals), so the Hessian is banded with half-bandwidth ≤ 10 and a banded
//! Cholesky costs O(n·b²) instead of O(n³).

use nalgebra::{DMatrix, DVector};

/// A symmetric matrix stored as its lower band: `data[i*(kd+1) + kd + j - i] = A(i, j)` for
/// `i - kd ≤ j ≤ i`.
#[derive(Clone, Debug, PartialEq)]
pub struct BandedMatrix {
    n: usize,
    kd: usize,
    data: Vec<f64>,
}

/// The Cholesky factor `L` of a [`BandedMatrix`] (same storage).
#[derive(Clone, Debug, PartialEq)]
pub struct BandedCholesky(BandedMatrix);

impl BandedMatrix {
    /// A zero `n × n` matrix of half-bandwidth `kd`.
    pub fn zeros(n: usize, kd: usize) -> Self {
        BandedMatrix { n, kd, data: vec![0.0; n * (kd + 1)] }
    }

    /// Dimension.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Half-bandwidth.
    pub fn kd(&self) -> usize {
        self.kd
    }

    fn at(&self, i: usize, j: usize) -> usize {
        i * (self.kd + 1) + self.kd + j - i
    }

    /// `A(i, j) += v` for `j ≤ i ≤ j + kd` (the lower triangle; the matrix is symmetric).
    pub fn add_lower(&mut self, i: usize, j: usize, v: f64) {
        debug_assert!(j <= i && i - j <= self.kd);
        let k = self.at(i, j);
        self.data[k] += v;
    }

    /// `A(i, j)` for any `i, j` (0 outside the band).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        if i - j > self.kd { 0.0 } else { self.data[self.at(i, j)] }
    }

    /// `A(i, i) += v` for every i.
    pub fn add_diagonal(&mut self, v: f64) {
        for i in 0..self.n {
            let k = self.at(i, i);
            self.data[k] += v;
        }
    }

    /// Largest diagonal entry.
    pub fn max_diagonal(&self) -> f64 {
        (0..self.n).map(|i| self.data[self.at(i, i)]).fold(0.0, f64::max)
    }

    /// Cholesky factorisation, `None` if the matrix is not (numerically) positive definite.
    pub fn cholesky(mut self) -> Option<BandedCholesky> {
        let kd = self.kd;
        for j in 0..self.n {
            let lo = j.saturating_sub(kd);
            let mut d = self.data[self.at(j, j)];
            for k in lo..j {
                let l = self.data[self.at(j, k)];
                d -= l * l;
            }
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let djj = d.sqrt();
            let k = self.at(j, j);
            self.data[k] = djj;
            for i in j + 1..(j + kd + 1).min(self.n) {
                let mut s = self.data[self.at(i, j)];
                for k in i.saturating_sub(kd)..j {
                    s -= self.data[self.at(i, k)] * self.data[self.at(j, k)];
                }
                let k = self.at(i, j);
                self.data[k] = s / djj;
            }
        }
        Some(BandedCholesky(self))
    }
}

impl BandedCholesky {
    /// Solves `A x = b`.
    #[allow(clippy::needless_range_loop)] // banded index arithmetic
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let l = &self.0;
        let (n, kd) = (l.n, l.kd);
        let mut y = b.to_vec();
        for i in 0..n {
            let mut s = y[i];
            for k in i.saturating_sub(kd)..i {
                s -= l.data[l.at(i, k)] * y[k];
            }
            y[i] = s / l.data[l.at(i, i)];
        }
        for i in (0..n).rev() {
            let mut s = y[i];
            for k in i + 1..(i + kd + 1).min(n) {
                s -= l.data[l.at(k, i)] * y[k];
            }
            y[i] = s / l.data[l.at(i, i)];
        }
        y
    }
}

/// The normal-equation matrix in either storage.
#[derive(Clone, Debug)]
pub(crate) enum Hessian {
    Banded(BandedMatrix),
    Dense(DMatrix<f64>),
}

impl Hessian {
    pub(crate) fn zeros(n: usize, kd: usize, dense: bool) -> Self {
        if dense { Hessian::Dense(DMatrix::zeros(n, n)) } else { Hessian::Banded(BandedMatrix::zeros(n, kd)) }
    }

    /// `H(i, j) += v` for `i ≥ j` (and its mirror for the dense storage).
    pub(crate) fn add_lower(&mut self, i: usize, j: usize, v: f64) {
        match self {
            Hessian::Banded(m) => m.add_lower(i, j, v),
            Hessian::Dense(m) => {
                m[(i, j)] += v;
                if i != j {
                    m[(j, i)] += v;
                }
            }
        }
    }

    pub(crate) fn max_diagonal(&self) -> f64 {
        match self {
            Hessian::Banded(m) => m.max_diagonal(),
            Hessian::Dense(m) => m.diagonal().iter().copied().fold(0.0, f64::max),
        }
    }

    /// Solves `(H + λI) δ = rhs`, `None` if not positive definite.
    pub(crate) fn solve_damped(&self, lambda: f64, rhs: &[f64]) -> Option<Vec<f64>> {
        match self {
            Hessian::Banded(m) => {
                let mut a = m.clone();
                a.add_diagonal(lambda);
                Some(a.cholesky()?.solve(rhs))
            }
            Hessian::Dense(m) => {
                let n = m.nrows();
                let a = m + DMatrix::identity(n, n) * lambda;
                let chol = a.cholesky()?;
                Some(chol.solve(&DVector::from_column_slice(rhs)).as_slice().to_vec())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn banded_cholesky_matches_dense() {
        let (n, kd) = (23, 4);
        let mut b = BandedMatrix::zeros(n, kd);
        let mut d = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for j in i.saturating_sub(kd)..=i {
                let v = if i == j { 10.0 + i as f64 } else { ((i * 31 + j * 17) % 7) as f64 * 0.3 - 1.0 };
                b.add_lower(i, j, v);
                d[(i, j)] = v;
                d[(j, i)] = v;
            }
        }
        let rhs: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let x = b.cholesky().unwrap().solve(&rhs);
        let y = d.cholesky().unwrap().solve(&DVector::from_column_slice(&rhs));
        for i in 0..n {
            assert!((x[i] - y[i]).abs() < 1e-10);
        }
    }
}
