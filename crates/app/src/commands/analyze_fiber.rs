//! `sinew analyze fiber`: the Hill musculotendon of every muscle along a motion (paper §4,
//! eqs 1–7). One `.sto` per quantity with a column per muscle, named as OpenSim's
//! MuscleAnalysis names them where it has them — `FiberLength.sto`, `PennationAngle.sto`,
//! `TendonLength.sto`, `ActiveFiberForce.sto`, `PassiveFiberForce.sto`, `TendonForce.sto` (at the
//! given activation) — and Sinew's `MinForce.sto` (f^min, a = 0) and `MaxForce.sto` (f^max,
//! a = 1).
//!
//! Fibre velocity: static (v^m = 0, as OpenSim's `equilibrateMuscles` with zero speeds) unless
//! `--speeds` gives coordinate speeds. Then each muscle's lengthening speed
//! `v^mt = −Σ r_c q̇_c` (moment arms from the geometry, coupled coordinates' speeds by the chain
//! rule) sets the fibre velocity as if the tendon were rigid in rate: the fibre's projection on
//! the tendon moves with the musculotendon, so with constant-thickness pennation
//! `v^m = v^mt cos α` (solved together with eq 6). Each frame is independent; the paper's
//! finite difference (eq 5) with l^m_prev from a solved force is the library's forward
//! repetition (`ForceLimits::accept_forces`), which needs the force-sharing step.

use std::path::Path;

use indicatif::{ProgressBar, ProgressStyle};
use sinew_core::Model;
use sinew_core::coordinate_table::{AngleUnits, coordinates_from_storage};
use sinew_core::model::MotionType;
use sinew_core::storage::Storage;
use sinew_muscle::{GeometryPlan, HillModel, MuscleGeometry, Status, Velocity};

use super::Angles;
use crate::model_source::load_model;

/// The output tables, in the order written.
const OUTPUTS: [&str; 8] = [
    "FiberLength",
    "PennationAngle",
    "TendonLength",
    "ActiveFiberForce",
    "PassiveFiberForce",
    "TendonForce",
    "MinForce",
    "MaxForce",
];

fn units(angles: Angles) -> AngleUnits {
    match angles {
        Angles::Header => AngleUnits::FromHeader,
        Angles::Degrees => AngleUnits::Degrees,
        Angles::Radians => AngleUnits::Radians,
    }
}

/// The coordinate a speed column names: the bare coordinate name or an OpenSim state path
/// `/…/<coordinate>/speed`.
fn speed_coordinate(model: &Model, label: &str) -> Option<usize> {
    if let Some(c) = model.coordinate_index(label) {
        return Some(c);
    }
    let parts: Vec<&str> = label.split('/').filter(|s| !s.is_empty()).collect();
    match parts.as_slice() {
        [.., name, "speed"] => model.coordinate_index(name),
        _ => None,
    }
}

/// Coordinate speeds per frame (rad/s, m/s): columns not in the file are 0; coupled coordinates
/// follow their independent coordinate by the chain rule.
fn read_speeds(
    model: &Model,
    path: &Path,
    angles: Angles,
    time: &[f64],
    frames: &[Vec<f64>],
) -> Result<Vec<Vec<f64>>, String> {
    let (table, warnings) = Storage::read_with_warnings(path).map_err(|e| e.to_string())?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    let degrees = match units(angles) {
        AngleUnits::Degrees => true,
        AngleUnits::Radians => false,
        AngleUnits::FromHeader => table.in_degrees.unwrap_or(false),
    };
    if table.n_rows() != time.len() {
        return Err(format!(
            "{}: has {} rows but the motion has {} frames; speeds must be given at the motion's frames",
            path.display(),
            table.n_rows(),
            time.len()
        ));
    }
    let columns: Vec<(usize, usize)> = table
        .labels
        .iter()
        .enumerate()
        .filter_map(|(k, l)| speed_coordinate(model, l).map(|c| (k, c)))
        .collect();
    if columns.is_empty() {
        return Err(format!("{}: no column names a coordinate of the model", path.display()));
    }
    let mut out = Vec::with_capacity(time.len());
    for (row, q) in frames.iter().enumerate() {
        if (table.time[row] - time[row]).abs() > 1e-6 {
            return Err(format!(
                "{}: row {} is at t = {} but the motion's frame is at t = {}",
                path.display(),
                row + 1,
                table.time[row],
                time[row]
            ));
        }
        let mut u = vec![0.0; model.coordinates.len()];
        for &(k, c) in &columns {
            let v = table.value(row, k);
            if !v.is_finite() {
                return Err(format!(
                    "{}: column '{}' row {}: {v} is not a finite number",
                    path.display(),
                    table.labels[k],
                    row + 1
                ));
            }
            let angle = model.coordinates[c].motion_type == MotionType::Rotational;
            u[c] = if angle && degrees { v.to_radians() } else { v };
        }
        for cp in &model.couplers {
            let (_, slope, _) = cp.function.evaluate(q[cp.independent]);
            u[cp.dependent] = cp.scale * slope * u[cp.independent];
        }
        out.push(u);
    }
    Ok(out)
}

pub fn run(
    model: Option<&Path>,
    motion: &Path,
    speeds: Option<&Path>,
    activation: f64,
    out_dir: &Path,
    angles: Angles,
) -> Result<(), String> {
    if !(activation.is_finite() && (0.0..=1.0).contains(&activation)) {
        return Err(format!("--activation {activation} must lie in [0, 1]"));
    }
    let model = load_model(model)?;
    let plan = GeometryPlan::new(&model)?;
    let hill = HillModel::new(&model).map_err(|e| e.to_string())?;
    for mt in &hill.muscles {
        if mt.curve_source == sinew_muscle::CurveSource::ThelenForMillard {
            eprintln!(
                "note: Millard2012 curves are not implemented; its muscles use Thelen 2003 curves with the Thelen defaults"
            );
            break;
        }
    }
    let (table, warnings) = Storage::read_with_warnings(motion).map_err(|e| e.to_string())?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    let trajectory = coordinates_from_storage(&model, &table, units(angles)).map_err(|e| e.to_string())?;
    if !trajectory.unmatched_columns.is_empty() {
        eprintln!(
            "note: {} column(s) of {} name no coordinate of the model and are ignored: {}",
            trajectory.unmatched_columns.len(),
            motion.display(),
            trajectory.unmatched_columns.join(", ")
        );
    }
    let speeds = match speeds {
        Some(p) => Some(read_speeds(&model, p, angles, &trajectory.time, &trajectory.frames)?),
        None => None,
    };
    std::fs::create_dir_all(out_dir).map_err(|e| format!("{}: cannot create: {e}", out_dir.display()))?;

    let names: Vec<String> = model.muscles.iter().map(|m| m.name.clone()).collect();
    let mut tables: Vec<Storage> = OUTPUTS.iter().map(|n| Storage::new(*n, names.clone())).collect();
    let n = model.muscles.len();
    let mut rows = vec![vec![0.0; n]; OUTPUTS.len()];
    let mut geometry = MuscleGeometry::new(&model, &plan);
    let mut clamped = 0usize;
    let progress = ProgressBar::new(trajectory.frames.len() as u64);
    progress.set_style(
        ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} frames")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    progress.set_message("fibre equilibrium");
    for (i, (t, q)) in trajectory.time.iter().zip(&trajectory.frames).enumerate() {
        geometry.update(&model, &plan, q);
        for (m, mt) in hill.muscles.iter().enumerate() {
            let velocity = match &speeds {
                Some(u) => Velocity::Musculotendon(geometry.lengthening_speed(&plan, m, &u[i])),
                None => Velocity::Static,
            };
            let l_mt = geometry.lengths[m];
            let at = |e: sinew_muscle::HillError| format!("t = {t}: {e}");
            let s = mt.equilibrium(l_mt, activation, velocity, 1.0).map_err(at)?;
            let (lo, hi) = mt.force_limits(l_mt, velocity, 1.0).map_err(at)?;
            for st in [&s, &lo, &hi] {
                if st.status == Status::FiberAtMinimumLength {
                    clamped += 1;
                }
            }
            let values = [
                s.fiber_length,
                s.pennation_angle,
                s.tendon_length,
                s.active_fiber_force,
                s.passive_fiber_force,
                s.tendon_force,
                lo.tendon_force,
                hi.tendon_force,
            ];
            for (row, v) in rows.iter_mut().zip(values) {
                row[m] = v;
            }
        }
        for (table, row) in tables.iter_mut().zip(&rows) {
            table.push_row(*t, row).map_err(|e| e.to_string())?;
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    if clamped > 0 {
        eprintln!(
            "note: {clamped} solution(s) have no equilibrium above the minimum fibre length; those fibres are \
             clamped at it and carry the tendon's force"
        );
    }
    for table in &mut tables {
        table.in_degrees = Some(false);
        let path = out_dir.join(format!("{}.sto", table.name));
        table.write(&path).map_err(|e| e.to_string())?;
    }
    eprintln!(
        "wrote {} ({} frames, {} muscles, activation {activation}, {}) to {}",
        OUTPUTS.map(|o| format!("{o}.sto")).join(", "),
        trajectory.frames.len(),
        n,
        if speeds.is_some() {
            "fibre velocity from --speeds"
        } else {
            "static"
        },
        out_dir.display()
    );
    Ok(())
}
