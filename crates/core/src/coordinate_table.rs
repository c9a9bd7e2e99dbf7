//! Coordinate trajectories from storage files: matches a `.mot`/`.sto` table's columns to a
//! model's coordinates, converts degrees, keeps defaults for missing coordinates, and catches a
//! header whose `inDegrees` contradicts the values.

use crate::error::{ModelError, ModelResult};
use crate::model::{Model, MotionType};
use crate::storage::Storage;

/// How to read the angles of a table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum AngleUnits {
    /// As the header's `inDegrees` says (radians when it says nothing).
    #[default]
    FromHeader,
    /// Degrees, whatever the header says.
    Degrees,
    /// Radians, whatever the header says.
    Radians,
}

/// Model coordinates at every frame of a table.
#[derive(Clone, Debug, PartialEq)]
pub struct CoordinateTrajectory {
    /// Frame times (s).
    pub time: Vec<f64>,
    /// One full model coordinate vector per frame (rad, m), couplers applied.
    pub frames: Vec<Vec<f64>>,
    /// Model coordinates the table does not have (kept at their defaults).
    pub missing: Vec<usize>,
    /// Table columns that match no model coordinate (ignored).
    pub unmatched_columns: Vec<String>,
    /// Whether angles were read as degrees.
    pub degrees: bool,
}

/// The coordinate a column label names: the bare name, or an OpenSim 4 state path such as
/// `/jointset/knee_r/knee_angle_r/value`. Speed columns (`…/speed`) name none.
fn coordinate_of_label(model: &Model, label: &str) -> Option<usize> {
    if let Some(i) = model.coordinate_index(label) {
        return Some(i);
    }
    let parts: Vec<&str> = label.split('/').filter(|s| !s.is_empty()).collect();
    match parts.as_slice() {
        [.., name, "value"] => model.coordinate_index(name),
        _ => None,
    }
}

/// Reads a table's coordinates. Errors name the file, line and column: a non-finite value in a
/// coordinate column, or a radian reading with an angle beyond 2π (the header's `inDegrees`
/// then contradicts the values; pass [`AngleUnits::Degrees`] to read them as degrees).
pub fn coordinates_from_storage(
    model: &Model,
    table: &Storage,
    units: AngleUnits,
) -> ModelResult<CoordinateTrajectory> {
    let degrees = match units {
        AngleUnits::Degrees => true,
        AngleUnits::Radians => false,
        AngleUnits::FromHeader => table.in_degrees.unwrap_or(false),
    };
    let source = table.source().to_string();
    let mut columns: Vec<(usize, usize)> = Vec::new(); // (table column, coordinate)
    let mut unmatched_columns = Vec::new();
    for (col, label) in table.labels.iter().enumerate() {
        match coordinate_of_label(model, label) {
            Some(c) => {
                if let Some(&(other, _)) = columns.iter().find(|(_, cc)| *cc == c) {
                    return Err(ModelError::at(
                        &source,
                        None,
                        format!(
                            "columns '{}' and '{label}' both give coordinate '{}'",
                            table.labels[other], model.coordinates[c].name
                        ),
                    ));
                }
                columns.push((col, c));
            }
            None => {
                if !label.ends_with("/speed") {
                    unmatched_columns.push(label.clone());
                }
            }
        }
    }
    let missing = (0..model.coordinates.len())
        .filter(|c| !columns.iter().any(|(_, cc)| cc == c) && !model.is_dependent(*c))
        .collect();
    let defaults = model.default_coordinates();
    let mut frames = Vec::with_capacity(table.n_rows());
    for row in 0..table.n_rows() {
        let mut q = defaults.clone();
        for &(col, c) in &columns {
            let v = table.value(row, col);
            let line = table.source_line_of_row(row);
            if !v.is_finite() {
                return Err(ModelError::at(
                    &source,
                    line,
                    format!("column '{}': value {v} is not a finite number", table.labels[col]),
                ));
            }
            let angle = model.coordinates[c].motion_type == MotionType::Rotational;
            q[c] = if angle && degrees {
                v.to_radians()
            } else {
                if angle && v.abs() > std::f64::consts::TAU {
                    return Err(ModelError::at(
                        &source,
                        line,
                        format!(
                            "column '{}' has {v}, beyond 2π for an angle in radians, but the file is read as radians ({}): the values look like degrees; read it as degrees (--angles degrees)",
                            table.labels[col],
                            match (units, table.in_degrees) {
                                (AngleUnits::Radians, _) => "as asked".to_string(),
                                (_, Some(false)) => "the header says inDegrees=no".to_string(),
                                _ => "the header has no inDegrees".to_string(),
                            }
                        ),
                    ));
                }
                v
            };
        }
        model.apply_couplers(&mut q);
        frames.push(q);
    }
    Ok(CoordinateTrajectory {
        time: table.time.clone(),
        frames,
        missing,
        unmatched_columns,
        degrees,
    })
}
