//! `sinew export`: a project's motion sampled at a frame rate over [0, t_f] (t_f always included),
//! as an OpenSim coordinate table (`.mot`/`.sto`, every model coordinate in model order) or as
//! glTF 2.0 (`.gltf` with an embedded buffer, or `.glb`): the model's skeleton with the motion as
//! a LINEAR animation, a skinned body of boxes and the muscles as lines at the first frame (see
//! `sinew_core::gltf_export`).

use std::path::{Path, PathBuf};

use clap::Args;
use sinew_core::gltf_export::{GltfExportOptions, write_gltf};
use sinew_optim::motion_io::{DEFAULT_FPS, export_storage, sample_coordinates};
use sinew_optim::project::Project;

/// `sinew export …`
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The project whose spline motion is exported (`*.sinew.json`).
    pub project: PathBuf,
    /// Where to write the motion: `.mot` or `.sto` (OpenSim coordinates), `.gltf` or `.glb` (glTF 2.0).
    #[arg(long)]
    pub out: PathBuf,
    /// Frames per second (t = t_f is always included as the last frame).
    #[arg(long, default_value_t = DEFAULT_FPS)]
    pub fps: f64,
    /// Write rotational coordinates in degrees (inDegrees=yes); radians otherwise (.mot/.sto only).
    #[arg(long)]
    pub degrees: bool,
    /// glTF: leave out the skinned body (the skeleton and its animation only).
    #[arg(long)]
    pub no_body: bool,
    /// glTF: leave out the muscle lines.
    #[arg(long)]
    pub no_muscles: bool,
}

/// The lower-case extension of `path`.
pub(crate) fn extension(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase)
}

/// Runs the export.
pub fn run(args: ExportArgs) -> Result<(), String> {
    let gltf = match extension(&args.out).as_deref() {
        Some("mot") | Some("sto") => false,
        Some("gltf") | Some("glb") => true,
        other => {
            return Err(format!(
                "{}: unknown motion format{}: export writes OpenSim .mot or .sto, or glTF .gltf or .glb",
                args.out.display(),
                other.map(|e| format!(" (.{e})")).unwrap_or_default()
            ));
        }
    };
    if !(args.fps.is_finite() && args.fps > 0.0) {
        return Err(format!(
            "--fps: {} must be a positive number of frames per second",
            args.fps
        ));
    }
    if gltf && args.degrees {
        return Err("--degrees: glTF stores rotations as quaternions; the option is for .mot/.sto".into());
    }
    if !gltf && (args.no_body || args.no_muscles) {
        return Err("--no-body and --no-muscles are for glTF (.gltf/.glb) exports".into());
    }
    let (project, model) = Project::load_with_model(&args.project).map_err(|e| e.to_string())?;
    if gltf {
        let (times, frames) =
            sample_coordinates(&project, &model, args.fps).map_err(|e| format!("{}: {e}", args.project.display()))?;
        let options = GltfExportOptions {
            body_mesh: !args.no_body,
            muscles: !args.no_muscles,
        };
        let summary = write_gltf(&args.out, &model, &times, &frames, &options).map_err(|e| e.to_string())?;
        eprintln!(
            "wrote {}: {} frames over {} s at {} fps, {} bodies ({} with animated translation), {} muscles, {} bytes",
            args.out.display(),
            summary.frames,
            project.spline.t_f,
            args.fps,
            summary.bodies,
            summary.animated_translations,
            summary.muscles,
            summary.bytes
        );
        return Ok(());
    }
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
