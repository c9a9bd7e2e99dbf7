//! `sinew export`: a project's motion as an OpenSim coordinate table (`.mot`/`.sto`), sampled at
//! a frame rate over [0, t_f] (t_f always included), every model coordinate in model order.

use std::path::{Path, PathBuf};

use clap::Args;
use sinew_optim::motion_io::{DEFAULT_FPS, export_storage};
use sinew_optim::project::Project;

/// `sinew export …`
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The project whose spline motion is exported (`*.sinew.json`).
    pub project: PathBuf,
    /// Where to write the motion: `.mot` or `.sto` (OpenSim coordinates; glTF is not available yet).
    #[arg(long)]
    pub out: PathBuf,
    /// Frames per second (t = t_f is always included as the last frame).
    #[arg(long, default_value_t = DEFAULT_FPS)]
    pub fps: f64,
    /// Write rotational coordinates in degrees (inDegrees=yes); radians otherwise.
    #[arg(long)]
    pub degrees: bool,
}

/// The lower-case extension of `path`.
pub(crate) fn extension(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase)
}

/// Runs the export.
pub fn run(args: ExportArgs) -> Result<(), String> {
    match extension(&args.out).as_deref() {
        Some("mot") | Some("sto") => {}
        Some(e @ ("gltf" | "glb")) => {
            return Err(format!(
                "{}: glTF export is not available yet (.{e})",
                args.out.display()
            ));
        }
        other => {
            return Err(format!(
                "{}: unknown motion format{}: export writes OpenSim .mot or .sto",
                args.out.display(),
                other.map(|e| format!(" (.{e})")).unwrap_or_default()
            ));
        }
    }
    if !(args.fps.is_finite() && args.fps > 0.0) {
        return Err(format!(
            "--fps: {} must be a positive number of frames per second",
            args.fps
        ));
    }
    let (project, model) = Project::load_with_model(&args.project).map_err(|e| e.to_string())?;
    let table = export_storage(&project, &model, args.fps, args.degrees)
        .map_err(|e| format!("{}: {e}", args.project.display()))?;
    table.write(&args.out).map_err(|e| e.to_string())?;
    eprintln!(
        "wrote {}: {} frames over {} s at {} fps, {} coordinates in {}",
        args.out.display(),
        table.n_rows(),
        project.spline.t_f,
        args.fps,
        table.labels.len(),
        if args.degrees { "degrees" } else { "radians" }
    );
    Ok(())
}
