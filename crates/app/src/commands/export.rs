//! `sinew export`: a project's motion sampled at a frame rate over [0, t_f] (t_f always included),
//! as an OpenSim coordinate table (`.mot`/`.sto`, every model coordinate in model order) or as
//! glTF 2.0 (`.gltf` with an embedded buffer, or `.glb`): the model's skeleton with the motion as
//! a LINEAR animation, a skinned body of boxes and the muscles as lines at the first frame (see
//! `sinew_core::gltf_export`).

use std::path::{Path, PathBuf};

use clap::Args;
use sinew_core::Model;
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

/// What an export writes besides the motion: the options of `sinew export`.
#[derive(Clone, Copy, Debug)]
pub struct ExportOptions {
    /// Frames per second.
    pub fps: f64,
    /// `.mot`/`.sto`: rotational coordinates in degrees.
    pub degrees: bool,
    /// glTF: the skinned body.
    pub body: bool,
    /// glTF: the muscle lines.
    pub muscles: bool,
}

impl Default for ExportOptions {
    fn default() -> Self {
        Self {
            fps: DEFAULT_FPS,
            degrees: false,
            body: true,
            muscles: true,
        }
    }
}

/// Checks the options against the output's format; returns whether it is glTF.
fn check_options(out: &Path, options: &ExportOptions) -> Result<bool, String> {
    let gltf = match extension(out).as_deref() {
        Some("mot") | Some("sto") => false,
        Some("gltf") | Some("glb") => true,
        other => {
            return Err(format!(
                "{}: unknown motion format{}: export writes OpenSim .mot or .sto, or glTF .gltf or .glb",
                out.display(),
                other.map(|e| format!(" (.{e})")).unwrap_or_default()
            ));
        }
    };
    if !(options.fps.is_finite() && options.fps > 0.0) {
        return Err(format!(
            "--fps: {} must be a positive number of frames per second",
            options.fps
        ));
    }
    if gltf && options.degrees {
        return Err("--degrees: glTF stores rotations as quaternions; the option is for .mot/.sto".into());
    }
    let all_of_it = options.body && options.muscles;
    if !gltf && !all_of_it {
        return Err("--no-body and --no-muscles are for glTF (.gltf/.glb) exports".into());
    }
    Ok(gltf)
}

/// Exports `project`'s spline motion on `model` to `out` (the format from its extension), written
/// atomically; returns what was written, in words (`wrote OUT: …`). `source` names the project in
/// errors. Shared by `sinew export` and the desktop app.
pub fn export_motion(
    project: &Project,
    model: &Model,
    source: &str,
    out: &Path,
    options: &ExportOptions,
) -> Result<String, String> {
    let gltf = check_options(out, options)?;
    if gltf {
        let (times, frames) = sample_coordinates(project, model, options.fps).map_err(|e| format!("{source}: {e}"))?;
        let gltf_options = GltfExportOptions {
            body_mesh: options.body,
            muscles: options.muscles,
        };
        let summary = write_gltf(out, model, &times, &frames, &gltf_options).map_err(|e| e.to_string())?;
        return Ok(format!(
            "wrote {}: {} frames over {} s at {} fps, {} bodies ({} with animated translation), {} muscles, {} bytes",
            out.display(),
            summary.frames,
            project.spline.t_f,
            options.fps,
            summary.bodies,
            summary.animated_translations,
            summary.muscles,
            summary.bytes
        ));
    }
    let table = export_storage(project, model, options.fps, options.degrees).map_err(|e| format!("{source}: {e}"))?;
    table.write(out).map_err(|e| e.to_string())?;
    Ok(format!(
        "wrote {}: {} frames over {} s at {} fps, {} coordinates in {}",
        out.display(),
        table.n_rows(),
        project.spline.t_f,
        options.fps,
        table.labels.len(),
        if options.degrees { "degrees" } else { "radians" }
    ))
}

/// Runs the export.
pub fn run(args: ExportArgs) -> Result<(), String> {
    let options = ExportOptions {
        fps: args.fps,
        degrees: args.degrees,
        body: !args.no_body,
        muscles: !args.no_muscles,
    };
    // The options first (naming the option), then the project.
    check_options(&args.out, &options)?;
    let (project, model) = Project::load_with_model(&args.project).map_err(|e| e.to_string())?;
    let written = export_motion(
        &project,
        &model,
        &args.project.display().to_string(),
        &args.out,
        &options,
    )?;
    eprintln!("{written}");
    Ok(())
}
