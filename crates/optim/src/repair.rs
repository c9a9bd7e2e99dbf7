//! Feasibility repair (paper §7, eqs 31–34): drive max K to ε with the minimax SQP, starting
//! from the user's motion. K is scaled by (body weight × 1 m)² inside the solver so that x's
//! angles, metres and seconds and the K values are all of order one; ε and every reported K are
//! in N²·m².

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

/// The feasibility problem as the SQP sees it.
pub struct RepairProblem<'p> {
    evaluator: MotionEvaluator<'p>,
    scale: f64,
}

impl<'p> RepairProblem<'p> {
    /// Wraps `problem` for motions shaped like `template`.
    pub fn new(problem: &'p FeasibilityProblem, template: &SplineMotion) -> Self {
        Self {
            evaluator: MotionEvaluator::new(problem, template),
            scale: problem.body.weight * problem.body.weight,
        }
    }

    /// The factor K is divided by inside the solver.
    pub fn scale(&self) -> f64 {
        self.scale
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

    fn evaluate_below(&mut self, x: &[f64], threshold: f64, k: &mut Vec<f64>) -> Result<bool, String> {
        let below = self.evaluator.evaluate_below(x, threshold * self.scale)?;
        k.clear();
        k.extend(self.evaluator.eval.samples.iter().map(|s| s.k / self.scale));
        Ok(below)
    }

    fn evaluate(&mut self, x: &[f64], gradients: bool, k: &mut Vec<f64>, g: &mut Vec<Vec<f64>>) -> Result<(), String> {
        self.evaluator.evaluate(x, gradients)?;
        let eval = &self.evaluator.eval;
        k.clear();
        k.extend(eval.samples.iter().map(|s| s.k / self.scale));
        if gradients {
            g.resize(eval.gradients.len(), Vec::new());
            for (gi, src) in g.iter_mut().zip(&eval.gradients) {
                gi.clear();
                gi.extend(src.iter().map(|v| v / self.scale));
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
}

impl<F: FnMut(&RepairProgress)> Observe<SqpState> for ProgressObserver<F> {
    fn observe_iter(&mut self, state: &SqpState, _kv: &KV) -> Result<(), ArgminError> {
        let x = state.get_param().cloned().unwrap_or_default();
        (self.callback)(&RepairProgress {
            iteration: state.get_iter(),
            max_k: state.get_cost() * self.scale,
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
    let mut sqp_problem = RepairProblem::new(problem, motion);
    let scale = sqp_problem.scale();
    let x0 = motion.to_vector();
    let (mut k0, mut g0) = (Vec::new(), Vec::new());
    sqp_problem.evaluate(&x0, false, &mut k0, &mut g0)?;
    let initial_max_k = k0.iter().copied().fold(0.0, f64::max) * scale;
    let solver = MinimaxSqp::new(settings.sqp.clone(), cancel);
    let observer = ProgressObserver {
        callback: on_iterate,
        scale,
    };
    let result = Executor::new(sqp_problem, solver)
        .configure(|s| {
            s.param(x0)
                .max_iters(settings.max_iterations)
                .target_cost(settings.epsilon / scale)
        })
        .add_observer(observer, ObserverMode::Always)
        .run()
        .map_err(|e| format!("feasibility repair failed: {e}"))?;
    let state = result.state();
    let best = state.get_best_param().cloned().unwrap_or_else(|| motion.to_vector());
    let mut best_motion = motion.clone();
    best_motion.set_from_vector(&best);
    let termination = match state.get_termination_reason() {
        Some(TerminationReason::TargetCostReached) => "max K ≤ ε".to_string(),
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
