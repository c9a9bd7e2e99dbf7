//! `sinew analyze muscles`: musculotendon lengths and moment arms along a motion, written as
//! OpenSim's MuscleAnalysis names them (`Length.sto`, `MomentArm_<coordinate>.sto`).

use std::path::Path;

use indicatif::{ProgressBar, ProgressStyle};
use sinew_core::coordinate_table::{AngleUnits, coordinates_from_storage};
use sinew_core::storage::Storage;
use sinew_muscle::{GeometryPlan, MuscleGeometry};

use super::Angles;
use crate::model_source::load_model;

pub fn run(model: Option<&Path>, motion: &Path, out_dir: &Path, angles: Angles) -> Result<(), String> {
    let model = load_model(model)?;
    let plan = GeometryPlan::new(&model)?;
    let (table, warnings) = Storage::read_with_warnings(motion).map_err(|e| e.to_string())?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    let units = match angles {
        Angles::Header => AngleUnits::FromHeader,
        Angles::Degrees => AngleUnits::Degrees,
        Angles::Radians => AngleUnits::Radians,
    };
    let trajectory = coordinates_from_storage(&model, &table, units).map_err(|e| e.to_string())?;
    if !trajectory.unmatched_columns.is_empty() {
        eprintln!(
            "note: {} column(s) of {} name no coordinate of the model and are ignored: {}",
            trajectory.unmatched_columns.len(),
            motion.display(),
            trajectory.unmatched_columns.join(", ")
        );
    }
    if !trajectory.missing.is_empty() {
        let names: Vec<&str> = trajectory
            .missing
            .iter()
            .map(|&c| model.coordinates[c].name.as_str())
            .collect();
        eprintln!(
            "note: coordinates not in the motion keep their defaults: {}",
            names.join(", ")
        );
    }
    std::fs::create_dir_all(out_dir).map_err(|e| format!("{}: cannot create: {e}", out_dir.display()))?;

    let muscle_names: Vec<String> = model.muscles.iter().map(|m| m.name.clone()).collect();
    let coordinates = model.independent_coordinates();
    let mut lengths = Storage::new("Length", muscle_names.clone());
    let mut arms: Vec<Storage> = coordinates
        .iter()
        .map(|&c| Storage::new(format!("MomentArm_{}", model.coordinates[c].name), muscle_names.clone()))
        .collect();
    let mut geometry = MuscleGeometry::new(&model, &plan);
    let mut row = vec![0.0; model.muscles.len()];
    let progress = ProgressBar::new(trajectory.frames.len() as u64);
    progress.set_style(
        ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} frames")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    progress.set_message("muscle geometry");
    for (t, q) in trajectory.time.iter().zip(&trajectory.frames) {
        geometry.update(&model, &plan, q);
        lengths.push_row(*t, &geometry.lengths).map_err(|e| e.to_string())?;
        for (k, &c) in coordinates.iter().enumerate() {
            for (m, r) in row.iter_mut().enumerate() {
                *r = geometry.moment_arm(&plan, m, c);
            }
            arms[k].push_row(*t, &row).map_err(|e| e.to_string())?;
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    for table in std::iter::once(&lengths).chain(arms.iter()) {
        let mut table = table.clone();
        table.in_degrees = Some(false);
        let path = out_dir.join(format!("{}.sto", table.name));
        table.write(&path).map_err(|e| e.to_string())?;
    }
    eprintln!(
        "wrote Length.sto and {} MomentArm_*.sto files ({} frames, {} muscles) to {}",
        arms.len(),
        trajectory.frames.len(),
        model.muscles.len(),
        out_dir.display()
    );
    Ok(())
}
