//! A project loaded for a solver command: its model, the command's strength edits, and the
//! solver settings given as options, checked with errors that name the option.

use std::path::Path;

use clap::Args;

use sinew_core::Model;
use sinew_optim::joint_limits::JointLimits;
use sinew_optim::project::Project;

use super::at_rest_arg::AtRestArg;
use super::muscle_edit_args::MuscleEditArgs;

/// The solver options `repair`, `optimize` and `fatigue` share (each overrides the project's own
/// setting); each command adds its own `--max-iterations`, which it applies differently.
#[derive(Args, Clone, Copy, Debug, Default)]
pub struct SolverArgs {
    /// Number of samples n_s (overrides the project's solver.n_samples).
    #[arg(long)]
    pub samples: Option<usize>,
    /// ε in N²·m²: the largest Kᵢ accepted as feasible (overrides solver.epsilon).
    #[arg(long)]
    pub epsilon: Option<f64>,
    /// How far (m) each coordinate of a planted sole vertex may drift from its planted place
    /// before K counts the drift (overrides solver.planted_tolerance; default 0.002).
    #[arg(long, value_name = "METRES")]
    pub planted_tolerance: Option<f64>,
    /// Which ends of the motion are at rest, every DOF's velocity zero there (overrides the
    /// project's at_rest; the solvers keep it).
    #[arg(long, value_enum)]
    pub at_rest: Option<AtRestArg>,
    /// Which joint limits bound the motion (overrides solver.joint_limits): the model's
    /// coordinate ranges, or those narrowed to a healthy adult's range of motion (AAOS).
    #[arg(long, value_enum)]
    pub joint_limits: Option<JointLimitsArg>,
}

/// `--joint-limits`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum JointLimitsArg {
    /// The model's coordinate ranges (gait2392's for the default model).
    Model,
    /// The model's ranges narrowed to the AAOS average normal ranges of motion (hip extension
    /// 30°, flexion 120°, knee 0–135° of flexion, ankle 20° dorsiflexion to 50° plantarflexion,
    /// lumbar 25° extension to 80° flexion, …).
    Anatomical,
}

impl JointLimitsArg {
    /// The limits.
    pub fn limits(self) -> JointLimits {
        match self {
            Self::Model => JointLimits::Model,
            Self::Anatomical => JointLimits::Anatomical,
        }
    }
}

/// Solver settings given on the command line (each overrides the project's own).
#[derive(Clone, Copy, Debug, Default)]
pub struct SolverOverrides {
    /// The shared options.
    pub solver: SolverArgs,
    /// `--max-iterations`, stored as solver.max_iterations.
    pub max_iterations: Option<u64>,
}

/// Loads `path` with its model, adds `edits` and applies `overrides`; a bad override is
/// reported as the option, not as a project field.
pub fn load_project(
    path: &Path,
    edits: &MuscleEditArgs,
    overrides: SolverOverrides,
) -> Result<(Project, Model), String> {
    let (mut project, model) = Project::load_with_model(path).map_err(|e| e.to_string())?;
    for note in edits.apply(&mut project, &model)? {
        eprintln!("{note}");
    }
    let solver = overrides.solver;
    if let Some(n) = solver.samples {
        project.solver.n_samples = n;
    }
    if let Some(e) = solver.epsilon {
        project.solver.epsilon = e;
    }
    if let Some(n) = overrides.max_iterations {
        project.solver.max_iterations = n;
    }
    if let Some(t) = solver.planted_tolerance {
        project.solver.planted_tolerance = t;
    }
    if let Some(rest) = solver.at_rest {
        project.at_rest = rest.conditions();
    }
    if let Some(limits) = solver.joint_limits {
        project.solver.joint_limits = limits.limits();
    }
    if let Err((field, message)) = project.check() {
        let option = match field.as_str() {
            "solver.n_samples" => "--samples",
            "solver.epsilon" => "--epsilon",
            "solver.max_iterations" => "--max-iterations",
            "at_rest" => "--at-rest",
            "solver.planted_tolerance" => "--planted-tolerance",
            _ => field.as_str(),
        };
        return Err(format!("{option}: {message}"));
    }
    Ok((project, model))
}
