//! `sinew fatigue`: the paper's repeated kick (§9.1) with the fatigue model of §6. The motion is
//! performed `--repeat` times; after each repetition every muscle's fatigue state is advanced
//! from the activations of that repetition's solved forces over its duration, then over
//! `--rest` seconds at activation 0, and the next repetition is retargetted from the project's
//! original motion by the fatigued body (f^ce × f^N, eq 21): repaired (§7) when the tired body
//! cannot perform its start, then optimized for `--objective` (§8) with every Kᵢ ≤ ε. Each
//! repetition after the first starts from the previous one's result unless `--cold-start`
//! (the constraints and the objective are the fatigued body's and the original problem's either
//! way), and keeps that result without optimizing again while the tired body can still perform
//! it and no muscle has got stronger (it is then still optimal) unless `--always-optimize`; see
//! `sinew_optim::fatigue_retarget` for the choices made.
//!
//! Writes into `--out-dir`:
//! - `report.json`: the run's settings and one entry per repetition (objective, peak height of
//!   the tracked point, max K, feasible, t_f, iterations, each muscle group's lowest f^N after
//!   the repetition and its rest, wall seconds); also copied to `--report` when given;
//! - `fatigue.sto`: f^N of every muscle, a row at time 0 (fresh) and one at the end of each
//!   repetition's rest (time = simulated seconds since the first repetition began);
//! - `last_repetition.sinew.json`: the project with the last repetition's motion (its planted
//!   feet, and a report in `results`). The project format does not store fatigue: re-evaluating
//!   that file evaluates the motion by the fresh body.
//!
//! Exits with status 2, still writing everything, when a repetition ends infeasible.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use sinew_core::atomic_write::write_atomic;
use sinew_core::storage::Storage;
use sinew_muscle::fatigue::{FatigueModel, MuscleFatigue, PhFatigue, ThreeCompartment};
use sinew_optim::fatigue_retarget::{
    FatigueProgress, FatigueRun, FatigueSettings, ProgressFn, RepetitionReport, Stage, fatigue_retarget,
};
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::motion::SplineMotion;
use sinew_optim::objective::{BodyPoint, Objective};
use sinew_optim::project::{Project, RunReport, base_dir};

use super::muscle_edit_args::MuscleEditArgs;
use super::optimize::build_objective;
use super::project_overrides::{SolverArgs, SolverOverrides, load_project};

/// Exit status of a run in which a repetition ends infeasible.
pub const EXIT_INFEASIBLE: u8 = 2;

/// The report file in the output directory.
pub const REPORT_FILE: &str = "report.json";
/// The fatigue time series in the output directory.
pub const FATIGUE_FILE: &str = "fatigue.sto";
/// The last repetition's project in the output directory.
pub const PROJECT_FILE: &str = "last_repetition.sinew.json";

/// The fatigue models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
pub enum FatigueModelName {
    /// The paper's intracellular-pH model (§6, eqs 17–21; physiological default constants, not
    /// Giat et al.'s, which are not available).
    #[value(name = "ph")]
    #[serde(rename = "ph")]
    Ph,
    /// Xia & Frey-Law's three-compartment model with rest recovery (general constants, Frey-Law
    /// et al. 2012, r = 15 from Looft et al. 2018).
    #[value(name = "3cc")]
    #[serde(rename = "3cc")]
    ThreeCompartment,
}

/// `sinew fatigue …`
#[derive(Args, Debug)]
pub struct FatigueArgs {
    /// The project whose motion is repeated (`*.sinew.json`).
    pub project: PathBuf,
    /// N: how many times the motion is performed (≥ 1).
    #[arg(long, value_name = "N")]
    pub repeat: u64,
    /// The fatigue model.
    #[arg(long, value_enum, default_value = "ph")]
    pub model: FatigueModelName,
    /// Rest after each repetition (seconds ≥ 0, at activation 0).
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0, allow_negative_numbers = true)]
    pub rest: f64,
    /// What each repetition optimizes: `effort`, `closeness` (to the project's reference
    /// trajectory, else its keyframe-fitted motion) or `height:<point>` (the point's greatest
    /// height; `<point>` is a joint name such as `ankle_r`, or `segment:x,y,z`). The paper's
    /// kick maximizes the right ankle's height.
    #[arg(long, default_value = "height:ankle_r")]
    pub objective: String,
    /// Closeness weights per DOF, `dof=w,dof=w,…` (others stay 1); only with `--objective
    /// closeness`.
    #[arg(long)]
    pub weights: Option<String>,
    /// The point whose peak height is reported (a joint name or `segment:x,y,z`); default: the
    /// height objective's point, else `ankle_r` when the model has that joint.
    #[arg(long)]
    pub point: Option<String>,
    /// Output directory (created if needed): report.json, fatigue.sto,
    /// last_repetition.sinew.json.
    #[arg(long)]
    pub out_dir: PathBuf,
    /// Also write the report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// SQP iteration limit of each repetition's optimization (default: solver.max_iterations;
    /// the repairs use solver.max_iterations).
    #[arg(long)]
    pub max_iterations: Option<u64>,
    /// Retarget every repetition from the original motion (repair, then optimize) instead of
    /// starting it from the previous repetition's result.
    #[arg(long)]
    pub cold_start: bool,
    /// Optimize every repetition, even when the previous repetition's optimum is still feasible
    /// for the tired body and no muscle has got stronger (by default it is then kept: it is
    /// still optimal).
    #[arg(long)]
    pub always_optimize: bool,
    /// Solver settings that override the project's.
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Strength edits, added to the project's own.
    #[command(flatten)]
    pub edits: MuscleEditArgs,
}

/// `report.json`.
#[derive(Serialize)]
struct FatigueReport<'a> {
    command: &'static str,
    project: String,
    fatigue_model: FatigueModelName,
    objective: &'a str,
    tracked_point: Option<&'a str>,
    repetitions_requested: u64,
    rest_seconds: f64,
    warm_start: bool,
    keep_feasible_optimum: bool,
    epsilon: f64,
    n_samples: usize,
    max_iterations: u64,
    all_feasible: bool,
    wall_seconds: f64,
    repetitions: &'a [RepetitionReport],
}

fn progress_bar(n: u64) -> Option<ProgressBar> {
    std::io::stderr().is_terminal().then(|| {
        let bar = ProgressBar::new(n);
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} repetitions {elapsed} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    })
}

/// One line per repetition.
fn repetition_line(r: &RepetitionReport, n: u64, point: Option<&str>) -> String {
    let peak = match (r.peak_height, point) {
        (Some(h), Some(p)) => format!("peak {p} {h:.4} m  "),
        _ => String::new(),
    };
    let lowest = r
        .group_fatigue
        .iter()
        .min_by(|a, b| a.lowest.total_cmp(&b.lowest))
        .map(|g| format!("lowest group f^N {:.4} ({})", g.lowest, g.group))
        .unwrap_or_else(|| format!("lowest f^N {:.4}", r.lowest_fatigue));
    format!(
        "repetition {:>4}/{n}  {peak}J {:.5}  max K {:.4} ({})  t_f {:.3} s  {lowest}  {} repair + {} optimize \
         iterations  {:.2} s",
        r.repetition,
        r.objective,
        r.max_k,
        if r.feasible { "feasible" } else { "INFEASIBLE" },
        r.t_f,
        r.repair_iterations,
        r.optimize_iterations,
        r.wall_seconds
    )
}

/// Runs the command: `Ok(0)` when every repetition is feasible, `Ok(2)` when not (everything
/// written either way).
pub fn run(args: FatigueArgs) -> Result<ExitCode, String> {
    let start = Instant::now();
    if args.repeat == 0 {
        return Err("--repeat: must be at least 1".into());
    }
    if !(args.rest.is_finite() && args.rest >= 0.0) {
        return Err(format!(
            "--rest: must be a finite number of seconds ≥ 0, got {}",
            args.rest
        ));
    }
    let repetitions = usize::try_from(args.repeat).map_err(|_| format!("--repeat: {} is too many", args.repeat))?;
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
    let (point_name, point) = match (&args.point, &objective) {
        (Some(p), _) => (
            Some(p.trim().to_string()),
            Some(BodyPoint::parse(&model, p.trim()).map_err(|e| format!("--point: {e}"))?),
        ),
        (None, Objective::Height { point }) => (
            args.objective
                .trim()
                .strip_prefix("height:")
                .map(|p| p.trim().to_string()),
            Some(point.clone()),
        ),
        (None, _) => match BodyPoint::parse(&model, "ankle_r") {
            Ok(p) => (Some("ankle_r".to_string()), Some(p)),
            Err(_) => (None, None),
        },
    };
    std::fs::create_dir_all(&args.out_dir)
        .map_err(|e| format!("--out-dir {}: cannot create it: {e}", args.out_dir.display()))?;
    let (mut problem, original) = project.to_problem(model)?;
    let settings = FatigueSettings {
        repetitions,
        rest_seconds: args.rest,
        repair: project.repair_settings(),
        max_iterations,
        warm_start: !args.cold_start,
        keep_feasible_optimum: !args.always_optimize,
    };
    settings.check()?;
    let initial_max_k = problem.evaluate_once(&original)?.max_k();
    eprintln!(
        "fatigue: {} × {} with the {} model, {} s rest, objective {}: {} DOFs × {} control points + t_f, {} samples, \
         ε = {}, {} start",
        repetitions,
        args.project.display(),
        match args.model {
            FatigueModelName::Ph => "pH",
            FatigueModelName::ThreeCompartment => "three-compartment",
        },
        args.rest,
        args.objective.trim(),
        problem.dofs.len(),
        problem.control_points,
        problem.n_samples,
        settings.repair.epsilon,
        if settings.warm_start {
            "warm (each repetition from the previous one's result)"
        } else {
            "cold (each repetition from the original motion)"
        }
    );

    let bar = progress_bar(args.repeat);
    let progress: ProgressFn = {
        let bar = bar.clone();
        let n = args.repeat;
        let point_name = point_name.clone();
        Rc::new(move |p: &FatigueProgress<'_>| match p {
            FatigueProgress::Iteration {
                repetition,
                stage,
                iteration,
                value,
                ..
            } => {
                if let Some(bar) = &bar {
                    let what = match stage {
                        Stage::Repair => format!("repair iteration {iteration} max K {value:.4}"),
                        Stage::Optimize => format!("optimize iteration {iteration} J {value:.5}"),
                    };
                    bar.set_message(format!("repetition {repetition}: {what}"));
                }
            }
            FatigueProgress::Body { .. } => {}
            FatigueProgress::Repetition(r) => {
                let line = repetition_line(r, n, point_name.as_deref());
                match &bar {
                    Some(bar) => {
                        bar.println(line);
                        bar.inc(1);
                    }
                    None => eprintln!("{line}"),
                }
            }
        })
    };
    let cancel = Arc::new(AtomicBool::new(false));
    let n_muscles = problem.body.hill.len();
    let result = match args.model {
        FatigueModelName::Ph => run_model(
            &mut problem,
            &original,
            &objective,
            point.as_ref(),
            PhFatigue::default(),
            n_muscles,
            &settings,
            cancel,
            progress,
        ),
        FatigueModelName::ThreeCompartment => run_model(
            &mut problem,
            &original,
            &objective,
            point.as_ref(),
            ThreeCompartment::default(),
            n_muscles,
            &settings,
            cancel,
            progress,
        ),
    };
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let run = result?;
    let all_feasible = run.repetitions.iter().all(|r| r.feasible);
    let wall_seconds = start.elapsed().as_secs_f64();
    let report = FatigueReport {
        command: "fatigue",
        project: args.project.display().to_string(),
        fatigue_model: args.model,
        objective: args.objective.trim(),
        tracked_point: point_name.as_deref(),
        repetitions_requested: args.repeat,
        rest_seconds: args.rest,
        warm_start: settings.warm_start,
        keep_feasible_optimum: settings.keep_feasible_optimum,
        epsilon: settings.repair.epsilon,
        n_samples: problem.n_samples,
        max_iterations,
        all_feasible,
        wall_seconds,
        repetitions: &run.repetitions,
    };
    let mut text = serde_json::to_string_pretty(&report).map_err(|e| format!("the report: {e}"))?;
    text.push('\n');
    let report_path = args.out_dir.join(REPORT_FILE);
    write_file(&report_path, &text)?;
    if let Some(path) = &args.report {
        write_file(path, &text)?;
    }
    let fatigue_path = args.out_dir.join(FATIGUE_FILE);
    fatigue_storage(&problem, &run)?
        .write(&fatigue_path)
        .map_err(|e| e.to_string())?;
    let project_path = args.out_dir.join(PROJECT_FILE);
    write_last_project(
        &args,
        project,
        &problem,
        &run,
        initial_max_k,
        wall_seconds,
        &project_path,
    )?;

    let (first, last) = (&run.repetitions[0], &run.repetitions[run.repetitions.len() - 1]);
    let heights = match (first.peak_height, last.peak_height, &point_name) {
        (Some(a), Some(b), Some(p)) => format!("peak {p} {a:.4} → {b:.4} m, "),
        _ => String::new(),
    };
    eprintln!(
        "{} repetitions in {wall_seconds:.1} s: {heights}J {:.5} → {:.5}, lowest f^N {:.4}; wrote {}, {} and {}",
        run.repetitions.len(),
        first.objective,
        last.objective,
        last.lowest_fatigue,
        report_path.display(),
        fatigue_path.display(),
        project_path.display()
    );
    if all_feasible {
        Ok(ExitCode::SUCCESS)
    } else {
        let bad: Vec<String> = run
            .repetitions
            .iter()
            .filter(|r| !r.feasible)
            .map(|r| r.repetition.to_string())
            .collect();
        eprintln!(
            "infeasible: repetition(s) {} end with max K > ε = {} (their best motions are reported)",
            bad.join(", "),
            settings.repair.epsilon
        );
        Ok(ExitCode::from(EXIT_INFEASIBLE))
    }
}

#[allow(clippy::too_many_arguments)]
fn run_model<M: FatigueModel>(
    problem: &mut FeasibilityProblem,
    original: &SplineMotion,
    objective: &Objective,
    point: Option<&BodyPoint>,
    model: M,
    n_muscles: usize,
    settings: &FatigueSettings,
    cancel: Arc<AtomicBool>,
    progress: ProgressFn,
) -> Result<FatigueRun, String> {
    let mut fatigue = MuscleFatigue::new(model, n_muscles);
    fatigue_retarget(
        problem,
        original,
        objective,
        point,
        &mut fatigue,
        settings,
        cancel,
        progress,
    )
}

/// f^N per muscle: fresh at time 0, then at the end of each repetition's rest.
fn fatigue_storage(problem: &FeasibilityProblem, run: &FatigueRun) -> Result<Storage, String> {
    let labels = problem.body.model.muscles.iter().map(|m| m.name.clone()).collect();
    let mut table = Storage::new("FatigueFactor", labels);
    table.metadata.push((
        String::new(),
        "f^N per muscle (eq 21 factor on f^ce): fresh at time 0, then at the end of each repetition's rest; \
         time in simulated seconds"
            .into(),
    ));
    let fresh = vec![1.0; problem.body.model.muscles.len()];
    table.push_row(0.0, &fresh).map_err(|e| e.to_string())?;
    for (t, f) in run.times.iter().zip(&run.factors) {
        table.push_row(*t, f).map_err(|e| e.to_string())?;
    }
    Ok(table)
}

fn write_file(path: &Path, text: &str) -> Result<(), String> {
    write_atomic(path, text.as_bytes()).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

/// The project with the last repetition's motion.
fn write_last_project(
    args: &FatigueArgs,
    mut out: Project,
    problem: &FeasibilityProblem,
    run: &FatigueRun,
    initial_max_k: f64,
    wall_seconds: f64,
    path: &Path,
) -> Result<(), String> {
    let (first, last) = (&run.repetitions[0], &run.repetitions[run.repetitions.len() - 1]);
    // K per sample of the last motion by the body that performed it (the problem still holds
    // that repetition's fatigue factors).
    let eval = problem.evaluate_once(&run.last_motion)?;
    out.set_motion(&run.last_motion)?;
    out.set_planted(&problem.planted);
    out.results = Some(RunReport {
        command: "fatigue".into(),
        objective: Some(args.objective.trim().to_string()),
        initial_objective: Some(first.objective),
        final_objective: Some(last.objective),
        repair_iterations: Some(last.repair_iterations),
        feasible: last.feasible,
        initial_max_k,
        final_max_k: last.max_k,
        epsilon: out.solver.epsilon,
        iterations: last.optimize_iterations,
        termination: format!(
            "repetition {} of {} by the fatigued body (lowest f^N {:.4}; the fatigue is not stored in the \
             project): {}",
            last.repetition, args.repeat, last.lowest_fatigue, last.termination
        ),
        wall_seconds,
        t_f: run.last_motion.t_f,
        n_samples: eval.samples.len(),
        per_sample_k: eval.samples.iter().map(|s| s.k).collect(),
    });
    out.rebase_model(&base_dir(&args.project), &base_dir(path));
    out.save(path)
}
