//! `sinew model convert`: an `.osim` model to Sinew's JSON model format.

use std::path::Path;

use sinew_core::atomic_write::write_atomic;
use sinew_core::default_model::build_paper_body;
use sinew_core::osim::load_osim;

pub fn run(input: &Path, out: &Path, paper_body: bool) -> Result<(), String> {
    if out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
        != Some("json")
    {
        return Err(format!(
            "{}: the output must be a Sinew model file ending in .json",
            out.display()
        ));
    }
    let model = load_osim(input).map_err(|e| e.to_string())?;
    let model = if paper_body {
        build_paper_body(&model).map_err(|e| e.to_string())?
    } else {
        model
    };
    let json = model.to_json_string();
    write_atomic(out, json.as_bytes()).map_err(|e| format!("{}: cannot write: {e}", out.display()))?;
    eprintln!(
        "wrote {} ({} segments, {} coordinates, {} muscles, {:.3} kg)",
        out.display(),
        model.bodies.len(),
        model.coordinates.len(),
        model.muscles.len(),
        model.total_mass()
    );
    Ok(())
}
