//! A project loaded for a solver command: its model, the command's strength edits, and the
//! solver settings given as options, checked with errors that name the option.

use std::path::Path;

use sinew_core::Model;
use sinew_optim::project::Project;

use super::at_rest_arg::AtRestArg;
use super::muscle_edit_args::MuscleEditArgs;

/// Solver settings given on the command line (each overrides the project's own).
#[derive(Clone, Copy, Debug, Default)]
pub struct SolverOverrides {
    /// `--samples`: solver.n_samples.
    pub samples: Option<usize>,
    /// `--epsilon`: solver.epsilon.
    pub epsilon: Option<f64>,
    /// `--max-iterations`, stored as solver.max_iterations.
    pub max_iterations: Option<u64>,
    /// `--at-rest`: the project's at_rest.
    pub at_rest: Option<AtRestArg>,
    /// `--planted-tolerance`: solver.planted_tolerance.
    pub planted_tolerance: Option<f64>,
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
    if let Some(n) = overrides.samples {
        project.solver.n_samples = n;
    }
    if let Some(e) = overrides.epsilon {
        project.solver.epsilon = e;
    }
    if let Some(n) = overrides.max_iterations {
        project.solver.max_iterations = n;
    }
    if let Some(t) = overrides.planted_tolerance {
        project.solver.planted_tolerance = t;
    }
    if let Some(rest) = overrides.at_rest {
        project.at_rest = rest.conditions();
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
