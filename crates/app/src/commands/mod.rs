//! The subcommands and their arguments.

mod analyze_fiber;
mod analyze_muscles;
mod at_rest_arg;
mod export;
mod fatigue;
mod import;
mod inverse_dynamics;
mod model_convert;
mod model_info;
mod muscle_edit_args;
mod optimize;
mod project_overrides;
mod repair;
mod report;
mod save_loop;
mod static_optimization;

use std::path::PathBuf;

use clap::{Subcommand, ValueEnum};

pub use export::{ExportArgs, ExportOptions, export_motion, run as run_export};
pub use fatigue::{FatigueArgs, run as run_fatigue};
pub use import::{ImportArgs, import_with_defaults, run as run_import};
pub use inverse_dynamics::{IdArgs, run as run_id};
pub use optimize::{OptimizeArgs, run as run_optimize};
pub use repair::{RepairArgs, run as run_repair};
pub use report::{ReportArgs, run as run_report};
pub use save_loop::{SaveLoopArgs, run as run_save_loop};
pub use static_optimization::{SoArgs, run as run_so};

/// `sinew model …`
#[derive(Subcommand, Debug)]
pub enum ModelCommand {
    /// Print a model's segments, degrees of freedom (with ranges) and muscles (with parameters).
    Info {
        /// Model file (.osim or Sinew .json); the default 17-segment model if omitted.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Convert an OpenSim .osim model to Sinew's model format (.json).
    Convert {
        /// The .osim file to read.
        input: PathBuf,
        /// Where to write the Sinew model (.json).
        #[arg(long)]
        out: PathBuf,
        /// Build the paper's 17-segment body from a gait2392 leg model (rigid feet, upper body
        /// from de Leva 1996) instead of converting the model as it is.
        #[arg(long)]
        paper_body: bool,
    },
}

/// How angles in a motion file are read.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Angles {
    /// As the file's `inDegrees` header says.
    Header,
    /// Degrees, whatever the header says.
    Degrees,
    /// Radians, whatever the header says.
    Radians,
}

/// `sinew analyze …`
#[derive(Subcommand, Debug)]
pub enum AnalyzeCommand {
    /// Musculotendon lengths and moment arms along a motion: writes DIR/Length.sto and
    /// DIR/MomentArm_<coordinate>.sto (a column per muscle, 0 where it does not cross).
    Muscles {
        /// Model file (.osim or Sinew .json); the default 17-segment model if omitted.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Coordinates over time (.mot or .sto); coordinates it lacks keep their defaults.
        #[arg(long)]
        motion: PathBuf,
        /// Output directory (created if needed).
        #[arg(long)]
        out_dir: PathBuf,
        /// How to read the motion's angles.
        #[arg(long, value_enum, default_value = "header")]
        angles: Angles,
    },
    /// Hill musculotendon equilibrium along a motion (static unless --speeds): writes
    /// DIR/FiberLength.sto, PennationAngle.sto, TendonLength.sto, ActiveFiberForce.sto,
    /// PassiveFiberForce.sto, TendonForce.sto (at --activation) and MinForce.sto, MaxForce.sto
    /// (f^min at a = 0, f^max at a = 1), a column per muscle.
    Fiber {
        /// Model file (.osim or Sinew .json); the default 17-segment model if omitted.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Coordinates over time (.mot or .sto); coordinates it lacks keep their defaults.
        #[arg(long)]
        motion: PathBuf,
        /// Coordinate speeds at the motion's frames (.sto); sets the fibre velocity from each
        /// muscle's lengthening speed. Without it the fibres are static (v = 0).
        #[arg(long)]
        speeds: Option<PathBuf>,
        /// Activation for FiberLength … TendonForce, in [0, 1].
        #[arg(long, default_value_t = 1.0)]
        activation: f64,
        /// Output directory (created if needed).
        #[arg(long)]
        out_dir: PathBuf,
        /// How to read the motion's (and speeds') angles.
        #[arg(long, value_enum, default_value = "header")]
        angles: Angles,
    },
}

/// Runs a `model` subcommand.
pub fn run_model(c: ModelCommand) -> Result<(), String> {
    match c {
        ModelCommand::Info { model, json } => model_info::run(model.as_deref(), json),
        ModelCommand::Convert { input, out, paper_body } => model_convert::run(&input, &out, paper_body),
    }
}

/// Runs an `analyze` subcommand.
pub fn run_analyze(c: AnalyzeCommand) -> Result<(), String> {
    match c {
        AnalyzeCommand::Muscles {
            model,
            motion,
            out_dir,
            angles,
        } => analyze_muscles::run(model.as_deref(), &motion, &out_dir, angles),
        AnalyzeCommand::Fiber {
            model,
            motion,
            speeds,
            activation,
            out_dir,
            angles,
        } => analyze_fiber::run(
            model.as_deref(),
            &motion,
            speeds.as_deref(),
            activation,
            &out_dir,
            angles,
        ),
    }
}
