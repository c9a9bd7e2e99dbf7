//! Quasi-Newton Hessian approximations for the SQPs: BFGS with Powell's damping (which keeps
//! the matrix positive definite), optionally partitioned into independent blocks of variables
//! (Griewank & Toint's partitioned updating), which keeps H sparse for Clarabel. Measured on the
//! kick (20 samples): per-DOF blocks cut the step QP from about 35 ms to a few ms but the repair
//! then needed over 200 iterations instead of 94, so the SQPs use one dense block unless a
//! problem asks otherwise.

use clarabel::algebra::CscMatrix;
use nalgebra::{DMatrix, DVector};

/// BFGS with Powell's damping on one dense matrix.
pub fn damped_bfgs(h: &mut DMatrix<f64>, s: &[f64], y: &[f64]) {
    let s = DVector::from_column_slice(s);
    let mut y = DVector::from_column_slice(y);
    let hs = &*h * &s;
    let shs = s.dot(&hs);
    if shs <= 1e-16 {
        return;
    }
    let sy = s.dot(&y);
    if sy < 0.2 * shs {
        let theta = 0.8 * shs / (shs - sy);
        y = &y * theta + &hs * (1.0 - theta);
    }
    let sy = s.dot(&y);
    if sy > 1e-16 {
        *h += &y * y.transpose() / sy - &hs * hs.transpose() / shs;
    }
}

/// A block-diagonal damped-BFGS approximation, H₀ = I.
#[derive(Clone, Debug)]
pub struct BlockBfgs {
    n: usize,
    blocks: Vec<Vec<usize>>,
    block_of: Vec<(usize, usize)>,
    matrices: Vec<DMatrix<f64>>,
}

impl BlockBfgs {
    /// `n` variables in `blocks` (each variable in exactly one block; `None`: one dense block).
    pub fn new(n: usize, blocks: Option<Vec<Vec<usize>>>) -> Self {
        let blocks = blocks.filter(|b| {
            let mut seen = vec![false; n];
            b.iter()
                .flatten()
                .all(|&i| i < n && !std::mem::replace(&mut seen[i], true))
                && seen.iter().all(|s| *s)
        });
        let blocks = blocks.unwrap_or_else(|| vec![(0..n).collect()]);
        let mut block_of = vec![(0, 0); n];
        for (b, members) in blocks.iter().enumerate() {
            for (k, &i) in members.iter().enumerate() {
                block_of[i] = (b, k);
            }
        }
        let matrices = blocks.iter().map(|m| DMatrix::identity(m.len(), m.len())).collect();
        Self {
            n,
            blocks,
            block_of,
            matrices,
        }
    }

    /// Restarts every block from the identity (H₀ = I), e.g. when rounding has cost H its
    /// positive definiteness.
    pub fn reset(&mut self) {
        for m in &mut self.matrices {
            m.fill_with_identity();
        }
    }

    /// Updates every block with its parts of the step `s` and the gradient change `y`.
    pub fn update(&mut self, s: &[f64], y: &[f64]) {
        for (members, h) in self.blocks.iter().zip(self.matrices.iter_mut()) {
            let sb: Vec<f64> = members.iter().map(|&i| s[i]).collect();
            let yb: Vec<f64> = members.iter().map(|&i| y[i]).collect();
            damped_bfgs(h, &sb, &yb);
        }
    }

    /// H as a dense matrix.
    pub fn dense(&self) -> DMatrix<f64> {
        let mut h = DMatrix::zeros(self.n, self.n);
        for (members, m) in self.blocks.iter().zip(&self.matrices) {
            for (a, &i) in members.iter().enumerate() {
                for (b, &j) in members.iter().enumerate() {
                    h[(i, j)] = 0.5 * (m[(a, b)] + m[(b, a)]);
                }
            }
        }
        h
    }

    /// H's upper triangle as a Clarabel matrix with `extra` trailing zero rows/columns (for the
    /// QP's auxiliary variables).
    pub fn upper_triangle(&self, extra: usize) -> CscMatrix<f64> {
        let size = self.n + extra;
        let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
        let mut column: Vec<(usize, f64)> = Vec::new();
        for j in 0..self.n {
            let (b, kj) = self.block_of[j];
            column.clear();
            for (ki, &i) in self.blocks[b].iter().enumerate() {
                if i <= j {
                    let h = &self.matrices[b];
                    let v = 0.5 * (h[(ki, kj)] + h[(kj, ki)]);
                    if v != 0.0 {
                        column.push((i, v));
                    }
                }
            }
            column.sort_by_key(|e| e.0);
            for &(i, v) in &column {
                rowval.push(i);
                nzval.push(v);
            }
            colptr.push(rowval.len());
        }
        for _ in 0..extra {
            colptr.push(rowval.len());
        }
        CscMatrix::new(size, size, colptr, rowval, nzval)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damping_keeps_positive_definiteness_and_secant_holds_when_undamped() {
        let mut h = DMatrix::identity(3, 3);
        let s = [0.1, -0.2, 0.05];
        let y = [0.3, -0.5, 0.2]; // sᵀy > 0.2 sᵀHs: no damping
        damped_bfgs(&mut h, &s, &y);
        let hs = &h * DVector::from_column_slice(&s);
        for k in 0..3 {
            assert!((hs[k] - y[k]).abs() < 1e-12, "secant equation");
        }
        // Negative curvature: damped, still positive definite.
        damped_bfgs(&mut h, &[1.0, 0.0, 0.0], &[-1.0, 0.0, 0.0]);
        assert!(h.clone().cholesky().is_some());
    }

    #[test]
    fn reset_restarts_every_block_from_the_identity() {
        let mut b = BlockBfgs::new(3, Some(vec![vec![0, 2], vec![1]]));
        b.update(&[0.1, 0.2, -0.1], &[0.4, 0.1, -0.5]);
        assert_ne!(b.dense(), DMatrix::identity(3, 3));
        b.reset();
        assert_eq!(b.dense(), DMatrix::identity(3, 3));
    }

    #[test]
    fn blocks_stay_independent_and_the_matrix_is_well_formed() {
        let mut b = BlockBfgs::new(4, Some(vec![vec![0, 1], vec![2, 3]]));
        b.update(&[0.1, 0.2, -0.1, 0.3], &[0.2, 0.5, -0.3, 0.4]);
        let p = b.upper_triangle(1);
        assert_eq!(p.n, 5);
        // No entry couples block {0,1} with {2,3}.
        for j in 0..4 {
            for idx in p.colptr[j]..p.colptr[j + 1] {
                let i = p.rowval[idx];
                assert!(i <= j && (i < 2) == (j < 2), "entry ({i}, {j})");
            }
        }
        // A bad partition falls back to one block.
        let dense = BlockBfgs::new(3, Some(vec![vec![0, 1]]));
        assert_eq!(dense.blocks.len(), 1);
    }
}
