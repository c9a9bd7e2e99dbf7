//! Spacetime optimization (paper §8, eq 38): from a feasible motion, minimize an objective while
//! every Kᵢ stays ≤ ε, with the constrained SQP.

use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{Error as ArgminError, Executor, KV, State, TerminationReason};

use crate::constrained_sqp::{ConstrainedProblem, ConstrainedSqp, ConstrainedState};
use crate::face_cuts::FaceCuts;
use crate::feasibility::{Evaluation, FeasibilityProblem, MotionEvaluator};
use crate::motion::SplineMotion;
use crate::objective::Objective;
use crate::repair::SOLVER_MARGIN;
use crate::sample::{NO_ZMP_DISTANCE, SampleWorkspace};

/// The spacetime problem as the constrained SQP sees it. Each constraint Kᵢ ≤ ε is posed as
/// `√((Kᵢ + δ)/ε) ≤ √(1 + δ/ε)` (δ = ε/100): K is a sum of squared torques, so its square root
/// is close to linear in x and the linearized constraints the QP sees stay honest a step away
/// (with K itself, steps along active constraints overshoot ε and every line search fails).
/// The balance part of K (s², zero with the ZMP inside the polygon, so its gradient says nothing
/// until the ZMP has left) is also posed as the ZMP's signed distance from the polygon's
/// boundary, which tells the QP how close each sample is to tipping. J is divided by |J| of the
/// start motion, so a violation of ε costs about as much as the whole
/// objective and the ℓ∞ merit cannot trade feasibility for objective.
///
/// Each sample's muscle part of √Kᵢ is the distance of its torques from what the muscles can
/// produce, a polytope whose corners √K rounds off over about 1 N·m — while a step moves the
/// torques by tens: a step the linearized √Kᵢ allows can end a hundred times over ε at a sample
/// that was inside, and the trust region then collapses to steps too small to make progress.
/// So the faces of that polytope met on the way (at samples over the bound, trial points
/// included) are kept and posed as further rows, `c_n/√k_scale ≤ 1` scaled like the others:
/// each is implied by Kᵢ ≤ k_scale (see [`crate::face_cuts`]) and is linear in the torques.
pub struct SpacetimeProblem<'p> {
    problem: &'p FeasibilityProblem,
    objective: &'p Objective,
    evaluator: MotionEvaluator<'p>,
    k_scale: f64,
    j_scale: f64,
    epsilon: f64,
    cuts: FaceCuts,
    scratch_arms: Vec<f64>,
    /// Evaluators free to evaluate a spare point (see [`ConstrainedProblem::evaluate_with_spare`]).
    idle: Vec<MotionEvaluator<'p>>,
    /// Spare points evaluated and not yet taken, each with its evaluator and outcome.
    aside: Vec<Spare<'p>>,
    /// How many evaluations took values set aside.
    spares_taken: usize,
    /// How many of those had been set aside beside the caller's own work
    /// ([`ConstrainedProblem::set_aside_while`]).
    spares_beside_work_taken: usize,
}

/// A spare point's evaluation, set aside until an evaluation there takes it.
struct Spare<'p> {
    x: Vec<f64>,
    evaluator: MotionEvaluator<'p>,
    outcome: Result<(), String>,
    /// Whether it was evaluated beside the caller's work rather than beside another point.
    beside_work: bool,
}

/// How many spare points a line search keeps aside at most (the constrained SQP sets one
/// aside beside its full step, one while it solves the second-order correction's QP and one
/// beside the corrected point).
const SPARES: usize = 3;

impl<'p> SpacetimeProblem<'p> {
    /// The problem of optimizing `objective` (whose value at the start `motion` is
    /// `initial_objective`) with every Kᵢ ≤ ε.
    fn new(
        problem: &'p FeasibilityProblem,
        objective: &'p Objective,
        motion: &SplineMotion,
        initial_objective: f64,
        epsilon: f64,
    ) -> Self {
        SpacetimeProblem {
            problem,
            objective,
            evaluator: MotionEvaluator::new(problem, motion),
            // Kᵢ ≤ k_scale is the constraint: a hair inside ε (see `SOLVER_MARGIN`).
            k_scale: epsilon * (1.0 - SOLVER_MARGIN),
            j_scale: initial_objective.abs().max(1e-3),
            epsilon,
            cuts: FaceCuts::new(problem.n_samples),
            scratch_arms: Vec::new(),
            idle: Vec::new(),
            aside: Vec::new(),
            spares_taken: 0,
            spares_beside_work_taken: 0,
        }
    }

    /// The sequential pass at x into `self.evaluator`, taking it from the spare points set
    /// aside when one is x, and skipped when gradients are asked at the x it already holds.
    fn pass(&mut self, x: &[f64], gradients: bool) -> Result<(), String> {
        if let Some(at) = self.aside.iter().position(|spare| spare.x == x) {
            let spare = self.aside.swap_remove(at);
            let previous = std::mem::replace(&mut self.evaluator, spare.evaluator);
            self.idle.push(previous);
            self.spares_taken += 1;
            self.spares_beside_work_taken += usize::from(spare.beside_work);
            return spare.outcome;
        }
        if !(gradients && self.evaluator.holds(x)) {
            self.evaluator.evaluate(x, false)?;
        }
        Ok(())
    }
}

impl ConstrainedProblem for SpacetimeProblem<'_> {
    fn n_variables(&self) -> usize {
        self.problem.n_variables()
    }
    fn lower(&self) -> &[f64] {
        &self.problem.lower
    }
    fn upper(&self) -> &[f64] {
        &self.problem.upper
    }
    fn ties(&self) -> &[(usize, usize)] {
        &self.problem.ties
    }
    fn has_new_rows(&self) -> bool {
        self.cuts.has_pending()
    }
    /// Each sample's planted-foot rows (both signs of every residual coordinate, after the
    /// K and ZMP rows): the residuals of a rigid sole move with the foot's few DOFs, so their
    /// gradients span a space of rank about 6 (30 residual coordinates on the kick's left foot).
    fn row_groups(&self) -> Vec<std::ops::Range<usize>> {
        let eval = &self.evaluator.eval;
        let mut start = 2 * eval.samples.len();
        eval.planted_residuals
            .iter()
            .map(|res| {
                let range = start..start + 2 * res.len();
                start = range.end;
                range
            })
            .collect()
    }
    fn epsilon(&self) -> f64 {
        (1.0 + SQRT_OFFSET).sqrt()
    }
    fn evaluate(
        &mut self,
        x: &[f64],
        gradients: bool,
        gj: &mut Vec<f64>,
        k: &mut Vec<f64>,
        g: &mut Vec<Vec<f64>>,
    ) -> Result<f64, String> {
        // The sequential pass (unless a trial just made it, or it was set aside), then the faces
        // it met, then (posing them first) the gradients.
        if gradients {
            self.discard_spares();
        }
        self.pass(x, gradients)?;
        self.finish(x, gradients, gj, k, g)
    }
    fn evaluate_with_spare(
        &mut self,
        x: &[f64],
        spare: &[f64],
        gj: &mut Vec<f64>,
        k: &mut Vec<f64>,
        g: &mut Vec<Vec<f64>>,
    ) -> Result<f64, String> {
        if self.aside.iter().any(|s| s.x == x) {
            return self.evaluate(x, false, gj, k, g);
        }
        let here = self.beside_spare(spare, false, |evaluator| evaluator.evaluate(x, false));
        match here {
            Some(here) => here?,
            None => return self.evaluate(x, false, gj, k, g),
        }
        self.finish(x, false, gj, k, g)
    }
    fn set_aside_while(&mut self, spare: &[f64], work: &mut (dyn FnMut() + Send)) {
        if self.beside_spare(spare, true, |_| work()).is_none() {
            work();
        }
    }
    fn discard_spares(&mut self) {
        for spare in self.aside.drain(..) {
            self.idle.push(spare.evaluator);
        }
    }
}

impl<'p> SpacetimeProblem<'p> {
    /// Runs `work` on the main evaluator here while another (an idle one, or a new one)
    /// evaluates `spare`, whose outcome is then set aside (`beside_work` says which caller set
    /// it). Each pass depends only on its point (every workspace starts it afresh), so the
    /// spare's values are those a later pass there would give. `None`, with nothing run, where
    /// `spare` is aside already or [`SPARES`] are.
    fn beside_spare<R: Send>(
        &mut self,
        spare: &[f64],
        beside_work: bool,
        work: impl FnOnce(&mut MotionEvaluator<'p>) -> R + Send,
    ) -> Option<R> {
        if self.aside.iter().any(|s| s.x == spare) || self.aside.len() >= SPARES {
            return None;
        }
        let mut other = match self.idle.pop() {
            Some(e) => e,
            None => MotionEvaluator::new(self.problem, &self.evaluator.motion),
        };
        let evaluator = &mut self.evaluator;
        let (result, outcome) = rayon::join(|| work(evaluator), || other.evaluate(spare, false));
        self.aside.push(Spare {
            x: spare.to_vec(),
            evaluator: other,
            outcome,
            beside_work,
        });
        Some(result)
    }

    /// Everything after the sequential pass at x: the faces it met, the constraint values and
    /// the objective and, with `gradients` (posing the faces first), their gradients.
    fn finish(
        &mut self,
        x: &[f64],
        gradients: bool,
        gj: &mut Vec<f64>,
        k: &mut Vec<f64>,
        g: &mut Vec<Vec<f64>>,
    ) -> Result<f64, String> {
        self.cuts.note(&self.evaluator.eval.bases, self.k_scale.sqrt());
        if gradients {
            self.cuts.activate();
            self.evaluator.evaluate_with_cuts(x, true, &self.cuts.normals)?;
        }
        k.clear();
        k.extend(
            self.evaluator
                .eval
                .samples
                .iter()
                .map(|s| (s.k / self.k_scale + SQRT_OFFSET).sqrt()),
        );
        // Balance as a signed distance: the ZMP may leave the support polygon by at most the
        // distance at which s alone reaches √ε.
        let bound = self.epsilon();
        let allowed = self.epsilon.sqrt() / self.problem.body.weight;
        let supported: Vec<bool> = self
            .evaluator
            .eval
            .samples
            .iter()
            .map(|s| s.zmp_distance != NO_ZMP_DISTANCE)
            .collect();
        for (s, on) in self.evaluator.eval.samples.iter().zip(&supported) {
            k.push(if *on {
                bound + (s.zmp_distance - allowed) / ZMP_DISTANCE_SCALE
            } else {
                bound - 1.0
            });
        }
        // Planted feet: each residual component (both signs) within the planted-foot tolerance
        // plus the drift beyond it that K ≤ ε allows alone (K counts W² × the squared excess, so
        // √ε / W, as for the ZMP). With the tolerance alone these rows were stricter than K: a
        // repaired start (max K 0.72 on the kick) then broke them by up to 0.9 mm, 157 of the
        // kick optimization's 174 progress lines reported an iterate outside them, and the steps
        // went into removing a drift K allows (200 iterations: ankle peak 1.386 m; 1.580 m with
        // the rows consistent with K).
        let tol = self.problem.body.planted_tolerance + allowed;
        for res in &self.evaluator.eval.planted_residuals {
            for r in res {
                k.push(bound + (r - tol) / ZMP_DISTANCE_SCALE);
                k.push(bound + (-r - tol) / ZMP_DISTANCE_SCALE);
            }
        }
        let pattern = &self.problem.body.pattern.muscles_of_dof;
        let cut_scale = bound / self.k_scale.sqrt();
        for &(s, r) in &self.cuts.order {
            let c = self.evaluator.eval.bases[s].cut(pattern, &self.cuts.normals[s][r], &mut self.scratch_arms);
            k.push(cut_scale * c);
        }
        if gradients {
            let ns = self.evaluator.eval.samples.len();
            let np: usize = self.evaluator.eval.planted_residuals.iter().map(|r| 2 * r.len()).sum();
            g.resize(2 * ns + np + self.cuts.len(), Vec::new());
            for (row, &(s, r)) in g[2 * ns + np..].iter_mut().zip(&self.cuts.order) {
                row.clear();
                row.extend(self.evaluator.eval.cut_gradients[s][r].iter().map(|v| cut_scale * v));
            }
            let mut row = 2 * ns;
            for rows in &self.evaluator.eval.planted_gradients {
                for src in rows {
                    for sign in [1.0, -1.0] {
                        g[row].clear();
                        g[row].extend(src.iter().map(|v| sign * v / ZMP_DISTANCE_SCALE));
                        row += 1;
                    }
                }
            }
            for i in 0..ns {
                let c = k[i];
                g[i].clear();
                g[i].extend(
                    self.evaluator.eval.gradients[i]
                        .iter()
                        .map(|v| v / (self.k_scale * 2.0 * c)),
                );
                let gz = &mut g[ns + i];
                gz.clear();
                if supported[i] {
                    gz.extend(
                        self.evaluator.eval.zmp_gradients[i]
                            .iter()
                            .map(|v| v / ZMP_DISTANCE_SCALE),
                    );
                } else {
                    gz.resize(self.n_variables(), 0.0);
                }
            }
            gj.resize(self.n_variables(), 0.0);
        }
        let j = self.objective.evaluate(
            self.problem,
            &self.evaluator.motion,
            &mut self.evaluator.scratch,
            gradients.then_some(&mut gj[..]),
        )?;
        if gradients {
            gj.iter_mut().for_each(|v| *v /= self.j_scale);
        }
        Ok(j / self.j_scale)
    }
}

/// δ/ε of the square-root constraint form.
const SQRT_OFFSET: f64 = 0.01;

/// ZMP distances are measured in units of this length (m) in the constraints.
const ZMP_DISTANCE_SCALE: f64 = 0.01;

/// The outcome of a spacetime optimization.
#[derive(Clone, Debug, PartialEq)]
pub struct OptimizeResult {
    /// The best motion found.
    pub motion: SplineMotion,
    /// J of the start motion.
    pub initial_objective: f64,
    /// J of the result.
    pub final_objective: f64,
    /// max K of the result (N²·m²).
    pub final_max_k: f64,
    /// K per sample of the result.
    pub per_sample_k: Vec<f64>,
    /// ε.
    pub epsilon: f64,
    /// Whether every Kᵢ ≤ ε.
    pub feasible: bool,
    /// Iterations.
    pub iterations: u64,
    /// Why it stopped.
    pub termination: String,
    /// Wall time (s).
    pub wall_seconds: f64,
}

/// One iterate of a spacetime optimization, as reported to the progress callback.
#[derive(Clone, Debug, PartialEq)]
pub struct OptimizeProgress {
    /// Iteration number.
    pub iteration: u64,
    /// J at the iterate (the objective's own units).
    pub objective: f64,
    /// Whether the iterate meets every constraint (each Kᵢ ≤ ε, the ZMP and planted-foot
    /// bounds), as the solver's merit function sees it.
    pub within_epsilon: bool,
    /// The iterate x.
    pub x: Vec<f64>,
}

/// Passes each iterate to a callback. The solver reports the scaled J of accepted steps; a
/// rejected step keeps x, hence J.
struct SpacetimeObserver<F: FnMut(&OptimizeProgress)> {
    callback: F,
    j_scale: f64,
    scaled_objective: f64,
}

impl<F: FnMut(&OptimizeProgress)> Observe<ConstrainedState> for SpacetimeObserver<F> {
    fn observe_iter(&mut self, state: &ConstrainedState, kv: &KV) -> Result<(), ArgminError> {
        if let Some(j) = kv.get("objective").and_then(|v| v.get_float()) {
            self.scaled_objective = j;
        }
        (self.callback)(&OptimizeProgress {
            iteration: state.get_iter(),
            objective: self.scaled_objective * self.j_scale,
            within_epsilon: state.get_cost() <= self.scaled_objective,
            x: state.get_param().cloned().unwrap_or_default(),
        });
        Ok(())
    }
}

/// Optimizes `objective` from `motion` (normally a repaired, feasible motion) keeping Kᵢ ≤ ε.
pub fn optimize(
    problem: &FeasibilityProblem,
    motion: &SplineMotion,
    objective: &Objective,
    epsilon: f64,
    max_iterations: u64,
    cancel: Arc<AtomicBool>,
) -> Result<OptimizeResult, String> {
    optimize_with_progress(problem, motion, objective, epsilon, max_iterations, cancel, |_| {})
}

/// [`optimize`], passing every iterate to `on_iterate` (progress bars, logs).
pub fn optimize_with_progress<F: FnMut(&OptimizeProgress) + 'static>(
    problem: &FeasibilityProblem,
    motion: &SplineMotion,
    objective: &Objective,
    epsilon: f64,
    max_iterations: u64,
    cancel: Arc<AtomicBool>,
    on_iterate: F,
) -> Result<OptimizeResult, String> {
    let start = Instant::now();
    let mut ws = SampleWorkspace::new(&problem.body);
    let initial_objective = objective.evaluate(problem, motion, &mut ws, None)?;
    let sp = SpacetimeProblem::new(problem, objective, motion, initial_objective, epsilon);
    let j_scale = sp.j_scale;
    let solver = ConstrainedSqp::new(0.1, 10.0, cancel);
    // The iterates the merit function counts as feasible, kept as fall-backs: the ℓ∞ merit
    // may end on an iterate a hair over ε (a start within ε must not come back outside it).
    let feasible_iterates = Arc::new(Mutex::new(Vec::<(f64, Vec<f64>)>::new()));
    let kept = Arc::clone(&feasible_iterates);
    let mut on_iterate = on_iterate;
    let observer = SpacetimeObserver {
        callback: move |p: &OptimizeProgress| {
            if p.within_epsilon
                && !p.x.is_empty()
                && let Ok(mut k) = kept.lock()
            {
                k.push((p.objective, p.x.clone()));
            }
            on_iterate(p);
        },
        j_scale,
        scaled_objective: initial_objective / j_scale,
    };
    let result = Executor::new(sp, solver)
        .configure(|s| s.param(motion.to_vector()).max_iters(max_iterations))
        .add_observer(observer, ObserverMode::Always)
        .run()
        .map_err(|e| format!("spacetime optimization failed: {e}"))?;
    let state = result.state();
    let best = state.get_best_param().cloned().unwrap_or_else(|| motion.to_vector());
    let mut out = motion.clone();
    out.set_from_vector(&best);
    let termination = match state.get_termination_reason() {
        Some(TerminationReason::SolverConverged) => "converged".to_string(),
        Some(r) => r.text().to_string(),
        None => "stopped".to_string(),
    };
    let mut scratch = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem.evaluate(&out, &mut ws, &mut scratch, false, &mut eval)?;
    if eval.max_k() > epsilon {
        // The best iterate within ε instead, by objective; the start motion last.
        let mut candidates = feasible_iterates.lock().map(|k| k.clone()).unwrap_or_default();
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
        candidates.push((initial_objective, motion.to_vector()));
        let mut trial = motion.clone();
        let mut trial_eval = Evaluation::default();
        for (_, x) in candidates {
            trial.set_from_vector(&x);
            problem.evaluate(&trial, &mut ws, &mut scratch, false, &mut trial_eval)?;
            if trial_eval.max_k() <= epsilon {
                out = trial;
                eval = trial_eval;
                break;
            }
        }
    }
    let final_objective = objective.evaluate(problem, &out, &mut ws, None)?;
    let final_max_k = eval.max_k();
    Ok(OptimizeResult {
        motion: out,
        initial_objective,
        final_objective,
        final_max_k,
        per_sample_k: eval.samples.iter().map(|s| s.k).collect(),
        epsilon,
        feasible: final_max_k <= epsilon,
        iterations: state.get_iter(),
        termination,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    use sinew_core::default_model::default_model;
    use sinew_muscle::edits::MuscleEdits;

    use crate::kick::{kick_dofs, kick_motion, kick_schedule};
    use crate::objective::BodyPoint;
    use crate::sample::BodySetup;

    /// A problem that evaluates one point at a time: every method but the spare ones is the
    /// inner problem's.
    struct OneAtATime<'p>(SpacetimeProblem<'p>);

    impl ConstrainedProblem for OneAtATime<'_> {
        fn n_variables(&self) -> usize {
            self.0.n_variables()
        }
        fn lower(&self) -> &[f64] {
            self.0.lower()
        }
        fn upper(&self) -> &[f64] {
            self.0.upper()
        }
        fn ties(&self) -> &[(usize, usize)] {
            self.0.ties()
        }
        fn has_new_rows(&self) -> bool {
            self.0.has_new_rows()
        }
        fn row_groups(&self) -> Vec<std::ops::Range<usize>> {
            self.0.row_groups()
        }
        fn epsilon(&self) -> f64 {
            self.0.epsilon()
        }
        fn evaluate(
            &mut self,
            x: &[f64],
            gradients: bool,
            gj: &mut Vec<f64>,
            k: &mut Vec<f64>,
            g: &mut Vec<Vec<f64>>,
        ) -> Result<f64, String> {
            self.0.evaluate(x, gradients, gj, k, g)
        }
    }

    /// The kick at 10 samples, its height objective, its motion and J there.
    fn kick_at_ten_samples() -> (FeasibilityProblem, Objective, SplineMotion, f64) {
        let model = default_model();
        let motion = kick_motion(&model).unwrap();
        let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
        let problem =
            FeasibilityProblem::new(body, kick_dofs(&model), &motion, kick_schedule(), 10, (0.3, 3.0)).unwrap();
        let objective = Objective::Height {
            point: BodyPoint::parse(&model, "ankle_r").unwrap(),
        };
        let mut ws = SampleWorkspace::new(&problem.body);
        let j0 = objective.evaluate(&problem, &motion, &mut ws, None).unwrap();
        (problem, objective, motion, j0)
    }

    #[test]
    fn spare_trial_points_leave_the_optimization_bitwise_as_one_at_a_time() {
        let (problem, objective, motion, j0) = kick_at_ten_samples();
        fn run<P: ConstrainedProblem>(op: P, start: Vec<f64>) -> (Vec<f64>, f64, u64, P) {
            let solver = ConstrainedSqp::new(0.1, 10.0, Arc::new(AtomicBool::new(false)));
            let result = Executor::new(op, solver)
                .configure(|s| s.param(start).max_iters(8))
                .run()
                .unwrap();
            let state = result.state();
            let x = state.get_best_param().cloned().unwrap();
            let (cost, iterations) = (state.get_best_cost(), state.get_iter());
            (x, cost, iterations, result.problem.problem.unwrap())
        }
        let x0 = motion.to_vector();
        let (x_spare, merit_spare, iterations_spare, spared) = run(
            SpacetimeProblem::new(&problem, &objective, &motion, j0, 1.0),
            x0.clone(),
        );
        let (x_one, merit_one, iterations_one, _) = run(
            OneAtATime(SpacetimeProblem::new(&problem, &objective, &motion, j0, 1.0)),
            x0.clone(),
        );
        // The runs must have backtracked and used values set aside, or they prove nothing.
        assert!(
            spared.spares_taken > 0,
            "no spare was taken in {iterations_spare} iterations"
        );
        assert!(
            spared.spares_beside_work_taken > 0,
            "no spare set aside beside a second-order correction's QP was taken in {iterations_spare} iterations"
        );
        assert_eq!(iterations_spare, iterations_one);
        assert_eq!(merit_spare.to_bits(), merit_one.to_bits());
        assert!(x_spare != x0, "the run did not move");
        for (a, b) in x_spare.iter().zip(&x_one) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
    }

    #[test]
    fn a_point_set_aside_beside_other_work_evaluates_bitwise_as_a_fresh_evaluation() {
        let (problem, objective, motion, j0) = kick_at_ten_samples();
        let x0 = motion.to_vector();
        // A point the line search could try: every variable moved a little.
        let y: Vec<f64> = x0
            .iter()
            .enumerate()
            .map(|(i, v)| v + 1e-3 * ((i % 7) as f64 - 3.0))
            .collect();
        let (mut gj, mut k, mut g) = (Vec::new(), Vec::new(), Vec::new());
        let mut fresh = SpacetimeProblem::new(&problem, &objective, &motion, j0, 1.0);
        let j_fresh = fresh.evaluate(&y, false, &mut gj, &mut k, &mut g).unwrap();
        let k_fresh = k.clone();
        let mut spared = SpacetimeProblem::new(&problem, &objective, &motion, j0, 1.0);
        spared.evaluate(&x0, false, &mut gj, &mut k, &mut g).unwrap();
        let mut ran = false;
        spared.set_aside_while(&y, &mut || ran = true);
        assert!(ran, "the caller's work did not run");
        let j_spared = spared.evaluate(&y, false, &mut gj, &mut k, &mut g).unwrap();
        assert_eq!(
            spared.spares_beside_work_taken, 1,
            "the evaluation did not take the spare"
        );
        assert_eq!(j_spared.to_bits(), j_fresh.to_bits());
        assert_eq!(k.len(), k_fresh.len());
        for (a, b) in k.iter().zip(&k_fresh) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        // Nothing is set aside at a point already aside, nor past the limit; the work still runs.
        for i in 0..SPARES + 1 {
            let z: Vec<f64> = y.iter().map(|v| v + 1e-4 * i as f64).collect();
            spared.set_aside_while(&z, &mut || {});
        }
        assert_eq!(spared.aside.len(), SPARES);
        let mut runs = 0;
        spared.set_aside_while(&y, &mut || runs += 1);
        assert_eq!((runs, spared.aside.len()), (1, SPARES));
    }
}
