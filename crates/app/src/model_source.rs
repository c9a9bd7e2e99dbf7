//! Where a command's model comes from: an `.osim` file, a Sinew model (`.json`), or the default.

use std::path::Path;

use sinew_core::Model;
use sinew_core::default_model::default_model;
use sinew_core::osim::load_osim;

/// Loads the model at `path`, or the default 17-segment model when `path` is `None`.
pub fn load_model(path: Option<&Path>) -> Result<Model, String> {
    let Some(path) = path else {
        return Ok(default_model());
    };
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("osim") | Some("xml") => load_osim(path).map_err(|e| e.to_string()),
        Some("json") => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
            Model::from_json_str(&text, &path.display().to_string()).map_err(|e| e.to_string())
        }
        _ => Err(format!(
            "{}: unknown model format (expected an OpenSim .osim or a Sinew model .json)",
            path.display()
        )),
    }
}
