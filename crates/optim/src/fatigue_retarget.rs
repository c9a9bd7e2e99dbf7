//! Retargetting a repeated motion with a tiring body (paper §9.1, with the fatigue model of §6):
//! the motion is performed N times; after each repetition every muscle's fatigue state is
//! advanced from the activations that repetition's solved forces need, then over a rest, and the
//! next repetition is retargetted from the user's original motion by the fatigued body, whose
//! f^ce is multiplied by each muscle's factor f^N (eq 21) — through
//! [`crate::sample::BodySetup::fatigue`], which every sample copies into its force limits.
//!
//! One repetition: the start motion (the original, or with [`FatigueSettings::warm_start`] the
//! previous repetition's result, which is close to the new optimum and saves most of the
//! iterations) is repaired (§7) when the fatigued body cannot perform it (max K > ε), then the
//! objective is optimized with every Kᵢ ≤ ε (§8, the constrained SQP of
//! [`crate::spacetime`]). The constraints and the objective are those of the fatigued body and
//! of the original problem (its samples, planted feet and, for closeness, the user's motion);
//! only the start differs. When the optimizer's best iterate leaves ε, the best iterate that
//! met every constraint is kept, else the feasible start. When the repair of a warm start fails,
//! the repetition is retargetted from the original motion instead; when that repair fails too
//! (or a cold start's), the repetition is reported infeasible with the best motion the repairs
//! found (the lower max K), and the body still tires from the forces it solved.
//!
//! With [`FatigueSettings::keep_feasible_optimum`], a warm repetition whose start (the previous
//! optimum) the tired body can still perform is not optimized again as long as no muscle has
//! become stronger since that optimization (up to [`STRONGER_TOLERANCE`] in f^N): a body that is
//! nowhere stronger can perform no motion the fresher one could not (lower f^max only raises
//! each sample's K; the forward-repeated fibre lengths make this hold to first order, not
//! exactly), so the previous local optimum, still feasible, is still one, and the optimizer
//! started there would only spend its iterations confirming it. The repetition's report says
//! so. (The spacetime SQP can stop short of a local optimum; re-optimizing such a motion then
//! climbs on, which this keeps from being mistaken for the body getting stronger.)
//!
//! Activations (choices, stated): at each sample the solved tendon force f of a muscle is turned
//! into the activation that yields it, [`sinew_muscle::Musculotendon::activation_for_force`],
//! with the sample's fibre velocity (eq 5, from the forward-repeated previous fibre length, as
//! the force limits use it), its strength edit (f / edit factor) and its current f^N; the value
//! is clamped into [0, 1] (the QP keeps forces within [f^min, f^max], so only rounding leaves
//! it). A removed muscle, or one whose fibre cannot produce active force at that length and
//! speed, has activation 0. Each sample's activation is held over its share of the motion's
//! duration t_f (the trapezoid weights: Δt/2 at the first and last samples, Δt between, with
//! Δt = t_f/(n_s − 1)), so a repetition lasts exactly t_f. The rest that follows is at
//! activation 0.

use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::Serialize;
use sinew_dynamics::forward_kinematics::forward_kinematics_positions;
use sinew_muscle::HillError;
use sinew_muscle::fatigue::{FatigueModel, MuscleFatigue};
use sinew_muscle::musculotendon::Velocity;

use crate::bspline::CubicBasis;
use crate::feasibility::FeasibilityProblem;
use crate::motion::SplineMotion;
use crate::objective::{BodyPoint, Objective};
use crate::repair::{RepairProgress, RepairSettings, repair};
use crate::sample::{SampleWorkspace, accept_sample};
use crate::spacetime::{OptimizeProgress, optimize_with_progress};

/// Settings of a fatigue run.
#[derive(Clone, Debug, PartialEq)]
pub struct FatigueSettings {
    /// N, the number of repetitions (≥ 1).
    pub repetitions: usize,
    /// Rest after each repetition (s, ≥ 0), at activation 0.
    pub rest_seconds: f64,
    /// The repair run when a repetition's start is not feasible (its ε is also the
    /// optimization's).
    pub repair: RepairSettings,
    /// Iteration limit of each repetition's optimization.
    pub max_iterations: u64,
    /// Start each repetition after the first from the previous one's result (else from the
    /// original motion).
    pub warm_start: bool,
    /// With `warm_start`: keep the previous repetition's motion as it is, without optimizing,
    /// while it is still feasible for the tired body and no muscle's f^N has risen by more than
    /// [`STRONGER_TOLERANCE`] since that motion was optimized (see the module doc).
    pub keep_feasible_optimum: bool,
}

/// How much a muscle's f^N may have risen (recovery) since a motion was optimized for the
/// previous repetition's body for that motion to be kept as still optimal (a choice: the
/// feasible set then grows by at most that much of one muscle's active force).
pub const STRONGER_TOLERANCE: f64 = 1e-3;

impl FatigueSettings {
    /// Checks the settings; an error names the setting.
    pub fn check(&self) -> Result<(), String> {
        if self.repetitions == 0 {
            return Err("repetitions: must be at least 1".into());
        }
        if !(self.rest_seconds.is_finite() && self.rest_seconds >= 0.0) {
            return Err(format!(
                "rest: must be a finite number of seconds ≥ 0, got {}",
                self.rest_seconds
            ));
        }
        if self.max_iterations == 0 {
            return Err("max_iterations: must be at least 1".into());
        }
        if !(self.repair.epsilon.is_finite() && self.repair.epsilon > 0.0) {
            return Err(format!(
                "epsilon: must be a positive number, got {}",
                self.repair.epsilon
            ));
        }
        Ok(())
    }
}

/// The lowest fatigue factor of one muscle group.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GroupFatigue {
    /// The group's name (as the model defines it).
    pub group: String,
    /// The lowest f^N of its muscles.
    pub lowest: f64,
    /// The muscle that has it.
    pub muscle: String,
}

/// What one repetition did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RepetitionReport {
    /// 1-based.
    pub repetition: usize,
    /// J of the repetition's motion (for the height objective, minus the soft maximum of the
    /// point's height, m).
    pub objective: f64,
    /// The greatest height of the tracked point over the samples (m), when one is tracked.
    pub peak_height: Option<f64>,
    /// max K of the repetition's motion by the body that performed it (N²·m²).
    pub max_k: f64,
    /// Whether max K ≤ ε.
    pub feasible: bool,
    /// t_f of the repetition's motion (s).
    pub t_f: f64,
    /// Iterations of the repair (0 when the start was feasible).
    pub repair_iterations: u64,
    /// Iterations of the optimization (0 when the repair ended infeasible).
    pub optimize_iterations: u64,
    /// How the repetition's solve ended.
    pub termination: String,
    /// Each muscle group's lowest f^N after the repetition and its rest (what the next
    /// repetition starts with); groups without muscles are left out.
    pub group_fatigue: Vec<GroupFatigue>,
    /// The lowest f^N of any muscle after the repetition and its rest.
    pub lowest_fatigue: f64,
    /// Wall time of the repetition (s).
    pub wall_seconds: f64,
}

/// The outcome of a fatigue run.
#[derive(Clone, Debug, PartialEq)]
pub struct FatigueRun {
    /// One per repetition performed.
    pub repetitions: Vec<RepetitionReport>,
    /// Simulated time at the end of each repetition's rest (s, from the start of the first).
    pub times: Vec<f64>,
    /// Every muscle's f^N at those times (`factors[r][m]`).
    pub factors: Vec<Vec<f64>>,
    /// The last repetition's motion.
    pub last_motion: SplineMotion,
    /// Whether the run was cancelled before all repetitions were done.
    pub cancelled: bool,
}

/// Which solve an iteration belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// The feasibility repair.
    Repair,
    /// The spacetime optimization.
    Optimize,
}

/// What a fatigue run reports while it runs.
#[derive(Debug)]
pub enum FatigueProgress<'a> {
    /// An iteration of a repetition's repair (`value` = max K) or optimization (`value` = J).
    Iteration {
        /// 1-based repetition.
        repetition: usize,
        /// The solve.
        stage: Stage,
        /// Its iteration number.
        iteration: u64,
        /// max K (repair) or J (optimization).
        value: f64,
        /// The iterate x (the spline's control points, then t_f), for live displays.
        x: &'a [f64],
    },
    /// Repetition `repetition` starts with this body: f^N per muscle (model order), the factors
    /// its repair and optimization use.
    Body {
        /// 1-based repetition.
        repetition: usize,
        /// f^N per muscle.
        factors: &'a [f64],
    },
    /// A repetition is done.
    Repetition(&'a RepetitionReport),
}

/// A progress callback.
pub type ProgressFn = Rc<dyn Fn(&FatigueProgress<'_>)>;

/// The solved pass of one motion: K and every muscle's activation at each sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SolvedActivations {
    /// K per sample (N²·m²).
    pub k: Vec<f64>,
    /// `activations[i][m]`: muscle m's activation at sample i, in [0, 1].
    pub activations: Vec<Vec<f64>>,
}

impl SolvedActivations {
    /// max K.
    pub fn max_k(&self) -> f64 {
        self.k.iter().copied().fold(0.0, f64::max)
    }
}

/// Evaluates `motion` sample by sample (forward repetition, as
/// [`FeasibilityProblem::evaluate_samples`]) and turns each sample's solved forces into
/// activations (see the module doc). `ws` is a workspace for the problem's body.
pub fn solved_activations(
    problem: &FeasibilityProblem,
    motion: &SplineMotion,
    ws: &mut SampleWorkspace,
    out: &mut SolvedActivations,
) -> Result<(), String> {
    let body = &problem.body;
    let n = problem.n_samples;
    let n_muscles = body.hill.len();
    let dt = motion.t_f / (n - 1) as f64;
    out.k.clear();
    out.activations.resize(n, Vec::new());
    ws.limits.reset();
    for i in 0..n {
        let sample = problem.sample_k(motion, i, ws)?;
        out.k.push(sample.k);
        let row = &mut out.activations[i];
        row.clear();
        for m in 0..n_muscles {
            let edit = body.edits.factor(m);
            let a = if edit > 0.0 {
                let velocity = if i > 0 && ws.limits.has_previous {
                    Velocity::FiniteDifference {
                        previous_fiber_length: ws.limits.previous_fiber_length[m],
                        dt,
                    }
                } else {
                    Velocity::Static
                };
                let force = ws.forces[m].max(0.0) / edit;
                match body.hill.muscles[m].activation_for_force(
                    ws.geometry.lengths[m],
                    force,
                    velocity,
                    body.fatigue[m],
                ) {
                    Ok(a) if a.is_nan() => 0.0,
                    Ok(a) => a.clamp(0.0, 1.0),
                    Err(HillError::NoActiveForce { .. }) => 0.0,
                    Err(e) => return Err(format!("sample {i}: activation of {}: {e}", body.model.muscles[m].name)),
                }
            } else {
                0.0
            };
            row.push(a);
        }
        accept_sample(body, ws).map_err(|e| format!("sample {i}: {e}"))?;
    }
    Ok(())
}

/// Advances `fatigue` over one performance of a motion of duration `t_f` from its per-sample
/// activations (each held over its trapezoid share of t_f, see the module doc).
pub fn advance_over_motion<M: FatigueModel>(fatigue: &mut MuscleFatigue<M>, activations: &[Vec<f64>], t_f: f64) {
    let n = activations.len();
    if n < 2 {
        return;
    }
    let dt = t_f / (n - 1) as f64;
    for (i, a) in activations.iter().enumerate() {
        let share = if i == 0 || i + 1 == n { 0.5 * dt } else { dt };
        fatigue.advance(a, share);
    }
}

/// The greatest height (y, m) of `point` over the samples of `motion`.
pub fn peak_height(
    problem: &FeasibilityProblem,
    motion: &SplineMotion,
    point: &BodyPoint,
    ws: &mut SampleWorkspace,
) -> Result<f64, String> {
    let basis = CubicBasis::new(motion.control_points)?;
    let nd = motion.dofs;
    let (mut mq, mut mqd, mut mqdd) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
    let mut q = problem.body.model.default_coordinates();
    let mut top = f64::NEG_INFINITY;
    for i in 0..problem.n_samples {
        motion.evaluate(&basis, problem.sample_u(i), &mut mq, &mut mqd, &mut mqdd);
        for (d, &c) in problem.dofs.iter().enumerate() {
            q[c] = mq[d];
        }
        forward_kinematics_positions(&problem.body.tree, &mut ws.dynamics, &q);
        top = top.max(ws.dynamics.point(point.body, point.location).y);
    }
    Ok(top)
}

/// Each non-empty muscle group's lowest factor.
fn group_fatigue(problem: &FeasibilityProblem, factors: &[f64]) -> Vec<GroupFatigue> {
    let model = &problem.body.model;
    model
        .groups
        .iter()
        .filter_map(|g| {
            let (m, lowest) = g
                .muscles
                .iter()
                .filter_map(|&m| factors.get(m).map(|f| (m, *f)))
                .min_by(|a, b| a.1.total_cmp(&b.1))?;
            Some(GroupFatigue {
                group: g.name.clone(),
                lowest,
                muscle: model.muscles[m].name.clone(),
            })
        })
        .collect()
}

/// An optimization iterate that met every constraint: (J, x).
type BestIterate = (f64, Vec<f64>);

/// One repetition's solve.
struct Solved {
    motion: SplineMotion,
    /// Whether the optimization ran.
    optimized: bool,
    repair_iterations: u64,
    optimize_iterations: u64,
    termination: String,
}

fn max_k(problem: &FeasibilityProblem, motion: &SplineMotion) -> Result<f64, String> {
    Ok(problem.evaluate_once(motion)?.max_k())
}

/// Repairs `start` when needed, then optimizes; keeps a feasible result where one was met.
#[allow(clippy::too_many_arguments)]
fn solve_repetition(
    problem: &FeasibilityProblem,
    start: &SplineMotion,
    start_max_k: f64,
    objective: &Objective,
    settings: &FatigueSettings,
    cancel: &Arc<AtomicBool>,
    repetition: usize,
    progress: &ProgressFn,
) -> Result<Solved, String> {
    let epsilon = settings.repair.epsilon;
    let mut feasible_start = start.clone();
    let mut repair_iterations = 0;
    if start_max_k > epsilon {
        let p = Rc::clone(progress);
        // The callbacks of the solvers must be 'static and are called on this thread only.
        let on_iterate = move |r: &RepairProgress| {
            p(&FatigueProgress::Iteration {
                repetition,
                stage: Stage::Repair,
                iteration: r.iteration,
                value: r.max_k,
                x: &r.x,
            })
        };
        let repaired = repair(problem, start, &settings.repair, Arc::clone(cancel), on_iterate)?;
        repair_iterations = repaired.iterations;
        if !repaired.feasible {
            return Ok(Solved {
                motion: repaired.motion,
                optimized: false,
                repair_iterations,
                optimize_iterations: 0,
                termination: format!(
                    "not optimized: the repair ended infeasible (max K = {}, {})",
                    repaired.final_max_k, repaired.termination
                ),
            });
        }
        feasible_start = repaired.motion;
    }
    // The best iterate that met every constraint, as the solver reports them.
    let best: Arc<Mutex<Option<BestIterate>>> = Arc::new(Mutex::new(None));
    let on_iterate = {
        let best = Arc::clone(&best);
        let p = Rc::clone(progress);
        move |o: &OptimizeProgress| {
            if o.within_epsilon
                && o.objective.is_finite()
                && let Ok(mut b) = best.lock()
                && b.as_ref().is_none_or(|(j, _)| o.objective < *j)
            {
                *b = Some((o.objective, o.x.clone()));
            }
            p(&FatigueProgress::Iteration {
                repetition,
                stage: Stage::Optimize,
                iteration: o.iteration,
                value: o.objective,
                x: &o.x,
            })
        }
    };
    let result = optimize_with_progress(
        problem,
        &feasible_start,
        objective,
        epsilon,
        settings.max_iterations,
        Arc::clone(cancel),
        on_iterate,
    )?;
    if result.feasible {
        return Ok(Solved {
            motion: result.motion,
            optimized: true,
            repair_iterations,
            optimize_iterations: result.iterations,
            termination: result.termination,
        });
    }
    // The solver's best (by its merit) leaves ε: the best iterate that met the constraints, or
    // the feasible start, checked again.
    let tracked = best.lock().ok().and_then(|mut b| b.take());
    let candidate = match tracked {
        Some((_, x)) => {
            let mut m = feasible_start.clone();
            m.set_from_vector(&x);
            m
        }
        None => feasible_start.clone(),
    };
    let (motion, termination) = if max_k(problem, &candidate)? <= epsilon {
        (
            candidate,
            format!(
                "{}; kept the best feasible iterate (the solver's best had max K = {})",
                result.termination, result.final_max_k
            ),
        )
    } else {
        (result.motion, result.termination)
    };
    Ok(Solved {
        motion,
        optimized: true,
        repair_iterations,
        optimize_iterations: result.iterations,
        termination,
    })
}

/// Performs the motion `settings.repetitions` times with a tiring body (see the module doc).
/// `problem` is the original problem (its `body.fatigue` is overwritten: on return it holds the
/// factors the last repetition was solved with); `original` the user's motion; `fatigue` the
/// muscles' fatigue states (rested, or carried over from an earlier run), advanced in place;
/// `point` the point whose peak height is reported. `cancel` stops after the solve in progress
/// (the repetitions done so far are returned).
#[allow(clippy::too_many_arguments)]
pub fn fatigue_retarget<M: FatigueModel>(
    problem: &mut FeasibilityProblem,
    original: &SplineMotion,
    objective: &Objective,
    point: Option<&BodyPoint>,
    fatigue: &mut MuscleFatigue<M>,
    settings: &FatigueSettings,
    cancel: Arc<AtomicBool>,
    progress: ProgressFn,
) -> Result<FatigueRun, String> {
    settings.check()?;
    let n_muscles = problem.body.hill.len();
    if fatigue.states.len() != n_muscles {
        return Err(format!(
            "the fatigue state has {} muscles, the model {n_muscles}",
            fatigue.states.len()
        ));
    }
    let mut factors = vec![1.0; n_muscles];
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut pass = SolvedActivations::default();
    let mut run = FatigueRun {
        repetitions: Vec::with_capacity(settings.repetitions),
        times: Vec::with_capacity(settings.repetitions),
        factors: Vec::with_capacity(settings.repetitions),
        last_motion: original.clone(),
        cancelled: false,
    };
    let mut clock = 0.0;
    // The factors the last motion was optimized with.
    let mut optimized_with: Option<Vec<f64>> = None;
    for r in 1..=settings.repetitions {
        if cancel.load(Ordering::Relaxed) {
            run.cancelled = true;
            break;
        }
        let started = Instant::now();
        fatigue.write_factors(&mut factors);
        problem.body.fatigue.copy_from_slice(&factors);
        progress(&FatigueProgress::Body {
            repetition: r,
            factors: &factors,
        });
        let warm = settings.warm_start && r > 1;
        let start = if warm {
            run.last_motion.clone()
        } else {
            original.clone()
        };
        let start_max_k = max_k(problem, &start)?;
        let still_optimal = warm
            && settings.keep_feasible_optimum
            && start_max_k <= settings.repair.epsilon
            && optimized_with.as_ref().is_some_and(|f: &Vec<f64>| {
                factors
                    .iter()
                    .zip(f)
                    .all(|(now, then)| *now <= then + STRONGER_TOLERANCE)
            });
        let solved = if still_optimal {
            Solved {
                motion: start,
                optimized: false,
                repair_iterations: 0,
                optimize_iterations: 0,
                termination: "kept the previous optimum: still feasible, and no muscle is stronger".into(),
            }
        } else {
            let mut solved =
                solve_repetition(problem, &start, start_max_k, objective, settings, &cancel, r, &progress)?;
            if warm && !solved.optimized && !cancel.load(Ordering::Relaxed) {
                // The previous motion could not be repaired: retarget from the original motion.
                let original_max_k = max_k(problem, original)?;
                let cold = solve_repetition(
                    problem,
                    original,
                    original_max_k,
                    objective,
                    settings,
                    &cancel,
                    r,
                    &progress,
                )?;
                let repair_iterations = solved.repair_iterations + cold.repair_iterations;
                let termination = format!(
                    "the previous motion could not be repaired ({}), so from the original motion: {}",
                    solved.termination, cold.termination
                );
                // Both repairs failed: report the better of their motions.
                let keep_warm = !cold.optimized && max_k(problem, &solved.motion)? < max_k(problem, &cold.motion)?;
                solved = Solved {
                    repair_iterations,
                    termination,
                    ..if keep_warm { solved } else { cold }
                };
            }
            if solved.optimized {
                optimized_with = Some(factors.clone());
            }
            solved
        };
        let motion = solved.motion;
        solved_activations(problem, &motion, &mut ws, &mut pass)?;
        let j = objective.evaluate(problem, &motion, &mut ws, None)?;
        let peak = match point {
            Some(p) => Some(peak_height(problem, &motion, p, &mut ws)?),
            None => None,
        };
        advance_over_motion(fatigue, &pass.activations, motion.t_f);
        fatigue.advance(&[], settings.rest_seconds);
        fatigue.write_factors(&mut factors);
        clock += motion.t_f + settings.rest_seconds;
        let max_k = pass.max_k();
        let report = RepetitionReport {
            repetition: r,
            objective: j,
            peak_height: peak,
            max_k,
            feasible: max_k <= settings.repair.epsilon,
            t_f: motion.t_f,
            repair_iterations: solved.repair_iterations,
            optimize_iterations: solved.optimize_iterations,
            termination: solved.termination,
            group_fatigue: group_fatigue(problem, &factors),
            lowest_fatigue: factors.iter().copied().fold(1.0, f64::min),
            wall_seconds: started.elapsed().as_secs_f64(),
        };
        progress(&FatigueProgress::Repetition(&report));
        run.repetitions.push(report);
        run.times.push(clock);
        run.factors.push(factors.clone());
        run.last_motion = motion;
    }
    Ok(run)
}
