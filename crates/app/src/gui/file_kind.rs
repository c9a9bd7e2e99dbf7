//! What the app does with a file: the four file commands (open, save as, import, export), their
//! dialog titles and extensions, and which command a dropped file gets from its name.

use std::path::Path;

/// A file command that needs a path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// Open a project (`*.sinew.json`).
    Open,
    /// Save the project under a new name.
    SaveAs,
    /// Import a motion as a new project (glTF, BVH, OpenSim coordinates).
    Import,
    /// Export the motion (glTF, OpenSim coordinates).
    Export,
}

/// Extensions a project file may have (`x.sinew.json` ends in `json`).
pub const PROJECT_EXTENSIONS: &[&str] = &["json"];
/// What `sinew import` reads.
pub const IMPORT_EXTENSIONS: &[&str] = &["gltf", "glb", "vrm", "bvh", "mot", "sto"];
/// What `sinew export` writes.
pub const EXPORT_EXTENSIONS: &[&str] = &["gltf", "glb", "mot", "sto"];

impl Purpose {
    /// The dialog's title.
    pub fn title(self) -> &'static str {
        match self {
            Purpose::Open => "Open project",
            Purpose::SaveAs => "Save project as",
            Purpose::Import => "Import motion",
            Purpose::Export => "Export motion",
        }
    }

    /// The extensions offered, and their name in the dialog's filter.
    pub fn filter(self) -> (&'static str, &'static [&'static str]) {
        match self {
            Purpose::Open | Purpose::SaveAs => ("Sinew project (*.sinew.json)", PROJECT_EXTENSIONS),
            Purpose::Import => ("glTF, VRM, BVH, OpenSim .mot/.sto", IMPORT_EXTENSIONS),
            Purpose::Export => ("glTF, OpenSim .mot/.sto", EXPORT_EXTENSIONS),
        }
    }

    /// Whether the path names a file that is about to be written.
    pub fn writes(self) -> bool {
        matches!(self, Purpose::SaveAs | Purpose::Export)
    }
}

/// The lower-case extension of `path`.
pub fn extension(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase)
}

/// What a file dropped onto the window is for: a project opens, a motion is imported; anything
/// else is refused (None).
pub fn dropped_purpose(path: &Path) -> Option<Purpose> {
    let ext = extension(path)?;
    if PROJECT_EXTENSIONS.contains(&ext.as_str()) {
        Some(Purpose::Open)
    } else if IMPORT_EXTENSIONS.contains(&ext.as_str()) {
        Some(Purpose::Import)
    } else {
        None
    }
}

/// `path`, with `.sinew.json` added when a project is saved under a name without `.json`.
pub fn project_path_for_save(path: &Path) -> std::path::PathBuf {
    if extension(path).as_deref() == Some("json") {
        path.to_path_buf()
    } else {
        let mut name = path.as_os_str().to_os_string();
        name.push(".sinew.json");
        name.into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dropped_files_open_or_import_by_extension() {
        assert_eq!(dropped_purpose(Path::new("/a/kick.sinew.json")), Some(Purpose::Open));
        assert_eq!(dropped_purpose(Path::new("walk.MOT")), Some(Purpose::Import));
        assert_eq!(dropped_purpose(Path::new("fox.glb")), Some(Purpose::Import));
        assert_eq!(dropped_purpose(Path::new("a.bvh")), Some(Purpose::Import));
        assert_eq!(dropped_purpose(Path::new("picture.png")), None);
        assert_eq!(dropped_purpose(Path::new("README")), None);
        assert_eq!(project_path_for_save(Path::new("x")), Path::new("x.sinew.json"));
        assert_eq!(
            project_path_for_save(Path::new("x.sinew.json")),
            Path::new("x.sinew.json")
        );
    }
}
