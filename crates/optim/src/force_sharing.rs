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
//!
//! The feasibility QP's blocks are solved by the primal active-set method of
//! [`crate::bounded_least_squares`] (a few tens of working-set changes on an nd × nd system), with
//! Clarabel where that does not settle; on the kick's height optimization Clarabel's
//! interior-point solves had taken ~40 % of the time. [`Feasibility::new_single_block`] keeps
//! Clarabel alone, as the reference.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSettingsBuilder, DefaultSolver, SolverStatus, SupportedConeT};
use rayon::prelude::*;

use crate::bounded_least_squares::{self, BlockProblem, BlockSolution, BlockWorkspace};
use crate::in_place_qp::solve_in_place;

/// Which muscle crosses which degree of freedom: `pattern[d]` lists the muscles with a moment
/// arm about DOF d.
#[derive(Clone, Debug, PartialEq)]
pub struct CrossingPattern {
    /// Number of muscles.
    pub n_muscles: usize,
    /// Muscles per degree of freedom.
    pub muscles_of_dof: Vec<Vec<usize>>,
}

/// The connected components of a crossing pattern's muscle–DOF graph.
#[derive(Clone, Debug, PartialEq)]
pub struct Components {
    /// Each component: its muscles and its DOFs (both ascending).
    pub blocks: Vec<(Vec<usize>, Vec<usize>)>,
    /// Muscles that cross no DOF of the pattern.
    pub idle: Vec<usize>,
    /// DOFs that no muscle crosses.
    pub uncrossed: Vec<usize>,
}

impl CrossingPattern {
    /// Independent sub-problems (e.g. one per leg), found by union–find over the muscles.
    /// Muscle indices must be below `n_muscles`.
    pub fn components(&self) -> Components {
        let n = self.n_muscles;
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(parent: &mut [usize], mut i: usize) -> usize {
            while parent[i] != i {
                parent[i] = parent[parent[i]];
                i = parent[i];
            }
            i
        }
        let mut crosses = vec![false; n];
        for ms in &self.muscles_of_dof {
            for &m in ms {
                crosses[m] = true;
            }
            if let Some((&first, rest)) = ms.split_first() {
                for &m in rest {
                    let (a, b) = (find(&mut parent, first), find(&mut parent, m));
                    if a != b {
                        parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
        let idle = (0..n).filter(|&m| !crosses[m]).collect();
        let mut roots: Vec<usize> = Vec::new();
        let mut blocks: Vec<(Vec<usize>, Vec<usize>)> = Vec::new();
        for m in (0..n).filter(|&m| crosses[m]) {
            let r = find(&mut parent, m);
            let k = roots.iter().position(|&x| x == r).unwrap_or_else(|| {
                roots.push(r);
                blocks.push((Vec::new(), Vec::new()));
                roots.len() - 1
            });
            blocks[k].0.push(m);
        }
        let mut uncrossed = Vec::new();
        for (d, ms) in self.muscles_of_dof.iter().enumerate() {
            match ms.first() {
                Some(&m) => {
                    let r = find(&mut parent, m);
                    if let Some(k) = roots.iter().position(|&x| x == r) {
                        blocks[k].1.push(d);
                    }
                }
                None => uncrossed.push(d),
            }
        }
        Components {
            blocks,
            idle,
            uncrossed,
        }
    }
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

/// Clarabel's settings for the per-sample QPs. One step of iterative refinement per KKT solve
/// instead of up to ten: on the repaired kick a K-and-gradients evaluation takes 18 % fewer
/// instructions (callgrind: 2.54 G → 2.07 G for ten evaluations) with K unchanged to 12 digits,
/// and the blocked QPs still meet KKT stationarity ≤ 1e-9 (`tests/feasibility_blocks.rs`);
/// without refinement they do not (7.9e-9).
fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .iterative_refinement_max_iter(1)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .max_iter(200)
        .build()
        .expect("valid Clarabel settings")
}

/// [`settings`] for the feasibility QP (eqs 26–27), which always has a solution (τ_ext is free,
/// and f^min ≤ f^max is checked first), with Clarabel's primal infeasibility test made strict
/// (tolerances 1e-8 → 1e-14). With the default ones, torques far beyond the muscles — 4·10⁴
/// N·m at a line-search trial point of the kick's optimization, or the sketched kick's torques
/// scaled up 30× — passed that test within three iterations and the QP was reported
/// infeasible. The test only decides when to stop: a QP that solves takes the same path.
fn feasibility_settings() -> DefaultSettings<f64> {
    let mut s = settings();
    s.tol_infeas_abs = 1e-14;
    s.tol_infeas_rel = 1e-14;
    s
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
    check_moment_arms(pattern, moment_arms, f0)?;
    for (d, ms) in pattern.muscles_of_dof.iter().enumerate() {
        for (k, &m) in ms.iter().enumerate() {
            a.matrix.nzval[a.slots[d][k]] = moment_arms[d][k] * f0[m];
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
        let solver = solve_in_place(
            &mut self.solver,
            &self.p,
            &self.q,
            &self.a.matrix,
            &self.b,
            &self.cones,
            settings,
        )
        .map_err(ShareError::Solver)?;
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
    /// Working-set changes the blocks' active-set solves made (none counted for a block that
    /// Clarabel solved).
    pub working_set_changes: usize,
}

/// One independent part of the feasibility QP: a connected component of the muscle–DOF
/// crossing graph (or, for [`Feasibility::new_single_block`], the whole pattern), solved as one
/// Clarabel QP that is set up once and updated in place.
struct FeasibilityBlock {
    /// Global indices of the block's muscles (local muscle i is `muscles[i]`).
    muscles: Vec<usize>,
    /// Global indices of the block's DOFs (local DOF k is `dofs[k]`).
    dofs: Vec<usize>,
    a: PatternMatrix,
    b: Vec<f64>,
    solver: Option<DefaultSolver<f64>>,
    p: CscMatrix<f64>,
    q: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    /// Whether the QP is first solved by the active-set method of
    /// [`crate::bounded_least_squares`] (else by Clarabel only).
    use_active_set: bool,
    /// Whether the last solution is the active-set method's (else Clarabel's).
    solved_by_active_set: bool,
    /// Per local DOF, the local index of each of its muscles (the pattern's order).
    local_of_dof: Vec<Vec<usize>>,
    /// A = R·F0, nd × n row-major, for the active-set method.
    dense_a: Vec<f64>,
    tau: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    effort_weight: f64,
    workspace: BlockWorkspace,
    active_set_solution: BlockSolution,
}

impl FeasibilityBlock {
    /// The QP over `muscles` × `dofs` of `pattern`; every muscle of those DOFs must be in
    /// `muscles`.
    fn new(
        pattern: &CrossingPattern,
        muscles: Vec<usize>,
        dofs: Vec<usize>,
        effort_weight: f64,
        use_active_set: bool,
    ) -> Self {
        let mut local = vec![usize::MAX; pattern.n_muscles];
        for (i, &m) in muscles.iter().enumerate() {
            local[m] = i;
        }
        // Same muscle order per DOF as the global pattern, so moment arm j of DOF dofs[k] is
        // slot [k][j].
        let local_pattern = CrossingPattern {
            n_muscles: muscles.len(),
            muscles_of_dof: dofs
                .iter()
                .map(|&d| pattern.muscles_of_dof[d].iter().map(|&m| local[m]).collect())
                .collect(),
        };
        let (n, nd) = (muscles.len(), dofs.len());
        let a = build_constraint_matrix(&local_pattern, true, true);
        let mut diag = vec![2.0 * effort_weight; n];
        diag.extend(std::iter::repeat_n(2.0, nd));
        Self {
            muscles,
            dofs,
            a,
            b: vec![0.0; nd + 2 * n],
            solver: None,
            p: diagonal(&diag),
            q: vec![0.0; n + nd],
            cones: vec![SupportedConeT::ZeroConeT(nd), SupportedConeT::NonnegativeConeT(2 * n)],
            use_active_set,
            solved_by_active_set: false,
            local_of_dof: local_pattern.muscles_of_dof,
            dense_a: vec![0.0; nd * n],
            tau: vec![0.0; nd],
            lower: vec![0.0; n],
            upper: vec![0.0; n],
            effort_weight,
            workspace: BlockWorkspace::new(nd, n),
            active_set_solution: BlockSolution::default(),
        }
    }

    /// Solves the block on validated global inputs (the solution stays in the solver until
    /// [`Self::scatter`]); `warm`: the active-set method starts from its last working set.
    #[allow(clippy::too_many_arguments)]
    fn solve(
        &mut self,
        pattern: &CrossingPattern,
        tau: &[f64],
        moment_arms: &[Vec<f64>],
        f0: &[f64],
        f_min: &[f64],
        f_max: &[f64],
        warm: bool,
    ) -> Result<(), ShareError> {
        let (n, nd) = (self.muscles.len(), self.dofs.len());
        for (k, &d) in self.dofs.iter().enumerate() {
            for (j, &m) in pattern.muscles_of_dof[d].iter().enumerate() {
                self.a.matrix.nzval[self.a.slots[k][j]] = moment_arms[d][j] * f0[m];
            }
            self.b[k] = tau[d];
        }
        for (i, &m) in self.muscles.iter().enumerate() {
            self.b[nd + i] = -f_min[m] / f0[m];
            self.b[nd + n + i] = f_max[m] / f0[m];
        }
        if self.use_active_set {
            for (k, &d) in self.dofs.iter().enumerate() {
                for (j, &i) in self.local_of_dof[k].iter().enumerate() {
                    self.dense_a[k * n + i] = self.a.matrix.nzval[self.a.slots[k][j]];
                }
                self.tau[k] = tau[d];
            }
            for i in 0..n {
                self.lower[i] = -self.b[nd + i];
                self.upper[i] = self.b[nd + n + i];
            }
            let problem = BlockProblem {
                a: &self.dense_a,
                tau: &self.tau,
                lower: &self.lower,
                upper: &self.upper,
                weight: self.effort_weight,
            };
            let (workspace, solution) = (&mut self.workspace, &mut self.active_set_solution);
            let mut solve_from =
                |warm| bounded_least_squares::solve_from(&problem, workspace, solution, warm).is_some();
            // A warm start that does not settle is retried cold before Clarabel is asked.
            let solved = solve_from(warm) || (warm && solve_from(false));
            if solved {
                self.solved_by_active_set = true;
                return Ok(());
            }
        }
        self.solved_by_active_set = false;
        let solver = solve_in_place(
            &mut self.solver,
            &self.p,
            &self.q,
            &self.a.matrix,
            &self.b,
            &self.cones,
            feasibility_settings,
        )
        .map_err(ShareError::Solver)?;
        match status_error(solver.solution.status) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Writes the last solution's part into `out` (pattern order); returns its objective.
    fn scatter(&self, f0: &[f64], out: &mut FeasibilitySolution) -> f64 {
        let (n, nd) = (self.muscles.len(), self.dofs.len());
        if self.solved_by_active_set {
            let sol = &self.active_set_solution;
            for (i, &m) in self.muscles.iter().enumerate() {
                out.forces[m] = sol.x[i] * f0[m];
                out.x[m] = sol.x[i];
                out.dual_lower[m] = sol.dual_lower[i];
                out.dual_upper[m] = sol.dual_upper[i];
            }
            for (k, &d) in self.dofs.iter().enumerate() {
                out.dual_torque[d] = sol.dual_torque[k];
                out.tau_ext[d] = sol.tau_ext[k];
            }
            return sol.objective;
        }
        let solution = &self.solver.as_ref().expect("solved before scattering").solution;
        let (x, z) = (&solution.x, &solution.z);
        for (i, &m) in self.muscles.iter().enumerate() {
            // The interior-point answer lies within Clarabel's tolerance of the bounds; it is
            // clamped into them, so that f^min ≤ f ≤ f^max holds up to rounding and a removed
            // muscle (f^min = f^max = 0) carries exactly zero force.
            let (lo, hi) = (-self.b[nd + i], self.b[nd + n + i]);
            let xi = x[i].max(lo).min(hi);
            out.forces[m] = xi * f0[m];
            out.x[m] = xi;
            out.dual_lower[m] = z[nd + i];
            out.dual_upper[m] = z[nd + n + i];
        }
        for (k, &d) in self.dofs.iter().enumerate() {
            out.dual_torque[d] = z[k];
            out.tau_ext[d] = x[n + k];
        }
        solution.obj_val
    }
}

/// The eqs 26–27 feasibility QP for one crossing pattern.
///
/// The QP separates into independent QPs, one per connected component of the muscle–DOF
/// crossing graph (for the default model: right leg, left leg), each solved by its own Clarabel
/// solver. Muscles that cross no DOF of the pattern form no block: they solve
/// `min w x²  s.t.  lo ≤ x ≤ hi` in closed form, x* = clamp(0, lo, hi), with the bound
/// multiplier equal to the gradient 2 w x* at the active bound. A DOF that no muscle crosses
/// has τ_ext = τ and torque multiplier −2τ. Results are reported in the pattern's order and
/// the objective is the sum over the parts.
pub struct Feasibility {
    pattern: CrossingPattern,
    blocks: Vec<FeasibilityBlock>,
    /// Muscles in no block (they cross no DOF of the pattern).
    idle: Vec<usize>,
    /// DOFs in no block (no muscle crosses them).
    uncrossed: Vec<usize>,
    /// The weight the QPs were set up with.
    weight: f64,
    /// Weight of the effort term Σ x² that makes the forces unique.
    pub effort_weight: f64,
    /// The last solution.
    pub solution: FeasibilitySolution,
    /// Whether the next solve starts warm ([`Self::set_warm_start`]).
    warm_next: bool,
}

impl Feasibility {
    /// A feasibility QP for this pattern with effort weight `effort_weight` (e.g. 1e-6), one
    /// Clarabel QP per connected component of the crossing graph.
    pub fn new(pattern: CrossingPattern, effort_weight: f64) -> Self {
        let Components {
            blocks: parts,
            idle,
            uncrossed,
        } = pattern.components();
        let blocks = parts
            .into_iter()
            .map(|(ms, ds)| FeasibilityBlock::new(&pattern, ms, ds, effort_weight, true))
            .collect();
        Self::with_blocks(pattern, blocks, idle, uncrossed, effort_weight)
    }

    /// The same QP solved as one Clarabel QP over all muscles and DOFs of the pattern (no block
    /// decomposition): a reference for the blocked solver and for benchmarks.
    pub fn new_single_block(pattern: CrossingPattern, effort_weight: f64) -> Self {
        let all = FeasibilityBlock::new(
            &pattern,
            (0..pattern.n_muscles).collect(),
            (0..pattern.muscles_of_dof.len()).collect(),
            effort_weight,
            false,
        );
        Self::with_blocks(pattern, vec![all], Vec::new(), Vec::new(), effort_weight)
    }

    fn with_blocks(
        pattern: CrossingPattern,
        blocks: Vec<FeasibilityBlock>,
        idle: Vec<usize>,
        uncrossed: Vec<usize>,
        effort_weight: f64,
    ) -> Self {
        let n = pattern.n_muscles;
        let nd = pattern.muscles_of_dof.len();
        Self {
            blocks,
            idle,
            uncrossed,
            weight: effort_weight,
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
                working_set_changes: 0,
            },
            pattern,
            warm_next: false,
        }
    }

    /// The independent QPs as (muscles, DOFs), pattern indices.
    pub fn blocks(&self) -> impl Iterator<Item = (&[usize], &[usize])> {
        self.blocks.iter().map(|b| (b.muscles.as_slice(), b.dofs.as_slice()))
    }

    /// Whether the next [`Self::solve`] (only the next: it clears this whatever its outcome)
    /// starts each block's active-set method from the working set of its last solve: for a QP
    /// close to the last one, such as the next sample of a motion. The solution is the same up
    /// to rounding; which rounding depends on the solves before, so a caller that wants results
    /// that depend only on their inputs sets it within a sequence it always starts cold.
    pub fn set_warm_start(&mut self, warm: bool) {
        self.warm_next = warm;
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
        let warm = std::mem::take(&mut self.warm_next);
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
        check_moment_arms(&self.pattern, moment_arms, f0)?;
        if let Some(d) = tau.iter().position(|t| !t.is_finite()) {
            return Err(ShareError::BadInput(format!("torque of DOF {d} is not finite")));
        }
        // The blocks are independent QPs: solved side by side (each result depends only on its
        // own inputs, so it is the same whatever the thread count).
        let pattern = &self.pattern;
        if self.blocks.len() > 1 {
            self.blocks
                .par_iter_mut()
                .try_for_each(|block| block.solve(pattern, tau, moment_arms, f0, f_min, f_max, warm))?;
        } else {
            for block in &mut self.blocks {
                block.solve(pattern, tau, moment_arms, f0, f_min, f_max, warm)?;
            }
        }
        // Every block solved: only now is the last solution replaced.
        let out = &mut self.solution;
        let mut objective = 0.0;
        out.working_set_changes = 0;
        for block in &self.blocks {
            objective += block.scatter(f0, out);
            if block.solved_by_active_set {
                out.working_set_changes += block.active_set_solution.iterations;
            }
        }
        // Muscles in no block: min w x² on [lo, hi]; the multiplier of the active bound is the
        // objective's slope there (KKT: 2 w x − z_lo + z_hi = 0).
        let w = self.weight;
        for &m in &self.idle {
            let (lo, hi) = (f_min[m] / f0[m], f_max[m] / f0[m]);
            let x = 0.0f64.max(lo).min(hi);
            out.x[m] = x;
            out.forces[m] = x * f0[m];
            out.dual_lower[m] = (2.0 * w * x).max(0.0);
            out.dual_upper[m] = (-2.0 * w * x).max(0.0);
            objective += w * x * x;
        }
        // DOFs no muscle crosses: τ_ext = τ (KKT: 2 τ_ext + z = 0).
        for &d in &self.uncrossed {
            out.tau_ext[d] = tau[d];
            out.dual_torque[d] = -2.0 * tau[d];
            objective += tau[d] * tau[d];
        }
        out.objective = objective;
        out.tau_ext_squared = out.tau_ext.iter().map(|t| t * t).sum();
        Ok(&self.solution)
    }
}

/// Checks the moment arms' shape and that `moment_arms[d][k] · F0` is finite.
fn check_moment_arms(pattern: &CrossingPattern, moment_arms: &[Vec<f64>], f0: &[f64]) -> Result<(), ShareError> {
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
            if !(moment_arms[d][k] * f0[m]).is_finite() {
                return Err(ShareError::BadInput(format!(
                    "DOF {d}, muscle {m}: moment arm × F0 is not finite"
                )));
            }
        }
    }
    Ok(())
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

#[cfg(test)]
mod block_tests {
    use super::*;

    /// Two components ({0, 1} on DOFs 0, 2; {3, 4} on DOF 3), an idle muscle 2 and an uncrossed
    /// DOF 1, with muscle 1 listed before muscle 0 on DOF 2.
    fn pattern() -> CrossingPattern {
        CrossingPattern {
            n_muscles: 5,
            muscles_of_dof: vec![vec![0, 1], vec![], vec![1, 0], vec![4, 3]],
        }
    }

    const F0: [f64; 5] = [500.0, 800.0, 300.0, 600.0, 400.0];
    const ARMS: [[f64; 2]; 4] = [[0.05, 0.02], [0.0, 0.0], [0.03, -0.04], [0.04, -0.02]];

    fn arms(p: &CrossingPattern) -> Vec<Vec<f64>> {
        p.muscles_of_dof
            .iter()
            .zip(ARMS)
            .map(|(ms, a)| a[..ms.len()].to_vec())
            .collect()
    }

    #[test]
    fn the_components_are_found() {
        let qp = Feasibility::new(pattern(), 1e-6);
        let blocks: Vec<_> = qp.blocks().map(|(m, d)| (m.to_vec(), d.to_vec())).collect();
        assert_eq!(blocks, vec![(vec![0, 1], vec![0, 2]), (vec![3, 4], vec![3])]);
        assert_eq!(Feasibility::new_single_block(pattern(), 1e-6).blocks().count(), 1);
    }

    #[test]
    fn blocks_match_the_single_qp() {
        let p = pattern();
        let arms = arms(&p);
        // Idle muscle 2 has a positive lower bound: it sits there with a binding multiplier.
        let lo = [10.0, 10.0, 30.0, 0.0, 5.0];
        let hi = F0;
        // A large effort weight pins x well (with w = 1e-6 a duality gap g of Clarabel's
        // tolerance leaves x free by up to √(g/w); tests/feasibility_blocks.rs covers that case).
        let mut blocked = Feasibility::new(p.clone(), 0.1);
        let mut single = Feasibility::new_single_block(p, 0.1);
        for tau in [[60.0, 3.0, 5.0, 10.0], [1.0, -2.0, -1.0, -30.0], [0.0; 4]] {
            let a = blocked.solve(&tau, &arms, &F0, &lo, &hi).unwrap().clone();
            let b = single.solve(&tau, &arms, &F0, &lo, &hi).unwrap().clone();
            assert!(
                (a.objective - b.objective).abs() <= 1e-9 * (1.0 + b.objective.abs()),
                "{a:?} vs {b:?}"
            );
            assert!((a.tau_ext_squared - b.tau_ext_squared).abs() <= 1e-8 * (1.0 + b.tau_ext_squared));
            let close =
                |u: &[f64], v: &[f64], tol: f64| u.iter().zip(v).all(|(x, y)| (x - y).abs() <= tol * (1.0 + y.abs()));
            // Forces to 1e-5 (1 + |f|) N (a muscle at its bound sits O(μ) inside it).
            assert!(close(&a.forces, &b.forces, 1e-5), "{:?} vs {:?}", a.forces, b.forces);
            assert!(
                close(&a.tau_ext, &b.tau_ext, 1e-6),
                "{:?} vs {:?}",
                a.tau_ext,
                b.tau_ext
            );
            assert!(
                close(&a.dual_torque, &b.dual_torque, 1e-6),
                "{:?} vs {:?}",
                a.dual_torque,
                b.dual_torque
            );
            assert!(
                close(&a.dual_lower, &b.dual_lower, 1e-6),
                "{:?} vs {:?}",
                a.dual_lower,
                b.dual_lower
            );
            assert!(
                close(&a.dual_upper, &b.dual_upper, 1e-6),
                "{:?} vs {:?}",
                a.dual_upper,
                b.dual_upper
            );
            assert_eq!(a.tau_ext[1], tau[1]);
            assert_eq!(a.x[2], 0.1);
        }
    }

    /// A warm start is for the next solve only, and that solve spends it even when it fails on
    /// its input: the solve after it starts cold.
    #[test]
    fn a_warm_start_is_spent_by_the_next_solve_even_when_that_one_fails() {
        let p = pattern();
        let arms = arms(&p);
        let (lo, hi) = ([10.0, 10.0, 30.0, 0.0, 5.0], F0);
        let (first, next) = ([60.0, 3.0, 5.0, 10.0], [61.0, 3.0, 5.1, 10.2]);
        let solve = |qp: &mut Feasibility, tau: &[f64; 4]| qp.solve(tau, &arms, &F0, &lo, &hi).unwrap().clone();
        let mut cold = Feasibility::new(p.clone(), 1e-6);
        solve(&mut cold, &first);
        let cold_next = solve(&mut cold, &next);
        assert!(
            cold_next.working_set_changes > 0,
            "a cold start frees the muscles one by one"
        );
        // Armed: the next torques, close to the first, need no change of the working set.
        let mut warm = Feasibility::new(p.clone(), 1e-6);
        solve(&mut warm, &first);
        warm.set_warm_start(true);
        let warm_next = solve(&mut warm, &next);
        assert!(warm_next.working_set_changes < cold_next.working_set_changes);
        // Armed, then a solve that fails on its input: the one after starts cold.
        let mut spent = Feasibility::new(p, 1e-6);
        solve(&mut spent, &first);
        spent.set_warm_start(true);
        assert!(spent.solve(&next, &arms, &F0[..4], &lo, &hi).is_err());
        let after = solve(&mut spent, &next);
        assert_eq!(after.working_set_changes, cold_next.working_set_changes);
        assert!(
            after
                .forces
                .iter()
                .zip(&cold_next.forces)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }

    /// The closed-form parts obey the envelope theorem too.
    #[test]
    fn idle_and_uncrossed_duals_are_objective_sensitivities() {
        let p = pattern();
        let arms = arms(&p);
        let tau = [20.0, 3.0, 5.0, 10.0];
        let lo = [10.0, 10.0, 30.0, 0.0, 5.0];
        let mut hi = F0;
        let mut qp = Feasibility::new(p, 1e-6);
        let base = qp.solve(&tau, &arms, &F0, &lo, &hi).unwrap().clone();
        let h = 1e-4;
        let mut t = tau;
        t[1] += h;
        let fd = (qp.solve(&t, &arms, &F0, &lo, &hi).unwrap().objective - base.objective) / h;
        assert!(
            (fd + base.dual_torque[1]).abs() < 1e-3,
            "fd {fd} vs −z {}",
            -base.dual_torque[1]
        );
        // Lower bound of idle muscle 2, in x units (b = −f^min/F0: the objective changes by z δlo).
        let mut l = lo;
        l[2] += h * F0[2];
        let fd = (qp.solve(&tau, &arms, &F0, &l, &hi).unwrap().objective - base.objective) / h;
        assert!(base.dual_lower[2] > 0.0 && base.dual_upper[2] == 0.0);
        assert!(
            (fd - base.dual_lower[2]).abs() < 1e-6,
            "fd {fd} vs z {}",
            base.dual_lower[2]
        );
        // A negative interval: the upper bound is active.
        let (mut l, mut u) = (lo, hi);
        l[2] = -0.5 * F0[2];
        u[2] = -0.2 * F0[2];
        let s = qp.solve(&tau, &arms, &F0, &l, &u).unwrap().clone();
        assert_eq!(s.x[2], -0.2);
        hi[2] = u[2] + h * F0[2];
        let fd = (qp.solve(&tau, &arms, &F0, &l, &hi).unwrap().objective - s.objective) / h;
        assert!(s.dual_upper[2] > 0.0 && s.dual_lower[2] == 0.0);
        assert!(
            (fd + s.dual_upper[2]).abs() < 1e-6,
            "fd {fd} vs −z {}",
            -s.dual_upper[2]
        );
    }
}
