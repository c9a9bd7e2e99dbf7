//! Writes the paper's kick as a Sinew project (the shipped `assets/motions/kick.sinew.json` is
//! made this way): `cargo run -p sinew-optim --example write_kick_project -- OUT.sinew.json`.

use std::path::PathBuf;
use std::process::ExitCode;

use sinew_optim::project::Project;

fn main() -> ExitCode {
    let Some(out) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: write_kick_project OUT.sinew.json");
        return ExitCode::from(2);
    };
    match Project::kick().and_then(|p| p.save(&out).map_err(|e| e.to_string())) {
        Ok(()) => {
            eprintln!("wrote {}", out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
