//! Feasibility repair (paper §7, eqs 31–34): drive max K to ε with the minimax SQP, starting
//! from the user's motion. ε and every reported K are in N²·m².
//!
//! The SQP minimizes max √(Kᵢ/W² + δ) (W: body weight × 0.5 m, δ = ε/100 W²) rather than max Kᵢ
//! itself: a monotone transform, so the same minimax points and the same stop (max K ≤ ε exactly
//! when max √(Kᵢ/W² + δ) ≤ √(ε/W² + δ)), but K is a sum of squared torques, so its square root
//! is close to linear in x and the step QP's linearization stays honest all the way down. With
//! K itself the linear model of each squared residual halves as the residual does, and the last
//! decade of the repair crawled: the kick took 93 iterations, 77 of them between max K = 6 and
//! ε = 1. Scaling by W makes x's angles, metres and seconds and the values of order one.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{Error as ArgminError, Executor, KV, State, TerminationReason};

use crate::feasibility::{Evaluation, FeasibilityProblem, MotionEvaluator};
use crate::motion::SplineMotion;
use crate::sample::SampleWorkspace;
use crate::sqp::{MinimaxProblem, MinimaxSqp, SqpSettings, SqpState};

/// Default ε (N²·m²): the largest K accepted as feasible — τ_ext and s of about 1 N·m.
pub const DEFAULT_EPSILON: f64 = 1.0;

/// How far inside ε (relative) the solvers aim: the repair stops at max K ≤ ε(1 − margin) and the
/// spacetime optimization keeps Kᵢ ≤ ε(1 − margin). Each Kᵢ is the optimum of a QP solved to
/// Clarabel's tolerance (about 1e-8 relative), so a motion that ends exactly at ε can be judged
/// feasible by one evaluation and a hair over by another (a fatigue repetition was reported at
/// max K = 1.00000003 with ε = 1 after its optimizer's check had passed); the verdict is taken
/// against ε itself.
pub const SOLVER_MARGIN: f64 = 1e-6;

/// δ as a fraction of ε (see the module's documentation).
const SQRT_OFFSET: f64 = 0.01;

/// The lever arm (m) of the body weight that K's square root is measured in: W = weight × this.
/// Half a metre puts the kick's √(K/W²) near 0.2 at the start (on the order of the steps, with
/// H₀ = I) and needed the fewest iterations among the 0.2–1 m tried (56 at 0.5 m, 58 at 0.33 m,
/// 63 at 0.2 m, 69 at 1 m).
const LEVER_ARM: f64 = 0.5;

/// The feasibility problem as the SQP sees it: each sample's value is √(Kᵢ/W² + δ).
pub struct RepairProblem<'p> {
    evaluator: MotionEvaluator<'p>,
    scale: f64,
    offset: f64,
}

impl<'p> RepairProblem<'p> {
    /// Wraps `problem` for motions shaped like `template`, with the feasibility threshold
    /// `epsilon` (N²·m², which sets δ).
    pub fn new(problem: &'p FeasibilityProblem, template: &SplineMotion, epsilon: f64) -> Self {
        let scale = (LEVER_ARM * problem.body.weight).powi(2);
        Self {
            evaluator: MotionEvaluator::new(problem, template),
            scale,
            offset: SQRT_OFFSET * epsilon.max(0.0) / scale,
        }
    }

    /// The solver's value of a sample with K = `k` (N²·m²).
    pub fn value_of_k(&self, k: f64) -> f64 {
        (k.max(0.0) / self.scale + self.offset).sqrt()
    }

    /// K (N²·m²) of a sample whose solver value is `v`: the inverse of [`Self::value_of_k`].
    pub fn k_of_value(&self, v: f64) -> f64 {
        ((v * v - self.offset) * self.scale).max(0.0)
    }
}

impl MinimaxProblem for RepairProblem<'_> {
    fn n_variables(&self) -> usize {
        self.evaluator.problem.n_variables()
    }

    fn lower(&self) -> &[f64] {
        &self.evaluator.problem.lower
    }

    fn upper(&self) -> &[f64] {
        &self.evaluator.problem.upper
    }

    fn ties(&self) -> &[(usize, usize)] {
        &self.evaluator.problem.ties
    }

    fn evaluate_below(&mut self, x: &[f64], threshold: f64, k: &mut Vec<f64>) -> Result<bool, String> {
        let below = self.evaluator.evaluate_below(x, self.k_of_value(threshold.max(0.0)))?;
        k.clear();
        let (scale, offset) = (self.scale, self.offset);
        k.extend(
            self.evaluator
                .eval
                .samples
                .iter()
                .map(|s| (s.k.max(0.0) / scale + offset).sqrt()),
        );
        Ok(below)
    }

    fn evaluate(&mut self, x: &[f64], gradients: bool, k: &mut Vec<f64>, g: &mut Vec<Vec<f64>>) -> Result<(), String> {
        self.evaluator.evaluate(x, gradients)?;
        let eval = &self.evaluator.eval;
        let (scale, offset) = (self.scale, self.offset);
        k.clear();
        k.extend(eval.samples.iter().map(|s| (s.k.max(0.0) / scale + offset).sqrt()));
        if gradients {
            // ∇√(K/W² + δ) = ∇K / (2 W² √(K/W² + δ)).
            g.resize(eval.gradients.len(), Vec::new());
            for ((gi, src), v) in g.iter_mut().zip(&eval.gradients).zip(k.iter()) {
                let factor = 1.0 / (2.0 * scale * v);
                gi.clear();
                gi.extend(src.iter().map(|d| d * factor));
            }
        }
        Ok(())
    }
}

/// One iterate, as reported to observers.
#[derive(Clone, Debug, PartialEq)]
pub struct RepairProgress {
    /// Iteration number.
    pub iteration: u64,
    /// max K at the iterate (N²·m²).
    pub max_k: f64,
    /// The iterate x.
    pub x: Vec<f64>,
}

/// Passes each iterate to a callback (progress bars, the GUI's live view, logs).
pub struct ProgressObserver<F: FnMut(&RepairProgress)> {
    callback: F,
    scale: f64,
    offset: f64,
}

impl<F: FnMut(&RepairProgress)> Observe<SqpState> for ProgressObserver<F> {
    fn observe_iter(&mut self, state: &SqpState, _kv: &KV) -> Result<(), ArgminError> {
        let x = state.get_param().cloned().unwrap_or_default();
        (self.callback)(&RepairProgress {
            iteration: state.get_iter(),
            max_k: ((state.get_cost().powi(2) - self.offset) * self.scale).max(0.0),
            x,
        });
        Ok(())
    }
}

/// Settings of a repair.
#[derive(Clone, Debug, PartialEq)]
pub struct RepairSettings {
    /// ε (N²·m²).
    pub epsilon: f64,
    /// Iteration limit.
    pub max_iterations: u64,
    /// SQP settings.
    pub sqp: SqpSettings,
}

impl Default for RepairSettings {
    fn default() -> Self {
        Self {
            epsilon: DEFAULT_EPSILON,
            max_iterations: 200,
            sqp: SqpSettings::default(),
        }
    }
}

/// The outcome of a repair.
#[derive(Clone, Debug, PartialEq)]
pub struct RepairResult {
    /// The best motion found.
    pub motion: SplineMotion,
    /// max K of the input motion (N²·m²).
    pub initial_max_k: f64,
    /// max K of the result.
    pub final_max_k: f64,
    /// K at every sample of the result.
    pub per_sample_k: Vec<f64>,
    /// ε.
    pub epsilon: f64,
    /// Whether max K ≤ ε.
    pub feasible: bool,
    /// SQP iterations.
    pub iterations: u64,
    /// Why it stopped.
    pub termination: String,
    /// Wall time (s).
    pub wall_seconds: f64,
}

/// Repairs `motion` (paper §7). `on_iterate` sees every iterate; `cancel` stops the solver from
/// another thread (the best motion so far is returned).
pub fn repair<F: FnMut(&RepairProgress) + 'static>(
    problem: &FeasibilityProblem,
    motion: &SplineMotion,
    settings: &RepairSettings,
    cancel: Arc<AtomicBool>,
    on_iterate: F,
) -> Result<RepairResult, String> {
    let start = Instant::now();
    let mut sqp_problem = RepairProblem::new(problem, motion, settings.epsilon);
    let x0 = motion.to_vector();
    let (mut k0, mut g0) = (Vec::new(), Vec::new());
    sqp_problem.evaluate(&x0, false, &mut k0, &mut g0)?;
    let initial_max_k = sqp_problem.k_of_value(k0.iter().copied().fold(0.0, f64::max));
    let target = sqp_problem.value_of_k(settings.epsilon * (1.0 - SOLVER_MARGIN));
    let solver = MinimaxSqp::new(settings.sqp.clone(), cancel);
    let observer = ProgressObserver {
        callback: on_iterate,
        scale: sqp_problem.scale,
        offset: sqp_problem.offset,
    };
    let result = Executor::new(sqp_problem, solver)
        .configure(|s| s.param(x0).max_iters(settings.max_iterations).target_cost(target))
        .add_observer(observer, ObserverMode::Always)
        .run()
        .map_err(|e| format!("feasibility repair failed: {e}"))?;
    let state = result.state();
    let best = state.get_best_param().cloned().unwrap_or_else(|| motion.to_vector());
    let mut best_motion = motion.clone();
    best_motion.set_from_vector(&best);
    let termination = match state.get_termination_reason() {
        Some(TerminationReason::TargetCostReached) => "max K ≤ ε".to_string(),
        // The step QP found no decrease: a first-order minimax point.
        Some(TerminationReason::SolverConverged) => "at a local minimum of max K (no step decreases it)".to_string(),
        Some(r) => r.text().to_string(),
        None => "stopped".to_string(),
    };
    let iterations = state.get_iter();
    // Re-evaluate the best motion for the report.
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut scratch = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem.evaluate(&best_motion, &mut ws, &mut scratch, false, &mut eval)?;
    let per_sample_k: Vec<f64> = eval.samples.iter().map(|s| s.k).collect();
    let final_max_k = eval.max_k();
    Ok(RepairResult {
        motion: best_motion,
        initial_max_k,
        final_max_k,
        per_sample_k,
        epsilon: settings.epsilon,
        feasible: final_max_k <= settings.epsilon,
        iterations,
        termination,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}
