//! Forward substitution with a dense lower-triangular matrix L (column-major, as nalgebra stores
//! it) for many right-hand sides at once: the step QP's change of variables e = Lᵀz needs L⁻¹
//! applied to every sample row (~1300 on the kick's height optimization) each iteration.
//!
//! Each right-hand side b goes through the column-oriented substitution, in the same order and
//! with the same roundings as nalgebra's `solve_lower_triangular_mut`: for i = 0, 1, …:
//! bᵢ ← bᵢ / Lᵢᵢ, then bⱼ ← bⱼ − bᵢLⱼᵢ for j > i. The results are bitwise those of nalgebra
//! (tested), so the optimizers' paths do not change; what changes is the loop: the columns of L
//! are taken four at a time, and each bⱼ below them takes their four updates (in order) in a
//! register, in a loop over contiguous slices the compiler vectorizes (on the kick's height
//! optimization the substitutions took 16 % of its time in nalgebra's generic strided loop).

/// Solves L X = B in place for the columns of `b` (column-major, `n` rows, any number of
/// columns), `l` column-major n × n lower triangular (its upper part is not read). Returns
/// `false`, leaving `b` untouched, when a diagonal entry of L is zero.
pub fn solve_lower_in_place(l: &[f64], n: usize, b: &mut [f64]) -> bool {
    assert_eq!(l.len(), n * n, "L is not n × n");
    if n == 0 {
        return true;
    }
    assert_eq!(b.len() % n, 0, "B's length is not a multiple of n");
    if (0..n).any(|i| l[i * n + i] == 0.0) {
        return false;
    }
    // Each group of four columns is substituted on its own, so many columns split into two
    // halves (at a group boundary) on two threads give bitwise the same result.
    let columns = b.len() / n;
    if columns >= PARALLEL_COLUMNS && rayon::current_num_threads() > 1 {
        let (first, second) = b.split_at_mut(4 * columns.div_ceil(8) * n);
        rayon::join(
            || substitute_all(l, n, first, false),
            || substitute_all(l, n, second, false),
        );
    } else {
        substitute_all(l, n, b, false);
    }
    true
}

/// From this many right-hand sides on, [`solve_lower_in_place`] splits them over two threads
/// (the step QP's rows, a few hundred of ~170 entries each: milliseconds of work against a
/// join's microseconds; 550 columns of n = 172 took 0.65–0.86 ms split, 1.36–1.52 ms on one
/// thread, in a scratch timing on the 2-core machine).
const PARALLEL_COLUMNS: usize = 64;

/// L⁻¹ (column-major n × n) of `l` (column-major n × n lower triangular with a positive
/// diagonal, as a Cholesky factor has): bitwise nalgebra's `solve_lower_triangular_mut` on the
/// identity, skipping the rows above each group of four columns (the leading zeros of its first
/// column and more: their updates subtract zeros, which leaves the zeros +0). `None` when a
/// diagonal entry is not positive.
pub fn lower_inverse(l: &[f64], n: usize) -> Option<Vec<f64>> {
    assert_eq!(l.len(), n * n, "L is not n × n");
    if (0..n).any(|i| l[i * n + i] <= 0.0 || l[i * n + i].is_nan()) {
        return None;
    }
    let mut inv = vec![0.0; n * n];
    if n > 0 {
        substitute_all(l, n, &mut inv, true);
    }
    Some(inv)
}

/// Every group of four columns of `b` (n > 0); with `identity`, `b` is zero and becomes L⁻¹:
/// each column gets its 1 and starts at its group's first row. On x86-64 CPUs with AVX2 the
/// same code runs compiled for AVX2, with the same operations in the same order (bitwise the
/// same results, tested).
fn substitute_all(l: &[f64], n: usize, b: &mut [f64], identity: bool) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        unsafe { substitute_all_avx2(l, n, b, identity) };
        return;
    }
    substitute_all_inline(l, n, b, identity);
}

/// [`substitute_all`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn substitute_all_avx2(l: &[f64], n: usize, b: &mut [f64], identity: bool) {
    substitute_all_inline(l, n, b, identity);
}

#[inline(always)]
fn substitute_all_inline(l: &[f64], n: usize, b: &mut [f64], identity: bool) {
    for (g, group) in b.chunks_mut(4 * n).enumerate() {
        let first = if identity { 4 * g } else { 0 };
        if identity {
            for (k, column) in group.chunks_exact_mut(n).enumerate() {
                column[first + k] = 1.0;
            }
        }
        substitute_group(l, n, group, first);
    }
}

/// Up to four right-hand sides (`group`: their columns, n each), from row `first` (the rows
/// above it are zero and stay so): L's columns four at a time, each block's own triangle column
/// by column, then each bⱼ below it takes the block's four updates in order in a register.
#[inline(always)]
fn substitute_group(l: &[f64], n: usize, group: &mut [f64], first: usize) {
    let mut rhs: [&mut [f64]; 4] = Default::default();
    let mut m = 0;
    for column in group.chunks_exact_mut(n) {
        rhs[m] = column;
        m += 1;
    }
    let rhs = &mut rhs[..m];
    let mut i0 = first;
    while i0 < n {
        let ie = (i0 + 4).min(n);
        for i in i0..ie {
            let diag = l[i * n + i];
            for b in rhs.iter_mut() {
                let c = b[i] / diag;
                b[i] = c;
                for j in i + 1..ie {
                    b[j] -= c * l[i * n + j];
                }
            }
        }
        if ie - i0 == 4 {
            let column = |i: usize| &l[i * n + ie..(i + 1) * n];
            let (l0, l1, l2, l3) = (column(i0), column(i0 + 1), column(i0 + 2), column(i0 + 3));
            for b in rhs.iter_mut() {
                let (c0, c1, c2, c3) = (b[i0], b[i0 + 1], b[i0 + 2], b[i0 + 3]);
                for ((((bj, &x0), &x1), &x2), &x3) in b[ie..].iter_mut().zip(l0).zip(l1).zip(l2).zip(l3) {
                    let mut v = *bj;
                    v -= c0 * x0;
                    v -= c1 * x1;
                    v -= c2 * x2;
                    v -= c3 * x3;
                    *bj = v;
                }
            }
        }
        i0 = ie;
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::DMatrix;

    use super::*;
    use crate::test_rng::Rng;

    fn random_factor(rng: &mut Rng, n: usize) -> DMatrix<f64> {
        let a = DMatrix::from_fn(n, n, |_, _| rng.symmetric());
        let spd = &a * a.transpose() + DMatrix::identity(n, n) * 0.1;
        spd.cholesky().unwrap().l()
    }

    #[test]
    fn the_substitution_is_bitwise_nalgebras_for_any_number_of_right_hand_sides() {
        let mut rng = Rng(0x5eed_1234);
        // (70 and 133 columns: split over two threads.)
        for (n, columns) in [(1, 1), (3, 5), (17, 4), (40, 9), (64, 1), (33, 0), (40, 70), (37, 133)] {
            let l = random_factor(&mut rng, n);
            let b = DMatrix::from_fn(n, columns, |_, _| 10.0 * rng.symmetric());
            let mut want = b.clone();
            assert!(l.solve_lower_triangular_mut(&mut want));
            let mut got = b.clone();
            assert!(solve_lower_in_place(l.as_slice(), n, got.as_mut_slice()));
            for (g, w) in got.iter().zip(want.iter()) {
                assert_eq!(g.to_bits(), w.to_bits(), "n {n}, {columns} columns");
            }
            // And it solves: L X = B to rounding.
            let residual = (&l * &got - &b).amax();
            assert!(residual < 1e-9 * (1.0 + b.amax()), "residual {residual}");
        }
    }

    #[test]
    fn the_inverse_is_bitwise_nalgebras_and_inverts() {
        let mut rng = Rng(0xfeed_beef);
        for n in [1, 2, 7, 30] {
            let l = random_factor(&mut rng, n);
            let mut want = DMatrix::identity(n, n);
            assert!(l.solve_lower_triangular_mut(&mut want));
            let got = lower_inverse(l.as_slice(), n).unwrap();
            for (g, w) in got.iter().zip(want.iter()) {
                assert_eq!(g.to_bits(), w.to_bits(), "n {n}");
            }
            let product = &l * DMatrix::from_column_slice(n, n, &got);
            assert!((product - DMatrix::identity(n, n)).amax() < 1e-9);
        }
    }

    #[test]
    fn the_avx2_build_gives_bitwise_the_portable_builds_results() {
        // On a CPU without AVX2 both calls run the portable build (and the test shows nothing).
        let mut rng = Rng(0x7777_1234_abcd);
        for (n, columns) in [(5, 3), (29, 11), (50, 8)] {
            let l = random_factor(&mut rng, n);
            let b = DMatrix::from_fn(n, columns, |_, _| rng.symmetric());
            let (mut fast, mut portable) = (b.clone(), b.clone());
            substitute_all(l.as_slice(), n, fast.as_mut_slice(), false);
            substitute_all_inline(l.as_slice(), n, portable.as_mut_slice(), false);
            assert!(
                fast.iter()
                    .zip(portable.iter())
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
            let (mut fast, mut portable) = (vec![0.0; n * n], vec![0.0; n * n]);
            substitute_all(l.as_slice(), n, &mut fast, true);
            substitute_all_inline(l.as_slice(), n, &mut portable, true);
            assert!(fast.iter().zip(&portable).all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }

    #[test]
    fn a_zero_diagonal_is_refused_and_leaves_b_untouched() {
        let l = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 2.0, 0.0]);
        let mut b = vec![1.0, 2.0, 3.0, 4.0];
        assert!(!solve_lower_in_place(l.as_slice(), 2, &mut b));
        assert_eq!(b, vec![1.0, 2.0, 3.0, 4.0]);
        assert!(lower_inverse(l.as_slice(), 2).is_none());
    }
}
