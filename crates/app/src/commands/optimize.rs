//! `sinew optimize`: spacetime optimization (paper §8, eq 38) of a project's motion: minimize an
//! objective while every Kᵢ stays ≤ ε. The constrained SQP needs a feasible start, so a motion
//! that is not yet feasible (max K > ε) is first repaired (paper §7, with the project's solver
//! settings; said on stderr). Writes the optimized project (its spline state, the planted feet
//! and the report in `results`) and optionally the report alone. An infeasible outcome (the
//! repair or the optimization ends with max K > ε) still writes both, with the best motion found,
//! and exits with status 2.
//!
//! Objectives (`--objective`):
//! - `effort`: ∫ Σ (f/f^max)² dt (eq 35).
//! - `closeness`: ∫ Δθᵀ M Δθ dt (eqs 36–37) against θ_u = the user's motion, not the project's
//!   current spline (which may be the output of an earlier repair or optimization): the
//!   project's dense `reference` trajectory when it has one (a captured motion, as `sinew import`
//!   writes it), as its least-squares spline with the project's control points and t_f (times
//!   normalized by the reference's last); else the smoothest spline through the project's
//!   keyframes (`SplineMotion::from_keyframes`), the motion the user sketched. M = diag(weights):
//!   1 for every DOF unless `--weights dof=w,…` says otherwise.
//! - `height:<point>`: maximize the soft max (over the samples) of the point's height (eq 39), the
//!   point being a joint's centre (`height:ankle_r`) or `segment:x,y,z` in that segment's frame
//!   (`height:foot_r:0.1,0,0`). J is minus that height (m).
//!
//! `--max-iterations` limits the optimization's SQP iterations only; the repair before it, when
//! needed, runs to the project's `solver.max_iterations`. In the report, `initial_max_k` is max K
//! of the input motion (before any repair), `initial_objective`/`final_objective` are J of the
//! optimization's start (the repaired motion, when a repair ran) and of the result,
//! `iterations` counts the optimization's iterations and `repair_iterations` the repair's, and
//! `wall_seconds` covers both.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use sinew_core::Model;
use sinew_core::atomic_write::write_atomic;
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::motion::SplineMotion;
use sinew_optim::objective::{BodyPoint, Objective};
use sinew_optim::project::{Project, RunReport, base_dir};
use sinew_optim::repair::{RepairProgress, repair};
use sinew_optim::sample::SampleWorkspace;
use sinew_optim::spacetime::{OptimizeProgress, optimize_with_progress};

use super::muscle_edit_args::MuscleEditArgs;
use super::project_overrides::{SolverArgs, SolverOverrides, load_project};

/// Exit status of an optimization that ends infeasible.
pub const EXIT_INFEASIBLE: u8 = 2;

/// `sinew optimize …`
#[derive(Args, Debug)]
pub struct OptimizeArgs {
    /// The project to optimize (`*.sinew.json`).
    pub project: PathBuf,
    /// What to optimize: `effort`, `closeness` (to the project's reference trajectory, else its
    /// keyframe-fitted motion) or
    /// `height:<point>` (maximize the point's greatest height; `<point>` is a joint name such as
    /// `ankle_r`, or `segment:x,y,z`).
    #[arg(long)]
    pub objective: String,
    /// Where to write the optimized project (its spline state and the report in `results`).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the report alone (JSON) here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// SQP iteration limit of the optimization (default: solver.max_iterations; the repair
    /// before it, when needed, always uses solver.max_iterations).
    #[arg(long)]
    pub max_iterations: Option<u64>,
    /// Closeness weights per DOF, `dof=w,dof=w,…` (others stay 1); only with `--objective
    /// closeness`.
    #[arg(long)]
    pub weights: Option<String>,
    /// Solver settings that override the project's.
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Strength edits, added to the project's own.
    #[command(flatten)]
    pub edits: MuscleEditArgs,
}

/// The objective as the command line names it, before it is tied to a problem.
enum ObjectiveSpec {
    Effort,
    Closeness(Vec<f64>),
    Height(BodyPoint),
}

/// Parses `--objective` (and `--weights`) against the project and its model.
fn parse_objective(
    spec: &str,
    weights: Option<&str>,
    project: &Project,
    model: &Model,
) -> Result<ObjectiveSpec, String> {
    let spec = spec.trim();
    let parsed = match spec.split_once(':') {
        None if spec == "effort" => ObjectiveSpec::Effort,
        None if spec == "closeness" => ObjectiveSpec::Closeness(parse_weights(weights.unwrap_or(""), project)?),
        Some(("height", point)) => {
            if point.trim().is_empty() {
                return Err(
                    "--objective: height needs a point: height:<joint> (e.g. height:ankle_r) or \
                     height:<segment>:x,y,z"
                        .into(),
                );
            }
            ObjectiveSpec::Height(BodyPoint::parse(model, point.trim()).map_err(|e| format!("--objective: {e}"))?)
        }
        _ => {
            return Err(format!(
                "--objective: unknown objective '{spec}' (expected effort, closeness or height:<point>)"
            ));
        }
    };
    if weights.is_some() && !matches!(parsed, ObjectiveSpec::Closeness(_)) {
        return Err("--weights: only used with --objective closeness".into());
    }
    Ok(parsed)
}

/// The objective `--objective` (and `--weights`) name, tied to the project: closeness is
/// against the project's reference trajectory, else its keyframe-fitted motion (module doc).
pub(super) fn build_objective(
    spec: &str,
    weights: Option<&str>,
    project: &Project,
    model: &Model,
) -> Result<Objective, String> {
    Ok(match parse_objective(spec, weights, project, model)? {
        ObjectiveSpec::Effort => Objective::Effort,
        ObjectiveSpec::Height(point) => Objective::Height { point },
        ObjectiveSpec::Closeness(weights) => Objective::Closeness {
            reference: project.closeness_reference()?,
            weights,
        },
    })
}

/// `dof=w,…` into a weight per project DOF (1 where not given).
fn parse_weights(text: &str, project: &Project) -> Result<Vec<f64>, String> {
    let mut weights = vec![1.0; project.dofs.len()];
    let mut seen = vec![false; project.dofs.len()];
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (name, value) = item
            .split_once('=')
            .ok_or_else(|| format!("--weights: '{item}' is not dof=weight"))?;
        let (name, value) = (name.trim(), value.trim());
        let d = project
            .dofs
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| format!("--weights: the project has no DOF '{name}'"))?;
        if seen[d] {
            return Err(format!("--weights: '{name}' is given twice"));
        }
        let w: f64 = value
            .parse()
            .map_err(|_| format!("--weights: '{value}' (for '{name}') is not a number"))?;
        if !(w.is_finite() && w >= 0.0) {
            return Err(format!(
                "--weights: the weight of '{name}' must be a finite number ≥ 0, got {value}"
            ));
        }
        weights[d] = w;
        seen[d] = true;
    }
    Ok(weights)
}

/// The best iterate that met every constraint: (iteration, J, x).
type BestIterate = (u64, f64, Vec<f64>);

/// A spinner on a terminal, plain lines otherwise.
fn progress_bar() -> Option<ProgressBar> {
    std::io::stderr().is_terminal().then(|| {
        let bar = ProgressBar::new_spinner();
        bar.set_style(
            ProgressStyle::with_template("{spinner} {elapsed} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        bar
    })
}

fn show(progress: &Option<ProgressBar>, line: String) {
    match progress {
        Some(bar) => {
            bar.set_message(line);
            bar.tick();
        }
        None => eprintln!("{line}"),
    }
}

/// Runs the optimization: `Ok(0)` when the result is feasible, `Ok(2)` when not (both files
/// written).
pub fn run(args: OptimizeArgs) -> Result<ExitCode, String> {
    let start = Instant::now();
    let overrides = SolverOverrides {
        solver: args.solver,
        max_iterations: None,
    };
    let (project, model) = load_project(&args.project, &args.edits, overrides)?;
    let max_iterations = args.max_iterations.unwrap_or(project.solver.max_iterations);
    if max_iterations == 0 {
        return Err("--max-iterations: must be at least 1".into());
    }
    let objective = build_objective(&args.objective, args.weights.as_deref(), &project, &model)?;
    let objective_name = args.objective.trim().to_string();
    let (problem, input_motion) = project.to_problem(model)?;
    let settings = project.repair_settings();
    let epsilon = settings.epsilon;
    eprintln!(
        "optimizing {} for {objective_name}: {} DOFs × {} control points + t_f = {} variables, {} samples, ε = {epsilon}",
        args.project.display(),
        problem.dofs.len(),
        problem.control_points,
        problem.n_variables(),
        problem.n_samples,
    );

    let initial_max_k = problem.evaluate_once(&input_motion)?.max_k();
    let progress = progress_bar();
    let mut motion = input_motion.clone();
    let mut repair_iterations = None;
    if initial_max_k > epsilon {
        eprintln!(
            "the motion is not feasible (max K = {initial_max_k:.6} > ε = {epsilon}): repairing it first (paper §7), \
             the optimization needs a feasible start"
        );
        let on_iterate = {
            let progress = progress.clone();
            let t0 = Instant::now();
            move |p: &RepairProgress| {
                let line = format!(
                    "repair iteration {:4}  max K {:14.6}  (ε = {epsilon})  {:7.2} s",
                    p.iteration,
                    p.max_k,
                    t0.elapsed().as_secs_f64()
                );
                show(&progress, line);
            }
        };
        let repaired = repair(
            &problem,
            &input_motion,
            &settings,
            Arc::new(AtomicBool::new(false)),
            on_iterate,
        );
        if let Some(bar) = &progress {
            bar.finish_and_clear();
        }
        let repaired = repaired?;
        eprintln!(
            "repair: max K {:.6} → {:.6} in {} iterations ({:.2} s, {})",
            repaired.initial_max_k,
            repaired.final_max_k,
            repaired.iterations,
            repaired.wall_seconds,
            repaired.termination
        );
        repair_iterations = Some(repaired.iterations);
        if !repaired.feasible {
            // No feasible start: nothing to optimize. Write the best motion the repair found.
            let mut ws = SampleWorkspace::new(&problem.body);
            let j = objective.evaluate(&problem, &repaired.motion, &mut ws, None)?;
            let report = RunReport {
                command: "optimize".into(),
                objective: Some(objective_name),
                initial_objective: Some(j),
                final_objective: Some(j),
                repair_iterations,
                feasible: false,
                initial_max_k,
                final_max_k: repaired.final_max_k,
                epsilon,
                iterations: 0,
                termination: format!("not optimized: the repair ended infeasible ({})", repaired.termination),
                wall_seconds: start.elapsed().as_secs_f64(),
                t_f: repaired.motion.t_f,
                n_samples: repaired.per_sample_k.len(),
                per_sample_k: repaired.per_sample_k.clone(),
            };
            write_outputs(&args, project, &problem, &repaired.motion, &report)?;
            eprintln!(
                "infeasible: best max K = {} (ε = {epsilon}); the repair found no feasible start, so nothing was \
                 optimized; the best motion found is in {}",
                report.final_max_k,
                args.out.display()
            );
            return Ok(ExitCode::from(EXIT_INFEASIBLE));
        }
        motion = repaired.motion;
    }

    let progress = progress_bar();
    let best_feasible: Arc<Mutex<Option<BestIterate>>> = Arc::new(Mutex::new(None));
    let on_iterate = {
        let progress = progress.clone();
        let best_feasible = Arc::clone(&best_feasible);
        let t0 = Instant::now();
        move |p: &OptimizeProgress| {
            if p.within_epsilon
                && p.objective.is_finite()
                && let Ok(mut best) = best_feasible.lock()
                && best.as_ref().is_none_or(|(_, j, _)| p.objective < *j)
            {
                *best = Some((p.iteration, p.objective, p.x.clone()));
            }
            let line = format!(
                "iteration {:4}  J {:14.6}  ({})  {:7.2} s",
                p.iteration,
                p.objective,
                if p.within_epsilon { "Kᵢ ≤ ε" } else { "violates ε" },
                t0.elapsed().as_secs_f64()
            );
            show(&progress, line);
        }
    };
    let result = optimize_with_progress(
        &problem,
        &motion,
        &objective,
        epsilon,
        max_iterations,
        Arc::new(AtomicBool::new(false)),
        on_iterate,
    );
    if let Some(bar) = &progress {
        bar.finish_and_clear();
    }
    let mut result = result?;
    if !result.feasible {
        // The solver's best iterate (by its merit) leaves ε: keep the best iterate that met every
        // constraint instead, or else the feasible start, checked again here.
        let tracked = best_feasible.lock().ok().and_then(|mut b| b.take());
        let (label, candidate) = match tracked {
            Some((iteration, _, x)) => {
                let mut m = motion.clone();
                m.set_from_vector(&x);
                (format!("iteration {iteration}"), m)
            }
            None => ("the start motion".to_string(), motion.clone()),
        };
        let eval = problem.evaluate_once(&candidate)?;
        if eval.max_k() <= epsilon {
            let mut ws = SampleWorkspace::new(&problem.body);
            let j = objective.evaluate(&problem, &candidate, &mut ws, None)?;
            eprintln!(
                "the solver's best iterate has max K = {} > ε; keeping the best feasible iterate ({label}: J = {j}, \
                 max K = {})",
                result.final_max_k,
                eval.max_k()
            );
            result.termination = format!(
                "{}; kept the best feasible iterate ({label}), the solver's best had max K = {}",
                result.termination, result.final_max_k
            );
            result.motion = candidate;
            result.final_objective = j;
            result.final_max_k = eval.max_k();
            result.per_sample_k = eval.samples.iter().map(|s| s.k).collect();
            result.feasible = true;
        }
    }
    let report = RunReport {
        command: "optimize".into(),
        objective: Some(objective_name.clone()),
        initial_objective: Some(result.initial_objective),
        final_objective: Some(result.final_objective),
        repair_iterations,
        feasible: result.feasible,
        initial_max_k,
        final_max_k: result.final_max_k,
        epsilon,
        iterations: result.iterations,
        termination: result.termination.clone(),
        wall_seconds: start.elapsed().as_secs_f64(),
        t_f: result.motion.t_f,
        n_samples: result.per_sample_k.len(),
        per_sample_k: result.per_sample_k.clone(),
    };
    write_outputs(&args, project, &problem, &result.motion, &report)?;
    let summary = format!(
        "{objective_name}: J {:.6} → {:.6}{}, max K {:.6} in {} iterations ({:.2} s in all, {}), t_f = {:.4} s; \
         wrote {}{}",
        result.initial_objective,
        result.final_objective,
        if matches!(objective, Objective::Height { .. }) {
            " (J = −max height, m)"
        } else {
            ""
        },
        report.final_max_k,
        report.iterations,
        report.wall_seconds,
        report.termination,
        report.t_f,
        args.out.display(),
        args.report
            .as_ref()
            .map(|p| format!(" and {}", p.display()))
            .unwrap_or_default()
    );
    if report.feasible {
        eprintln!("feasible: {summary}");
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!("{summary}");
        eprintln!(
            "infeasible: best max K = {} (ε = {epsilon}); the best motion found is in {}",
            report.final_max_k,
            args.out.display()
        );
        Ok(ExitCode::from(EXIT_INFEASIBLE))
    }
}

/// Writes OUT (the project with `motion`, the problem's planted feet and the report) and, when
/// asked, the report alone.
fn write_outputs(
    args: &OptimizeArgs,
    mut out: Project,
    problem: &FeasibilityProblem,
    motion: &SplineMotion,
    report: &RunReport,
) -> Result<(), String> {
    out.set_motion(motion)?;
    out.set_planted(&problem.planted);
    out.results = Some(report.clone());
    out.rebase_model(&base_dir(&args.project), &base_dir(&args.out));
    out.save(&args.out)?;
    if let Some(path) = &args.report {
        write_report(path, report)?;
    }
    Ok(())
}

fn write_report(path: &Path, report: &RunReport) -> Result<(), String> {
    let text = report
        .to_json_string()
        .map_err(|e| format!("{}: not written: {e}", path.display()))?;
    write_atomic(path, text.as_bytes()).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}
