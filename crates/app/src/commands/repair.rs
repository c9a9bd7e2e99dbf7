//! `sinew repair`: feasibility repair (paper §7) of a project's motion. Writes the repaired
//! project (its spline state, the planted feet and the solver settings used, and the report in
//! `results`) and optionally the report alone. An infeasible outcome still writes both, with
//! the best motion found, and exits with status 2.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use sinew_core::atomic_write::write_atomic;
use sinew_optim::project::{RunReport, base_dir};
use sinew_optim::repair::{RepairProgress, repair};

use super::muscle_edit_args::MuscleEditArgs;
use super::project_overrides::{SolverArgs, SolverOverrides, load_project};

/// Exit status of a repair that ends infeasible.
pub const EXIT_INFEASIBLE: u8 = 2;

/// `sinew repair …`
#[derive(Args, Debug)]
pub struct RepairArgs {
    /// The project to repair (`*.sinew.json`).
    pub project: PathBuf,
    /// Where to write the repaired project (its spline state and the report in `results`).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the report alone (JSON) here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// SQP iteration limit (overrides solver.max_iterations).
    #[arg(long)]
    pub max_iterations: Option<u64>,
    /// Solver settings that override the project's.
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Strength edits, added to the project's own.
    #[command(flatten)]
    pub edits: MuscleEditArgs,
}

/// Runs the repair: `Ok(0)` when feasible, `Ok(2)` when infeasible (both files written).
pub fn run(args: RepairArgs) -> Result<ExitCode, String> {
    let overrides = SolverOverrides {
        solver: args.solver,
        max_iterations: args.max_iterations,
    };
    let (project, model) = load_project(&args.project, &args.edits, overrides)?;
    let (problem, motion) = project.to_problem(model)?;
    let settings = project.repair_settings();
    eprintln!(
        "repairing {}: {} DOFs × {} control points + t_f = {} variables, {} samples, ε = {}",
        args.project.display(),
        problem.dofs.len(),
        problem.control_points,
        problem.n_variables(),
        problem.n_samples,
        settings.epsilon
    );

    let progress = if std::io::stderr().is_terminal() {
        let bar = ProgressBar::new_spinner();
        bar.set_style(
            ProgressStyle::with_template("{spinner} {elapsed} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        Some(bar)
    } else {
        None
    };
    let on_iterate = {
        let progress = progress.clone();
        let epsilon = settings.epsilon;
        let start = Instant::now();
        move |p: &RepairProgress| {
            let line = format!(
                "iteration {:4}  max K {:14.6}  (ε = {epsilon})  {:7.2} s",
                p.iteration,
                p.max_k,
                start.elapsed().as_secs_f64()
            );
            match &progress {
                Some(bar) => {
                    bar.set_message(line);
                    bar.tick();
                }
                None => eprintln!("{line}"),
            }
        }
    };
    let result = repair(
        &problem,
        &motion,
        &settings,
        Arc::new(AtomicBool::new(false)),
        on_iterate,
    );
    if let Some(bar) = &progress {
        bar.finish_and_clear();
    }
    let result = result?;

    let report = RunReport::from_repair(&result);
    let mut out = project;
    out.set_motion(&result.motion)?;
    out.set_planted(&problem.planted);
    out.results = Some(report.clone());
    out.rebase_model(&base_dir(&args.project), &base_dir(&args.out));
    out.save(&args.out)?;
    if let Some(path) = &args.report {
        write_report(path, &report)?;
    }
    let summary = format!(
        "max K {:.6} → {:.6} in {} iterations ({:.2} s, {}), t_f = {:.4} s; wrote {}{}",
        report.initial_max_k,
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
            "infeasible: best max K = {} (ε = {}); the best motion found is in {}",
            report.final_max_k,
            report.epsilon,
            args.out.display()
        );
        Ok(ExitCode::from(EXIT_INFEASIBLE))
    }
}

fn write_report(path: &Path, report: &RunReport) -> Result<(), String> {
    let text = report
        .to_json_string()
        .map_err(|e| format!("{}: not written: {e}", path.display()))?;
    write_atomic(path, text.as_bytes()).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}
