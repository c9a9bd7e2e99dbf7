//! `sinew save-loop` (hidden, for the crash test): saves a project to `--out` over and over with
//! the desktop app's save (`gui::project_file::save_project`, atomic), alternating two versions
//! (the description ends in ` [save 0]` or ` [save 1]`), so that a test can kill it at any moment
//! and check that the file is always one whole version.

use std::path::PathBuf;

use clap::Args;
use sinew_optim::project::{Project, base_dir};

use crate::gui::project_file::save_project;

/// `sinew save-loop …`
#[derive(Args, Debug)]
pub struct SaveLoopArgs {
    /// The project to save (`*.sinew.json`).
    pub project: PathBuf,
    /// Where to save it.
    #[arg(long)]
    pub out: PathBuf,
    /// How many saves (until killed if omitted).
    #[arg(long)]
    pub times: Option<u64>,
}

/// The version written by save `k` (0 or 1): `project` with ` [save k]` after its description.
pub fn version(project: &Project, k: u64) -> Project {
    let mut p = project.clone();
    p.description = format!("{} [save {}]", p.description, k % 2);
    p
}

/// Runs the loop.
pub fn run(args: SaveLoopArgs) -> Result<(), String> {
    let (mut project, _) = Project::load_with_model(&args.project).map_err(|e| e.to_string())?;
    project.rebase_model(&base_dir(&args.project), &base_dir(&args.out));
    let versions = [version(&project, 0), version(&project, 1)];
    let mut k = 0u64;
    while args.times.is_none_or(|n| k < n) {
        save_project(&versions[(k % 2) as usize], &args.out)?;
        k += 1;
    }
    Ok(())
}
