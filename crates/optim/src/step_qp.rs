//! The step QP of both SQPs, solved in Clarabel in the scaled variables e = Lᵀz (H_z = LLᵀ, the
//! quasi-Newton matrix on the free variables z, below):
//!
//! `min_{d,t} ½ dᵀHd + cᵀd + w t  s.t.  gᵢᵀd − t ≤ bᵢ,  [t ≥ 0],  x_min ≤ x + d ≤ x_max,  |Lᵀz| ≤ Δ`
//!
//! (the minimax SQP: t = γ, w = 1, c = 0, bᵢ = −Kᵢ; the constrained SQP: t = σ ≥ 0, w the
//! penalty, c = ∇J, bᵢ = ε − Kᵢ). Tied variables (`ties`: pairs (anchor, follower) with equal
//! values in x) are one variable: d = Zz with Z the 0/1 matrix of the classes of tied
//! variables, H_z = ZᵀHZ, the rows Zᵀgᵢ, so every step keeps them exactly tied. In e, P is the
//! identity and the sample rows are n_s × n_z, so Clarabel factors a sparse KKT system instead of
//! one holding H's dense block (on the kick's 205 variables: 13 ms a step QP with the dense
//! block and faer's LDLᵀ, 23 ms with QDLDL, a few ms this way). The ties used to be equality
//! rows d_i − d_j = 0, dense in e like the sample rows: on the kick at n_s = 52 with a dense H
//! (34 ties, 52 sample rows, 12 bound rows), eliminating them and QDLDL instead of faer took
//! the repair from 2.09 s (31 iterations) to 1.23 s (28). The box trust region lives in H_z's
//! metric (the usual scaled trust region; with H = I it is the plain box on the free
//! variables, and a tied pair moves at most Δ/√2). Of x's bounds, only the rows a step inside the
//! box can reach are posed. The multipliers of the sample rows are those of the same
//! constraints on d.
//!
//! Row groups (`row_groups`): rows whose gradients span a space of low rank r — the spacetime
//! SQP's planted-foot rows of one sample, both signs of every coordinate of every sole vertex
//! (30 coordinates, rank 6 on the kick: a rigid foot's residuals move with its pose) — are
//! posed through an orthonormal basis U of that space: r auxiliary variables w = Uᵀe (equality
//! rows, dense) and each row cᵀw − t ≤ b with r + 1 entries, instead of one dense row each. On
//! the kick's height optimization (171 free variables, ~1280 rows of which ~650 within reach,
//! most of them planted-foot rows) this took the step QP's KKT factorization from most of an
//! iteration's time to a fraction: 200 iterations in 36 s instead of 88 s.
//!
//! The constrained SQP's QPs (t ≥ 0) are solved first by the dual active-set method of
//! Goldfarb and Idnani ([`crate::dual_active_set`]), for which the identity P in e is the
//! easiest case; Clarabel solves the minimax SQP's QPs (t free, no curvature) and any QP the
//! active-set method fails on. On the kick's height optimization the interior-point method
//! took ~150 ms a step QP (20 iterations, each factoring a KKT system of ~1300 rows) and the
//! active-set method ~20 ms, to a lower QP cost (by ~10⁻⁹ relative: it solves to rounding,
//! Clarabel to its tolerance).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

use crate::dual_active_set;
use crate::lower_triangular;
use crate::quasi_newton::BlockBfgs;

/// The data of one step QP (see the module documentation).
pub struct StepQp<'a> {
    /// The quasi-Newton matrix H.
    pub hessian: &'a BlockBfgs,
    /// c, the linear term in d (empty: zero).
    pub linear: &'a [f64],
    /// w, the cost of t.
    pub t_cost: f64,
    /// Whether t ≥ 0 is a constraint.
    pub t_nonnegative: bool,
    /// gᵢ, one per sample row.
    pub rows: &'a [Vec<f64>],
    /// bᵢ.
    pub rhs: &'a [f64],
    /// The current x.
    pub x: &'a [f64],
    /// x's lower bounds.
    pub lower: &'a [f64],
    /// x's upper bounds.
    pub upper: &'a [f64],
    /// Δ.
    pub trust: f64,
    /// Pairs (i, j) of variables that stay equal (one variable of the QP: d_i = d_j exactly).
    pub ties: &'a [(usize, usize)],
    /// Ranges of rows whose gradients span a space of low rank (the planted-foot rows of one
    /// sample: a rigid foot's residuals move with its few DOFs); each is posed through a basis
    /// of that space (see [`low_rank_group`]). Empty: none.
    pub row_groups: &'a [std::ops::Range<usize>],
}

/// The curvature μ/w given to t for the dual active-set method (see
/// `StepQp::solve_by_active_set`).
const ELASTIC_CURVATURE: f64 = 1e-9;

/// The error of a step QP whose quasi-Newton matrix has lost positive definiteness to rounding
/// (Powell's damping keeps it positive definite in exact arithmetic only).
pub const HESSIAN_NOT_POSITIVE_DEFINITE: &str = "the quasi-Newton matrix is not positive definite";
/// The relative margin by which the cheap bound on a row's reach must clear its right-hand
/// side for the row to be left untransformed (rounding in L⁻¹'s column sums and in the
/// substitution that would give the exact reach stays far below it).
const REACH_MARGIN: f64 = 1e-6;

/// The error of a step QP whose quasi-Newton matrix is numerically singular.
pub const HESSIAN_SINGULAR: &str = "the quasi-Newton matrix is singular";

/// Whether a step QP failed on its quasi-Newton matrix (not on the problem), or numerically in
/// Clarabel, which an ill-conditioned quasi-Newton matrix also causes.
fn failed_on_hessian(error: &str) -> bool {
    error == HESSIAN_NOT_POSITIVE_DEFINITE || error == HESSIAN_SINGULAR || error.ends_with("NumericalError")
}

/// Runs `solve` (a step QP) with `hessian`; when it fails on the quasi-Newton matrix (or
/// numerically), restarts the approximation from H = I and runs it once more.
pub fn with_hessian_restart<T>(
    hessian: &mut BlockBfgs,
    solve: impl Fn(&BlockBfgs) -> Result<T, String>,
) -> Result<T, String> {
    match solve(hessian) {
        Err(e) if failed_on_hessian(&e) => {
            hessian.reset();
            solve(hessian)
        }
        result => result,
    }
}

/// Makes each tied pair (anchor, follower) of `x` equal: the follower takes the anchor's value
/// (for a rest condition, the end posture stays). A start point the tie rows can keep.
pub fn tie(x: &mut [f64], ties: &[(usize, usize)]) {
    for &(anchor, follower) in ties {
        x[follower] = x[anchor];
    }
}

/// A step QP's solution.
#[derive(Clone, Debug)]
pub struct StepSolution {
    /// The step d (within x's bounds).
    pub d: Vec<f64>,
    /// t.
    pub t: f64,
    /// The multipliers of the sample rows.
    pub multipliers: Vec<f64>,
}

/// Clarabel's settings for a step QP: QDLDL (on the kick's step QPs at n_s = 52 with a dense
/// quasi-Newton matrix, 12.8 ms a QP against faer's supernodal LDLᵀ's 26.9 ms; both single
/// threaded, so results do not depend on the machine).
pub fn step_qp_settings() -> Result<DefaultSettings<f64>, String> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(100)
        .direct_solve_method("qdldl".to_owned())
        .build()
        .map_err(|e| format!("{e:?}"))
}

/// The classes of variables that tied pairs make equal (union–find over `ties`): the class of
/// each variable, numbered in order of first appearance, and the number of classes.
fn tie_classes(n: usize, ties: &[(usize, usize)]) -> (Vec<usize>, usize) {
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut parent: Vec<usize> = (0..n).collect();
    for &(i, j) in ties {
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        if a != b {
            parent[a.max(b)] = a.min(b);
        }
    }
    let mut class_of_root = vec![usize::MAX; n];
    let mut count = 0;
    let class = (0..n)
        .map(|j| {
            let r = root(&mut parent, j);
            if class_of_root[r] == usize::MAX {
                class_of_root[r] = count;
                count += 1;
            }
            class_of_root[r]
        })
        .collect();
    (class, count)
}

/// A step QP over the reduced variables z (one per class of tied variables; d = Zz): H_z = ZᵀHZ,
/// the rows and the linear term Zᵀ·, and each class's room the tightest of its members'.
struct ReducedQp {
    hessian: DMatrix<f64>,
    /// One column per sample row.
    rows: DMatrix<f64>,
    linear: DVector<f64>,
    /// How far each reduced variable may move down (≥ 0) and up (≥ 0) within x's bounds.
    room_down: Vec<f64>,
    room_up: Vec<f64>,
}

/// A step QP prepared for its right-hand sides ([`StepQp::prepare`]): the reduced QP, L (H_z =
/// LLᵀ), L⁻¹ and its column sums, the linear term and the rows transformed so far into e, and
/// the bound rows.
pub struct PreparedStepQp {
    /// Each variable's class of tied variables.
    class: Vec<usize>,
    reduced: ReducedQp,
    l: DMatrix<f64>,
    inv: DMatrix<f64>,
    inv_column_sums: Vec<f64>,
    /// The rows in e (L⁻¹gᵢ) where `transformed` says so; the others as in `reduced`.
    rows_e: DMatrix<f64>,
    transformed: Vec<bool>,
    linear_e: DVector<f64>,
    bound_rows: Vec<(usize, f64, f64)>,
}

/// Below this fraction of the largest singular value a direction of a row group is dropped
/// (the planted-foot rows' gradients come from finite differences: on the kick their
/// seventh singular value is ~5e-8 of the first, the sixth ~1.6e-2).
const GROUP_RANK_TOLERANCE: f64 = 1e-5;

/// The columns M (n × p, p rows of a group in e) as M ≈ U C, U (n × r) orthonormal, C (r × p),
/// from the eigen-decomposition of MᵀM, keeping the directions with singular values above
/// [`GROUP_RANK_TOLERANCE`] of the largest; `None` when that saves no dense row (r ≥ p / 2).
fn low_rank_group(columns: &DMatrix<f64>) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let p = columns.ncols();
    if p < 4 {
        return None;
    }
    let gram = columns.transpose() * columns;
    let eigen = gram.symmetric_eigen();
    let largest = eigen.eigenvalues.iter().copied().fold(0.0f64, f64::max);
    if largest <= 0.0 {
        return None;
    }
    let kept: Vec<usize> = (0..p)
        .filter(|&i| eigen.eigenvalues[i] > GROUP_RANK_TOLERANCE * GROUP_RANK_TOLERANCE * largest)
        .collect();
    let r = kept.len();
    if 2 * r >= p {
        return None;
    }
    // U = M V_r Σ_r⁻¹, C = Σ_r V_rᵀ = Uᵀ M.
    let mut basis = DMatrix::zeros(columns.nrows(), r);
    for (c, &i) in kept.iter().enumerate() {
        let sigma = eigen.eigenvalues[i].sqrt();
        let u = columns * eigen.eigenvectors.column(i) / sigma;
        basis.set_column(c, &u);
    }
    let coefficients = basis.transpose() * columns;
    Some((basis, coefficients))
}

/// How a step QP is solved: by the dual active-set method where it applies (t ≥ 0), else by
/// Clarabel's interior-point method; or by Clarabel alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepQpMethod {
    /// [`crate::dual_active_set`] for the constrained SQP's QPs, Clarabel for the others and
    /// where the active-set method fails.
    ActiveSet,
    /// Clarabel only.
    InteriorPoint,
}

impl StepQp<'_> {
    /// Solves the QP (by [`StepQpMethod::ActiveSet`]).
    pub fn solve(&self) -> Result<StepSolution, String> {
        self.solve_with(StepQpMethod::ActiveSet)
    }

    /// Solves the QP by `method`.
    pub fn solve_with(&self, method: StepQpMethod) -> Result<StepSolution, String> {
        let mut prepared = self.prepare()?;
        self.solve_prepared(&mut prepared, method)
    }

    /// What the QP's solution needs of H, the rows, x, its bounds and Δ, but not of the
    /// right-hand sides: for [`Self::solve_prepared`], once or again with other `rhs` (the
    /// second-order correction's QP differs from its step QP in them alone).
    pub fn prepare(&self) -> Result<PreparedStepQp, String> {
        let n = self.x.len();
        let ns = self.rows.len();
        if self.rhs.len() != ns
            || self.lower.len() != n
            || self.upper.len() != n
            || !(self.linear.is_empty() || self.linear.len() == n)
        {
            return Err("step QP: inconsistent sizes".into());
        }
        if self.ties.iter().any(|&(i, j)| i >= n || j >= n || i == j) {
            return Err("step QP: a tie names a variable out of range or itself".into());
        }
        if self.rows.iter().any(|g| g.len() != n) {
            return Err("step QP: a row has the wrong length".into());
        }
        let (class, nz) = tie_classes(n, self.ties);
        let h = self.hessian.dense();
        let mut reduced = ReducedQp {
            hessian: DMatrix::zeros(nz, nz),
            rows: DMatrix::zeros(nz, ns),
            linear: DVector::zeros(nz),
            room_down: vec![f64::INFINITY; nz],
            room_up: vec![f64::INFINITY; nz],
        };
        for j in 0..n {
            let cj = class[j];
            for i in 0..n {
                reduced.hessian[(class[i], cj)] += h[(i, j)];
            }
            if let Some(c) = self.linear.get(j) {
                reduced.linear[cj] += c;
            }
            let down = (self.x[j] - self.lower[j]).max(0.0);
            let up = (self.upper[j] - self.x[j]).max(0.0);
            reduced.room_down[cj] = reduced.room_down[cj].min(down);
            reduced.room_up[cj] = reduced.room_up[cj].min(up);
        }
        // Zᵀgᵢ row by row (each entry takes its class's members in increasing j, as before).
        for (r, gi) in self.rows.iter().enumerate() {
            let column = &mut reduced.rows.column_mut(r);
            for (j, g) in gi.iter().enumerate() {
                column[class[j]] += g;
            }
        }
        let chol = reduced
            .hessian
            .clone()
            .cholesky()
            .ok_or(HESSIAN_NOT_POSITIVE_DEFINITE)?;
        let l = chol.l();
        // L⁻¹; (L⁻ᵀ)_jk = (L⁻¹)_kj, so z_j = Σ_k (L⁻¹)_kj e_k and |z_j| ≤ Δ ‖column j of L⁻¹‖₁.
        let inv = DMatrix::from_vec(
            nz,
            nz,
            lower_triangular::lower_inverse(l.as_slice(), nz).ok_or(HESSIAN_SINGULAR)?,
        );
        // ‖L⁻¹e_j‖₁ per column j of L⁻¹.
        let inv_column_sums: Vec<f64> = (0..nz).map(|j| inv.column(j).iter().map(|v| v.abs()).sum()).collect();
        let mut linear_e = reduced.linear.clone();
        if !lower_triangular::solve_lower_in_place(l.as_slice(), nz, linear_e.as_mut_slice()) {
            return Err(HESSIAN_SINGULAR.into());
        }
        // (j, sign, room): sign·z_j ≤ room.
        let mut bound_rows: Vec<(usize, f64, f64)> = Vec::new();
        for (j, column_sum) in inv_column_sums.iter().enumerate() {
            let reach = self.trust * column_sum;
            if reduced.room_up[j] < reach {
                bound_rows.push((j, 1.0, reduced.room_up[j]));
            }
            if reduced.room_down[j] < reach {
                bound_rows.push((j, -1.0, reduced.room_down[j]));
            }
        }
        Ok(PreparedStepQp {
            class,
            rows_e: reduced.rows.clone(),
            transformed: vec![false; ns],
            reduced,
            l,
            inv,
            inv_column_sums,
            linear_e,
            bound_rows,
        })
    }

    /// Solves the QP by `method` from `prepared`, which [`Self::prepare`] made from a QP with
    /// the same H, rows, linear term, x, bounds, Δ, ties and t's terms as this one (only `rhs`
    /// may differ). The rows this QP's right-hand sides bring within reach that `prepared`
    /// has not transformed yet are transformed into it; the solution is bitwise the one
    /// [`Self::solve_with`] gives (each row's substitution is independent of the others').
    pub fn solve_prepared(&self, prepared: &mut PreparedStepQp, method: StepQpMethod) -> Result<StepSolution, String> {
        let n = self.x.len();
        if self.rhs.len() != self.rows.len()
            || prepared.transformed.len() != self.rows.len()
            || prepared.class.len() != n
        {
            return Err("step QP: the preparation is of another QP".into());
        }
        let (mut dz, t, multipliers) = self.solve_reduced(prepared, method)?;
        let qp = &prepared.reduced;
        // Within the bounds exactly (the QP's tolerance may leave a hair outside): each class
        // within its tightest member's room, so that d = Zz keeps tied pairs exactly equal.
        for (v, (down, up)) in dz.iter_mut().zip(qp.room_down.iter().zip(&qp.room_up)) {
            *v = v.clamp(-down, *up);
        }
        let class = &prepared.class;
        let d = (0..n)
            .map(|j| dz[class[j]].clamp(self.lower[j] - self.x[j], self.upper[j] - self.x[j]))
            .collect();
        Ok(StepSolution { d, t, multipliers })
    }

    /// The QP in e = L_zᵀz (H_z = L_zL_zᵀ): returns z, t and the sample rows' multipliers.
    fn solve_reduced(
        &self,
        prepared: &mut PreparedStepQp,
        method: StepQpMethod,
    ) -> Result<(Vec<f64>, f64, Vec<f64>), String> {
        let qp = &prepared.reduced;
        let n = qp.linear.len();
        let ns = qp.rows.ncols();
        let inv_column_sums = &prepared.inv_column_sums;
        // With t ≥ 0, a sample row that no step inside the box can reach is left out below
        // (bᵢ ≥ Δ‖L⁻¹gᵢ‖₁). Rows that the bound ‖L⁻¹gᵢ‖₁ ≤ Σ_j |g_ij|‖L⁻¹e_j‖₁ already shows
        // out of reach (with a margin for rounding) are not transformed at all: O(n) each
        // instead of a substitution's O(n²), for the ~half of the spacetime SQP's rows that
        // are far from their bounds.
        let reachable = |i: usize| {
            if !self.t_nonnegative {
                return true;
            }
            let bound: f64 = qp
                .rows
                .column(i)
                .iter()
                .zip(inv_column_sums)
                .map(|(g, c)| g.abs() * c)
                .sum();
            self.rhs[i] < self.trust * bound * (1.0 + REACH_MARGIN)
        };
        let candidates: Vec<usize> = (0..ns).filter(|&i| reachable(i)).collect();
        // Sample rows in e: L⁻¹gᵢ for the candidates not transformed yet (the other columns
        // are never read).
        let fresh: Vec<usize> = candidates
            .iter()
            .copied()
            .filter(|&i| !prepared.transformed[i])
            .collect();
        if !fresh.is_empty() {
            let mut gathered = DMatrix::from_fn(n, fresh.len(), |k, c| qp.rows[(k, fresh[c])]);
            if !lower_triangular::solve_lower_in_place(prepared.l.as_slice(), n, gathered.as_mut_slice()) {
                return Err(HESSIAN_SINGULAR.into());
            }
            for (c, &i) in fresh.iter().enumerate() {
                prepared.rows_e.column_mut(i).copy_from(&gathered.column(c));
                prepared.transformed[i] = true;
            }
        }
        let PreparedStepQp {
            reduced: qp,
            rows_e,
            inv,
            linear_e,
            bound_rows,
            ..
        } = &*prepared;
        let bound_rows = &bound_rows[..];
        // With t ≥ 0, a sample row that no step inside the box can reach (bᵢ ≥ Δ‖L⁻¹gᵢ‖₁ ≥
        // gᵢᵀd − t) is implied by the box and left out: the same QP, a smaller KKT system (most
        // of the spacetime SQP's ZMP and planted-foot rows are far from their bounds).
        let posed: Vec<usize> = candidates
            .iter()
            .copied()
            .filter(|&i| {
                !self.t_nonnegative || self.rhs[i] < self.trust * rows_e.column(i).iter().map(|v| v.abs()).sum::<f64>()
            })
            .collect();
        let nposed = posed.len();
        // The posed rows of each low-rank group, through a basis: w_g = U_gᵀe (equality rows),
        // each row cᵀw_g − t ≤ b.
        let mut position = vec![usize::MAX; ns];
        for (r, &i) in posed.iter().enumerate() {
            position[i] = r;
        }
        let mut groups: Vec<(Vec<usize>, DMatrix<f64>, DMatrix<f64>)> = Vec::new();
        let mut grouped = vec![false; nposed];
        for range in self.row_groups {
            let members: Vec<usize> = range
                .clone()
                .filter(|&i| i < ns && position[i] != usize::MAX)
                .map(|i| position[i])
                .collect();
            let columns = DMatrix::from_fn(n, members.len(), |k, j| rows_e[(k, posed[members[j]])]);
            if let Some((basis, coefficients)) = low_rank_group(&columns) {
                for &r in &members {
                    grouped[r] = true;
                }
                groups.push((members, basis, coefficients));
            }
        }
        if method == StepQpMethod::ActiveSet
            && self.t_nonnegative
            && let Some(solution) = self.solve_by_active_set(qp, rows_e, linear_e, inv, &posed, &groups, bound_rows)
        {
            return Ok(solution);
        }
        let n_eq: usize = groups.iter().map(|g| g.1.ncols()).sum();
        let nvar = n + 1 + n_eq;
        let t_row = usize::from(self.t_nonnegative);
        let posed_start = n_eq;
        let box_start = posed_start + nposed + t_row;
        let bound_start = box_start + 2 * n;
        let n_rows = bound_start + bound_rows.len();
        // Column-major A: for e_k the equality rows of the groups' bases, the ungrouped sample
        // rows, the box rows, then the bound rows; for t its column; for each w_g its equality
        // rows and its group's rows.
        let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
        for k in 0..n {
            let mut eq_row = 0;
            for (_, basis, _) in &groups {
                for c in 0..basis.ncols() {
                    let v = basis[(k, c)];
                    if v != 0.0 {
                        rowval.push(eq_row + c);
                        nzval.push(-v);
                    }
                }
                eq_row += basis.ncols();
            }
            for (r, &i) in posed.iter().enumerate() {
                let v = rows_e[(k, i)];
                if !grouped[r] && v != 0.0 {
                    rowval.push(posed_start + r);
                    nzval.push(v);
                }
            }
            rowval.push(box_start + k);
            nzval.push(1.0);
            rowval.push(box_start + n + k);
            nzval.push(-1.0);
            for (r, &(j, sign, _)) in bound_rows.iter().enumerate() {
                let v = inv[(k, j)];
                if v != 0.0 {
                    rowval.push(bound_start + r);
                    nzval.push(sign * v);
                }
            }
            colptr.push(rowval.len());
        }
        for r in 0..nposed {
            rowval.push(posed_start + r);
            nzval.push(-1.0);
        }
        if self.t_nonnegative {
            rowval.push(posed_start + nposed);
            nzval.push(-1.0);
        }
        colptr.push(rowval.len());
        let mut eq_row = 0;
        for (members, basis, coefficients) in &groups {
            for c in 0..basis.ncols() {
                // w_c: +1 in its equality row, its coefficient in each of the group's rows
                // (in row order: the members are increasing).
                rowval.push(eq_row + c);
                nzval.push(1.0);
                for (j, &r) in members.iter().enumerate() {
                    let v = coefficients[(c, j)];
                    if v != 0.0 {
                        rowval.push(posed_start + r);
                        nzval.push(v);
                    }
                }
                colptr.push(rowval.len());
            }
            eq_row += basis.ncols();
        }
        let a = CscMatrix::new(n_rows, nvar, colptr, rowval, nzval);
        let mut b = Vec::with_capacity(n_rows);
        b.extend(std::iter::repeat_n(0.0, n_eq));
        b.extend(posed.iter().map(|&i| self.rhs[i]));
        if self.t_nonnegative {
            b.push(0.0);
        }
        b.extend(std::iter::repeat_n(self.trust, 2 * n));
        b.extend(bound_rows.iter().map(|r| r.2));
        let p = CscMatrix::new(
            nvar,
            nvar,
            (0..=nvar).map(|j| j.min(n)).collect(),
            (0..n).collect(),
            vec![1.0; n],
        );
        let mut q: Vec<f64> = linear_e.iter().copied().collect();
        q.push(self.t_cost);
        q.extend(std::iter::repeat_n(0.0, n_eq));
        let mut cones = Vec::with_capacity(2);
        if n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(n_eq));
        }
        cones.push(SupportedConeT::NonnegativeConeT(n_rows - n_eq));
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, step_qp_settings()?).map_err(|e| e.to_string())?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            other => return Err(format!("the step QP stopped: {other:?}")),
        }
        let sol = &solver.solution;
        let z = inv.transpose() * DVector::from_column_slice(&sol.x[..n]);
        let mut multipliers = vec![0.0; ns];
        for (r, &i) in posed.iter().enumerate() {
            multipliers[i] = sol.z[posed_start + r];
        }
        Ok((z.iter().copied().collect(), sol.x[n], multipliers))
    }

    /// The QP by the dual active-set method ([`crate::dual_active_set`]), which needs a
    /// Hessian positive definite in every variable: t gets the curvature ½μt² with
    /// μ = [`ELASTIC_CURVATURE`]·w, posed as s = √μ·t. Where t > 0 that moves the optimum from
    /// Σμᵢ = w to Σμᵢ = w + μt, a relative change of 10⁻⁹·t in the penalty; where t = 0 it
    /// changes nothing. `None` where the method fails (then Clarabel solves it).
    #[allow(clippy::too_many_arguments)]
    fn solve_by_active_set(
        &self,
        qp: &ReducedQp,
        rows_e: &DMatrix<f64>,
        linear_e: &DVector<f64>,
        inv: &DMatrix<f64>,
        posed: &[usize],
        groups: &[(Vec<usize>, DMatrix<f64>, DMatrix<f64>)],
        bound_rows: &[(usize, f64, f64)],
    ) -> Option<(Vec<f64>, f64, Vec<f64>)> {
        let n = qp.linear.len();
        let ns = qp.rows.ncols();
        let nposed = posed.len();
        let root_mu = (ELASTIC_CURVATURE * self.t_cost).sqrt();
        if !(root_mu > 0.0 && root_mu.is_finite()) {
            return None;
        }
        // Variables (e, s); rows: the posed rows gᵢᵀe − s/√μ ≤ bᵢ, the bound rows, −s ≤ 0.
        let mut normals = DMatrix::zeros(n + 1, nposed + bound_rows.len() + 1);
        for (r, &i) in posed.iter().enumerate() {
            normals.view_mut((0, r), (n, 1)).copy_from(&rows_e.column(i));
        }
        // A grouped row as the QP poses it: its basis times its coefficients.
        for (members, basis, coefficients) in groups {
            let columns = basis * coefficients;
            for (c, &r) in members.iter().enumerate() {
                normals.view_mut((0, r), (n, 1)).copy_from(&columns.column(c));
            }
        }
        for r in 0..nposed {
            normals[(n, r)] = -1.0 / root_mu;
        }
        for (b, &(j, sign, _)) in bound_rows.iter().enumerate() {
            normals
                .view_mut((0, nposed + b), (n, 1))
                .copy_from(&(inv.column(j) * sign));
        }
        normals[(n, nposed + bound_rows.len())] = -1.0;
        let rhs: Vec<f64> = posed
            .iter()
            .map(|&i| self.rhs[i])
            .chain(bound_rows.iter().map(|r| r.2))
            .chain(std::iter::once(0.0))
            .collect();
        let linear: Vec<f64> = linear_e
            .iter()
            .copied()
            .chain(std::iter::once(self.t_cost / root_mu))
            .collect();
        let sol = dual_active_set::solve(&normals, &rhs, &linear, self.trust, n).ok()?;
        let mut multipliers = vec![0.0; ns];
        for (r, &i) in posed.iter().enumerate() {
            multipliers[i] = sol.multipliers[r];
        }
        let z = inv.transpose() * DVector::from_column_slice(&sol.e[..n]);
        Some((z.iter().copied().collect(), sol.e[n] / root_mu, multipliers))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// H = 2I, built by two damped BFGS updates from I with y = 2s.
    fn twice_identity() -> BlockBfgs {
        let mut h = BlockBfgs::new(2, None);
        h.update(&[1.0, 0.0], &[2.0, 0.0]);
        h.update(&[0.0, 1.0], &[0.0, 2.0]);
        h
    }

    fn qp<'a>(h: &'a BlockBfgs, rows: &'a [Vec<f64>], rhs: &'a [f64], trust: f64) -> StepQp<'a> {
        StepQp {
            hessian: h,
            linear: &[1.0, -2.0],
            t_cost: 10.0,
            t_nonnegative: true,
            rows,
            rhs,
            x: &[0.0, 0.0],
            lower: &[-5.0, -5.0],
            upper: &[5.0, 5.0],
            trust,
            ties: &[],
            row_groups: &[],
        }
    }

    #[test]
    fn an_unconstrained_step_is_the_quasi_newton_step() {
        let h = twice_identity();
        // An inactive row: 0ᵀd − t ≤ 1.
        let rows = vec![vec![0.0, 0.0]];
        let s = qp(&h, &rows, &[1.0], 10.0).solve().unwrap();
        // d = −H⁻¹c = (−0.5, 1), t = 0.
        assert!((s.d[0] + 0.5).abs() < 1e-7 && (s.d[1] - 1.0).abs() < 1e-7, "{:?}", s.d);
        assert!(s.t.abs() < 1e-7 && s.multipliers[0].abs() < 1e-7);
    }

    #[test]
    fn the_trust_region_is_a_box_in_h_metric() {
        let h = twice_identity();
        let rows = vec![vec![0.0, 0.0]];
        // |Lᵀd| = √2 |d| ≤ 0.5: |d| ≤ 0.5/√2 in each variable, both at the box.
        let s = qp(&h, &rows, &[1.0], 0.5).solve().unwrap();
        let edge = 0.5 / 2f64.sqrt();
        assert!(
            (s.d[0] + edge).abs() < 1e-7 && (s.d[1] - edge).abs() < 1e-7,
            "{:?}",
            s.d
        );
    }

    #[test]
    fn a_failure_on_the_hessian_restarts_it_once_and_other_failures_pass_through() {
        let mut h = twice_identity();
        let identity = DMatrix::identity(2, 2);
        let only_at_identity = |h: &BlockBfgs| {
            if h.dense() == identity {
                Ok(1)
            } else {
                Err(HESSIAN_NOT_POSITIVE_DEFINITE.to_string())
            }
        };
        assert_eq!(with_hessian_restart(&mut h, only_at_identity), Ok(1));
        assert_eq!(h.dense(), identity, "restarted from H = I");
        let mut h = twice_identity();
        let other = with_hessian_restart(&mut h, |_| {
            Err::<(), _>("the step QP stopped: MaxIterations".to_string())
        });
        assert!(other.is_err());
        assert_ne!(h.dense(), identity, "a failure of the problem keeps H");
    }

    #[test]
    fn rows_out_of_the_trust_regions_reach_change_nothing() {
        let h = twice_identity();
        let active = vec![vec![0.0, 1.0]];
        let with_far = vec![vec![0.0, 1.0], vec![3.0, -1.0], vec![-2.0, 0.5]];
        // |gᵀd| ≤ Δ‖L⁻¹g‖₁ = 0.5 (3 + 1)/√2 ≈ 1.41 < 2 for the second row, and ≈ 0.88 < 5 for
        // the third: neither can bind. The first (d₂ ≤ 0.2) binds.
        let a = qp(&h, &active, &[0.2], 0.5).solve().unwrap();
        let b = qp(&h, &with_far, &[0.2, 2.0, 5.0], 0.5).solve().unwrap();
        for k in 0..2 {
            assert!((a.d[k] - b.d[k]).abs() < 1e-7, "{:?} vs {:?}", a.d, b.d);
        }
        assert!((a.multipliers[0] - b.multipliers[0]).abs() < 1e-6);
        assert_eq!(&b.multipliers[1..], &[0.0, 0.0]);
        assert!(a.multipliers[0] > 0.1, "the first row binds: {:?}", a.multipliers);
    }

    #[test]
    fn a_violated_row_is_paid_for_through_t() {
        let h = twice_identity();
        // d₂ − t ≤ 0.2: without it d₂ = 1; the penalty 10 exceeds the objective's slope at
        // d₂ = 0.2 (2·0.2 − 2 = −1.6), so d₂ = 0.2 and t = 0, with multiplier 1.6.
        let rows = vec![vec![0.0, 1.0]];
        let s = qp(&h, &rows, &[0.2], 10.0).solve().unwrap();
        assert!((s.d[1] - 0.2).abs() < 1e-6 && (s.d[0] + 0.5).abs() < 1e-6, "{:?}", s.d);
        assert!(s.t.abs() < 1e-6 && (s.multipliers[0] - 1.6).abs() < 1e-5, "{s:?}");
        // A bound closer than the step: x₁ ≥ −0.1 caps d₁.
        let mut near = qp(&h, &rows, &[0.2], 10.0);
        let lower = [-0.1, -5.0];
        near.lower = &lower;
        let s = near.solve().unwrap();
        assert!((s.d[0] + 0.1).abs() < 1e-7, "{:?}", s.d);
    }

    #[test]
    fn tied_variables_step_together_to_the_reduced_problems_minimum() {
        // A non-diagonal H, so that the tie rows go through L⁻¹.
        let mut h = BlockBfgs::new(2, None);
        h.update(&[1.0, 0.0], &[3.0, 1.0]);
        h.update(&[0.0, 1.0], &[1.0, 2.0]);
        let dense = h.dense();
        assert!(dense[(0, 1)].abs() > 0.1, "H is not diagonal: {dense}");
        let rows = vec![vec![0.0, 0.0]];
        let ties = [(0, 1)];
        let mut tied = qp(&h, &rows, &[1.0], 10.0);
        tied.ties = &ties;
        let s = tied.solve().unwrap();
        // d = δ(1, 1): min ½δ²·1ᵀH1 + δ(c₀ + c₁), c = (1, −2).
        let want = -(1.0 - 2.0) / dense.sum();
        assert_eq!(s.d[0], s.d[1], "the pair moves exactly together");
        assert!((s.d[0] - want).abs() < 1e-7, "{:?} vs δ = {want}", s.d);
        let free = qp(&h, &rows, &[1.0], 10.0).solve().unwrap();
        assert!((free.d[0] - free.d[1]).abs() > 0.5, "untied, they differ: {:?}", free.d);
        let mut bad = qp(&h, &rows, &[1.0], 10.0);
        let out_of_range = [(0, 2)];
        bad.ties = &out_of_range;
        assert!(bad.solve().is_err());
    }

    #[test]
    fn chained_and_repeated_ties_make_one_class() {
        assert_eq!(tie_classes(5, &[(3, 1), (1, 4), (4, 3)]), (vec![0, 1, 2, 1, 1], 3));
        assert_eq!(tie_classes(3, &[]), (vec![0, 1, 2], 3));
        // A chain of three variables moves as one; the bound of one member holds for all.
        let h = BlockBfgs::new(3, None);
        let rows = vec![vec![0.0; 3]];
        let ties = [(0, 1), (2, 1)];
        let qp = StepQp {
            hessian: &h,
            linear: &[-1.0, -1.0, -1.0],
            t_cost: 10.0,
            t_nonnegative: true,
            rows: &rows,
            rhs: &[1.0],
            x: &[0.0; 3],
            lower: &[-5.0; 3],
            upper: &[5.0, 0.5, 5.0],
            trust: 10.0,
            ties: &ties,
            row_groups: &[],
        };
        let s = qp.solve().unwrap();
        // Unbounded, δ = 3/3 = 1; x₁ ≤ 0.5 caps all three.
        assert_eq!(s.d[0], s.d[1]);
        assert_eq!(s.d[1], s.d[2]);
        assert!((s.d[0] - 0.5).abs() < 1e-7, "{:?}", s.d);
    }

    /// ½dᵀHd + cᵀd + w·t.
    fn step_cost(h: &DMatrix<f64>, c: &[f64], w: f64, sol: &StepSolution) -> f64 {
        let d = DVector::from_column_slice(&sol.d);
        0.5 * d.dot(&(h * &d)) + c.iter().zip(&sol.d).map(|(a, b)| a * b).sum::<f64>() + w * sol.t
    }

    /// A dense quasi-Newton H on `n` variables (six damped BFGS updates from I), 30 rows of
    /// which the last ten are a rank-2 group, and a linear term, all from `seed`.
    fn random_qp(n: usize, seed: u64) -> (BlockBfgs, Vec<Vec<f64>>, Vec<f64>) {
        let mut rng = crate::test_rng::Rng(seed);
        let mut uniform = move || rng.symmetric();
        let mut h = BlockBfgs::new(n, None);
        for _ in 0..6 {
            let s: Vec<f64> = (0..n).map(|_| uniform()).collect();
            let y: Vec<f64> = s.iter().map(|v| 2.0 * v + 0.5 * uniform()).collect();
            h.update(&s, &y);
        }
        let (a, b): (Vec<f64>, Vec<f64>) = (0..n).map(|_| (uniform(), uniform())).unzip();
        let mut rows: Vec<Vec<f64>> = (0..20).map(|_| (0..n).map(|_| uniform()).collect()).collect();
        for _ in 0..10 {
            let (ca, cb) = (uniform(), uniform());
            rows.push(a.iter().zip(&b).map(|(x, y)| ca * x + cb * y).collect());
        }
        let linear: Vec<f64> = (0..n).map(|_| 3.0 * uniform()).collect();
        (h, rows, linear)
    }

    #[test]
    fn a_preparation_reused_for_other_right_hand_sides_gives_bitwise_the_fresh_solution() {
        // As the second-order correction reuses its step QP's preparation: the first right-hand
        // sides leave rows out of reach (untransformed), the second bring them in; the reused
        // preparation must give bitwise the fresh QP's step, t and multipliers, by both methods.
        let n = 12;
        let (h, rows, linear) = random_qp(n, 0x9e37_79b9_7f4a_7c15);
        let x = vec![0.0; n];
        let (mut lower, upper) = (vec![-5.0; n], vec![5.0; n]);
        lower[3] = -0.05;
        let group = 20..30;
        // Far rows first (most out of reach), then near and violated ones.
        let first: Vec<f64> = (0..30).map(|i| if i % 2 == 0 { 50.0 } else { 0.3 }).collect();
        let second: Vec<f64> = (0..30).map(|i| -0.5 + 0.1 * (i % 4) as f64).collect();
        let with_first = StepQp {
            hessian: &h,
            linear: &linear,
            t_cost: 10.0,
            t_nonnegative: true,
            rows: &rows,
            rhs: &first,
            x: &x,
            lower: &lower,
            upper: &upper,
            trust: 0.8,
            ties: &[(1, 5)],
            row_groups: std::slice::from_ref(&group),
        };
        let with_second = StepQp {
            rhs: &second,
            ..with_first
        };
        for method in [StepQpMethod::ActiveSet, StepQpMethod::InteriorPoint] {
            let mut prepared = with_first.prepare().unwrap();
            let a = with_first.solve_prepared(&mut prepared, method).unwrap();
            let before = prepared.transformed.iter().filter(|&&t| t).count();
            let reused = with_second.solve_prepared(&mut prepared, method).unwrap();
            let after = prepared.transformed.iter().filter(|&&t| t).count();
            assert!(
                before < after,
                "the second QP brought no new row within reach ({before} → {after})"
            );
            for (qp, got) in [(&with_first, &a), (&with_second, &reused)] {
                let fresh = qp.solve_with(method).unwrap();
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got.d), bits(&fresh.d), "{method:?}: d");
                assert_eq!(got.t.to_bits(), fresh.t.to_bits(), "{method:?}: t");
                assert_eq!(
                    bits(&got.multipliers),
                    bits(&fresh.multipliers),
                    "{method:?}: multipliers"
                );
            }
            assert!(
                reused.t > 1e-6,
                "the second right-hand sides are violated: t = {}",
                reused.t
            );
        }
    }

    #[test]
    fn the_active_set_method_and_clarabel_give_the_same_step() {
        // Twelve variables with a dense H, a tie, bounds within reach, 30 rows of which ten
        // are a rank-2 group; the rows met (t = 0) and, with tighter right-hand sides, not
        // (t > 0).
        let n = 12;
        let (h, rows, linear) = random_qp(n, 0x2545_f491_4f6c_dd1d);
        let x = vec![0.0; n];
        let (mut lower, upper) = (vec![-5.0; n], vec![5.0; n]);
        lower[3] = -0.05;
        lower[7] = -0.1;
        let group = 20..30;
        let dense = h.dense();
        for (offset, expect_elastic) in [(0.3, false), (-2.0, true)] {
            let rhs: Vec<f64> = (0..30).map(|i| offset + 0.2 * (i % 3) as f64).collect();
            let qp = StepQp {
                hessian: &h,
                linear: &linear,
                t_cost: 10.0,
                t_nonnegative: true,
                rows: &rows,
                rhs: &rhs,
                x: &x,
                lower: &lower,
                upper: &upper,
                trust: 0.8,
                ties: &[(1, 5)],
                row_groups: std::slice::from_ref(&group),
            };
            let active = qp.solve_with(StepQpMethod::ActiveSet).unwrap();
            let interior = qp.solve_with(StepQpMethod::InteriorPoint).unwrap();
            assert_eq!(active.t > 1e-6, expect_elastic, "t = {}", active.t);
            assert_eq!(active.d[1], active.d[5], "the tie holds");
            let diff = active
                .d
                .iter()
                .zip(&interior.d)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
            assert!(
                diff < 1e-6,
                "offset {offset}: |Δd|∞ = {diff:e}: {:?} vs {:?}",
                active.d,
                interior.d
            );
            assert!(
                (active.t - interior.t).abs() < 1e-6 * (1.0 + interior.t),
                "t {} vs {}",
                active.t,
                interior.t
            );
            let (ca, ci) = (
                step_cost(&dense, &linear, 10.0, &active),
                step_cost(&dense, &linear, 10.0, &interior),
            );
            assert!(ca <= ci + 1e-8 * (1.0 + ci.abs()), "cost {ca} vs {ci}");
            assert!(
                active.d[3] >= -0.05 - 1e-12 && active.d[7] >= -0.1 - 1e-12,
                "within the bounds"
            );
        }
    }

    #[test]
    fn a_low_rank_row_group_gives_the_same_step_as_its_rows() {
        // Six variables, a non-diagonal H; rows 1..9 are ± combinations of two directions
        // (rank 2 of 8 rows), rows 0 and 9 stand alone.
        let mut h = BlockBfgs::new(6, None);
        h.update(&[1.0, 0.5, 0.0, 0.0, -0.3, 0.1], &[2.0, 1.0, 0.3, 0.0, -0.5, 0.2]);
        h.update(&[0.0, 1.0, 0.2, -0.4, 0.0, 0.3], &[0.1, 1.8, 0.5, -0.9, 0.1, 0.4]);
        let a = [0.3, -0.2, 0.5, 0.1, 0.0, 0.4];
        let b = [-0.1, 0.6, 0.0, 0.2, -0.3, 0.1];
        let mut rows = vec![vec![0.2, 0.1, -0.3, 0.0, 0.5, 0.0]];
        let mut rhs = vec![0.3];
        for (i, (ca, cb)) in [(1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (2.0, -1.0)].iter().enumerate() {
            let g: Vec<f64> = a.iter().zip(&b).map(|(x, y)| ca * x + cb * y).collect();
            rows.push(g.clone());
            rows.push(g.iter().map(|v| -v).collect());
            rhs.push(0.02 + 0.01 * i as f64);
            rhs.push(0.05);
        }
        rows.push(vec![0.0, 0.0, 0.4, -0.2, 0.1, 0.3]);
        rhs.push(0.1);
        let group = 1..9;
        let groups = std::slice::from_ref(&group);
        let qp = |row_groups| StepQp {
            hessian: &h,
            linear: &[1.0, -2.0, 0.5, 0.3, -1.0, 0.8],
            t_cost: 10.0,
            t_nonnegative: true,
            rows: &rows,
            rhs: &rhs,
            x: &[0.0; 6],
            lower: &[-5.0; 6],
            upper: &[5.0; 6],
            trust: 2.0,
            ties: &[],
            row_groups,
        };
        let plain = qp(&[]).solve().unwrap();
        let grouped = qp(groups).solve().unwrap();
        for k in 0..6 {
            assert!(
                (plain.d[k] - grouped.d[k]).abs() < 1e-7,
                "{:?} vs {:?}",
                plain.d,
                grouped.d
            );
        }
        assert!((plain.t - grouped.t).abs() < 1e-7);
        for (p, g) in plain.multipliers.iter().zip(&grouped.multipliers) {
            assert!(
                (p - g).abs() < 1e-6,
                "{:?} vs {:?}",
                plain.multipliers,
                grouped.multipliers
            );
        }
        assert!(
            plain.multipliers[1..9].iter().any(|m| *m > 0.1),
            "some grouped row binds: {:?}",
            plain.multipliers
        );
        // The group is posed through two directions.
        let columns = DMatrix::from_fn(6, 8, |k, j| rows[1 + j][k]);
        let (basis, coefficients) = low_rank_group(&columns).unwrap();
        assert_eq!(basis.ncols(), 2);
        assert!((&basis * &coefficients - &columns).abs().max() < 1e-12);
        // Full rank: nothing to gain.
        assert!(low_rank_group(&DMatrix::identity(6, 6)).is_none());
    }
}
