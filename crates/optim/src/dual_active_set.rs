//! The dual active-set method of Goldfarb and Idnani (Math. Programming 27, 1983) for a QP
//! whose Hessian is the identity,
//!
//! `min_e ½|e|² + cᵀe  s.t.  nᵢᵀe ≤ bᵢ (the dense rows),  |e_k| ≤ Δ (the box),`
//!
//! which is the constrained SQP's step QP in its scaled variables when the linearized
//! constraints can be met ([`crate::step_qp`]). It starts from the unconstrained minimum
//! e = −c and adds, one at a time, the most violated constraint, dropping those whose
//! multiplier would turn negative; every iterate is dual feasible, so it ends, after finitely
//! many steps in exact arithmetic, at the solution or with the proof that the rows cannot be met.
//! The box sides it handles by fixing their coordinates: only the active rows are factored,
//! on the free coordinates (see `solve_inline`).
//!
//! Where an interior-point method factors a KKT system of every row at each of its ~20
//! iterations, this one works on the rows that end up active, and the step QPs of the kick's
//! height optimization have few of them besides the box: the box rows it handles as unit
//! normals, never storing them.

use nalgebra::{DMatrix, DVector};

use crate::active_rows::ActiveRows;

/// Why the method stopped without a solution.
#[derive(Clone, Debug, PartialEq)]
pub enum DualActiveSetFailure {
    /// The constraints cannot all be met (a violated row depends linearly on active rows whose
    /// multipliers cannot give way).
    Infeasible,
    /// The iteration limit was reached (cycling by rounding).
    IterationLimit,
}

/// What [`solve`] returns.
pub type Solved = Result<DualActiveSetSolution, DualActiveSetFailure>;

/// The solution.
#[derive(Clone, Debug)]
pub struct DualActiveSetSolution {
    /// The minimizer e.
    pub e: Vec<f64>,
    /// The multiplier of each dense row (zero where inactive).
    pub multipliers: Vec<f64>,
    /// The multipliers of the box (zero past the boxed variables): `upper[k]` of e_k ≤ Δ,
    /// `lower[k]` of −e_k ≤ Δ.
    pub box_upper: Vec<f64>,
    /// See `box_upper`.
    pub box_lower: Vec<f64>,
    /// Constraints added and dropped on the way.
    pub iterations: usize,
}

/// A constraint: a dense row (its column in the normals) or a side of the box (coordinate,
/// sign: sign·e_k ≤ Δ).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Constraint {
    Row(usize),
    Box(usize, f64),
}

/// Relative size below which a new normal's component outside the active normals' span counts
/// as zero (the normal then depends on the active ones).
pub(crate) const DEPENDENCE_TOLERANCE: f64 = 1e-10;

/// A row counts as met when its violation, as a distance in e, is within this.
const FEASIBILITY_TOLERANCE: f64 = 1e-11;

/// The QP: `normals` holds nᵢ as columns (n × m), `rhs` the bᵢ, `linear` c (length n), `trust`
/// Δ (> 0; infinite: no box) on the first `boxed` variables.
///
/// Which violated constraint to add is free (every choice keeps the iterates dual feasible):
/// a scan of all of them costs as much as a dozen additions, so one scan's violated
/// constraints are taken in order of their violation then, each re-checked before it is added,
/// and the next scan waits until they are all met or added.
///
/// On x86-64 CPUs with AVX2 the same code runs compiled for AVX2 (twice the vector width in the
/// dot products and vector updates that take most of its time); it does the same
/// operations in the same order, so the results are bitwise those of the portable build
/// (tested).
pub fn solve(normals: &DMatrix<f64>, rhs: &[f64], linear: &[f64], trust: f64, boxed: usize) -> Solved {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { solve_avx2(normals, rhs, linear, trust, boxed) };
    }
    solve_inline(normals, rhs, linear, trust, boxed)
}

/// [`solve`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn solve_avx2(normals: &DMatrix<f64>, rhs: &[f64], linear: &[f64], trust: f64, boxed: usize) -> Solved {
    solve_inline(normals, rhs, linear, trust, boxed)
}

/// The method, inlined into [`solve`] and [`solve_avx2`] (with its helpers): one build each.
///
/// The active set is a set of box sides B and of dense rows A. A box side fixes its
/// coordinate, so the active normals' span is that of the unit vectors of B plus that of the
/// rows restricted to the free coordinates F (N_{F,A}); only the latter is factored
/// ([`ActiveRows`]: N_{F,A} = QR, Q orthonormal and zero on B, with T = R⁻¹). For a
/// constraint p with normal n_p: β = TQᵀn_{p,F} (the active rows' share of n_p),
/// z = −(n_{p,F} − QQᵀn_{p,F}) (the step in e: zero on B, orthogonal to every active normal),
/// and each active box side k's share σ_k(n_{p,k} − Σ_a β_a n_{a,k}). Each change of the
/// active set costs O(n|A| + |A|²): the kick's step QPs end with ~156 box sides and ~6 rows
/// active of 172 variables, where the factorization of all active normals this replaced (J, R
/// of n × n, Givens-updated) cost O(n²) per change (on the kick's height optimization, 2.6 s
/// of GI time in 400 step QPs, 0.8 s with this factorization, 0.7 s with the start below).
#[inline(always)]
fn solve_inline(normals: &DMatrix<f64>, rhs: &[f64], linear: &[f64], trust: f64, boxed: usize) -> Solved {
    let n = normals.nrows();
    assert!(boxed <= n, "dual active set: more boxed variables than variables");
    let m = normals.ncols();
    assert_eq!(rhs.len(), m, "dual active set: one right-hand side per row");
    assert_eq!(
        linear.len(),
        n,
        "dual active set: the linear term has the variables' length"
    );
    let norms: Vec<f64> = (0..m).map(|i| normals.column(i).norm()).collect();
    let mut e = DVector::from_iterator(n, linear.iter().map(|v| -v));
    let mut factor = ActiveRows::new(n);
    let mut coefficients = vec![0.0; n];
    // 1 on the free coordinates, 0 on those an active box side fixes.
    let mut free = vec![1.0; n];
    let mut active: Vec<Constraint> = Vec::new();
    let mut u: Vec<f64> = Vec::new();
    let mut np = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut fitted = vec![0.0; n];
    let mut beta = vec![0.0; n];
    let mut rv: Vec<f64> = Vec::new();
    let mut row_values = DVector::<f64>::zeros(m);
    let mut is_active_row = vec![false; m];
    let mut is_active_box = vec![[false; 2]; n];
    let mut iterations = 0usize;
    let limit = 20 * (n + m) + 100;
    let mut candidates: Vec<(Constraint, f64)> = Vec::new();
    // Every box side the unconstrained minimum −c violates starts active, at e_k = ±Δ with
    // the multiplier |c_k| − Δ > 0: the minimum of the QP with those sides as equalities and
    // nothing else, so the start is dual feasible, as the method needs. (Adding them one by
    // one from e = −c reaches the same point: each is a unit normal orthogonal to the others.)
    if trust.is_finite() {
        for k in 0..boxed {
            let sign = if e[k] > 0.0 { 1.0 } else { -1.0 };
            let violation = sign * e[k] - trust;
            if violation > FEASIBILITY_TOLERANCE {
                let c = Constraint::Box(k, sign);
                e[k] = sign * trust;
                free[k] = 0.0;
                active.push(c);
                u.push(violation);
                mark(c, true, &mut is_active_row, &mut is_active_box);
            }
        }
    }
    loop {
        // The next violated constraint: from the last scan's, re-checked; a new scan when none
        // of them is still violated.
        let mut next = None;
        while let Some((c, _)) = candidates.pop() {
            let scale = match c {
                Constraint::Row(i) => norms[i],
                Constraint::Box(..) => 1.0,
            };
            if !is_active(c, &is_active_row, &is_active_box)
                && constraint_value(c, normals, &e) - rhs_of(c, rhs, trust) > FEASIBILITY_TOLERANCE * scale
            {
                next = Some(c);
                break;
            }
        }
        if next.is_none() {
            normals.tr_mul_to(&e, &mut row_values);
            for i in 0..m {
                if is_active_row[i] {
                    continue;
                }
                if norms[i] == 0.0 {
                    // 0 ≤ bᵢ, which no step changes.
                    if rhs[i] < -FEASIBILITY_TOLERANCE {
                        return Err(DualActiveSetFailure::Infeasible);
                    }
                    continue;
                }
                let v = (row_values[i] - rhs[i]) / norms[i];
                if v > FEASIBILITY_TOLERANCE {
                    candidates.push((Constraint::Row(i), v));
                }
            }
            if trust.is_finite() {
                for k in 0..boxed {
                    for (side, sign) in [(0, 1.0), (1, -1.0)] {
                        let v = sign * e[k] - trust;
                        if !is_active_box[k][side] && v > FEASIBILITY_TOLERANCE {
                            candidates.push((Constraint::Box(k, sign), v));
                        }
                    }
                }
            }
            // Most violated last, to be popped first.
            candidates.sort_by(|a, b| a.1.total_cmp(&b.1));
            next = candidates.pop().map(|(c, _)| c);
        }
        let Some(p) = next else {
            break;
        };
        let scale = match p {
            Constraint::Row(i) => norms[i],
            Constraint::Box(..) => 1.0,
        };
        // Add p, dropping active constraints as their multipliers reach zero.
        let mut u_p = 0.0;
        loop {
            iterations += 1;
            if iterations > limit {
                return Err(DualActiveSetFailure::IterationLimit);
            }
            // n_p on the free coordinates (a side of a free coordinate's box, or a row).
            match p {
                Constraint::Row(i) => {
                    for ((v, a), f) in np.iter_mut().zip(normals.column(i).as_slice()).zip(&free) {
                        *v = a * f;
                    }
                }
                Constraint::Box(k, sign) => {
                    np.fill(0.0);
                    np[k] = sign * free[k];
                }
            }
            // z = −(n_{p,F} − N_{F,A}β), β the least-squares fit of n_{p,F} by N_{F,A}.
            let q_rows = factor.len();
            factor.fit(normals, &np, &mut z, &mut coefficients, &mut beta, &mut fitted);
            for v in z.iter_mut() {
                *v = -*v;
            }
            let z_norm_sq: f64 = z.iter().map(|v| v * v).sum();
            let independent = z_norm_sq.sqrt() > DEPENDENCE_TOLERANCE * scale;
            // Each active constraint's share r of n_p (its multiplier falls by t·r).
            rv.clear();
            for c in &active {
                rv.push(match *c {
                    Constraint::Row(i) => beta[factor.position(i)],
                    Constraint::Box(k, sign) => {
                        // (p is not a side of a fixed coordinate: n_p's entry is the row's.)
                        let full = match p {
                            Constraint::Row(i) => normals[(k, i)],
                            Constraint::Box(..) => 0.0,
                        };
                        sign * (full - fitted[k])
                    }
                });
            }
            // The partial step: the largest t that keeps the active multipliers ≥ 0.
            let mut partial: Option<(usize, f64)> = None;
            for (a, &ra) in rv.iter().enumerate() {
                if ra > 0.0 {
                    let t = u[a] / ra;
                    if partial.is_none_or(|(_, tp)| t < tp) {
                        partial = Some((a, t));
                    }
                }
            }
            let violation = constraint_value(p, normals, &e) - rhs_of(p, rhs, trust);
            // (Rounding may leave p met after a partial step: it joins with a zero step.)
            let full = independent.then(|| violation.max(0.0) / z_norm_sq);
            let (t, drop) = match (full, partial) {
                (None, None) => return Err(DualActiveSetFailure::Infeasible),
                (None, Some((a, tp))) => (tp, Some(a)),
                (Some(tf), Some((a, tp))) if tp < tf => (tp, Some(a)),
                (Some(tf), _) => (tf, None),
            };
            if independent {
                for (ek, zk) in e.iter_mut().zip(&z) {
                    *ek += t * zk;
                }
            }
            for (ua, ra) in u.iter_mut().zip(&rv) {
                *ua -= t * ra;
            }
            u_p += t;
            let refactored = match drop {
                None => {
                    active.push(p);
                    u.push(u_p);
                    mark(p, true, &mut is_active_row, &mut is_active_box);
                    match p {
                        Constraint::Row(i) => {
                            // −z is n_p's part outside the span.
                            let z_norm = z_norm_sq.sqrt();
                            for v in z.iter_mut() {
                                *v = -*v / z_norm;
                            }
                            factor.append(normals, &free, i, &z, &coefficients[..q_rows], z_norm)
                        }
                        Constraint::Box(k, _) => {
                            free[k] = 0.0;
                            factor.fix(normals, &free, k)
                        }
                    }
                }
                Some(a) => {
                    let c = active.remove(a);
                    u.remove(a);
                    mark(c, false, &mut is_active_row, &mut is_active_box);
                    match c {
                        Constraint::Row(i) => factor.remove(normals, &free, i),
                        Constraint::Box(k, _) => {
                            free[k] = 1.0;
                            factor.release(normals, &free, k)
                        }
                    }
                }
            };
            if !refactored {
                // The active rows lost their independence on the free coordinates to rounding.
                return Err(DualActiveSetFailure::IterationLimit);
            }
            if drop.is_none() {
                break;
            }
        }
    }
    let mut multipliers = vec![0.0; m];
    let (mut box_upper, mut box_lower) = (vec![0.0; n], vec![0.0; n]);
    for (c, &v) in active.iter().zip(&u) {
        match *c {
            Constraint::Row(i) => multipliers[i] = v,
            Constraint::Box(k, sign) if sign > 0.0 => box_upper[k] = v,
            Constraint::Box(k, _) => box_lower[k] = v,
        }
    }
    Ok(DualActiveSetSolution {
        e: e.iter().copied().collect(),
        multipliers,
        box_upper,
        box_lower,
        iterations,
    })
}

#[inline(always)]
fn constraint_value(c: Constraint, normals: &DMatrix<f64>, e: &DVector<f64>) -> f64 {
    match c {
        Constraint::Row(i) => normals.column(i).dot(e),
        Constraint::Box(k, sign) => sign * e[k],
    }
}

#[inline(always)]
fn rhs_of(c: Constraint, rhs: &[f64], trust: f64) -> f64 {
    match c {
        Constraint::Row(i) => rhs[i],
        Constraint::Box(..) => trust,
    }
}

#[inline(always)]
fn is_active(c: Constraint, rows: &[bool], boxes: &[[bool; 2]]) -> bool {
    match c {
        Constraint::Row(i) => rows[i],
        Constraint::Box(k, sign) => boxes[k][usize::from(sign < 0.0)],
    }
}

#[inline(always)]
fn mark(c: Constraint, value: bool, rows: &mut [bool], boxes: &mut [[bool; 2]]) {
    match c {
        Constraint::Row(i) => rows[i] = value,
        Constraint::Box(k, sign) => boxes[k][usize::from(sign < 0.0)] = value,
    }
}

/// aᵀb with four partial sums (which the compiler can keep in vector registers).
#[inline(always)]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    acc[0] + acc[1] + acc[2] + acc[3] + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::Rng;
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

    /// The same QP in Clarabel: (e, status).
    fn clarabel(normals: &DMatrix<f64>, rhs: &[f64], linear: &[f64], trust: f64) -> (Vec<f64>, SolverStatus) {
        let (n, m) = normals.shape();
        let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
        for k in 0..n {
            for i in 0..m {
                rowval.push(i);
                nzval.push(normals[(k, i)]);
            }
            rowval.push(m + k);
            nzval.push(1.0);
            rowval.push(m + n + k);
            nzval.push(-1.0);
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(m + 2 * n, n, colptr, rowval, nzval);
        let p = CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), vec![1.0; n]);
        let mut b = rhs.to_vec();
        b.extend(std::iter::repeat_n(trust, 2 * n));
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-11)
            .tol_gap_rel(1e-11)
            .tol_feas(1e-11)
            .build()
            .unwrap();
        let cones = [SupportedConeT::NonnegativeConeT(m + 2 * n)];
        let mut solver = DefaultSolver::new(&p, linear, &a, &b, &cones, settings).unwrap();
        solver.solve();
        (solver.solution.x.clone(), solver.solution.status)
    }

    fn random_qp(rng: &mut Rng, n: usize, m: usize) -> (DMatrix<f64>, Vec<f64>, Vec<f64>) {
        let normals = DMatrix::from_fn(n, m, |_, _| rng.symmetric());
        // The rows are met at e = 0 with room, so the QP is feasible.
        let rhs = (0..m).map(|_| 0.05 + 0.3 * rng.symmetric().abs()).collect();
        let linear = (0..n).map(|_| 2.0 * rng.symmetric()).collect();
        (normals, rhs, linear)
    }

    /// That `sol` is the QP's solution: within `reference_tolerance` of Clarabel's, and its
    /// KKT conditions (primal and dual feasibility, complementarity, stationarity).
    fn assert_solves(
        sol: &DualActiveSetSolution,
        normals: &DMatrix<f64>,
        rhs: &[f64],
        linear: &[f64],
        trust: f64,
        reference_tolerance: f64,
    ) {
        let (n, m) = normals.shape();
        let (reference, status) = clarabel(normals, rhs, linear, trust.min(1e6));
        assert_eq!(status, SolverStatus::Solved);
        let diff = sol
            .e
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            diff < reference_tolerance,
            "n {n} m {m} Δ {trust}: |e − e_ref|∞ = {diff:e}"
        );
        // KKT: e + c + Σuᵢnᵢ + box terms = 0, u ≥ 0, complementarity.
        let mut grad: Vec<f64> = (0..n)
            .map(|k| sol.e[k] + linear[k] + sol.box_upper[k] - sol.box_lower[k])
            .collect();
        for i in 0..m {
            assert!(sol.multipliers[i] >= 0.0);
            let slack = rhs[i] - normals.column(i).dot(&DVector::from_column_slice(&sol.e));
            assert!(slack > -1e-9, "row {i} violated by {}", -slack);
            assert!(sol.multipliers[i] * slack.abs() < 1e-9, "row {i}: complementarity");
            for (k, g) in grad.iter_mut().enumerate() {
                *g += sol.multipliers[i] * normals[(k, i)];
            }
        }
        let stationarity = grad.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(stationarity < 1e-9, "stationarity {stationarity:e}");
    }

    #[test]
    fn the_avx2_build_gives_bitwise_the_portable_builds_solution() {
        // On a CPU without AVX2 both calls run the portable build (and the test shows nothing).
        let mut rng = Rng(0x0123_4567_89ab_cdef);
        for (n, m, trust) in [(7, 12, 0.3), (33, 80, 0.1), (64, 40, 0.02)] {
            for _ in 0..4 {
                let (normals, rhs, linear) = random_qp(&mut rng, n, m);
                let fast = solve(&normals, &rhs, &linear, trust, n).unwrap();
                let portable = solve_inline(&normals, &rhs, &linear, trust, n).unwrap();
                assert_eq!(fast.iterations, portable.iterations);
                for (a, b) in fast
                    .e
                    .iter()
                    .chain(&fast.multipliers)
                    .chain(&fast.box_upper)
                    .chain(&fast.box_lower)
                    .zip(
                        portable
                            .e
                            .iter()
                            .chain(&portable.multipliers)
                            .chain(&portable.box_upper)
                            .chain(&portable.box_lower),
                    )
                {
                    assert_eq!(a.to_bits(), b.to_bits(), "n {n}, m {m}");
                }
            }
        }
    }

    #[test]
    fn random_feasible_qps_match_an_interior_point_solution() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for (n, m, trust) in [
            (3, 2, 10.0),
            (8, 20, 0.4),
            (20, 60, 0.2),
            (40, 15, 0.05),
            (30, 90, f64::INFINITY),
        ] {
            for _ in 0..5 {
                let (normals, rhs, linear) = random_qp(&mut rng, n, m);
                let sol = solve(&normals, &rhs, &linear, trust, n).unwrap();
                assert_solves(&sol, &normals, &rhs, &linear, trust, 1e-7);
            }
        }
    }

    #[test]
    fn qps_with_most_box_sides_active_and_low_rank_rows_match_an_interior_point_solution() {
        // The kick's shape: a linear term far outside the box (most coordinates end on a side)
        // and rows in groups of low rank (a foot's rows move with its few DOFs), some repeated,
        // so that fixing coordinates makes rows dependent on the free ones.
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        for (n, groups, trust) in [(30, 3, 0.05), (60, 6, 0.02), (90, 4, 0.1)] {
            for _ in 0..4 {
                let mut columns = Vec::new();
                for _ in 0..groups {
                    let basis: Vec<Vec<f64>> = (0..3).map(|_| (0..n).map(|_| rng.symmetric()).collect()).collect();
                    for _ in 0..8 {
                        let w: Vec<f64> = (0..3).map(|_| rng.symmetric()).collect();
                        let row: Vec<f64> = (0..n).map(|k| (0..3).map(|b| w[b] * basis[b][k]).sum()).collect();
                        columns.push(row.clone());
                        if rng.symmetric() > 0.6 {
                            columns.push(row.iter().map(|v| 2.0 * v).collect());
                        }
                    }
                }
                let m = columns.len();
                let normals = DMatrix::from_fn(n, m, |k, i| columns[i][k]);
                let rhs: Vec<f64> = (0..m).map(|_| 0.01 * rng.symmetric().abs()).collect();
                let linear: Vec<f64> = (0..n).map(|_| 0.5 * rng.symmetric()).collect();
                let sol = solve(&normals, &rhs, &linear, trust, n).unwrap();
                let on_box = sol.e.iter().filter(|v| (v.abs() - trust).abs() < 1e-12).count();
                assert!(on_box > n / 2, "most coordinates on the box: {on_box} of {n}");
                // (Clarabel's own accuracy on these degenerate rows is ~1e-7; the KKT conditions
                // are the exact test.)
                assert_solves(&sol, &normals, &rhs, &linear, trust, 1e-6);
                for k in 0..n {
                    assert!(sol.e[k].abs() <= trust + 1e-12, "coordinate {k} outside the box");
                    assert!(sol.box_upper[k] >= 0.0 && sol.box_lower[k] >= 0.0);
                    assert!(sol.box_upper[k] * (trust - sol.e[k]) < 1e-12, "upper side {k}");
                    assert!(sol.box_lower[k] * (trust + sol.e[k]) < 1e-12, "lower side {k}");
                }
            }
        }
    }

    #[test]
    fn repeated_and_opposite_rows_are_handled_as_dependent() {
        // Rows: e₀ + e₁ ≤ 1 three times (one scaled), and −e₀ − e₁ ≤ −1: together e₀ + e₁ = 1.
        let normals = DMatrix::from_column_slice(2, 4, &[1.0, 1.0, 1.0, 1.0, 2.0, 2.0, -1.0, -1.0]);
        let sol = solve(&normals, &[1.0, 1.0, 2.0, -1.0], &[-3.0, 1.0], f64::INFINITY, 2).unwrap();
        // min ½|e|² − 3e₀ + e₁ on e₀ + e₁ = 1: e = (2.5, −1.5).
        assert!(
            (sol.e[0] - 2.5).abs() < 1e-12 && (sol.e[1] + 1.5).abs() < 1e-12,
            "{:?}",
            sol.e
        );
        // Stationarity: e + c + Σ uᵢnᵢ = 0.
        for k in 0..2 {
            let g = sol.e[k] + [-3.0, 1.0][k] + (0..4).map(|i| sol.multipliers[i] * normals[(k, i)]).sum::<f64>();
            assert!(g.abs() < 1e-12, "stationarity {g:e}");
        }
        assert!(sol.multipliers.iter().all(|&u| u >= 0.0));
    }

    #[test]
    fn rows_that_cannot_be_met_are_reported_infeasible() {
        // e₀ ≤ −1 and −e₀ ≤ −1 (e₀ ≥ 1).
        let normals = DMatrix::from_column_slice(2, 2, &[1.0, 0.0, -1.0, 0.0]);
        assert_eq!(
            solve(&normals, &[-1.0, -1.0], &[0.0, 0.0], f64::INFINITY, 2).unwrap_err(),
            DualActiveSetFailure::Infeasible
        );
        // e₀ ≤ −1 outside the box |e| ≤ 0.5.
        let normals = DMatrix::from_column_slice(2, 1, &[1.0, 0.0]);
        assert_eq!(
            solve(&normals, &[-1.0], &[0.0, 0.0], 0.5, 2).unwrap_err(),
            DualActiveSetFailure::Infeasible
        );
    }

    #[test]
    fn the_box_alone_clips_the_unconstrained_minimum() {
        let normals = DMatrix::zeros(3, 0);
        let sol = solve(&normals, &[], &[-2.0, 0.3, 5.0], 1.0, 3).unwrap();
        assert_eq!(sol.e, vec![1.0, -0.3, -1.0]);
        assert_eq!(sol.box_upper, vec![1.0, 0.0, 0.0]);
        assert_eq!(sol.box_lower, vec![0.0, 0.0, 4.0]);
    }
}
