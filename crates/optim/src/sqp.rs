//! A minimax SQP (paper eqs 31–34, DESIGN §5) as an argmin `Solver`: minimize Φ(x) = maxᵢ Kᵢ(x)
//! subject to bounds. Each iteration solves, with Clarabel, the epigraph QP
//!
//! `min_{d,γ} ½ dᵀHd + γ  s.t.  Kᵢ + ∇Kᵢᵀd ≤ γ,  x_min ≤ x + d ≤ x_max,  |Lᵀd| ≤ Δ`,
//!
//! line-searches on Φ (Armijo on the QP's predicted decrease γ − Φ), and updates H by BFGS with
//! Powell's damping (H₀ = I) on the gradient of the Lagrangian Σ μᵢ Kᵢ (μ: the QP's multipliers).
//! A box trust region Δ in H's metric (H = LLᵀ; the plain box on d while H = I) keeps early BFGS
//! steps sane, shrinks to twice the accepted step after a partial step and to a quarter when a
//! line search fails, and doubles after a full step. The QP is solved in e = Lᵀd, where P is the
//! identity: on the kick (205 variables) that took the step QP from 13 ms with H's dense block
//! in Clarabel's KKT system to a few, and the repair from 61 iterations in 3.2 s to 58 in 2.2 s
//! (same loaded machine, back to back).
//!
//! The iteration logic knows nothing of muscles: problems implement [`MinimaxProblem`]
//! (Clarabel.rs's split of solver core and problem, DESIGN §9).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::quasi_newton::BlockBfgs;
use crate::step_qp::{StepQp, tie, with_hessian_restart};
use argmin::core::{Error as ArgminError, IterState, KV, Problem, Solver, State, TerminationReason, TerminationStatus};

/// A problem the minimax SQP can solve.
pub trait MinimaxProblem {
    /// Number of variables.
    fn n_variables(&self) -> usize;
    /// Lower bounds of x.
    fn lower(&self) -> &[f64];
    /// Upper bounds of x.
    fn upper(&self) -> &[f64];
    /// The values Kᵢ(x) into `k`, and with `gradients` every ∇Kᵢ into `g`.
    fn evaluate(&mut self, x: &[f64], gradients: bool, k: &mut Vec<f64>, g: &mut Vec<Vec<f64>>) -> Result<(), String>;
    /// Whether max Kᵢ(x) ≤ `threshold`, the values into `k`, no gradients: what the line search
    /// asks. A problem may stop at the first Kᵢ above `threshold` (`k` then holds the values
    /// evaluated so far) — a rejected trial point costs only the samples up to its first
    /// violation.
    fn evaluate_below(&mut self, x: &[f64], threshold: f64, k: &mut Vec<f64>) -> Result<bool, String> {
        self.evaluate(x, false, k, &mut Vec::new())?;
        Ok(max_of(k) <= threshold)
    }
    /// Independent blocks of variables for a partitioned quasi-Newton Hessian (`None`: dense).
    fn hessian_blocks(&self) -> Option<Vec<Vec<usize>>> {
        None
    }
    /// Disjoint pairs (anchor, follower) of variables that every step keeps equal (a start
    /// point that has them apart is tied by giving each follower its anchor's value).
    fn ties(&self) -> &[(usize, usize)] {
        &[]
    }
}

/// The state argmin carries: x (`Vec<f64>`), cost Φ (`f64`).
pub type SqpState = IterState<Vec<f64>, (), (), (), (), f64>;

/// Settings of the minimax SQP.
#[derive(Clone, Debug, PartialEq)]
pub struct SqpSettings {
    /// Initial trust-region half-width per variable.
    pub trust_region: f64,
    /// Smallest trust region before giving up.
    pub min_trust_region: f64,
    /// Armijo fraction of the predicted decrease.
    pub armijo: f64,
    /// Step halvings per line search.
    pub max_halvings: usize,
    /// Stop as stalled when Φ fell by less than `stall_fraction` of itself over the last
    /// `stall_iterations` iterations (a stationary point of max K above the target: the motion
    /// cannot be made feasible from here).
    pub stall_iterations: usize,
    /// See `stall_iterations`.
    pub stall_fraction: f64,
}

impl Default for SqpSettings {
    fn default() -> Self {
        Self {
            trust_region: 0.3,
            min_trust_region: 1e-6,
            armijo: 0.1,
            max_halvings: 6,
            stall_iterations: 15,
            stall_fraction: 1e-3,
        }
    }
}

/// The minimax SQP solver.
pub struct MinimaxSqp {
    settings: SqpSettings,
    cancel: Arc<AtomicBool>,
    hessian: BlockBfgs,
    k: Vec<f64>,
    g: Vec<Vec<f64>>,
    k_trial: Vec<f64>,
    g_trial: Vec<Vec<f64>>,
    trust: f64,
    /// Whether H was restarted from the identity since the last accepted step.
    restarted: bool,
    stop: Option<TerminationReason>,
    /// Φ after each accepted iteration (the last `stall_iterations + 1`).
    history: std::collections::VecDeque<f64>,
    /// Trial points whose evaluation failed (rejected).
    evaluation_failures: u64,
}

impl MinimaxSqp {
    /// A solver; setting `cancel` from another thread stops it after the current iteration.
    pub fn new(settings: SqpSettings, cancel: Arc<AtomicBool>) -> Self {
        let trust = settings.trust_region;
        Self {
            settings,
            cancel,
            hessian: BlockBfgs::new(0, None),
            k: Vec::new(),
            g: Vec::new(),
            k_trial: Vec::new(),
            g_trial: Vec::new(),
            trust,
            restarted: false,
            stop: None,
            history: std::collections::VecDeque::new(),
            evaluation_failures: 0,
        }
    }

    /// The values Kᵢ at the current iterate.
    pub fn current_k(&self) -> &[f64] {
        &self.k
    }

    /// How many trial points could not be evaluated (a per-sample QP without a solution there)
    /// and were rejected as if they had failed the line search.
    pub fn evaluation_failures(&self) -> u64 {
        self.evaluation_failures
    }
}

fn max_of(k: &[f64]) -> f64 {
    k.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// The step QP's answer.
struct Step {
    d: Vec<f64>,
    gamma: f64,
    multipliers: Vec<f64>,
}

/// The step QP (epigraph form, t = γ) through [`StepQp`]: in e = Lᵀd, with the trust region in
/// H's metric.
#[allow(clippy::too_many_arguments)]
fn solve_step_scaled(
    h: &BlockBfgs,
    k: &[f64],
    g: &[Vec<f64>],
    x: &[f64],
    lower: &[f64],
    upper: &[f64],
    ties: &[(usize, usize)],
    trust: f64,
) -> Result<Step, String> {
    let rhs: Vec<f64> = k.iter().map(|v| -v).collect();
    let sol = StepQp {
        hessian: h,
        linear: &[],
        t_cost: 1.0,
        t_nonnegative: false,
        rows: g,
        rhs: &rhs,
        x,
        lower,
        upper,
        trust,
        ties,
        row_groups: &[],
    }
    .solve()?;
    Ok(Step {
        d: sol.d,
        gamma: sol.t,
        multipliers: sol.multipliers,
    })
}

impl<O: MinimaxProblem> Solver<O, SqpState> for MinimaxSqp {
    fn name(&self) -> &str {
        "Sinew minimax SQP"
    }

    fn init(&mut self, problem: &mut Problem<O>, state: SqpState) -> Result<(SqpState, Option<KV>), ArgminError> {
        let op = problem.problem.as_mut().ok_or_else(|| ArgminError::msg("no problem"))?;
        let x = state
            .get_param()
            .cloned()
            .ok_or_else(|| ArgminError::msg("no initial x: configure the state's param"))?;
        if x.len() != op.n_variables() {
            return Err(ArgminError::msg(format!(
                "x has {} values, the problem {}",
                x.len(),
                op.n_variables()
            )));
        }
        // Start inside the bounds, tied pairs equal.
        let mut x: Vec<f64> = x
            .iter()
            .zip(op.lower())
            .zip(op.upper())
            .map(|((v, l), u)| v.clamp(*l, *u))
            .collect();
        tie(&mut x, op.ties());
        op.evaluate(&x, true, &mut self.k, &mut self.g)
            .map_err(ArgminError::msg)?;
        self.hessian = BlockBfgs::new(x.len(), op.hessian_blocks());
        let phi = max_of(&self.k);
        Ok((state.param(x).cost(phi), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        mut state: SqpState,
    ) -> Result<(SqpState, Option<KV>), ArgminError> {
        if self.cancel.load(Ordering::Relaxed) {
            self.stop = Some(TerminationReason::SolverExit("cancelled".into()));
            return Ok((state, None));
        }
        let op = problem.problem.as_mut().ok_or_else(|| ArgminError::msg("no problem"))?;
        let x = state.take_param().ok_or_else(|| ArgminError::msg("no x"))?;
        let phi = max_of(&self.k);
        let trust = self.trust;
        let step = match with_hessian_restart(&mut self.hessian, |h| {
            solve_step_scaled(h, &self.k, &self.g, &x, op.lower(), op.upper(), op.ties(), trust)
        }) {
            Ok(step) => step,
            Err(e) => {
                // Clarabel can fail numerically on a step QP (a nearly degenerate one: every
                // coordinate's range a few mrad wide, say); the run then ends on its best iterate
                // and says why, rather than losing it.
                self.stop = Some(TerminationReason::SolverExit(format!("the step QP failed: {e}")));
                return Ok((state.param(x).cost(phi), None));
            }
        };
        let predicted = step.gamma - phi;
        if predicted > -1e-14 * phi.abs().max(1e-300) {
            self.stop = Some(TerminationReason::SolverConverged);
            return Ok((state.param(x).cost(phi), Some(argmin::kv!("predicted" => predicted;))));
        }
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..=self.settings.max_halvings {
            let trial: Vec<f64> = x.iter().zip(&step.d).map(|(v, d)| v + alpha * d).collect();
            let threshold = phi + self.settings.armijo * alpha * predicted;
            // A trial point the per-sample QPs cannot evaluate (Clarabel's status there is no
            // solution: see `evaluation_failures`) is rejected like one above the threshold.
            match op.evaluate_below(&trial, threshold, &mut self.k_trial) {
                Ok(true) => {
                    accepted = Some(trial);
                    break;
                }
                Ok(false) => {}
                Err(_) => self.evaluation_failures += 1,
            }
            alpha *= 0.5;
        }
        // The accepted point's gradients; where they cannot be had, the step is rejected too.
        let accepted = accepted.filter(
            |x_new| match op.evaluate(x_new, true, &mut self.k_trial, &mut self.g_trial) {
                Ok(()) => true,
                Err(_) => {
                    self.evaluation_failures += 1;
                    false
                }
            },
        );
        let Some(x_new) = accepted else {
            self.trust *= 0.25;
            if self.trust < self.settings.min_trust_region {
                if self.restarted {
                    self.stop = Some(TerminationReason::SolverExit(
                        "line search failed at the smallest trust region".into(),
                    ));
                } else {
                    // The quasi-Newton model may be what failed (BFGS built up along a path
                    // that no longer describes K here): restart it from H = I with the first
                    // trust region once before giving up.
                    self.hessian.reset();
                    self.trust = self.settings.trust_region;
                    self.restarted = true;
                }
            }
            let kv = argmin::kv!("alpha" => 0.0; "trust_region" => self.trust;);
            return Ok((state.param(x).cost(phi), Some(kv)));
        };
        self.restarted = false;
        let phi_new = max_of(&self.k_trial);
        // BFGS on the Lagrangian's gradient Σ μᵢ ∇Kᵢ.
        let n = x.len();
        let s: Vec<f64> = (0..n).map(|j| x_new[j] - x[j]).collect();
        let mut y = vec![0.0; n];
        for (i, mu) in step.multipliers.iter().enumerate() {
            if *mu > 0.0 {
                for ((yj, new), old) in y.iter_mut().zip(&self.g_trial[i]).zip(&self.g[i]) {
                    *yj += mu * (new - old);
                }
            }
        }
        self.hessian.update(&s, &y);
        std::mem::swap(&mut self.k, &mut self.k_trial);
        std::mem::swap(&mut self.g, &mut self.g_trial);
        if alpha == 1.0 {
            self.trust = (self.trust * 2.0).min(4.0 * self.settings.trust_region);
        } else {
            // The model held for a step of α·Δ: the next trust region is twice that (the kick:
            // 47 iterations in 1.7 s instead of 58 in 2.2 s keeping Δ, whose first trial failed
            // at nearly every iteration; 1× gave 53 in 1.8 s, 4× 46 in 1.9 s).
            self.trust = (2.0 * alpha * self.trust).clamp(self.settings.min_trust_region, self.trust);
        }
        let window = self.settings.stall_iterations;
        if window > 0 {
            self.history.push_back(phi_new);
            if self.history.len() > window + 1 {
                self.history.pop_front();
            }
            if let (true, Some(&old)) = (self.history.len() == window + 1, self.history.front())
                && old - phi_new <= self.settings.stall_fraction * old
            {
                self.stop = Some(TerminationReason::SolverExit(format!(
                    "stalled: max K fell by less than {:.1} % over {window} iterations",
                    100.0 * self.settings.stall_fraction
                )));
            }
        }
        let kv = argmin::kv!("alpha" => alpha; "trust_region" => self.trust; "predicted" => predicted;);
        Ok((state.param(x_new).cost(phi_new), Some(kv)))
    }

    fn terminate(&mut self, _state: &SqpState) -> TerminationStatus {
        match self.stop.take() {
            Some(reason) => TerminationStatus::Terminated(reason),
            None => TerminationStatus::NotTerminated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::step_qp::step_qp_settings;
    use argmin::core::Executor;
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

    /// The step QP in d itself, with H's dense block in P and the trust region a box on d: the
    /// reference [`solve_step_scaled`] is tested against.
    fn solve_step(
        h: &BlockBfgs,
        k: &[f64],
        g: &[Vec<f64>],
        x: &[f64],
        lower: &[f64],
        upper: &[f64],
        trust: f64,
    ) -> Result<Step, String> {
        let n = x.len();
        let ns = k.len();
        let nvar = n + 1;
        // P: H's upper triangle (column-major), zero for γ.
        let p = h.upper_triangle(1);
        let mut q = vec![0.0; nvar];
        q[n] = 1.0;
        // A: sample rows [∇Kᵢ, −1] ≤ −Kᵢ; then d ≤ min(upper − x, Δ); −d ≤ min(x − lower, Δ).
        let rows = ns + 2 * n;
        let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
        for j in 0..n {
            for (i, gi) in g.iter().enumerate() {
                if gi[j] != 0.0 {
                    rowval.push(i);
                    nzval.push(gi[j]);
                }
            }
            rowval.push(ns + j);
            nzval.push(1.0);
            rowval.push(ns + n + j);
            nzval.push(-1.0);
            colptr.push(rowval.len());
        }
        for i in 0..ns {
            rowval.push(i);
            nzval.push(-1.0);
        }
        colptr.push(rowval.len());
        let a = CscMatrix::new(rows, nvar, colptr, rowval, nzval);
        let mut b = Vec::with_capacity(rows);
        b.extend(k.iter().map(|v| -v));
        for j in 0..n {
            b.push((upper[j] - x[j]).max(0.0).min(trust));
        }
        for j in 0..n {
            b.push((x[j] - lower[j]).max(0.0).min(trust));
        }
        let settings = step_qp_settings()?;
        let cones = [SupportedConeT::NonnegativeConeT(rows)];
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| e.to_string())?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            other => return Err(format!("the step QP stopped: {other:?}")),
        }
        let sol = &solver.solution;
        Ok(Step {
            d: sol.x[..n].to_vec(),
            gamma: sol.x[n],
            multipliers: sol.z[..ns].to_vec(),
        })
    }

    /// max of three smooth functions of 2 variables with a known minimax point.
    struct ThreeParabolas {
        lower: Vec<f64>,
        upper: Vec<f64>,
        /// Where the evaluation fails (as a per-sample QP without a solution does).
        hole: fn(&[f64]) -> bool,
    }

    impl MinimaxProblem for ThreeParabolas {
        fn n_variables(&self) -> usize {
            2
        }
        fn lower(&self) -> &[f64] {
            &self.lower
        }
        fn upper(&self) -> &[f64] {
            &self.upper
        }
        fn evaluate(
            &mut self,
            x: &[f64],
            gradients: bool,
            k: &mut Vec<f64>,
            g: &mut Vec<Vec<f64>>,
        ) -> Result<(), String> {
            if (self.hole)(x) {
                return Err(format!("no solution at {x:?}"));
            }
            let (a, b) = (x[0], x[1]);
            k.clear();
            k.extend([
                (a - 1.0).powi(2) + b * b,
                (a + 1.0).powi(2) + b * b,
                a * a + (b - 2.0).powi(2),
            ]);
            if gradients {
                g.clear();
                g.push(vec![2.0 * (a - 1.0), 2.0 * b]);
                g.push(vec![2.0 * (a + 1.0), 2.0 * b]);
                g.push(vec![2.0 * a, 2.0 * (b - 2.0)]);
            }
            Ok(())
        }
    }

    #[test]
    fn trial_points_that_cannot_be_evaluated_are_rejected_not_fatal() {
        // The evaluation fails (as a per-sample QP without a solution does) wherever a > 0.9
        // and b > −1: where the first full step from (3, −2) lands, (1, 0).
        let problem = ThreeParabolas {
            lower: vec![-5.0, -5.0],
            upper: vec![5.0, 5.0],
            hole: |x| x[0] > 0.9 && x[1] > -1.0,
        };
        let settings = SqpSettings {
            trust_region: 2.0,
            ..SqpSettings::default()
        };
        let solver = MinimaxSqp::new(settings, Arc::new(AtomicBool::new(false)));
        let res = Executor::new(problem, solver)
            .configure(|s| s.param(vec![3.0, -2.0]).max_iters(100))
            .run()
            .unwrap();
        assert!(
            res.solver.evaluation_failures() > 0,
            "no trial point fell into the hole"
        );
        let x = res.state.get_best_param().unwrap().clone();
        assert!((x[0]).abs() < 1e-5 && (x[1] - 0.75).abs() < 1e-5, "{x:?}");
    }

    #[test]
    fn finds_the_minimax_point() {
        // max of the three is minimized where all three are equal: a = 0, b = 3/4, Φ = 1 + 9/16.
        let problem = ThreeParabolas {
            lower: vec![-5.0, -5.0],
            upper: vec![5.0, 5.0],
            hole: |_| false,
        };
        let solver = MinimaxSqp::new(SqpSettings::default(), Arc::new(AtomicBool::new(false)));
        let res = Executor::new(problem, solver)
            .configure(|s| s.param(vec![3.0, -2.0]).max_iters(100))
            .run()
            .unwrap();
        let x = res.state.get_best_param().unwrap().clone();
        assert!((x[0]).abs() < 1e-5 && (x[1] - 0.75).abs() < 1e-5, "{x:?}");
        assert!((res.state.get_best_cost() - 1.5625).abs() < 1e-8);
    }

    #[test]
    fn respects_bounds_and_stops_on_cancel() {
        let problem = ThreeParabolas {
            lower: vec![-5.0, 1.0],
            upper: vec![5.0, 5.0],
            hole: |_| false,
        };
        let solver = MinimaxSqp::new(SqpSettings::default(), Arc::new(AtomicBool::new(false)));
        let res = Executor::new(problem, solver)
            .configure(|s| s.param(vec![3.0, 4.0]).max_iters(100))
            .run()
            .unwrap();
        let x = res.state.get_best_param().unwrap();
        assert!(
            x[1] >= 1.0 - 1e-9 && (x[0]).abs() < 1e-5 && (x[1] - 1.0).abs() < 1e-6,
            "{x:?}"
        );
        let cancel = Arc::new(AtomicBool::new(true));
        let problem = ThreeParabolas {
            lower: vec![-5.0, -5.0],
            upper: vec![5.0, 5.0],
            hole: |_| false,
        };
        let res = Executor::new(problem, MinimaxSqp::new(SqpSettings::default(), cancel))
            .configure(|s| s.param(vec![3.0, -2.0]).max_iters(100))
            .run()
            .unwrap();
        assert!(res.state.get_iter() <= 1);
    }

    /// A random SPD H (5 damped BFGS updates from I), 4 gradients in 6 variables.
    fn random_step_data() -> (BlockBfgs, Vec<f64>, Vec<Vec<f64>>) {
        let n = 6;
        let mut h = BlockBfgs::new(n, None);
        let mut seed = 3u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..5 {
            let s: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let y: Vec<f64> = s.iter().map(|v| 2.0 * v + 0.3 * rnd()).collect();
            h.update(&s, &y);
        }
        let k = vec![0.5, 0.8, 0.3, 0.6];
        let g: Vec<Vec<f64>> = (0..4).map(|_| (0..n).map(|_| rnd()).collect()).collect();
        (h, k, g)
    }

    #[test]
    fn the_scaled_step_equals_the_step_qp_in_d_when_the_trust_region_is_inactive() {
        let (h, k, g) = random_step_data();
        let n = 6;
        let x = vec![0.0; n];
        let (lower, upper) = (vec![-10.0; n], vec![10.0; n]);
        let full = solve_step(&h, &k, &g, &x, &lower, &upper, 10.0).unwrap();
        let scaled = solve_step_scaled(&h, &k, &g, &x, &lower, &upper, &[], 10.0).unwrap();
        for (a, b) in full.d.iter().zip(&scaled.d) {
            assert!((a - b).abs() < 1e-6, "d: {a} vs {b}");
        }
        assert!((full.gamma - scaled.gamma).abs() < 1e-7);
        for (a, b) in full.multipliers.iter().zip(&scaled.multipliers) {
            assert!((a - b).abs() < 1e-6, "μ: {a} vs {b}");
        }
        // The step is not trivially small: the trust region of 10 is inactive, not the bounds.
        assert!(full.d.iter().any(|v| v.abs() > 1e-2));
    }

    #[test]
    fn with_h_the_identity_the_scaled_step_is_the_box_trust_region_step() {
        let (_, k, g) = random_step_data();
        let h = BlockBfgs::new(6, None);
        let x = vec![0.0; 6];
        let (lower, upper) = (vec![-10.0; 6], vec![10.0; 6]);
        let full = solve_step(&h, &k, &g, &x, &lower, &upper, 0.05).unwrap();
        let scaled = solve_step_scaled(&h, &k, &g, &x, &lower, &upper, &[], 0.05).unwrap();
        assert!(
            full.d.iter().any(|v| (v.abs() - 0.05).abs() < 1e-6),
            "the box is active"
        );
        for (a, b) in full.d.iter().zip(&scaled.d) {
            assert!((a - b).abs() < 1e-6, "d: {a} vs {b}");
        }
    }

    #[test]
    fn the_scaled_step_keeps_x_within_its_bounds() {
        // x sits 1e-3 from its lower bound in every variable; the unconstrained step would
        // leave by far more, whatever H.
        let (h, k, g) = random_step_data();
        let n = 6;
        let x = vec![0.0; n];
        let lower = vec![-1e-3; n];
        let upper = vec![1e-3; n];
        let full = solve_step(&h, &k, &g, &x, &lower, &upper, 10.0).unwrap();
        let scaled = solve_step_scaled(&h, &k, &g, &x, &lower, &upper, &[], 10.0).unwrap();
        for j in 0..n {
            assert!(scaled.d[j] >= -1e-3 && scaled.d[j] <= 1e-3, "d[{j}] = {}", scaled.d[j]);
            assert!(
                (full.d[j] - scaled.d[j]).abs() < 1e-6,
                "d[{j}]: {} vs {}",
                full.d[j],
                scaled.d[j]
            );
        }
        assert!(
            scaled.d.iter().any(|v| (v.abs() - 1e-3).abs() < 1e-8),
            "a bound is active"
        );
    }
}
