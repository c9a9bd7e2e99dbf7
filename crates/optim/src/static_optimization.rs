//! Static optimization: muscle activations frame by frame from the generalized forces of
//! inverse dynamics, as OpenSim's `StaticOptimization` does it with
//! `use_muscle_physiology = false` — the paper's criterion (eq 9, §5.3) with bounds:
//!
//! ```text
//! min Σ_m x_m²   s.t.   Σ_m r_{d,m} F0_m x_m = τ_d   for every DOF d crossed by a muscle,
//!                       a_min ≤ x_m ≤ a_max          (default [0.01, 1]),
//! ```
//!
//! with activations `x = f / F0` (minimizing Σ(f/PCSA)² is the same since PCSA ∝ F0).
//!
//! * **Blocks.** The problem splits into independent QPs, one per connected component of the
//!   muscle–DOF bipartite graph (for gait2392: right leg, left leg, trunk). Each block is one
//!   Clarabel QP, set up at its first solve and updated in place afterwards (only the moment-arm
//!   values of the fixed sparsity pattern and the torques change); nothing is allocated per
//!   solve. A block is solved first without its upper bounds, whose KKT system is a third
//!   smaller; only when that optimum has an activation above a_max is the whole QP solved (on
//!   subject01's walk: 270 → 210 µs per frame).
//! * **Unactuated DOFs.** A DOF that no muscle crosses cannot be balanced by muscles: its torque
//!   is reported in [`SoFrame::unmet`] (not an error), for the caller to absorb (e.g. with
//!   [`WeakResiduals`] on the pelvis) or to report.
//! * **Infeasible frames.** A torque beyond what the muscles can make within the bounds gives
//!   [`SoStatus::Infeasible`] naming the DOFs of the blocks concerned; those blocks' activations
//!   and forces are NaN (no made-up values), the other blocks are solved as usual.
//! * **Residuals.** [`WeakResiduals`] are OpenSim's six "weak" pelvis residual actuators of
//!   optimal force 1 (`gait2392_SO_weak_Residual_Actuators.xml`): point actuators FX, FY, FZ at
//!   the root body's centre of mass with directions −x, −y, −z of ground and torque actuators
//!   MX, MY, MZ about −x, −y, −z of ground. No muscle acts on the root's six coordinates
//!   (a muscle's length does not change when the whole body moves), so the residuals follow from
//!   those six rows alone: `Gᵀ s = τ_root` with G the 6×6 map from residual controls to
//!   generalized forces (Jacobian transposes), solved exactly; they do not change the muscle
//!   solution, and their own cost Σ s² is reported apart from the muscles' objective.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use glam::DVec3;
use rayon::prelude::*;
use sinew_dynamics::{DynamicsData, MultibodyModel};

use crate::force_sharing::Components;
pub use crate::force_sharing::CrossingPattern;
use crate::in_place_qp::solve_in_place;

/// Why static optimization could not be set up or run.
#[derive(Clone, Debug, PartialEq)]
pub enum SoError {
    /// Input sizes or values are wrong.
    BadInput(String),
}

impl std::fmt::Display for SoError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SoError::BadInput(s) => write!(f, "static optimization: {s}"),
        }
    }
}

impl std::error::Error for SoError {}

/// Options of [`StaticOptimization`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoOptions {
    /// Lower activation bound (OpenSim's default 0.01).
    pub activation_min: f64,
    /// Upper activation bound.
    pub activation_max: f64,
}

impl Default for SoOptions {
    fn default() -> Self {
        Self {
            activation_min: 0.01,
            activation_max: 1.0,
        }
    }
}

/// The outcome of one frame.
#[derive(Clone, Debug, PartialEq)]
pub enum SoStatus {
    /// Every block solved.
    Solved,
    /// Some blocks have no solution within the bounds: the DOFs (pattern indices) of those
    /// blocks. Their muscles' activations and forces are NaN.
    Infeasible {
        /// The DOFs of the infeasible blocks.
        dofs: Vec<usize>,
    },
    /// Clarabel stopped without a solution in some block (e.g. at its iteration limit).
    SolverFailed {
        /// The DOFs of the failed blocks.
        dofs: Vec<usize>,
        /// Clarabel's status.
        reason: String,
    },
}

/// The result of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct SoFrame {
    /// Activation per muscle (NaN in infeasible or failed blocks).
    pub activations: Vec<f64>,
    /// Force per muscle, `activation · F0` (N).
    pub forces: Vec<f64>,
    /// Σ activation² over the solved blocks.
    pub objective: f64,
    /// Torques of the DOFs that no muscle crosses: (DOF, torque), in pattern order.
    pub unmet: Vec<(usize, f64)>,
    /// How the frame went.
    pub status: SoStatus,
}

impl SoFrame {
    /// True when every block was solved.
    pub fn is_solved(&self) -> bool {
        self.status == SoStatus::Solved
    }
}

/// Clarabel's settings, `refined` or not. Two gap tolerances of 1e-8 (were 1e-9): 427 → 352 µs
/// per frame (`cargo bench --bench static_optimization`), with the reference frames' figures
/// against OpenSim unchanged (objective −0.0119 %, |ΔF| ≤ 1.465 N). Looser ones (1e-7, feasibility
/// 1e-8) save an iteration but miss the small tests' 1e-9 checks.
///
/// A frame is solved first without iterative refinement: each KKT solve is then one
/// back-substitution instead of up to three with two products by the KKT matrix, and the 43×7 leg
/// blocks take 10–12 iterations either way (27 % fewer µs per frame, same minutes: 231 → 188 and
/// 273 → 175 µs). Clarabel checks its stopping criteria on the unregularized data, so a frame it
/// reports `Solved` meets the same tolerances (the reference frames: the same figures against
/// OpenSim, |R F − τ| 5e-11 instead of 8e-13; subject01's 211 frames: forces within 0.036 N of
/// the refined ones). Any other outcome but a proven infeasibility (an earlier version saw the
/// trunk block stall, `InsufficientProgress`, without refinement) is solved again with
/// refinement — up to two steps, stopping once the KKT residual is 1e-10 (Clarabel's defaults
/// 1e-12 and 1e-13 made it take both steps at every iteration).
fn settings(refined: bool) -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .iterative_refinement_enable(refined)
        .iterative_refinement_max_iter(2)
        .iterative_refinement_reltol(1e-10)
        .iterative_refinement_abstol(1e-10)
        .tol_gap_abs(1e-8)
        .tol_gap_rel(1e-8)
        .tol_feas(1e-10)
        .max_iter(100)
        .build()
        .expect("valid Clarabel settings")
}

/// One Clarabel QP of a block: `A = [R F0 (local DOFs); −I]` with, when `upper`, `+I` below,
/// and `b = [τ; −a_min]` (then `a_max`).
struct Stage {
    /// `slots[k][j]`: index into `a.nzval` and F0 of the j-th muscle of the pattern's list for
    /// DOF k of the block.
    slots: Vec<Vec<(usize, f64)>>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    p: CscMatrix<f64>,
    q: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    solver: Option<DefaultSolver<f64>>,
    /// Whether the last solve was done again with iterative refinement.
    refined: bool,
    /// The iterations of the unrefined pass then.
    unrefined_iterations: u32,
}

impl Stage {
    fn new(
        pattern: &CrossingPattern,
        muscles: &[usize],
        dofs: &[usize],
        f0: &[f64],
        options: SoOptions,
        upper: bool,
    ) -> Self {
        let n = muscles.len();
        let nd = dofs.len();
        // Local index of each global muscle of the block.
        let local = |m: usize| muscles.binary_search(&m).ok();
        // For each local muscle: (local dof k, j) pairs, in DOF order.
        let mut entries: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
        for (k, &d) in dofs.iter().enumerate() {
            for (j, &m) in pattern.muscles_of_dof[d].iter().enumerate() {
                if let Some(i) = local(m) {
                    entries[i].push((k, j));
                }
            }
        }
        let mut slots: Vec<Vec<(usize, f64)>> = dofs
            .iter()
            .map(|&d| vec![(usize::MAX, 0.0); pattern.muscles_of_dof[d].len()])
            .collect();
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        for (i, list) in entries.iter().enumerate() {
            for &(k, j) in list {
                slots[k][j] = (nzval.len(), f0[muscles[i]]);
                rowval.push(k);
                nzval.push(0.0);
            }
            rowval.push(nd + i);
            nzval.push(-1.0);
            if upper {
                rowval.push(nd + n + i);
                nzval.push(1.0);
            }
            colptr.push(rowval.len());
        }
        let n_bounds = if upper { 2 * n } else { n };
        let mut b = vec![0.0; nd + n_bounds];
        b[nd..nd + n].fill(-options.activation_min);
        b[nd + n..].fill(options.activation_max);
        Self {
            slots,
            a: CscMatrix::new(nd + n_bounds, n, colptr, rowval, nzval),
            b,
            p: CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), vec![2.0; n]),
            q: vec![0.0; n],
            cones: vec![
                SupportedConeT::ZeroConeT(nd),
                SupportedConeT::NonnegativeConeT(n_bounds),
            ],
            solver: None,
            refined: false,
            unrefined_iterations: 0,
        }
    }

    /// Writes the data of one frame and solves; `Ok(status)` of Clarabel, `Err` when Clarabel
    /// refused the data.
    fn solve(&mut self, dofs: &[usize], tau: &[f64], moment_arms: &[Vec<f64>]) -> Result<SolverStatus, String> {
        for (k, &d) in dofs.iter().enumerate() {
            for (&(slot, f0), &r) in self.slots[k].iter().zip(&moment_arms[d]) {
                if let Some(v) = self.a.nzval.get_mut(slot) {
                    *v = r * f0;
                }
            }
            self.b[k] = tau[d];
        }
        let solver = solve_in_place(
            &mut self.solver,
            &self.p,
            &self.q,
            &self.a,
            &self.b,
            &self.cones,
            || settings(false),
        )?;
        self.refined = false;
        let status = solver.solution.status;
        if matches!(status, SolverStatus::Solved | SolverStatus::PrimalInfeasible) {
            return Ok(status);
        }
        // Rare (see `settings`): the same data again, with iterative refinement.
        self.refined = true;
        self.unrefined_iterations = solver.info.iterations;
        solver.update_settings(settings(true)).map_err(|e| e.to_string())?;
        solver.solve();
        let status = solver.solution.status;
        solver.update_settings(settings(false)).map_err(|e| e.to_string())?;
        Ok(status)
    }

    fn x(&self) -> &[f64] {
        self.solver.as_ref().map_or(&[], |s| &s.solution.x)
    }

    /// Clarabel's iterations at the last solve, both passes of a refined one together.
    fn iterations(&self) -> u32 {
        self.solver.as_ref().map_or(0, |s| s.info.iterations) + if self.refined { self.unrefined_iterations } else { 0 }
    }
}

/// One independent problem: some muscles and the DOFs they (alone) cross.
///
/// It is solved first without the upper bounds `x ≤ a_max` (a third smaller KKT system, fewer
/// interior-point iterations): when that optimum keeps every activation ≤ a_max it is the
/// optimum of the whole problem too (it is feasible there, and no point of the smaller feasible
/// set can do better than the optimum of the larger one), else the whole problem is solved. An
/// infeasible relaxation means an infeasible problem.
struct Block {
    /// Global muscle indices (ascending).
    muscles: Vec<usize>,
    /// Global DOF indices (ascending).
    dofs: Vec<usize>,
    /// F0 per local muscle.
    f0: Vec<f64>,
    activation_max: f64,
    /// Without the upper bounds.
    relaxed: Stage,
    /// With every bound.
    full: Stage,
    /// Whether the last solve needed `full`.
    used_full: bool,
}

impl Block {
    fn new(pattern: &CrossingPattern, muscles: Vec<usize>, dofs: Vec<usize>, f0: &[f64], options: SoOptions) -> Self {
        Self {
            f0: muscles.iter().map(|&m| f0[m]).collect(),
            activation_max: options.activation_max,
            relaxed: Stage::new(pattern, &muscles, &dofs, f0, options, false),
            full: Stage::new(pattern, &muscles, &dofs, f0, options, true),
            used_full: false,
            muscles,
            dofs,
        }
    }

    /// Solves one frame; `Ok(status)` of Clarabel, `Err` when Clarabel refused the data.
    fn solve(&mut self, tau: &[f64], moment_arms: &[Vec<f64>]) -> Result<SolverStatus, String> {
        self.used_full = false;
        let status = self.relaxed.solve(&self.dofs, tau, moment_arms)?;
        let within = |x: &[f64]| x.iter().all(|&v| v <= self.activation_max);
        if matches!(status, SolverStatus::PrimalInfeasible) || (is_solved(status) && within(self.relaxed.x())) {
            return Ok(status);
        }
        self.used_full = true;
        self.full.solve(&self.dofs, tau, moment_arms)
    }

    fn x(&self) -> &[f64] {
        if self.used_full {
            self.full.x()
        } else {
            self.relaxed.x()
        }
    }

    /// Clarabel's iterations at the last solve, both stages together.
    fn iterations(&self) -> u32 {
        self.relaxed.iterations() + if self.used_full { self.full.iterations() } else { 0 }
    }

    /// Whether a stage of the last solve was done again with iterative refinement.
    fn refined(&self) -> bool {
        self.relaxed.refined || (self.used_full && self.full.refined)
    }
}

fn is_solved(status: SolverStatus) -> bool {
    matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

/// Static optimization for one crossing pattern and one set of F0, set up once; call
/// [`StaticOptimization::solve`] per frame.
pub struct StaticOptimization {
    pattern: CrossingPattern,
    options: SoOptions,
    f0: Vec<f64>,
    blocks: Vec<Block>,
    uncrossed: Vec<usize>,
    /// Muscles that cross no DOF.
    idle: Vec<usize>,
    frame: SoFrame,
    /// Per-block solver outcomes of the frame being solved (reused).
    statuses: Vec<Result<SolverStatus, String>>,
}

impl StaticOptimization {
    /// Sets the problem up for `pattern` (every DOF of the model may be listed; those no muscle
    /// crosses are reported as unmet), F0 per muscle (N, positive) and the bounds.
    pub fn new(pattern: CrossingPattern, f0: &[f64], options: SoOptions) -> Result<Self, SoError> {
        let n = pattern.n_muscles;
        if f0.len() != n {
            return Err(SoError::BadInput(format!("{} F0 values for {n} muscles", f0.len())));
        }
        if let Some(m) = f0.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(SoError::BadInput(format!(
                "muscle {m}: F0 = {} must be positive (leave the muscle out of the pattern instead)",
                f0[m]
            )));
        }
        let (lo, hi) = (options.activation_min, options.activation_max);
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi) {
            return Err(SoError::BadInput(format!(
                "activation bounds [{lo}, {hi}] must satisfy 0 ≤ min < max"
            )));
        }
        for (d, ms) in pattern.muscles_of_dof.iter().enumerate() {
            if let Some(&m) = ms.iter().find(|&&m| m >= n) {
                return Err(SoError::BadInput(format!("DOF {d} lists muscle {m} of {n}")));
            }
            let mut sorted = ms.clone();
            sorted.sort_unstable();
            if sorted.windows(2).any(|w| w[0] == w[1]) {
                return Err(SoError::BadInput(format!("DOF {d} lists a muscle twice")));
            }
        }
        let Components {
            blocks: parts,
            idle,
            uncrossed,
        } = pattern.components();
        let blocks = parts
            .into_iter()
            .map(|(ms, ds)| Block::new(&pattern, ms, ds, f0, options))
            .collect();
        let frame = SoFrame {
            activations: vec![f64::NAN; n],
            forces: vec![f64::NAN; n],
            objective: f64::NAN,
            unmet: Vec::with_capacity(uncrossed.len()),
            status: SoStatus::Solved,
        };
        Ok(Self {
            f0: f0.to_vec(),
            pattern,
            options,
            blocks,
            uncrossed,
            idle,
            frame,
            statuses: Vec::new(),
        })
    }

    /// The pattern it was set up for.
    pub fn pattern(&self) -> &CrossingPattern {
        &self.pattern
    }

    /// The bounds.
    pub fn options(&self) -> SoOptions {
        self.options
    }

    /// The independent blocks as (muscles, DOFs), global indices.
    pub fn blocks(&self) -> impl Iterator<Item = (&[usize], &[usize])> {
        self.blocks.iter().map(|b| (b.muscles.as_slice(), b.dofs.as_slice()))
    }

    /// Clarabel's iteration count per block at the last solve, both stages of a block that
    /// needed the whole problem together (0 before the first).
    pub fn iterations(&self) -> Vec<u32> {
        self.blocks.iter().map(Block::iterations).collect()
    }

    /// How many blocks had to be solved again with iterative refinement at the last solve (see
    /// the settings: rare).
    pub fn refined_blocks(&self) -> usize {
        self.blocks.iter().filter(|b| b.refined()).count()
    }

    /// DOFs that no muscle crosses.
    pub fn uncrossed_dofs(&self) -> &[usize] {
        &self.uncrossed
    }

    /// Muscles that cross no DOF keep activation `activation_min` (they are in no block).
    fn set_idle_muscles(&mut self) {
        for &m in &self.idle {
            self.frame.activations[m] = self.options.activation_min;
            self.frame.forces[m] = self.options.activation_min * self.f0[m];
        }
    }

    /// Solves one frame: `tau` per DOF of the pattern (N·m or N), `moment_arms[d][j]` the moment
    /// arm about DOF d of the j-th muscle of `pattern.muscles_of_dof[d]` (m). Errors only on
    /// malformed input; infeasibility is a status of the returned frame.
    pub fn solve(&mut self, tau: &[f64], moment_arms: &[Vec<f64>]) -> Result<&SoFrame, SoError> {
        let nd = self.pattern.muscles_of_dof.len();
        if tau.len() != nd {
            return Err(SoError::BadInput(format!("{} torques for {nd} DOFs", tau.len())));
        }
        if moment_arms.len() != nd {
            return Err(SoError::BadInput(format!(
                "{} rows of moment arms for {nd} DOFs",
                moment_arms.len()
            )));
        }
        for (d, ms) in self.pattern.muscles_of_dof.iter().enumerate() {
            if moment_arms[d].len() != ms.len() {
                return Err(SoError::BadInput(format!(
                    "DOF {d}: {} moment arms for {} muscles",
                    moment_arms[d].len(),
                    ms.len()
                )));
            }
            if let Some(j) = moment_arms[d].iter().position(|r| !r.is_finite()) {
                return Err(SoError::BadInput(format!(
                    "DOF {d}, muscle {}: the moment arm is not finite",
                    ms[j]
                )));
            }
            if !tau[d].is_finite() {
                return Err(SoError::BadInput(format!("the torque of DOF {d} is not finite")));
            }
        }
        self.set_idle_muscles();
        let mut objective = 0.0;
        let mut infeasible: Vec<usize> = Vec::new();
        let mut failed: Vec<usize> = Vec::new();
        let mut reason = String::new();
        // The blocks are independent QPs, solved side by side; their results are gathered in
        // block order (the same whatever the thread count).
        let mut statuses = std::mem::take(&mut self.statuses);
        self.blocks
            .par_iter_mut()
            .map(|b| b.solve(tau, moment_arms))
            .collect_into_vec(&mut statuses);
        for (b, status) in self.blocks.iter().zip(statuses.drain(..)) {
            let ok = matches!(status, Ok(s) if is_solved(s));
            if ok {
                for (&m, (&x, &f0)) in b.muscles.iter().zip(b.x().iter().zip(&b.f0)) {
                    self.frame.activations[m] = x;
                    self.frame.forces[m] = x * f0;
                    objective += x * x;
                }
                continue;
            }
            for &m in &b.muscles {
                self.frame.activations[m] = f64::NAN;
                self.frame.forces[m] = f64::NAN;
            }
            match status {
                Ok(SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible) => {
                    infeasible.extend(&b.dofs);
                }
                Ok(other) => {
                    failed.extend(&b.dofs);
                    reason = format!("{other:?}");
                }
                Err(e) => {
                    failed.extend(&b.dofs);
                    reason = e;
                }
            }
        }
        self.frame.objective = objective;
        self.frame.unmet.clear();
        self.frame.unmet.extend(self.uncrossed.iter().map(|&d| (d, tau[d])));
        self.frame.status = if !failed.is_empty() {
            SoStatus::SolverFailed { dofs: failed, reason }
        } else if !infeasible.is_empty() {
            SoStatus::Infeasible { dofs: infeasible }
        } else {
            SoStatus::Solved
        };
        self.statuses = statuses;
        Ok(&self.frame)
    }
}

/// Names of the residual actuators, in order.
pub const RESIDUAL_NAMES: [&str; 6] = ["FX", "FY", "FZ", "MX", "MY", "MZ"];

/// Residual actuators for [`WeakResiduals`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Residuals {
    /// None: the root's torques are unmet.
    #[default]
    None,
    /// OpenSim's six weak pelvis residuals (optimal force 1).
    Weak,
}

/// OpenSim's six weak residual actuators on the root body (see the module docs). Their
/// "activations" equal their forces (optimal force 1).
pub struct WeakResiduals {
    body: usize,
    point: DVec3,
    /// The six velocity coordinates of the root joint.
    first_v: usize,
    jacobian: Vec<DVec3>,
}

impl WeakResiduals {
    /// Residuals on `body` (the tree's root, whose joint to ground has six coordinates), the
    /// point actuators at `point` in its frame (OpenSim puts them at the centre of mass).
    pub fn new(tree: &MultibodyModel, body: usize, point: DVec3) -> Result<Self, SoError> {
        let Some(b) = tree.bodies.get(body) else {
            return Err(SoError::BadInput(format!("no body {body} in the tree")));
        };
        if b.parent.is_some() || b.joint.nv() != 6 {
            return Err(SoError::BadInput(format!(
                "residuals need a body joined to ground by six coordinates; '{}' has {} and {}",
                b.name,
                b.joint.nv(),
                if b.parent.is_some() {
                    "a parent body"
                } else {
                    "ground as parent"
                }
            )));
        }
        if !point.is_finite() {
            return Err(SoError::BadInput("the residuals' point is not finite".to_string()));
        }
        Ok(Self {
            body,
            point,
            first_v: b.idx_v,
            jacobian: vec![DVec3::ZERO; tree.nv],
        })
    }

    /// The root's body index.
    pub fn body(&self) -> usize {
        self.body
    }

    /// The six coordinates (velocity indices) the residuals act on.
    pub fn coordinates(&self) -> std::ops::Range<usize> {
        self.first_v..self.first_v + 6
    }

    /// Residual controls FX…MZ that make the root's generalized forces `tau[first_v..first_v+6]`
    /// (the other entries are ignored). `data` must hold the poses and subspaces of the frame's q
    /// (e.g. after RNEA or `forward_kinematics_positions`). Errors when the 6×6 system is
    /// singular.
    pub fn solve(&mut self, tree: &MultibodyModel, data: &DynamicsData, tau: &[f64]) -> Result<[f64; 6], SoError> {
        let v = self.coordinates();
        if tau.len() < v.end || data.subspace.len() < v.end {
            return Err(SoError::BadInput(format!(
                "{} generalized forces; the residuals' coordinates end at {}",
                tau.len(),
                v.end
            )));
        }
        sinew_dynamics::jacobian::point_jacobian(tree, data, self.body, self.point, &mut self.jacobian);
        // G[k][a]: generalized force on root coordinate k per unit control of actuator a.
        let mut g = nalgebra::Matrix6::<f64>::zeros();
        let axes = [DVec3::X, DVec3::Y, DVec3::Z];
        for k in 0..6 {
            let col = self.first_v + k;
            let j = self.jacobian[col];
            let w = data.subspace[col].angular;
            for (a, axis) in axes.iter().enumerate() {
                g[(k, a)] = j.dot(-*axis);
                g[(k, 3 + a)] = w.dot(-*axis);
            }
        }
        let rhs = nalgebra::Vector6::from_iterator(tau[v].iter().copied());
        let s = g
            .lu()
            .solve(&rhs)
            .filter(|s| s.iter().all(|x| x.is_finite()))
            .ok_or_else(|| {
                SoError::BadInput(
                    "the residual actuators cannot produce the root's generalized forces at this pose (singular map)"
                        .to_string(),
                )
            })?;
        Ok([s[0], s[1], s[2], s[3], s[4], s[5]])
    }
}
