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
//! The active normals are kept as N_A = J₁R with J = [J₁ J₂] orthogonal (J starts as the
//! identity, since the Hessian is), updated by Givens rotations when a constraint is added or
//! dropped.
//!
//! Where an interior-point method factors a KKT system of every row at each of its ~20
//! iterations, this one works on the rows that end up active, and the step QPs of the kick's
//! height optimization have few of them besides the box: the box rows it handles as unit
//! normals, never storing them.

use nalgebra::{DMatrix, DVector};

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
const DEPENDENCE_TOLERANCE: f64 = 1e-10;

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
/// Givens rotations and the dot products that take most of its time); it does the same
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
    // J (n × n, orthogonal) and R (q × q upper triangular, in the leading block of an n × n
    // array), both column-major.
    let mut j = vec![0.0; n * n];
    for c in 0..n {
        j[c * n + c] = 1.0;
    }
    let mut r = vec![0.0; n * n];
    let mut active: Vec<Constraint> = Vec::new();
    let mut u: Vec<f64> = Vec::new();
    let mut d = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut rv = vec![0.0; n];
    let mut row_values = DVector::<f64>::zeros(m);
    let mut is_active_row = vec![false; m];
    let mut is_active_box = vec![[false; 2]; n];
    let mut iterations = 0usize;
    let limit = 20 * (n + m) + 100;
    let mut candidates: Vec<(Constraint, f64)> = Vec::new();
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
        // Add p, dropping active constraints as their multipliers reach zero.
        let mut u_p = 0.0;
        loop {
            iterations += 1;
            if iterations > limit {
                return Err(DualActiveSetFailure::IterationLimit);
            }
            let q = active.len();
            // d = Jᵀn_p.
            match p {
                Constraint::Row(i) => {
                    let normal = normals.column(i);
                    let normal = normal.as_slice();
                    for (c, dc) in d.iter_mut().enumerate() {
                        *dc = dot(&j[c * n..(c + 1) * n], normal);
                    }
                }
                Constraint::Box(k, sign) => {
                    for (c, dc) in d.iter_mut().enumerate() {
                        *dc = sign * j[c * n + k];
                    }
                }
            }
            let scale = match p {
                Constraint::Row(i) => norms[i],
                Constraint::Box(..) => 1.0,
            };
            // z = −J₂d₂; r solves R r = d₁ (by columns of R).
            z.fill(0.0);
            for c in q..n {
                let dc = d[c];
                if dc != 0.0 {
                    for (zk, jk) in z.iter_mut().zip(&j[c * n..(c + 1) * n]) {
                        *zk -= dc * jk;
                    }
                }
            }
            rv[..q].copy_from_slice(&d[..q]);
            for b in (0..q).rev() {
                let column = &r[b * n..b * n + b + 1];
                rv[b] /= column[b];
                let v = rv[b];
                for (ra, cb) in rv[..b].iter_mut().zip(column) {
                    *ra -= v * cb;
                }
            }
            let d2_norm_sq: f64 = d[q..].iter().map(|v| v * v).sum();
            let independent = d2_norm_sq.sqrt() > DEPENDENCE_TOLERANCE * scale;
            // The partial step: the largest t that keeps the active multipliers ≥ 0.
            let mut partial: Option<(usize, f64)> = None;
            for a in 0..q {
                if rv[a] > 0.0 {
                    let t = u[a] / rv[a];
                    if partial.is_none_or(|(_, tp)| t < tp) {
                        partial = Some((a, t));
                    }
                }
            }
            let violation = constraint_value(p, normals, &e) - rhs_of(p, rhs, trust);
            // (Rounding may leave p met after a partial step: it joins with a zero step.)
            let full = independent.then(|| violation.max(0.0) / d2_norm_sq);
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
            for a in 0..q {
                u[a] -= t * rv[a];
            }
            u_p += t;
            match drop {
                None => {
                    // p joins the active set: rotate d₂ onto its first entry.
                    for c in (q + 1..n).rev() {
                        let (x, y) = (d[c - 1], d[c]);
                        if y == 0.0 {
                            continue;
                        }
                        let h = x.hypot(y);
                        d[c - 1] = h;
                        d[c] = 0.0;
                        rotate_columns(&mut j, n, c - 1, x / h, y / h);
                    }
                    r[q * n..q * n + q + 1].copy_from_slice(&d[..=q]);
                    active.push(p);
                    u.push(u_p);
                    mark(p, true, &mut is_active_row, &mut is_active_box);
                    break;
                }
                Some(a) => {
                    mark(active[a], false, &mut is_active_row, &mut is_active_box);
                    active.remove(a);
                    u.remove(a);
                    // Remove R's column a and restore its triangle, rotating J's columns alike.
                    r.copy_within((a + 1) * n..q * n, a * n);
                    r[(q - 1) * n..q * n].fill(0.0);
                    for k in a..q - 1 {
                        let (x, y) = (r[k * n + k], r[k * n + k + 1]);
                        let h = x.hypot(y);
                        if h == 0.0 {
                            continue;
                        }
                        let (cs, sn) = (x / h, y / h);
                        for col in k..q - 1 {
                            let (v1, v2) = (r[col * n + k], r[col * n + k + 1]);
                            r[col * n + k] = cs * v1 + sn * v2;
                            r[col * n + k + 1] = -sn * v1 + cs * v2;
                        }
                        rotate_columns(&mut j, n, k, cs, sn);
                    }
                    for col in 0..q - 1 {
                        r[col * n + q - 1] = 0.0;
                    }
                }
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

/// Rotates the columns a and a + 1 of the column-major n × n matrix `j`:
/// (J_a, J_{a+1}) ← (c·J_a + s·J_{a+1}, −s·J_a + c·J_{a+1}).
#[inline(always)]
fn rotate_columns(j: &mut [f64], n: usize, a: usize, c: f64, s: f64) {
    let (left, right) = j[a * n..(a + 2) * n].split_at_mut(n);
    for (v1, v2) in left.iter_mut().zip(right.iter_mut()) {
        let (x, y) = (*v1, *v2);
        *v1 = c * x + s * y;
        *v2 = -s * x + c * y;
    }
}

/// aᵀb with four partial sums (which the compiler can keep in vector registers).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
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
                let (reference, status) = clarabel(&normals, &rhs, &linear, trust.min(1e6));
                assert_eq!(status, SolverStatus::Solved);
                let diff = sol
                    .e
                    .iter()
                    .zip(&reference)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(diff < 1e-7, "n {n} m {m} Δ {trust}: |e − e_ref|∞ = {diff:e}");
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
