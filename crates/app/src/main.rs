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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Model(c)) => commands::run_model(c),
        Some(Command::Analyze(c)) => commands::run_analyze(c),
        Some(Command::Id(a)) => commands::run_id(a),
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
