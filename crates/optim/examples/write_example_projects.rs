//! Writes the shipped example projects from their code: `kick.sinew.json`,
//! `standup.sinew.json` and `gait.sinew.json` into the directory given (default
//! `assets/motions`).
//!
//! ```sh
//! cargo run -p sinew-optim --example write_example_projects -- assets/motions
//! ```

use std::path::PathBuf;

use sinew_optim::project::Project;

/// A shipped project's file name and the function that makes it.
type Example = (&'static str, fn() -> Result<Project, String>);

fn main() {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "assets/motions".into()));
    let projects: [Example; 3] = [
        ("kick.sinew.json", Project::kick),
        ("standup.sinew.json", Project::standup),
        ("gait.sinew.json", Project::gait),
    ];
    for (name, make) in projects {
        let path = dir.join(name);
        let written = make().and_then(|p| p.save(&path).map_err(|e| e.to_string()));
        match written {
            Ok(()) => println!("wrote {}", path.display()),
            Err(e) => {
                eprintln!("{}: {e}", path.display());
                std::process::exit(1);
            }
        }
    }
}
