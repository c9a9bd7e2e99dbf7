//! An SQP for `min J(x) s.t. Kᵢ(x) ≤ ε, x_min ≤ x ≤ x_max` (the paper's eq 38, spacetime
//! optimization from a feasible motion), as an argmin `Solver`. Each iteration solves (the step
//! QP of [`crate::step_qp`], by a dual active-set method)
//! `min ½dᵀHd + ∇Jᵀd + ρσ  s.t.  Kᵢ + ∇Kᵢᵀd ≤ ε + σ, σ ≥ 0`, bounds and a box trust
//! region (the elastic σ keeps the QP solvable when the linearization is), line-searches on the
//! ℓ∞ merit `J + ρ·max(0, maxᵢ Kᵢ − ε)`, and updates H by damped BFGS on the Lagrangian
//! `J + Σ μᵢ Kᵢ`. The cost argmin tracks is the merit, so its best iterate is the best
//! feasible-or-nearly-feasible one.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::quasi_newton::BlockBfgs;
use crate::step_qp::{PreparedStepQp, StepQp, StepQpMethod, tie, with_hessian_restart};
use argmin::core::{Error as ArgminError, IterState, KV, Problem, Solver, State, TerminationReason, TerminationStatus};

/// A constrained problem: an objective and the constraint functions Kᵢ.
pub trait ConstrainedProblem {
    /// Number of variables.
    fn n_variables(&self) -> usize;
    /// Lower bounds.
    fn lower(&self) -> &[f64];
    /// Upper bounds.
    fn upper(&self) -> &[f64];
    /// The constraint bound ε.
    fn epsilon(&self) -> f64;
    /// J(x) and, with `gradients`, ∇J into `gj`; Kᵢ(x) into `k` and, with `gradients`, ∇Kᵢ into
    /// `g`.
    fn evaluate(
        &mut self,
        x: &[f64],
        gradients: bool,
        gj: &mut Vec<f64>,
        k: &mut Vec<f64>,
        g: &mut Vec<Vec<f64>>,
    ) -> Result<f64, String>;
    /// [`Self::evaluate`] of x without gradients and, beside it (on another thread, where the
    /// problem can), the values at `spare`: a point the caller may evaluate next, kept aside so
    /// that a later `evaluate(spare, false, ..)` takes them instead of evaluating again. Every
    /// call returns exactly what the same calls in sequence without the spare would; values
    /// kept aside have no effect until taken. By default only x is evaluated.
    fn evaluate_with_spare(
        &mut self,
        x: &[f64],
        spare: &[f64],
        gj: &mut Vec<f64>,
        k: &mut Vec<f64>,
        g: &mut Vec<Vec<f64>>,
    ) -> Result<f64, String> {
        let _ = spare;
        self.evaluate(x, false, gj, k, g)
    }
    /// Runs `work` on this thread while, where the problem can, the values at `spare` are set
    /// aside on another (as [`Self::evaluate_with_spare`] sets its spare aside), for a caller
    /// with work of its own before its next evaluation. By default `work` alone runs.
    fn set_aside_while(&mut self, spare: &[f64], work: &mut (dyn FnMut() + Send)) {
        let _ = spare;
        work();
    }
    /// Drops the values that [`Self::evaluate_with_spare`] kept aside and nothing took.
    fn discard_spares(&mut self) {}
    /// Independent blocks of variables for a partitioned quasi-Newton Hessian (`None`: dense).
    fn hessian_blocks(&self) -> Option<Vec<Vec<usize>>> {
        None
    }
    /// Disjoint pairs (anchor, follower) of variables that every step keeps equal (a start
    /// point that has them apart is tied by giving each follower its anchor's value).
    fn ties(&self) -> &[(usize, usize)] {
        &[]
    }
    /// Whether the evaluations since the last one with gradients found constraint rows that
    /// the next evaluation with gradients will append (after the others, which keep their
    /// places). A solver whose line search failed then re-evaluates its iterate with them.
    fn has_new_rows(&self) -> bool {
        false
    }
    /// Ranges of constraint rows whose gradients span a space of low rank (e.g. the
    /// planted-foot rows of one sample), which the step QP poses through a basis of it.
    fn row_groups(&self) -> Vec<std::ops::Range<usize>> {
        Vec::new()
    }
}

/// The state: x and the merit.
pub type ConstrainedState = IterState<Vec<f64>, (), (), (), (), f64>;

/// The solver.
pub struct ConstrainedSqp {
    cancel: Arc<AtomicBool>,
    penalty: f64,
    trust: f64,
    initial_trust: f64,
    /// Whether H was restarted from the identity since the last accepted step.
    restarted: bool,
    hessian: BlockBfgs,
    lower: Vec<f64>,
    upper: Vec<f64>,
    ties: Vec<(usize, usize)>,
    j: f64,
    gj: Vec<f64>,
    k: Vec<f64>,
    g: Vec<Vec<f64>>,
    trial_gj: Vec<f64>,
    trial_k: Vec<f64>,
    trial_g: Vec<Vec<f64>>,
    stop: Option<TerminationReason>,
    /// The merit after each iteration (the last [`STALL_WINDOW`] + 1).
    merits: std::collections::VecDeque<f64>,
    /// Objective at the current iterate.
    pub objective: f64,
    /// Trial points whose evaluation failed (rejected).
    pub evaluation_failures: u64,
}

/// Iterations over which the merit must fall by [`STALL_TOLERANCE`] for the run to go on.
pub const STALL_WINDOW: usize = 20;

/// The relative fall of the merit, (1 + |merit|)·this, below which [`STALL_WINDOW`] iterations
/// that end feasible count as stalled: the run ends there, converged to that tolerance. (The
/// line search accepts only damped steps near the constraints' boundary, and without this
/// the spacetime SQP spends its iterations on gains of ~10⁻⁶ m per iteration on the kick's
/// height: a warm-started fatigue repetition took 30–200 of them to raise its peak by ~10⁻⁴ m.)
pub const STALL_TOLERANCE: f64 = 1e-4;

impl ConstrainedSqp {
    /// A solver with initial trust region `trust` and ℓ∞ penalty `penalty` (raised when the
    /// multipliers exceed it).
    pub fn new(trust: f64, penalty: f64, cancel: Arc<AtomicBool>) -> Self {
        Self {
            cancel,
            penalty,
            trust,
            initial_trust: trust,
            restarted: false,
            hessian: BlockBfgs::new(0, None),
            lower: Vec::new(),
            upper: Vec::new(),
            ties: Vec::new(),
            j: 0.0,
            gj: Vec::new(),
            k: Vec::new(),
            g: Vec::new(),
            trial_gj: Vec::new(),
            trial_k: Vec::new(),
            trial_g: Vec::new(),
            stop: None,
            merits: std::collections::VecDeque::new(),
            objective: 0.0,
            evaluation_failures: 0,
        }
    }

    /// Records the merit after an iteration; whether the run has stalled there: the iterate
    /// is `feasible` and the merit fell by less than [`STALL_TOLERANCE`]·(1 + |merit|) over
    /// the last [`STALL_WINDOW`] iterations.
    fn stalled(&mut self, merit: f64, feasible: bool) -> bool {
        self.merits.push_back(merit);
        if self.merits.len() > STALL_WINDOW + 1 {
            self.merits.pop_front();
        }
        feasible
            && self.merits.len() == STALL_WINDOW + 1
            && self.merits[0] - merit < STALL_TOLERANCE * (1.0 + merit.abs())
    }

    fn merit(&self, j: f64, k: &[f64], epsilon: f64) -> f64 {
        let violation = k.iter().copied().fold(0.0f64, |a, v| a.max(v - epsilon));
        j + self.penalty * violation
    }
}

struct Step {
    d: Vec<f64>,
    sigma: f64,
    multipliers: Vec<f64>,
    predicted: f64,
}

/// A trial point's values (no gradients), with `spare` set aside beside it when given.
fn evaluate_trial<O: ConstrainedProblem>(
    op: &mut O,
    trial: &[f64],
    spare: Option<Vec<f64>>,
    gj: &mut Vec<f64>,
    k: &mut Vec<f64>,
    g: &mut Vec<Vec<f64>>,
) -> Result<f64, String> {
    match spare {
        Some(spare) => op.evaluate_with_spare(trial, &spare, gj, k, g),
        None => op.evaluate(trial, false, gj, k, g),
    }
}

/// The step QP (t = σ ≥ 0, the ℓ∞ violation, costing the penalty) through [`StepQp`]: in
/// e = Lᵀd, with the trust region in H's metric. Its rows are `∇Kᵢᵀd − σ ≤ rhsᵢ`: `ε − Kᵢ` for
/// the SQP step, other values for the second-order correction; the predicted merit change is
/// measured from `old_violation` (max(0, maxᵢ Kᵢ − ε) at x). `prepared`: the preparation of
/// a QP that differs from this one in `rhs` alone, used and extended; with `None`, the QP is
/// prepared here and its preparation left there (for the second-order correction, whose QP
/// differs from the step's in its right-hand sides alone: the same solution to the bit, without
/// ZᵀHZ, its factor, L⁻¹ and the rows' substitutions again).
#[allow(clippy::too_many_arguments)]
fn solve_step(
    h: &BlockBfgs,
    gj: &[f64],
    rhs: &[f64],
    old_violation: f64,
    g: &[Vec<f64>],
    x: &[f64],
    lower: &[f64],
    upper: &[f64],
    ties: &[(usize, usize)],
    row_groups: &[std::ops::Range<usize>],
    penalty: f64,
    trust: f64,
    prepared: &mut Option<PreparedStepQp>,
) -> Result<Step, String> {
    let qp = StepQp {
        hessian: h,
        linear: gj,
        t_cost: penalty,
        t_nonnegative: true,
        rows: g,
        rhs,
        x,
        lower,
        upper,
        trust,
        ties,
        row_groups,
    };
    let sol = match prepared {
        Some(p) => qp.solve_prepared(p, StepQpMethod::ActiveSet)?,
        None => {
            let p = prepared.insert(qp.prepare()?);
            qp.solve_prepared(p, StepQpMethod::ActiveSet)?
        }
    };
    let sigma = sol.t.max(0.0);
    // Predicted merit change: linearized J change + penalty × (new linearized violation − old).
    let lin_j: f64 = gj.iter().zip(&sol.d).map(|(a, b)| a * b).sum();
    let predicted = lin_j + penalty * (sigma - old_violation);
    Ok(Step {
        d: sol.d,
        sigma,
        multipliers: sol.multipliers,
        predicted,
    })
}

impl<O: ConstrainedProblem> Solver<O, ConstrainedState> for ConstrainedSqp {
    fn name(&self) -> &str {
        "Sinew constrained SQP"
    }

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        state: ConstrainedState,
    ) -> Result<(ConstrainedState, Option<KV>), ArgminError> {
        let op = problem.problem.as_mut().ok_or_else(|| ArgminError::msg("no problem"))?;
        let x = state
            .get_param()
            .cloned()
            .ok_or_else(|| ArgminError::msg("no initial x"))?;
        let mut x: Vec<f64> = x
            .iter()
            .zip(op.lower())
            .zip(op.upper())
            .map(|((v, l), u)| v.clamp(*l, *u))
            .collect();
        tie(&mut x, op.ties());
        self.j = op
            .evaluate(&x, true, &mut self.gj, &mut self.k, &mut self.g)
            .map_err(ArgminError::msg)?;
        self.objective = self.j;
        self.hessian = BlockBfgs::new(x.len(), op.hessian_blocks());
        self.lower = op.lower().to_vec();
        self.upper = op.upper().to_vec();
        self.ties = op.ties().to_vec();
        let merit = self.merit(self.j, &self.k, op.epsilon());
        self.merits.clear();
        self.merits.push_back(merit);
        Ok((state.param(x).cost(merit), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        mut state: ConstrainedState,
    ) -> Result<(ConstrainedState, Option<KV>), ArgminError> {
        if self.cancel.load(Ordering::Relaxed) {
            self.stop = Some(TerminationReason::SolverExit("cancelled".into()));
            return Ok((state, None));
        }
        let op = problem.problem.as_mut().ok_or_else(|| ArgminError::msg("no problem"))?;
        let eps = op.epsilon();
        let x = state.take_param().ok_or_else(|| ArgminError::msg("no x"))?;
        let merit = self.merit(self.j, &self.k, eps);
        let (penalty, trust) = (self.penalty, self.trust);
        let rhs: Vec<f64> = self.k.iter().map(|v| eps - v).collect();
        let old_violation = self.k.iter().copied().fold(0.0f64, |acc, v| acc.max(v - eps));
        let (lower, upper, ties) = (&self.lower, &self.upper, &self.ties);
        let (gj, g) = (&self.gj, &self.g);
        let groups = op.row_groups();
        let solve = |h: &BlockBfgs, rhs: &[f64], prepared: &mut Option<PreparedStepQp>| {
            solve_step(
                h,
                gj,
                rhs,
                old_violation,
                g,
                &x,
                lower,
                upper,
                ties,
                &groups,
                penalty,
                trust,
                prepared,
            )
        };
        let step_and_preparation = with_hessian_restart(&mut self.hessian, |h| {
            let mut prepared = None;
            solve(h, &rhs, &mut prepared).map(|step| (step, prepared))
        });
        let (step, mut prepared) = match step_and_preparation {
            Ok(solved) => solved,
            Err(e) => {
                // As the minimax SQP: a step QP Clarabel cannot solve ends the run on its best
                // iterate, saying why.
                self.stop = Some(TerminationReason::SolverExit(format!("the step QP failed: {e}")));
                return Ok((state.param(x).cost(merit), None));
            }
        };
        let max_mu = step.multipliers.iter().copied().fold(0.0, f64::max);
        if max_mu > 0.5 * self.penalty {
            self.penalty = 2.0 * max_mu.max(self.penalty);
        }
        if step.predicted > -1e-12 * (1.0 + merit.abs()) {
            self.stop = Some(TerminationReason::SolverConverged);
            return Ok((state.param(x).cost(merit), None));
        }
        // Backtracking on α = 1, ½, ¼, … (attempts 0 … 5), the full step's rejection followed by
        // a second-order correction. Each evaluation that is not already aside sets aside the
        // next trial point this search may need (the problem evaluates it on the other core):
        // the same evaluations in the same order as one by one, in fewer rounds when steps are
        // backtracked, as most are.
        const ATTEMPTS: usize = 6;
        op.discard_spares();
        let trial_at = |attempt: usize| -> Vec<f64> {
            let alpha = 0.5f64.powi(attempt as i32);
            x.iter().zip(&step.d).map(|(v, d)| v + alpha * d).collect()
        };
        let mut aside = [false; ATTEMPTS];
        let next_aside = |aside: &mut [bool; ATTEMPTS], from: usize| -> Option<usize> {
            let a = (from..ATTEMPTS).find(|&a| !aside[a])?;
            aside[a] = true;
            Some(a)
        };
        let mut alpha = 1.0;
        let mut accepted = None;
        let mut corrected = false;
        for attempt in 0..ATTEMPTS {
            let trial = trial_at(attempt);
            let spare = if aside[attempt] {
                None
            } else {
                aside[attempt] = true;
                next_aside(&mut aside, attempt + 1).map(trial_at)
            };
            let evaluated = evaluate_trial(
                op,
                &trial,
                spare,
                &mut self.trial_gj,
                &mut self.trial_k,
                &mut self.trial_g,
            );
            // A trial point the per-sample QPs cannot evaluate (no solution in Clarabel's status
            // there) is rejected like one that does not lower the merit.
            let Ok(j) = evaluated else {
                self.evaluation_failures += 1;
                alpha *= 0.5;
                continue;
            };
            let m = self.merit(j, &self.trial_k, eps);
            if m <= merit + 0.1 * alpha * step.predicted {
                accepted = Some(trial);
                break;
            }
            if attempt == 0 {
                // Second-order correction (Fletcher; Nocedal & Wright §18.3): the full step was
                // rejected, typically because the constraints it rode along curve away (the
                // Maratos effect, which otherwise cuts the steps near the optimum until the
                // trust region collapses). Solve the step QP again with each row's constant
                // taken from the trial point, Kᵢ(x + d) − ∇Kᵢᵀd in place of Kᵢ(x), and try
                // x + d̂ against the first step's predicted decrease.
                let rhs_soc: Vec<f64> = self
                    .trial_k
                    .iter()
                    .zip(&self.g)
                    .map(|(kt, gi)| eps - (kt - gi.iter().zip(&step.d).map(|(a, b)| a * b).sum::<f64>()))
                    .collect();
                // While its QP is solved here, the next trial point not yet aside is set aside
                // on the other core: most corrections are rejected, and the search then goes on
                // down the α's.
                let mut soc = None;
                let mut work = || soc = Some(solve(&self.hessian, &rhs_soc, &mut prepared));
                match next_aside(&mut aside, 1).map(trial_at) {
                    Some(spare) => op.set_aside_while(&spare, &mut work),
                    None => work(),
                }
                if let Some(Ok(soc)) = soc {
                    let trial: Vec<f64> = x.iter().zip(&soc.d).map(|(v, d)| v + d).collect();
                    let spare = next_aside(&mut aside, 1).map(trial_at);
                    match evaluate_trial(
                        op,
                        &trial,
                        spare,
                        &mut self.trial_gj,
                        &mut self.trial_k,
                        &mut self.trial_g,
                    ) {
                        Ok(j) if self.merit(j, &self.trial_k, eps) <= merit + 0.1 * step.predicted => {
                            accepted = Some(trial);
                            corrected = true;
                            break;
                        }
                        Ok(_) => {}
                        Err(_) => self.evaluation_failures += 1,
                    }
                }
            }
            alpha *= 0.5;
        }
        op.discard_spares();
        // The accepted point's gradients; where they cannot be had, the step is rejected too.
        let accepted = accepted.and_then(|x_new| {
            match op.evaluate(&x_new, true, &mut self.trial_gj, &mut self.trial_k, &mut self.trial_g) {
                Ok(j) => Some((x_new, j)),
                Err(_) => {
                    self.evaluation_failures += 1;
                    None
                }
            }
        });
        let Some((x_new, j_new)) = accepted else {
            if op.has_new_rows() {
                // The rejected trials met constraints the step QP did not see: pose them.
                self.j = op
                    .evaluate(&x, true, &mut self.gj, &mut self.k, &mut self.g)
                    .map_err(ArgminError::msg)?;
            }
            self.trust *= 0.25;
            if self.trust < 1e-6 {
                if self.restarted {
                    self.stop = Some(TerminationReason::SolverExit(
                        "line search failed at the smallest trust region".into(),
                    ));
                } else {
                    // Restart the quasi-Newton model from H = I with the first trust region
                    // once before giving up (as the minimax SQP does).
                    self.hessian.reset();
                    self.trust = self.initial_trust;
                    self.restarted = true;
                }
            }
            self.stalled(merit, false);
            return Ok((state.param(x).cost(merit), None));
        };
        self.restarted = false;
        let n = x.len();
        let s: Vec<f64> = (0..n).map(|i| x_new[i] - x[i]).collect();
        let mut y: Vec<f64> = (0..n).map(|i| self.trial_gj[i] - self.gj[i]).collect();
        for (i, mu) in step.multipliers.iter().enumerate() {
            if *mu > 0.0 {
                for (jj, yj) in y.iter_mut().enumerate() {
                    *yj += mu * (self.trial_g[i][jj] - self.g[i][jj]);
                }
            }
        }
        self.hessian.update(&s, &y);
        self.j = j_new;
        self.objective = j_new;
        std::mem::swap(&mut self.gj, &mut self.trial_gj);
        std::mem::swap(&mut self.k, &mut self.trial_k);
        std::mem::swap(&mut self.g, &mut self.trial_g);
        // A full step, plain or second-order corrected, was taken: the region was not too
        // large, so it may grow (a corrected step is no sign of a poor model: the correction
        // only put back the constraints' curvature along it).
        if alpha == 1.0 {
            self.trust = (self.trust * 2.0).min(1.0);
        }
        let merit_new = self.merit(self.j, &self.k, eps);
        let feasible = self.k.iter().all(|&v| v <= eps);
        if self.stalled(merit_new, feasible) {
            self.stop = Some(TerminationReason::SolverExit(format!(
                "converged: the merit fell by less than {STALL_TOLERANCE:e} (relative) over {STALL_WINDOW} iterations"
            )));
        }
        let kv = argmin::kv!("objective" => self.j; "alpha" => alpha; "sigma" => step.sigma; "corrected" => corrected;);
        Ok((state.param(x_new).cost(merit_new), Some(kv)))
    }

    fn terminate(&mut self, _state: &ConstrainedState) -> TerminationStatus {
        match self.stop.take() {
            Some(r) => TerminationStatus::Terminated(r),
            None => TerminationStatus::NotTerminated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use argmin::core::Executor;
    use argmin::core::observers::{Observe, ObserverMode};
    use std::sync::Mutex;

    /// min f(a, b) s.t. a² + b² ≤ 1 (K = a² + b², ε = 1), inside the box [−3, 3]².
    struct Disc {
        /// f and ∇f.
        objective: fn(f64, f64) -> (f64, [f64; 2]),
        lower: Vec<f64>,
        upper: Vec<f64>,
        /// Where the evaluation fails (as a per-sample QP without a solution does).
        hole: fn(&[f64]) -> bool,
    }

    impl Disc {
        fn new(objective: fn(f64, f64) -> (f64, [f64; 2])) -> Self {
            Self {
                objective,
                lower: vec![-3.0; 2],
                upper: vec![3.0; 2],
                hole: |_| false,
            }
        }
    }

    impl ConstrainedProblem for Disc {
        fn n_variables(&self) -> usize {
            2
        }
        fn lower(&self) -> &[f64] {
            &self.lower
        }
        fn upper(&self) -> &[f64] {
            &self.upper
        }
        fn epsilon(&self) -> f64 {
            1.0
        }
        fn evaluate(
            &mut self,
            x: &[f64],
            gradients: bool,
            gj: &mut Vec<f64>,
            k: &mut Vec<f64>,
            g: &mut Vec<Vec<f64>>,
        ) -> Result<f64, String> {
            if (self.hole)(x) {
                return Err(format!("no solution at {x:?}"));
            }
            let (a, b) = (x[0], x[1]);
            let (f, grad) = (self.objective)(a, b);
            k.clear();
            k.push(a * a + b * b);
            if gradients {
                gj.clear();
                gj.extend(grad);
                g.clear();
                g.push(vec![2.0 * a, 2.0 * b]);
            }
            Ok(f)
        }
    }

    /// Counts the accepted steps that were second-order corrections.
    struct Corrections(Arc<Mutex<usize>>);

    impl Observe<ConstrainedState> for Corrections {
        fn observe_iter(&mut self, _state: &ConstrainedState, kv: &KV) -> Result<(), ArgminError> {
            if kv.get("corrected").and_then(|v| v.get_bool()) == Some(true)
                && let Ok(mut n) = self.0.lock()
            {
                *n += 1;
            }
            Ok(())
        }
    }

    /// (a − 2)² + (b − 1)² and its gradient: on the unit disc, least at the point towards (2, 1).
    fn towards_two_one(a: f64, b: f64) -> (f64, [f64; 2]) {
        (
            (a - 2.0).powi(2) + (b - 1.0).powi(2),
            [2.0 * (a - 2.0), 2.0 * (b - 1.0)],
        )
    }

    #[test]
    fn finds_the_constrained_minimum() {
        let problem = Disc::new(towards_two_one);
        let solver = ConstrainedSqp::new(0.5, 10.0, Arc::new(AtomicBool::new(false)));
        let res = Executor::new(problem, solver)
            .configure(|s| s.param(vec![0.0, 0.0]).max_iters(100))
            .run()
            .unwrap();
        let x = res.state.get_best_param().unwrap();
        let r = 5f64.sqrt();
        assert!((x[0] - 2.0 / r).abs() < 1e-4 && (x[1] - 1.0 / r).abs() < 1e-4, "{x:?}");
    }

    #[test]
    fn a_run_stalls_when_its_feasible_merit_stops_falling_over_the_window() {
        let solver = || {
            let mut s = ConstrainedSqp::new(1.0, 10.0, Arc::new(AtomicBool::new(false)));
            s.merits.push_back(-1.0);
            s
        };
        // Falling by 10⁻⁶ an iteration: (1 + |J|)·STALL_TOLERANCE ≈ 2·10⁻⁴ over the window
        // is not met, so the run stalls at the window's end, and not before.
        let mut slow = solver();
        let stalls: Vec<bool> = (1..=STALL_WINDOW + 3)
            .map(|i| slow.stalled(-1.0 - 1e-6 * i as f64, true))
            .collect();
        assert!(stalls[..STALL_WINDOW - 1].iter().all(|s| !s), "{stalls:?}");
        assert!(stalls[STALL_WINDOW - 1..].iter().all(|s| *s), "{stalls:?}");
        // The same progress at infeasible iterates never stops it.
        let mut infeasible = solver();
        assert!((1..=3 * STALL_WINDOW).all(|i| !infeasible.stalled(-1.0 - 1e-6 * i as f64, false)));
        // Falling by 10⁻⁴ an iteration (2·10⁻³ over the window) goes on.
        let mut fast = solver();
        assert!((1..=3 * STALL_WINDOW).all(|i| !fast.stalled(-1.0 - 1e-4 * i as f64, true)));
        // A rise (a rejected step leaves the merit; a worse iterate) counts as no fall.
        let mut flat = solver();
        let flat_stalls: Vec<bool> = (1..=STALL_WINDOW).map(|_| flat.stalled(-1.0, true)).collect();
        assert_eq!(flat_stalls.iter().filter(|s| **s).count(), 1, "{flat_stalls:?}");
    }

    #[test]
    fn trial_points_that_cannot_be_evaluated_are_rejected_not_fatal() {
        // As `finds_the_constrained_minimum`, with the evaluation failing wherever a > 0.95:
        // the first steps from the origin, a full trust region towards (2, 1), land there.
        let problem = Disc {
            hole: |x| x[0] > 0.95,
            ..Disc::new(towards_two_one)
        };
        let solver = ConstrainedSqp::new(1.0, 10.0, Arc::new(AtomicBool::new(false)));
        let res = Executor::new(problem, solver)
            .configure(|s| s.param(vec![0.0, 0.0]).max_iters(100))
            .run()
            .unwrap();
        assert!(res.solver.evaluation_failures > 0, "no trial point fell into the hole");
        let x = res.state.get_best_param().unwrap();
        let r = 5f64.sqrt();
        assert!((x[0] - 2.0 / r).abs() < 1e-4 && (x[1] - 1.0 / r).abs() < 1e-4, "{x:?}");
    }

    #[test]
    fn corrected_steps_reach_a_constrained_optimum_along_a_curved_constraint() {
        // min −2(a² + b²) − a (after Nocedal & Wright's Example 15.4, the Maratos effect): the
        // optimum is (1, 0) on the circle, with multiplier 2.5 and the Lagrangian's Hessian the
        // identity. From a point on the circle the SQP step runs along the tangent, off the
        // circle: the ℓ∞ merit rises although the step is a good one.
        let problem = Disc::new(|a, b| (-2.0 * (a * a + b * b) - a, [-4.0 * a - 1.0, -4.0 * b]));
        let corrections = Arc::new(Mutex::new(0));
        let solver = ConstrainedSqp::new(1.0, 10.0, Arc::new(AtomicBool::new(false)));
        let theta = 1.0f64;
        let res = Executor::new(problem, solver)
            .configure(|s| s.param(vec![theta.cos(), theta.sin()]).max_iters(40))
            .add_observer(Corrections(Arc::clone(&corrections)), ObserverMode::Always)
            .run()
            .unwrap();
        let x = res.state.get_best_param().unwrap();
        assert!((x[0] - 1.0).abs() < 1e-6 && x[1].abs() < 1e-5, "{x:?}");
        let n = *corrections.lock().unwrap();
        assert!(n > 0, "no step needed a second-order correction");
    }
}
