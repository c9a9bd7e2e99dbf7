//! Muscle force sharing as Clarabel quadratic programs (paper eqs 9, 26–27; DESIGN §4.7–4.8).
//!
//! Forces are solved in activation-like units `x_i = f_i / F0_i`, so that the paper's
//! criterion Σ (f_i/A_i)² with PCSA A_i = F0_i / 25 N·cm⁻² becomes (25 N·cm⁻²)² Σ x_i²: the same
//! minimizer, and a well-scaled problem.
//!
//! * Sharing (eq 9): `min Σ x²  s.t.  R F0 x = τ,  x ≥ f^min/F0` (no upper bound, §5.3).
//! * Feasibility (eqs 26–27): `min |τ_ext|² + w Σ x²  s.t.  R F0 x + τ_ext = τ,
//!   f^min/F0 ≤ x ≤ f^max/F0`, always feasible; the small effort weight `w` makes x unique.
//!
//! A solver is set up once for a sparsity pattern (which muscle crosses which degree of
//! freedom) and updated in place for each sample; nothing is allocated per solve.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// Which muscle crosses which degree of freedom: `pattern[d]` lists the muscles with a moment
/// arm about DOF d.
#[derive(Clone, Debug, PartialEq)]
pub struct CrossingPattern {
    /// Number of muscles.
    pub n_muscles: usize,
    /// Muscles per degree of freedom.
    pub muscles_of_dof: Vec<Vec<usize>>,
}

/// Why a QP gave no answer.
#[derive(Clone, Debug, PartialEq)]
pub enum ShareError {
    /// Input sizes or values are wrong.
    BadInput(String),
    /// The constraints cannot be met (e.g. a torque no muscle can produce).
    Infeasible,
    /// Clarabel stopped without a solution.
    Solver(String),
}

impl std::fmt::Display for ShareError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ShareError::BadInput(s) => write!(f, "bad force-sharing input: {s}"),
            ShareError::Infeasible => write!(f, "no muscle forces can produce these torques within the bounds"),
            ShareError::Solver(s) => write!(f, "the QP solver stopped: {s}"),
        }
    }
}

impl std::error::Error for ShareError {}

fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .max_iter(200)
        .build()
        .expect("valid Clarabel settings")
}

/// Column-major sparse matrix with a fixed pattern whose values are rewritten in place.
struct PatternMatrix {
    matrix: CscMatrix<f64>,
    /// For each (dof, k-th muscle of that dof) the index into `nzval`.
    slots: Vec<Vec<usize>>,
}

/// The eq-9 sharing QP for one crossing pattern.
pub struct ForceSharing {
    pattern: CrossingPattern,
    a: PatternMatrix,
    b: Vec<f64>,
    solver: Option<DefaultSolver<f64>>,
    p: CscMatrix<f64>,
    q: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    /// Forces of the last solution (N).
    pub forces: Vec<f64>,
}

/// Builds A = [R F0 (rows = DOFs); −I (muscles); optionally +I (muscles); optional τ_ext columns].
fn build_constraint_matrix(pattern: &CrossingPattern, upper: bool, ext: bool) -> PatternMatrix {
    let n = pattern.n_muscles;
    let nd = pattern.muscles_of_dof.len();
    let rows = nd + n + if upper { n } else { 0 };
    let cols = n + if ext { nd } else { 0 };
    // Rows touched by each muscle column.
    let mut dofs_of_muscle: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (d, ms) in pattern.muscles_of_dof.iter().enumerate() {
        for &m in ms {
            dofs_of_muscle[m].push(d);
        }
    }
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    let mut slots: Vec<Vec<usize>> = pattern
        .muscles_of_dof
        .iter()
        .map(|ms| vec![usize::MAX; ms.len()])
        .collect();
    for (m, dofs) in dofs_of_muscle.iter().enumerate() {
        for &d in dofs {
            let k = pattern.muscles_of_dof[d].iter().position(|&x| x == m).unwrap_or(0);
            slots[d][k] = nzval.len();
            rowval.push(d);
            nzval.push(0.0);
        }
        rowval.push(nd + m);
        nzval.push(-1.0);
        if upper {
            rowval.push(nd + n + m);
            nzval.push(1.0);
        }
        colptr.push(rowval.len());
    }
    if ext {
        for d in 0..nd {
            rowval.push(d);
            nzval.push(1.0);
            colptr.push(rowval.len());
        }
    }
    PatternMatrix {
        matrix: CscMatrix::new(rows, cols, colptr, rowval, nzval),
        slots,
    }
}

fn diagonal(values: &[f64]) -> CscMatrix<f64> {
    let n = values.len();
    CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), values.to_vec())
}

/// Writes `moment_arms[d][k] · F0` (DOF d, its k-th muscle) into the pattern matrix.
fn fill_moment_arms(
    a: &mut PatternMatrix,
    pattern: &CrossingPattern,
    moment_arms: &[Vec<f64>],
    f0: &[f64],
) -> Result<(), ShareError> {
    if moment_arms.len() != pattern.muscles_of_dof.len() {
        return Err(ShareError::BadInput(format!(
            "{} rows of moment arms for {} DOFs",
            moment_arms.len(),
            pattern.muscles_of_dof.len()
        )));
    }
    for (d, ms) in pattern.muscles_of_dof.iter().enumerate() {
        if moment_arms[d].len() != ms.len() {
            return Err(ShareError::BadInput(format!(
                "DOF {d}: {} moment arms for {} muscles",
                moment_arms[d].len(),
                ms.len()
            )));
        }
        for (k, &m) in ms.iter().enumerate() {
            let v = moment_arms[d][k] * f0[m];
            if !v.is_finite() {
                return Err(ShareError::BadInput(format!(
                    "DOF {d}, muscle {m}: moment arm × F0 is not finite"
                )));
            }
            a.matrix.nzval[a.slots[d][k]] = v;
        }
    }
    Ok(())
}

fn status_error(status: SolverStatus) -> Option<ShareError> {
    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => None,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => Some(ShareError::Infeasible),
        other => Some(ShareError::Solver(format!("{other:?}"))),
    }
}

impl ForceSharing {
    /// A sharing QP for this pattern.
    pub fn new(pattern: CrossingPattern) -> Self {
        let n = pattern.n_muscles;
        let nd = pattern.muscles_of_dof.len();
        let a = build_constraint_matrix(&pattern, false, false);
        Self {
            b: vec![0.0; nd + n],
            a,
            solver: None,
            p: diagonal(&vec![2.0; n]),
            q: vec![0.0; n],
            cones: vec![SupportedConeT::ZeroConeT(nd), SupportedConeT::NonnegativeConeT(n)],
            forces: vec![0.0; n],
            pattern,
        }
    }

    /// Solves eq 9 for torques `tau` (one per DOF of the pattern), moment arms per DOF (in the
    /// pattern's muscle order), F0 and the lower bounds f^min (N). Returns the forces (N).
    pub fn solve(
        &mut self,
        tau: &[f64],
        moment_arms: &[Vec<f64>],
        f0: &[f64],
        f_min: &[f64],
    ) -> Result<&[f64], ShareError> {
        let (n, nd) = (self.pattern.n_muscles, self.pattern.muscles_of_dof.len());
        if tau.len() != nd || f0.len() != n || f_min.len() != n {
            return Err(ShareError::BadInput(format!(
                "expected {nd} torques and {n} F0 and f^min values"
            )));
        }
        if let Some(m) = f0.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(ShareError::BadInput(format!(
                "muscle {m}: F0 must be positive (remove a muscle by leaving it out of the pattern)"
            )));
        }
        fill_moment_arms(&mut self.a, &self.pattern, moment_arms, f0)?;
        if let Some(d) = tau.iter().position(|t| !t.is_finite()) {
            return Err(ShareError::BadInput(format!("torque of DOF {d} is not finite")));
        }
        self.b[..nd].copy_from_slice(tau);
        for m in 0..n {
            self.b[nd + m] = -f_min[m] / f0[m];
        }
        let solver = match self.solver.as_mut() {
            Some(s) => {
                s.update_A(&self.a.matrix.nzval)
                    .map_err(|e| ShareError::Solver(e.to_string()))?;
                s.update_b(&self.b).map_err(|e| ShareError::Solver(e.to_string()))?;
                s
            }
            None => {
                let s = DefaultSolver::new(&self.p, &self.q, &self.a.matrix, &self.b, &self.cones, settings())
                    .map_err(|e| ShareError::Solver(e.to_string()))?;
                self.solver.insert(s)
            }
        };
        solver.solve();
        if let Some(e) = status_error(solver.solution.status) {
            return Err(e);
        }
        for ((f, x), f0) in self.forces.iter_mut().zip(&solver.solution.x).zip(f0) {
            *f = x * f0;
        }
        Ok(&self.forces)
    }
}

/// The result of the feasibility QP at one sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FeasibilitySolution {
    /// Muscle forces (N).
    pub forces: Vec<f64>,
    /// Activation-unit solution x = f/F0.
    pub x: Vec<f64>,
    /// Multipliers of the torque equalities (Clarabel's z: the objective changes by −zᵀδτ).
    pub dual_torque: Vec<f64>,
    /// Multipliers of the lower bounds x ≥ f^min/F0 (≥ 0).
    pub dual_lower: Vec<f64>,
    /// Multipliers of the upper bounds x ≤ f^max/F0 (≥ 0).
    pub dual_upper: Vec<f64>,
    /// The QP objective |τ_ext|² + w Σ x².
    pub objective: f64,
    /// Supplementary torques τ_ext per DOF.
    pub tau_ext: Vec<f64>,
    /// |τ_ext|².
    pub tau_ext_squared: f64,
}

/// The eqs 26–27 feasibility QP for one crossing pattern.
pub struct Feasibility {
    pattern: CrossingPattern,
    a: PatternMatrix,
    b: Vec<f64>,
    solver: Option<DefaultSolver<f64>>,
    p: CscMatrix<f64>,
    q: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    /// Weight of the effort term Σ x² that makes the forces unique.
    pub effort_weight: f64,
    /// The last solution.
    pub solution: FeasibilitySolution,
}

impl Feasibility {
    /// A feasibility QP for this pattern with effort weight `effort_weight` (e.g. 1e-6).
    pub fn new(pattern: CrossingPattern, effort_weight: f64) -> Self {
        let n = pattern.n_muscles;
        let nd = pattern.muscles_of_dof.len();
        let a = build_constraint_matrix(&pattern, true, true);
        let mut diag = vec![2.0 * effort_weight; n];
        diag.extend(std::iter::repeat_n(2.0, nd));
        Self {
            b: vec![0.0; nd + 2 * n],
            a,
            solver: None,
            p: diagonal(&diag),
            q: vec![0.0; n + nd],
            cones: vec![SupportedConeT::ZeroConeT(nd), SupportedConeT::NonnegativeConeT(2 * n)],
            effort_weight,
            solution: FeasibilitySolution {
                forces: vec![0.0; n],
                x: vec![0.0; n],
                dual_torque: vec![0.0; nd],
                dual_lower: vec![0.0; n],
                dual_upper: vec![0.0; n],
                objective: 0.0,
                tau_ext: vec![0.0; nd],
                tau_ext_squared: 0.0,
            },
            pattern,
        }
    }

    /// Solves for torques `tau`, moment arms, F0 and the bounds [f^min, f^max] (N).
    pub fn solve(
        &mut self,
        tau: &[f64],
        moment_arms: &[Vec<f64>],
        f0: &[f64],
        f_min: &[f64],
        f_max: &[f64],
    ) -> Result<&FeasibilitySolution, ShareError> {
        let (n, nd) = (self.pattern.n_muscles, self.pattern.muscles_of_dof.len());
        if tau.len() != nd || f0.len() != n || f_min.len() != n || f_max.len() != n {
            return Err(ShareError::BadInput(format!(
                "expected {nd} torques and {n} F0, f^min and f^max values"
            )));
        }
        if let Some(m) = f0.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(ShareError::BadInput(format!("muscle {m}: F0 must be positive")));
        }
        if let Some(m) = (0..n).find(|&m| !(f_min[m].is_finite() && f_max[m].is_finite() && f_min[m] <= f_max[m])) {
            return Err(ShareError::BadInput(format!(
                "muscle {m}: bounds [{}, {}] are not an interval",
                f_min[m], f_max[m]
            )));
        }
        fill_moment_arms(&mut self.a, &self.pattern, moment_arms, f0)?;
        if let Some(d) = tau.iter().position(|t| !t.is_finite()) {
            return Err(ShareError::BadInput(format!("torque of DOF {d} is not finite")));
        }
        self.b[..nd].copy_from_slice(tau);
        for m in 0..n {
            self.b[nd + m] = -f_min[m] / f0[m];
            self.b[nd + n + m] = f_max[m] / f0[m];
        }
        let solver = match self.solver.as_mut() {
            Some(s) => {
                s.update_A(&self.a.matrix.nzval)
                    .map_err(|e| ShareError::Solver(e.to_string()))?;
                s.update_b(&self.b).map_err(|e| ShareError::Solver(e.to_string()))?;
                s
            }
            None => {
                let s = DefaultSolver::new(&self.p, &self.q, &self.a.matrix, &self.b, &self.cones, settings())
                    .map_err(|e| ShareError::Solver(e.to_string()))?;
                self.solver.insert(s)
            }
        };
        solver.solve();
        if let Some(e) = status_error(solver.solution.status) {
            return Err(e);
        }
        let x = &solver.solution.x;
        let z = &solver.solution.z;
        for m in 0..n {
            self.solution.forces[m] = x[m] * f0[m];
            self.solution.x[m] = x[m];
            self.solution.dual_lower[m] = z[nd + m];
            self.solution.dual_upper[m] = z[nd + n + m];
        }
        self.solution.dual_torque.copy_from_slice(&z[..nd]);
        self.solution.objective = solver.solution.obj_val;
        let mut sq = 0.0;
        for d in 0..nd {
            self.solution.tau_ext[d] = x[n + d];
            sq += x[n + d] * x[n + d];
        }
        self.solution.tau_ext_squared = sq;
        Ok(&self.solution)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern() -> CrossingPattern {
        // 2 DOFs, 4 muscles: muscle 0, 1 on DOF 0; 1, 2, 3 on DOF 1.
        CrossingPattern {
            n_muscles: 4,
            muscles_of_dof: vec![vec![0, 1], vec![1, 2, 3]],
        }
    }

    #[test]
    fn sharing_matches_the_closed_form_when_no_bound_is_active() {
        let f0 = [800.0, 1200.0, 500.0, 900.0];
        let arms = vec![vec![0.04, 0.03], vec![0.02, 0.05, 0.01]];
        let tau = [30.0, 20.0];
        let mut qp = ForceSharing::new(pattern());
        let f = qp.solve(&tau, &arms, &f0, &[0.0; 4]).unwrap().to_vec();
        // Closed form of min |x|² s.t. B x = τ: x = Bᵀ (B Bᵀ)⁻¹ τ with B = R F0.
        let b = nalgebra::DMatrix::from_row_slice(
            2,
            4,
            &[
                0.04 * 800.0,
                0.03 * 1200.0,
                0.0,
                0.0,
                0.0,
                0.02 * 1200.0,
                0.05 * 500.0,
                0.01 * 900.0,
            ],
        );
        let x = b.transpose() * (&b * b.transpose()).try_inverse().unwrap() * nalgebra::DVector::from_row_slice(&tau);
        assert!(x.iter().all(|v| *v > 0.0), "this case has no active bound");
        for m in 0..4 {
            assert!(
                (f[m] - x[m] * f0[m]).abs() < 1e-5,
                "muscle {m}: {} vs {}",
                f[m],
                x[m] * f0[m]
            );
        }
    }

    #[test]
    fn an_antagonist_stays_at_its_lower_bound() {
        let f0 = [800.0, 1200.0, 500.0, 900.0];
        let arms = vec![vec![0.04, 0.03], vec![0.02, 0.05, -0.01]];
        let mut qp = ForceSharing::new(pattern());
        let f = qp.solve(&[30.0, 20.0], &arms, &f0, &[5.0; 4]).unwrap().to_vec();
        assert!((f[3] - 5.0).abs() < 1e-4, "the antagonist sits at f^min: {f:?}");
        assert!(f.iter().all(|v| *v >= 5.0 - 1e-6));
        assert!((0.04 * f[0] + 0.03 * f[1] - 30.0).abs() < 1e-6);
        assert!((0.02 * f[1] + 0.05 * f[2] - 0.01 * f[3] - 20.0).abs() < 1e-6);
    }

    #[test]
    fn feasibility_reports_the_torque_muscles_cannot_make() {
        let f0 = [800.0, 1200.0, 500.0, 900.0];
        let arms = vec![vec![0.04, 0.03], vec![0.02, 0.05, -0.01]];
        let f_min = [0.0; 4];
        let f_max = f0;
        let mut qp = Feasibility::new(pattern(), 1e-6);
        // Feasible: τ_ext ≈ 0.
        let s = qp.solve(&[30.0, 20.0], &arms, &f0, &f_min, &f_max).unwrap().clone();
        assert!(s.tau_ext_squared < 1e-8, "{}", s.tau_ext_squared);
        // DOF 0 can give at most 0.04·800 + 0.03·1200 = 68 N·m: ask 100 → τ_ext ≈ 32.
        let s = qp.solve(&[100.0, 0.0], &arms, &f0, &f_min, &f_max).unwrap().clone();
        assert!((s.tau_ext[0] - 32.0).abs() < 1e-3, "{:?}", s.tau_ext);
        assert!((s.forces[0] - 800.0).abs() < 1e-2 && (s.forces[1] - 1200.0).abs() < 1e-2);
    }

    #[test]
    fn sharing_an_impossible_torque_is_infeasible() {
        let mut qp = ForceSharing::new(pattern());
        // Only positive forces on positive arms: a negative DOF-0 torque is impossible.
        let r = qp.solve(
            &[-10.0, 0.0],
            &[vec![0.04, 0.03], vec![0.02, 0.05, -0.01]],
            &[800.0, 1200.0, 500.0, 900.0],
            &[0.0; 4],
        );
        assert_eq!(r.unwrap_err(), ShareError::Infeasible);
    }
}

#[cfg(test)]
mod envelope_tests {
    use super::*;

    /// The multipliers give the objective's sensitivity to τ and to the bounds (the envelope
    /// theorem the feasibility gradients rest on).
    #[test]
    fn duals_are_objective_sensitivities() {
        let pattern = CrossingPattern {
            n_muscles: 3,
            muscles_of_dof: vec![vec![0, 1], vec![1, 2]],
        };
        let f0 = [500.0, 800.0, 300.0];
        let arms = vec![vec![0.05, 0.02], vec![0.03, -0.04]];
        let lo = [10.0, 10.0, 10.0];
        let hi = [500.0, 800.0, 300.0];
        // DOF 0 asks more than the muscles can give: τ_ext > 0 and muscle 0 at its upper bound.
        let tau = [60.0, 5.0];
        let mut qp = Feasibility::new(pattern, 1e-6);
        let base = qp.solve(&tau, &arms, &f0, &lo, &hi).unwrap().clone();
        let h = 1e-4;
        for d in 0..2 {
            let mut t = tau;
            t[d] += h;
            let obj = qp.solve(&t, &arms, &f0, &lo, &hi).unwrap().objective;
            let fd = (obj - base.objective) / h;
            let predicted = -base.dual_torque[d];
            assert!(
                (fd - predicted).abs() < 1e-3 * (1.0 + predicted.abs()),
                "τ[{d}]: fd {fd} vs −z {predicted}"
            );
        }
        for m in 0..3 {
            let mut h_hi = hi;
            h_hi[m] += 1e-3 * f0[m];
            let obj = qp.solve(&tau, &arms, &f0, &lo, &h_hi).unwrap().objective;
            let fd = (obj - base.objective) / 1e-3;
            let predicted = -base.dual_upper[m];
            assert!(
                (fd - predicted).abs() < 1e-2 * (1.0 + predicted.abs()),
                "f^max[{m}]: fd {fd} vs {predicted}"
            );
        }
        assert!(base.dual_upper[0] > 1.0, "muscle 0 is at its bound and binding");
    }
}
