//! What the desktop app's Optimize and Fatigue buttons run on the solver thread
//! ([`super::solver_worker`]), built from the library as `sinew optimize` and `sinew fatigue`
//! build them: the objective from [`Project::closeness_reference`] / [`BodyPoint::parse`],
//! [`repair`] first when the start is not feasible (the constrained SQP needs a feasible start),
//! then [`optimize_with_progress`] (which keeps the best iterate within ε itself); a fatigue run
//! is [`fatigue_retarget`] on the app's project with its strength edits. Every iterate goes to
//! the UI; the optimization's iterates are evaluated here for their max K (one forward pass each,
//! small beside an SQP iteration).

use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use sinew_core::Model;
use sinew_muscle::fatigue::{FatigueModel, MuscleFatigue, PhFatigue, ThreeCompartment};
use sinew_optim::fatigue_retarget::{
    FatigueProgress, FatigueRun, FatigueSettings, ProgressFn, Stage, fatigue_retarget,
};
use sinew_optim::feasibility::{Evaluation, FeasibilityProblem};
use sinew_optim::motion::SplineMotion;
use sinew_optim::objective::{BodyPoint, Objective};
use sinew_optim::project::Project;
use sinew_optim::repair::{RepairProgress, RepairSettings, repair};
use sinew_optim::sample::SampleWorkspace;
use sinew_optim::spacetime::{OptimizeProgress, optimize_with_progress};

use super::solver_worker::{EventSink, Job, SolverEvent, SolverIterate};

/// The objectives of the picker (paper §8).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectiveChoice {
    /// ∫ Σ (f/f^max)² dt (eq 35).
    Effort,
    /// ∫ Δθᵀ M Δθ dt against the user's motion (eqs 36–37, M = diag of the per-DOF weights).
    Closeness,
    /// The greatest height of a point (eq 39).
    Height,
}

impl ObjectiveChoice {
    /// Every choice, in the picker's order.
    pub const ALL: [ObjectiveChoice; 3] = [Self::Effort, Self::Closeness, Self::Height];

    /// How the picker names it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Effort => "effort",
            Self::Closeness => "closeness",
            Self::Height => "height of a point",
        }
    }

    /// The objective for `project` on `model`; `point` is the height objective's point (a joint
    /// name such as `ankle_r`, or `segment:x,y,z`), `weights` the closeness weights (one per
    /// project DOF, each finite and ≥ 0, not all 0). Also returns its name as the CLI spells it.
    pub fn build(
        self,
        point: &str,
        weights: &[f64],
        project: &Project,
        model: &Model,
    ) -> Result<(Objective, String), String> {
        Ok(match self {
            Self::Effort => (Objective::Effort, "effort".into()),
            Self::Closeness => {
                check_weights(weights, &project.dofs)?;
                let spelled: Vec<String> = project
                    .dofs
                    .iter()
                    .zip(weights)
                    .filter(|(_, w)| **w != 1.0)
                    .map(|(n, w)| format!("{n}={w}"))
                    .collect();
                let name = if spelled.is_empty() {
                    "closeness".to_string()
                } else {
                    format!("closeness (--weights {})", spelled.join(","))
                };
                (
                    Objective::Closeness {
                        reference: project.closeness_reference()?,
                        weights: weights.to_vec(),
                    },
                    name,
                )
            }
            Self::Height => {
                let point = point.trim();
                let parsed = BodyPoint::parse(model, point).map_err(|e| format!("height objective: {e}"))?;
                (Objective::Height { point: parsed }, format!("height:{point}"))
            }
        })
    }
}

/// Refuses closeness weights that are not one finite number ≥ 0 per DOF, or all 0 (nothing
/// would be compared).
fn check_weights(weights: &[f64], dofs: &[String]) -> Result<(), String> {
    if weights.len() != dofs.len() {
        return Err(format!("closeness: {} weights for {} DOFs", weights.len(), dofs.len()));
    }
    if let Some((name, w)) = dofs.iter().zip(weights).find(|(_, w)| !(w.is_finite() && **w >= 0.0)) {
        return Err(format!(
            "closeness: the weight of {name} must be a finite number ≥ 0, got {w}"
        ));
    }
    if weights.iter().all(|w| *w == 0.0) {
        return Err("closeness: every weight is 0, so no DOF is compared".into());
    }
    Ok(())
}

/// The fatigue models (as `sinew fatigue --model`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FatigueModelChoice {
    /// The paper's intracellular-pH model (§6).
    Ph,
    /// Xia & Frey-Law's three-compartment model with rest recovery.
    ThreeCompartment,
}

impl FatigueModelChoice {
    /// How the picker names it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Ph => "pH (paper §6)",
            Self::ThreeCompartment => "3CC-r",
        }
    }
}

/// An optimization of the displayed motion.
pub struct OptimizeJob {
    /// The app's problem.
    pub problem: Arc<FeasibilityProblem>,
    /// The motion it starts from.
    pub start: SplineMotion,
    /// What it minimizes.
    pub objective: Objective,
    /// The objective's name (as the CLI spells it).
    pub objective_name: String,
    /// The repair run first when the start is not feasible (its ε is the optimization's).
    pub repair: RepairSettings,
    /// Iteration limit of the optimization.
    pub max_iterations: u64,
}

/// How an optimization ended.
#[derive(Clone, Debug, PartialEq)]
pub struct OptimizeOutcome {
    /// The objective's name.
    pub objective_name: String,
    /// max K of the start motion (N²·m²).
    pub initial_max_k: f64,
    /// The repair's iterations, when one ran.
    pub repair_iterations: Option<u64>,
    /// J of the optimization's start (None when it did not run).
    pub initial_objective: Option<f64>,
    /// J of the result.
    pub final_objective: Option<f64>,
    /// The resulting motion (the best found).
    pub motion: SplineMotion,
    /// max K of the result.
    pub final_max_k: f64,
    /// K per sample of the result.
    pub per_sample_k: Vec<f64>,
    /// max K ≤ ε.
    pub feasible: bool,
    /// The optimization's iterations.
    pub iterations: u64,
    /// Why it stopped.
    pub termination: String,
    /// Wall time (s).
    pub wall_seconds: f64,
    /// Whether it was cancelled.
    pub cancelled: bool,
}

/// A fatigue run of the displayed motion.
pub struct FatigueJob {
    /// The app's project (with its strength edits): the run builds its own problem from it,
    /// whose body tires.
    pub project: Project,
    /// Its model.
    pub model: Model,
    /// The motion performed (the displayed one): every repetition is retargetted from it.
    pub start: SplineMotion,
    /// What each repetition optimizes.
    pub objective: Objective,
    /// The point whose peak height is reported.
    pub point: Option<BodyPoint>,
    /// The fatigue model.
    pub fatigue_model: FatigueModelChoice,
    /// N, the rest, the repair and the iteration limit.
    pub settings: FatigueSettings,
}

/// How a fatigue run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct FatigueOutcome {
    /// The run (one report per repetition done, the last motion, whether it was cancelled).
    pub run: FatigueRun,
    /// N as asked.
    pub requested: usize,
    /// Wall time (s).
    pub wall_seconds: f64,
}

/// What a job produced.
#[derive(Clone, Debug, PartialEq)]
pub enum JobResult {
    /// An optimization.
    Optimized(OptimizeOutcome),
    /// A fatigue run.
    Fatigue(FatigueOutcome),
}

impl OptimizeJob {
    /// The job for the solver thread.
    pub fn into_job(self) -> Job {
        Box::new(move |sink, cancel| self.run(sink, cancel).map(JobResult::Optimized))
    }

    fn run(self, sink: &EventSink, cancel: Arc<AtomicBool>) -> Result<OptimizeOutcome, String> {
        let t0 = Instant::now();
        let problem = &*self.problem;
        let epsilon = self.repair.epsilon;
        let initial_max_k = problem.evaluate_once(&self.start)?.max_k();
        let mut motion = self.start.clone();
        let mut repair_iterations = None;
        if initial_max_k > epsilon {
            let s = sink.clone();
            let on_iterate = move |r: &RepairProgress| {
                s.send(SolverEvent::Iterate(SolverIterate {
                    repetition: None,
                    stage: Stage::Repair,
                    iteration: r.iteration,
                    max_k: Some(r.max_k),
                    objective: None,
                    x: r.x.clone(),
                }))
            };
            let repaired = repair(problem, &self.start, &self.repair, Arc::clone(&cancel), on_iterate)?;
            repair_iterations = Some(repaired.iterations);
            let cancelled = cancel.load(Ordering::Relaxed);
            if !repaired.feasible || cancelled {
                let termination = if cancelled {
                    format!("cancelled during the repair ({})", repaired.termination)
                } else {
                    format!("not optimized: the repair ended infeasible ({})", repaired.termination)
                };
                return Ok(OptimizeOutcome {
                    objective_name: self.objective_name,
                    initial_max_k,
                    repair_iterations,
                    initial_objective: None,
                    final_objective: None,
                    motion: repaired.motion,
                    final_max_k: repaired.final_max_k,
                    per_sample_k: repaired.per_sample_k,
                    feasible: repaired.feasible,
                    iterations: 0,
                    termination,
                    wall_seconds: t0.elapsed().as_secs_f64(),
                    cancelled,
                });
            }
            motion = repaired.motion;
        }
        let on_iterate = {
            let s = sink.clone();
            let problem = Arc::clone(&self.problem);
            let mut trial = motion.clone();
            let mut ws = SampleWorkspace::new(&problem.body);
            let mut scratch = SampleWorkspace::new(&problem.body);
            let mut eval = Evaluation::default();
            move |o: &OptimizeProgress| {
                if o.x.len() != problem.n_variables() {
                    return;
                }
                trial.set_from_vector(&o.x);
                let max_k = problem
                    .evaluate(&trial, &mut ws, &mut scratch, false, &mut eval)
                    .ok()
                    .map(|_| eval.max_k());
                s.send(SolverEvent::Iterate(SolverIterate {
                    repetition: None,
                    stage: Stage::Optimize,
                    iteration: o.iteration,
                    max_k,
                    objective: Some(o.objective),
                    x: o.x.clone(),
                }))
            }
        };
        let result = optimize_with_progress(
            problem,
            &motion,
            &self.objective,
            epsilon,
            self.max_iterations,
            Arc::clone(&cancel),
            on_iterate,
        )?;
        Ok(OptimizeOutcome {
            objective_name: self.objective_name,
            initial_max_k,
            repair_iterations,
            initial_objective: Some(result.initial_objective),
            final_objective: Some(result.final_objective),
            motion: result.motion,
            final_max_k: result.final_max_k,
            per_sample_k: result.per_sample_k,
            feasible: result.feasible,
            iterations: result.iterations,
            termination: result.termination,
            wall_seconds: t0.elapsed().as_secs_f64(),
            cancelled: cancel.load(Ordering::Relaxed),
        })
    }
}

impl FatigueJob {
    /// The job for the solver thread.
    pub fn into_job(self) -> Job {
        Box::new(move |sink, cancel| self.run(sink, cancel).map(JobResult::Fatigue))
    }

    fn run(self, sink: &EventSink, cancel: Arc<AtomicBool>) -> Result<FatigueOutcome, String> {
        let t0 = Instant::now();
        let (mut problem, _) = self.project.to_problem(self.model.clone())?;
        if self.start.dofs != problem.dofs.len() || self.start.control_points != problem.control_points {
            return Err("the displayed motion does not fit the project's problem".into());
        }
        let n = self.settings.repetitions;
        let progress: ProgressFn = {
            let s = sink.clone();
            Rc::new(move |p: &FatigueProgress<'_>| match p {
                FatigueProgress::Iteration {
                    repetition,
                    stage,
                    iteration,
                    value,
                    x,
                } => s.send(SolverEvent::Iterate(SolverIterate {
                    repetition: Some((*repetition, n)),
                    stage: *stage,
                    iteration: *iteration,
                    max_k: (*stage == Stage::Repair).then_some(*value),
                    objective: (*stage == Stage::Optimize).then_some(*value),
                    x: x.to_vec(),
                })),
                FatigueProgress::Body { repetition, factors } => s.send(SolverEvent::Body {
                    repetition: *repetition,
                    factors: factors.to_vec(),
                }),
                FatigueProgress::Repetition(r) => s.send(SolverEvent::Repetition((*r).clone())),
            })
        };
        let run = match self.fatigue_model {
            FatigueModelChoice::Ph => run_model(&mut problem, &self, PhFatigue::default(), cancel, progress),
            FatigueModelChoice::ThreeCompartment => {
                run_model(&mut problem, &self, ThreeCompartment::default(), cancel, progress)
            }
        }?;
        Ok(FatigueOutcome {
            run,
            requested: n,
            wall_seconds: t0.elapsed().as_secs_f64(),
        })
    }
}

fn run_model<M: FatigueModel>(
    problem: &mut FeasibilityProblem,
    job: &FatigueJob,
    model: M,
    cancel: Arc<AtomicBool>,
    progress: ProgressFn,
) -> Result<FatigueRun, String> {
    let mut fatigue = MuscleFatigue::new(model, problem.body.hill.len());
    fatigue_retarget(
        problem,
        &job.start,
        &job.objective,
        job.point.as_ref(),
        &mut fatigue,
        &job.settings,
        cancel,
        progress,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gui::app::AppState;

    #[test]
    fn closeness_takes_the_per_dof_weights_and_refuses_bad_ones() {
        let state = AppState::kick().expect("the kick");
        let (project, model) = (&state.project, &state.problem.body.model);
        let n = project.dofs.len();
        let hip = project
            .dofs
            .iter()
            .position(|d| d == "hip_flexion_r")
            .expect("hip_flexion_r");
        let mut weights = vec![1.0; n];
        let (objective, name) = ObjectiveChoice::Closeness
            .build("", &weights, project, model)
            .expect("all 1");
        assert_eq!(name, "closeness");
        assert!(matches!(&objective, Objective::Closeness { weights: w, .. } if *w == vec![1.0; n]));
        weights[hip] = 3.5;
        weights[0] = 0.0;
        let (objective, name) = ObjectiveChoice::Closeness
            .build("", &weights, project, model)
            .expect("edited");
        match objective {
            Objective::Closeness { weights: w, .. } => assert_eq!(w, weights),
            other => panic!("{other:?}"),
        }
        assert!(
            name.contains("hip_flexion_r=3.5") && name.contains(&format!("{}=0", project.dofs[0])),
            "{name}"
        );
        for bad in [
            vec![1.0; n - 1],
            vec![0.0; n],
            {
                let mut w = vec![1.0; n];
                w[hip] = f64::NAN;
                w
            },
            {
                let mut w = vec![1.0; n];
                w[hip] = -1.0;
                w
            },
        ] {
            assert!(
                ObjectiveChoice::Closeness.build("", &bad, project, model).is_err(),
                "{bad:?}"
            );
        }
        // The other objectives do not look at the weights.
        assert!(ObjectiveChoice::Effort.build("", &[], project, model).is_ok());
    }
}
