//! Cholesky factorization of small dense symmetric positive definite matrices (row-major, the
//! lower triangle used), for the solvers' normal equations of a few to a few dozen unknowns
//! (pose and spline fits, the feasibility QP's active-set steps), without allocation.

/// Overwrites the lower triangle of the n × n matrix `m` (row-major) with its Cholesky factor L
/// (M = LLᵀ); the upper triangle is not read. False where M is not numerically positive definite
/// (a pivot ≤ 0 or not finite).
pub fn factor_in_place(m: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = m[j * n + j];
        for k in 0..j {
            d -= m[j * n + k] * m[j * n + k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        m[j * n + j] = d;
        for i in j + 1..n {
            let mut s = m[i * n + j];
            for k in 0..j {
                s -= m[i * n + k] * m[j * n + k];
            }
            m[i * n + j] = s / d;
        }
    }
    true
}

/// Solves LLᵀ x = b in place (b becomes x), L from [`factor_in_place`].
pub fn solve_in_place(l: &[f64], b: &mut [f64], n: usize) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_and_refuses_indefinite() {
        let mut a = vec![4.0, 2.0, 2.0, 3.0];
        let mut b = vec![2.0, 1.0];
        assert!(factor_in_place(&mut a, 2));
        solve_in_place(&a, &mut b, 2);
        assert!((b[0] - 0.5).abs() < 1e-15 && b[1].abs() < 1e-15);
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!factor_in_place(&mut a, 2));
        let mut a = vec![1.0, 0.0, 0.0, f64::NAN];
        assert!(!factor_in_place(&mut a, 2));
    }

    #[test]
    fn a_three_by_three_system_round_trips() {
        // M = AᵀA + I for a fixed A; x recovered from b = M x.
        let a = [[1.0, 2.0, 0.5], [0.0, -1.0, 3.0], [2.0, 0.3, 1.0]];
        let mut m = vec![0.0; 9];
        for i in 0..3 {
            for j in 0..3 {
                m[i * 3 + j] = (0..3).map(|k| a[k][i] * a[k][j]).sum::<f64>() + if i == j { 1.0 } else { 0.0 };
            }
        }
        let x = [0.3, -1.2, 2.5];
        let mut b: Vec<f64> = (0..3).map(|i| (0..3).map(|j| m[i * 3 + j] * x[j]).sum()).collect();
        assert!(factor_in_place(&mut m, 3));
        solve_in_place(&m, &mut b, 3);
        for k in 0..3 {
            assert!((b[k] - x[k]).abs() < 1e-13, "{b:?}");
        }
    }
}
