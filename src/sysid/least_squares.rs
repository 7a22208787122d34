//! Linear least squares `y = Phi theta` (3.12): a one-shot solver by SVD (accurate to round-off,
//! used by the studies) and an accumulator of the normal equations (bounded memory, used online).

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum LsError {
    #[error("least squares: {rows} rows for {cols} unknowns (need at least as many rows)")]
    TooFewRows { rows: usize, cols: usize },
    #[error("least squares: regressor matrix is rank deficient (rank {rank} < {cols})")]
    RankDeficient { rank: usize, cols: usize },
    #[error("least squares: {0}")]
    Invalid(String),
}

/// Solves `min ||Phi theta - y||` by singular value decomposition. Rejects rank-deficient
/// problems (singular values below `1e-12 * largest`) instead of returning an arbitrary solution.
pub fn least_squares(phi: &DMatrix<f64>, y: &DVector<f64>) -> Result<DVector<f64>, LsError> {
    let (rows, cols) = phi.shape();
    if y.len() != rows {
        return Err(LsError::Invalid(format!(
            "{rows} regressor rows but {} outputs",
            y.len()
        )));
    }
    if rows < cols || cols == 0 {
        return Err(LsError::TooFewRows { rows, cols });
    }
    if phi.iter().chain(y.iter()).any(|x| !x.is_finite()) {
        return Err(LsError::Invalid("data contain NaN or infinity".into()));
    }
    let svd = phi.clone().svd(true, true);
    let smax = svd.singular_values.max();
    let eps = smax * 1e-12;
    let rank = svd.rank(eps);
    if rank < cols {
        return Err(LsError::RankDeficient { rank, cols });
    }
    svd.solve(y, eps)
        .map_err(|e| LsError::Invalid(e.to_string()))
}

/// Condition number (largest / smallest singular value) of a regressor matrix.
pub fn condition_number(phi: &DMatrix<f64>) -> f64 {
    let sv = phi.clone().svd(false, false).singular_values;
    sv.max() / sv.min()
}

/// Running sums `Phi^T Phi` and `Phi^T y` of a least-squares problem: rows are added one at a
/// time in O(n^2) and the memory does not grow with the number of rows.
#[derive(Debug, Clone)]
pub struct NormalEquations {
    ata: DMatrix<f64>,
    aty: DVector<f64>,
    rows: usize,
}

impl NormalEquations {
    pub fn new(n: usize) -> Self {
        NormalEquations {
            ata: DMatrix::zeros(n, n),
            aty: DVector::zeros(n),
            rows: 0,
        }
    }

    pub fn unknowns(&self) -> usize {
        self.aty.len()
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Adds one row `phi . theta = y` (ignored when it holds a non-finite value).
    pub fn add(&mut self, phi: &[f64], y: f64) {
        let n = self.unknowns();
        debug_assert_eq!(phi.len(), n);
        if !y.is_finite() || phi.iter().any(|x| !x.is_finite()) {
            return;
        }
        for i in 0..n {
            self.aty[i] += phi[i] * y;
            for j in 0..=i {
                self.ata[(i, j)] += phi[i] * phi[j];
            }
        }
        self.rows += 1;
    }

    /// The least-squares solution (Cholesky of the normal equations; falls back to an SVD of
    /// the normal matrix when Cholesky fails), or an error when the rows do not determine it.
    pub fn solve(&self) -> Result<DVector<f64>, LsError> {
        let n = self.unknowns();
        if self.rows < n {
            return Err(LsError::TooFewRows {
                rows: self.rows,
                cols: n,
            });
        }
        let mut m = self.ata.clone();
        for i in 0..n {
            for j in 0..i {
                m[(j, i)] = m[(i, j)];
            }
        }
        let svd = m.clone().svd(false, false);
        let smax = svd.singular_values.max();
        let smin = svd.singular_values.min();
        // The normal matrix squares the condition number, so 1e-13 here is ~3e-7 on Phi.
        if smin.partial_cmp(&(smax * 1e-13)) != Some(std::cmp::Ordering::Greater) {
            let rank = svd
                .singular_values
                .iter()
                .filter(|&&s| s > smax * 1e-13)
                .count();
            return Err(LsError::RankDeficient { rank, cols: n });
        }
        match m.clone().cholesky() {
            Some(ch) => Ok(ch.solve(&self.aty)),
            None => m
                .svd(true, true)
                .solve(&self.aty, smax * 1e-13)
                .map_err(|e| LsError::Invalid(e.to_string())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_exact_linear_model_and_rejects_rank_deficiency() {
        let theta = [2.0, -0.5, 3.0];
        let rows: Vec<[f64; 3]> = (0..20)
            .map(|i| {
                let x = i as f64;
                [1.0, x, (0.3 * x).sin()]
            })
            .collect();
        let phi = DMatrix::from_fn(rows.len(), 3, |r, c| rows[r][c]);
        let y = DVector::from_iterator(
            rows.len(),
            rows.iter()
                .map(|r| r.iter().zip(theta).map(|(a, b)| a * b).sum()),
        );
        let est = least_squares(&phi, &y).unwrap();
        let mut ne = NormalEquations::new(3);
        for (r, yi) in rows.iter().zip(y.iter()) {
            ne.add(r, *yi);
        }
        let est2 = ne.solve().unwrap();
        for i in 0..3 {
            assert!((est[i] - theta[i]).abs() < 1e-12);
            assert!((est2[i] - theta[i]).abs() < 1e-9);
        }
        let dup = DMatrix::from_fn(10, 2, |r, _| r as f64);
        assert!(matches!(
            least_squares(&dup, &DVector::zeros(10)),
            Err(LsError::RankDeficient { .. })
        ));
        assert!(matches!(
            NormalEquations::new(3).solve(),
            Err(LsError::TooFewRows { .. })
        ));
    }
}
