//! `sinew import`: a project from an OpenSim coordinate table (`.mot`/`.sto`): the model's
//! independent coordinates as DOFs, N keyframes at evenly spaced times (linear interpolation
//! between frames), the spline fitted to them, t_f the motion's duration, one stance throughout.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use sinew_core::coordinate_table::AngleUnits;
use sinew_core::storage::Storage;
use sinew_optim::contact::Stance;
use sinew_optim::motion_io::{ImportSettings, MAX_IMPORT_CONTROL_POINTS, project_from_storage};
use sinew_optim::project::{DEFAULT_MODEL_REF, base_dir};

use super::Angles;
use super::export::extension;
use crate::model_source::load_model;

/// The stance of the imported project's contact schedule.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum StanceArg {
    /// Left foot only.
    Left,
    /// Right foot only.
    Right,
    /// Both feet.
    Both,
    /// No foot (flight).
    None,
}

/// `sinew import …`
#[derive(Args, Debug)]
pub struct ImportArgs {
    /// The motion to import: OpenSim coordinates (.mot or .sto).
    pub input: PathBuf,
    /// Where to write the project (`*.sinew.json`).
    #[arg(long)]
    pub out: PathBuf,
    /// Model file (.osim or Sinew .json); the default 17-segment model if omitted.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// How to read the motion's angles.
    #[arg(long, value_enum, default_value = "header")]
    pub angles: Angles,
    /// Number of keyframes (≥ 2), taken at evenly spaced times from the first to the last frame.
    #[arg(long, default_value_t = 2)]
    pub keyframes: usize,
    /// Control points per DOF of the fitted spline (≥ 4, ≥ --keyframes).
    #[arg(long, default_value_t = 6)]
    pub control_points: usize,
    /// Which feet support the body throughout (the contact schedule is constant).
    #[arg(long, value_enum, default_value = "both")]
    pub stance: StanceArg,
}

/// Runs the import.
pub fn run(args: ImportArgs) -> Result<(), String> {
    let input = &args.input;
    match extension(input).as_deref() {
        Some("mot") | Some("sto") => {}
        Some(e @ ("gltf" | "glb" | "vrm")) => {
            return Err(format!("{}: glTF import (.{e}) is not available yet", input.display()));
        }
        Some("bvh") => return Err(format!("{}: BVH import is not available yet", input.display())),
        other => {
            return Err(format!(
                "{}: unknown motion format{}: import reads OpenSim .mot or .sto",
                input.display(),
                other.map(|e| format!(" (.{e})")).unwrap_or_default()
            ));
        }
    }
    // The settings first, naming the option.
    if args.keyframes < 2 {
        return Err(format!(
            "--keyframes {}: at least 2 are needed (the first and last frames, at u = 0 and u = 1)",
            args.keyframes
        ));
    }
    if !(4..=MAX_IMPORT_CONTROL_POINTS).contains(&args.control_points) {
        return Err(format!(
            "--control-points {}: a cubic spline needs at least 4 (and this import fits at most {MAX_IMPORT_CONTROL_POINTS})",
            args.control_points
        ));
    }
    if args.keyframes > args.control_points {
        return Err(format!(
            "--keyframes {}: more keyframes than control points per DOF ({}); raise --control-points",
            args.keyframes, args.control_points
        ));
    }
    let model = load_model(args.model.as_deref())?;
    let (table, warnings) = Storage::read_with_warnings(input).map_err(|e| e.to_string())?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    let settings = ImportSettings {
        units: match args.angles {
            Angles::Header => AngleUnits::FromHeader,
            Angles::Degrees => AngleUnits::Degrees,
            Angles::Radians => AngleUnits::Radians,
        },
        keyframes: args.keyframes,
        control_points: args.control_points,
        stance: match args.stance {
            StanceArg::Left => Stance::Left,
            StanceArg::Right => Stance::Right,
            StanceArg::Both => Stance::Both,
            StanceArg::None => Stance::None,
        },
        model_ref: match &args.model {
            Some(p) => p.to_string_lossy().into_owned(),
            None => DEFAULT_MODEL_REF.into(),
        },
    };
    let imported = project_from_storage(&model, &table, &settings)?;
    if !imported.unmatched_columns.is_empty() {
        eprintln!(
            "note: {} column(s) of {} name no coordinate of the model and are ignored: {}",
            imported.unmatched_columns.len(),
            input.display(),
            imported.unmatched_columns.join(", ")
        );
    }
    if !imported.missing.is_empty() {
        eprintln!(
            "note: coordinates not in the motion keep their defaults: {}",
            imported.missing.join(", ")
        );
    }
    let mut project = imported.project;
    // The model path was given relative to the working directory; the project resolves it
    // relative to its own directory.
    project.rebase_model(std::path::Path::new("."), &base_dir(&args.out));
    project.save(&args.out)?;
    eprintln!(
        "wrote {}: {} frames over {} s ({}), {} DOFs, {} keyframes, {} control points, n_s = {}",
        args.out.display(),
        imported.frames,
        project.spline.t_f,
        if imported.degrees { "degrees" } else { "radians" },
        project.dofs.len(),
        project.keyframes.len(),
        project.spline.control_points,
        project.solver.n_samples
    );
    Ok(())
}
