//! Projects as files for the desktop app: opening one (a new [`AppState`]), importing a motion
//! as one (through `sinew import`'s code), the project text with the displayed motion, saving
//! it atomically, and the recovery copy. Errors are one line naming the file (and line and
//! field where the project error has them).

use std::path::{Path, PathBuf};
use std::time::Instant;

use sinew_core::atomic_write::write_atomic;
use sinew_optim::motion::SplineMotion;
use sinew_optim::project::{DEFAULT_MODEL_REF, Project, base_dir};

use super::app::AppState;

/// A project read from a file, ready to replace the app's.
pub struct Loaded {
    /// The new session.
    pub state: AppState,
    /// The file the project is saved to (None: not saved yet, e.g. an import).
    pub path: Option<PathBuf>,
    /// Whether the displayed motion is what the file holds (false for an import or a recovery).
    pub saved: bool,
    /// What happened, in words (for the status bar).
    pub note: String,
}

/// The folder of the model file `project` names from `base` (its file's folder), where the
/// model's bone meshes are looked for; None for the built-in model.
fn model_dir(project: &Project, base: &Path) -> Option<PathBuf> {
    if project.model == DEFAULT_MODEL_REF {
        return None;
    }
    base.join(&project.model).parent().map(Path::to_path_buf)
}

/// Opens the project at `path` (its model resolved next to it) as a new session.
pub fn open_project(path: &Path) -> Result<Loaded, String> {
    let start = Instant::now();
    let (project, model) = Project::load_with_model(path).map_err(|e| e.to_string())?;
    let source = path.display().to_string();
    let dir = model_dir(&project, &base_dir(path));
    let mut state = AppState::new(project, model, source.clone()).map_err(|e| format!("{source}: {e}"))?;
    state.model_dir = dir;
    Ok(Loaded {
        state,
        path: Some(path.to_path_buf()),
        saved: true,
        note: format!("Opened {source} ({:.0} ms).", start.elapsed().as_secs_f64() * 1e3),
    })
}

/// Imports the motion file at `path` with `sinew import`'s defaults as a new, unsaved session.
pub fn import_motion(path: &Path) -> Result<Loaded, String> {
    let start = Instant::now();
    let out = path.with_extension("sinew.json");
    let (project, summary) = crate::commands::import_with_defaults(path, &out)?;
    let model = project
        .resolve_model(&base_dir(&out))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let source = format!("{} (imported, not saved)", path.display());
    let dir = model_dir(&project, &base_dir(&out));
    let mut state = AppState::new(project, model, source).map_err(|e| format!("{}: {e}", path.display()))?;
    state.model_dir = dir;
    Ok(Loaded {
        state,
        path: None,
        saved: false,
        note: format!(
            "Imported {}: {summary} ({:.0} ms). Save it as a project to keep it.",
            path.display(),
            start.elapsed().as_secs_f64() * 1e3
        ),
    })
}

/// Opens a recovery copy as an unsaved session belonging to `project_path`.
pub fn recover(file: &Path, project_path: Option<&Path>) -> Result<Loaded, String> {
    let mut loaded = open_project(file)?;
    if let Some(p) = project_path {
        // Its model was made absolute for the copy; saved back, it resolves from there again.
        loaded.state.project.rebase_model(&base_dir(file), &base_dir(p));
        loaded.state.source = format!("{} (recovered, not saved)", p.display());
    } else {
        loaded.state.source = "recovered project (not saved)".to_string();
    }
    loaded.path = project_path.map(Path::to_path_buf);
    loaded.saved = false;
    loaded.note = format!(
        "Recovered the unsaved changes{}. Save to keep them.",
        project_path.map(|p| format!(" to {}", p.display())).unwrap_or_default()
    );
    Ok(loaded)
}

/// `project` with `motion` as its spline, its model path rebased from the directory of `from`
/// (the file it was read from; None: the working directory) to the directory of `to`.
pub fn project_for(
    project: &Project,
    motion: &SplineMotion,
    from: Option<&Path>,
    to: &Path,
) -> Result<Project, String> {
    let mut p = project.clone();
    p.set_motion(motion)?;
    let from_dir = from.map(base_dir).unwrap_or_else(|| PathBuf::from("."));
    p.rebase_model(&from_dir, &base_dir(to));
    Ok(p)
}

/// Writes `project` to `path` atomically; returns the bytes written. Temporary files that
/// killed writers left next to `path` are removed first ([`remove_stale_temps`]).
pub fn save_project(project: &Project, path: &Path) -> Result<usize, String> {
    remove_stale_temps(path);
    let text = project
        .to_json_string()
        .map_err(|e| format!("{}: not saved: {e}", path.display()))?;
    write_atomic(path, text.as_bytes()).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    Ok(text.len())
}

/// Longest part of a file name in `write_atomic`'s temporary names (as in sinew_core).
const MAX_NAME_IN_TEMP: usize = 128;

/// Removes the temporary files (`.NAME.tmp-PID-N`) that `write_atomic` calls for `path` left
/// behind when their process was killed mid-write: those of processes that no longer run
/// (Linux: no `/proc/PID`). Returns how many were removed; elsewhere it does nothing.
pub fn remove_stale_temps(path: &Path) -> usize {
    if !cfg!(target_os = "linux") {
        return 0;
    }
    let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return 0;
    };
    let mut cut = name.len().min(MAX_NAME_IN_TEMP);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    let prefix = format!(".{}.tmp-", &name[..cut]);
    let Ok(entries) = std::fs::read_dir(base_dir(path)) else {
        return 0;
    };
    let own = std::process::id();
    let mut removed = 0;
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix) else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        let alive = pid == own || Path::new("/proc").join(pid.to_string()).exists();
        if !alive && entry.file_type().is_ok_and(|t| t.is_file()) && std::fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}
