//! `sinew`: the command-line front end. Each subcommand is a thin shell over the library.

mod commands;
mod model_source;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Sinew: physiologically feasible human motion with a musculoskeletal body model
/// (Komura, Shinagawa & Kunii 2000).
#[derive(Parser, Debug)]
#[command(name = "sinew", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Inspect and convert models.
    #[command(subcommand)]
    Model(commands::ModelCommand),
    /// Analyses of a motion (OpenSim MuscleAnalysis-style outputs).
    #[command(subcommand)]
    Analyze(commands::AnalyzeCommand),
    /// Inverse dynamics along a motion (OpenSim InverseDynamicsTool semantics): generalized
    /// forces per frame, with external loads.
    Id(commands::IdArgs),
    /// Static optimization along a motion (OpenSim StaticOptimization with
    /// use_muscle_physiology=false): muscle activations minimizing Σ a², written as
    /// DIR/activation.sto and DIR/force.sto.
    So(commands::SoArgs),
    /// Feasibility repair of a project's motion (paper §7): drives max K to ε, writes the
    /// repaired project and a JSON report; exits with status 2, still writing both, when the
    /// motion stays infeasible.
    Repair(commands::RepairArgs),
    /// Spacetime optimization of a project's motion (paper §8): minimizes effort, closeness to
    /// the keyframes or the height objective while every Kᵢ stays ≤ ε (repairing the motion
    /// first when it is not yet feasible); writes the optimized project and a JSON report;
    /// exits with status 2, still writing both, when the result is infeasible.
    Optimize(commands::OptimizeArgs),
    /// Import a motion (OpenSim .mot/.sto coordinates) as a new project: keyframes at evenly
    /// spaced times, the spline fitted to them, t_f the motion's duration.
    Import(commands::ImportArgs),
    /// Export a project's motion as OpenSim coordinates (.mot/.sto), sampled at --fps.
    Export(commands::ExportArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Model(c)) => commands::run_model(c),
        Some(Command::Analyze(c)) => commands::run_analyze(c),
        Some(Command::Id(a)) => commands::run_id(a),
        Some(Command::So(a)) => commands::run_so(a),
        Some(Command::Repair(a)) => match commands::run_repair(a) {
            Ok(code) => return code,
            Err(message) => Err(message),
        },
        Some(Command::Optimize(a)) => match commands::run_optimize(a) {
            Ok(code) => return code,
            Err(message) => Err(message),
        },
        Some(Command::Import(a)) => commands::run_import(a),
        Some(Command::Export(a)) => commands::run_export(a),
        None => {
            eprintln!(
                "sinew: the desktop app is not part of this build yet; the command-line tools are.\n\
                 Run `sinew --help` for the commands."
            );
            Err("no command given".to_string())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
