//! `sinew`: the desktop app (with no command) and the command-line front end. Each subcommand
//! is a thin shell over the library.

mod commands;
mod contact_detection;
mod gui;
mod model_source;
mod report;

use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand};

/// Sinew: physiologically feasible human motion with a musculoskeletal body model
/// (Komura, Shinagawa & Kunii 2000). With no command, opens the desktop app on the kick example.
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
    /// the user's motion (its reference trajectory or keyframes) or the height objective while
    /// every Kᵢ stays ≤ ε (repairing the motion first when it is not yet feasible); writes the
    /// optimized project and a JSON report; exits with status 2, still writing both, when the
    /// result is infeasible.
    Optimize(commands::OptimizeArgs),
    /// The repeated motion with a tiring body (paper §9.1, fatigue model §6): performs the
    /// project's motion --repeat times, advancing every muscle's fatigue from its solved
    /// activations and retargetting each next repetition with the fatigued body (the project's
    /// problem again, started from the previous repetition's result; --cold-start starts each
    /// from the original motion); writes a per-repetition report, the fatigue time series and
    /// the last repetition's project; exits with status 2, still writing them, when a repetition
    /// ends infeasible.
    Fatigue(commands::FatigueArgs),
    /// Import a motion as a new project: OpenSim .mot/.sto coordinates, or a skeleton motion
    /// (BVH, glTF, GLB, VRM) mapped onto the model and fitted frame by frame; keyframes at
    /// evenly spaced times, t_f the motion's duration.
    Import(commands::ImportArgs),
    /// Export a project's motion as OpenSim coordinates (.mot/.sto), sampled at --fps.
    Export(commands::ExportArgs),
    /// Figures of a project's motion in --out-dir: joint angles against the user's motion, K per
    /// sample with ε, force/f^max of muscle groups, the ZMP path in the support polygon, fatigue
    /// over repetitions (with --fatigue), a glTF of the motion, and an index.md with the key
    /// numbers.
    Report(commands::ReportArgs),
    /// Saves a project over and over as the desktop app saves (for the crash test).
    #[command(hide = true)]
    SaveLoop(commands::SaveLoopArgs),
}

fn main() -> ExitCode {
    let started = Instant::now();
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
        Some(Command::Fatigue(a)) => match commands::run_fatigue(a) {
            Ok(code) => return code,
            Err(message) => Err(message),
        },
        Some(Command::Import(a)) => commands::run_import(a),
        Some(Command::Export(a)) => commands::run_export(a),
        Some(Command::Report(a)) => commands::run_report(a),
        Some(Command::SaveLoop(a)) => commands::run_save_loop(a),
        None => gui::run(started),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
