//! `sinew id`: inverse dynamics along a motion, as OpenSim's InverseDynamicsTool does it.
//!
//! - Coordinates come from the motion (`.mot`/`.sto`, degrees converted as its header or
//!   `--angles` says; coordinates it lacks keep their defaults).
//! - Without `--speeds`/`--accelerations`, every coordinate is low-pass filtered (3rd-order
//!   Butterworth forward and backward after padding by half the length, 6 Hz unless `--lowpass`
//!   says otherwise; `--lowpass -1` or `0` turns it off) and differentiated through an
//!   interpolating natural quintic spline (see `sinew_core::signal`); the filtered coordinates
//!   are the ones used, as in OpenSim. Given both files, q, u and u̇ are used exactly as they are.
//! - External loads follow an OpenSim `ExternalLoads` `.xml` (see `sinew_core::external_loads`),
//!   interpolated linearly at each frame's time; loads expressed in bodies are placed with the
//!   frame's (filtered) coordinates.
//! - The output has one row per motion frame and a column per model coordinate, in model order:
//!   `<coordinate>_force` for translations, `<coordinate>_moment` otherwise (N, N·m).

use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use sinew_core::Model;
use sinew_core::coordinate_table::{AngleUnits, CoordinateTrajectory, coordinates_from_storage};
use sinew_core::external_loads::{BodyPose, ExternalLoads};
use sinew_core::kinematics::{KinematicsData, update_kinematics};
use sinew_core::model::MotionType;
use sinew_core::signal::{ButterworthLowpass, OPENSIM_FILTER_ORDER, smooth_and_differentiate, uniform_step};
use sinew_core::storage::Storage;
use sinew_dynamics::{DynamicsData, ExternalForce, MultibodyModel, rnea};

use super::Angles;
use crate::model_source::load_model;

/// The default low-pass cutoff for the coordinates (Hz), as in OpenSim's gait examples.
const DEFAULT_LOWPASS_HZ: f64 = 6.0;

/// Given speeds or accelerations whose size differs from the motion's finite differences by more
/// than this factor (either way) are taken to be in the wrong angle unit (degrees are 57.3×).
const UNIT_MISMATCH_FACTOR: f64 = 20.0;

/// Arguments of `sinew id`.
#[derive(Args, Debug)]
pub struct IdArgs {
    #[command(flatten)]
    pub input: IdInput,
    /// Where to write the generalized forces (.sto).
    #[arg(long)]
    pub out: PathBuf,
}

/// What inverse dynamics reads: the model, the motion and how to differentiate it, the loads
/// (shared with `sinew so`).
#[derive(Args, Debug)]
pub struct IdInput {
    /// Model file (.osim or Sinew .json); the default 17-segment model if omitted.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Coordinates over time (.mot or .sto); coordinates it lacks keep their defaults.
    #[arg(long)]
    pub motion: PathBuf,
    /// Generalized speeds (.sto), one column per coordinate (name, <name>_u or
    /// /jointset/<joint>/<name>/speed), same rows as the motion. Needs --accelerations.
    #[arg(long)]
    pub speeds: Option<PathBuf>,
    /// Generalized accelerations (.sto), one column per coordinate (name, <name>_udot or
    /// /jointset/<joint>/<name>/accel), same rows as the motion. Needs --speeds.
    #[arg(long)]
    pub accelerations: Option<PathBuf>,
    /// OpenSim ExternalLoads .xml (its <datafile> is read relative to it).
    #[arg(long)]
    pub external_loads: Option<PathBuf>,
    /// Low-pass cutoff (Hz) for the coordinates before differentiating them [default: 6];
    /// -1 or 0 turns filtering off. Unused with --speeds/--accelerations.
    #[arg(long, allow_hyphen_values = true, value_name = "HZ")]
    pub lowpass: Option<f64>,
    /// How to read angles in the motion, speeds and accelerations.
    #[arg(long, value_enum, default_value = "header")]
    pub angles: Angles,
}

pub(crate) fn angle_units(angles: Angles) -> AngleUnits {
    match angles {
        Angles::Header => AngleUnits::FromHeader,
        Angles::Degrees => AngleUnits::Degrees,
        Angles::Radians => AngleUnits::Radians,
    }
}

pub(crate) fn read_table(path: &Path) -> Result<Storage, String> {
    let (table, warnings) = Storage::read_with_warnings(path).map_err(|e| e.to_string())?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    Ok(table)
}

/// Which derivative a table holds.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Derivative {
    Speed,
    Acceleration,
}

impl Derivative {
    fn word(self) -> &'static str {
        match self {
            Derivative::Speed => "speeds",
            Derivative::Acceleration => "accelerations",
        }
    }
}

/// The coordinate a speed or acceleration column names.
fn coordinate_of_derivative_label(model: &Model, label: &str, kind: Derivative) -> Option<usize> {
    if let Some(c) = model.coordinate_index(label) {
        return Some(c);
    }
    let suffix = match kind {
        Derivative::Speed => "_u",
        Derivative::Acceleration => "_udot",
    };
    if let Some(c) = label.strip_suffix(suffix).and_then(|n| model.coordinate_index(n)) {
        return Some(c);
    }
    let leaf = match kind {
        Derivative::Speed => "speed",
        Derivative::Acceleration => "accel",
    };
    let parts: Vec<&str> = label.split('/').filter(|s| !s.is_empty()).collect();
    match parts.as_slice() {
        [.., name, last] if *last == leaf => model.coordinate_index(name),
        _ => None,
    }
}

/// Reads a speeds or accelerations table into one vector per motion frame (rad/s or rad/s², m/s
/// or m/s²), checking its rows against the motion's and its angle unit against the motion's
/// finite differences.
fn read_derivatives(
    model: &Model,
    path: &Path,
    kind: Derivative,
    units: AngleUnits,
    motion: &CoordinateTrajectory,
    motion_source: &str,
) -> Result<Vec<Vec<f64>>, String> {
    let table = read_table(path)?;
    let source = table.source().to_string();
    let mut columns: Vec<(usize, usize)> = Vec::new(); // (table column, coordinate)
    for (col, label) in table.labels.iter().enumerate() {
        if let Some(c) = coordinate_of_derivative_label(model, label, kind) {
            if let Some(&(other, _)) = columns.iter().find(|(_, cc)| *cc == c) {
                return Err(format!(
                    "{source}: columns '{}' and '{label}' both give the {} of coordinate '{}'",
                    table.labels[other],
                    kind.word(),
                    model.coordinates[c].name
                ));
            }
            columns.push((col, c));
        }
    }
    let lacking: Vec<&str> = (0..model.coordinates.len())
        .filter(|c| !columns.iter().any(|(_, cc)| cc == c) && !motion.missing.contains(c))
        .map(|c| model.coordinates[c].name.as_str())
        .collect();
    if !lacking.is_empty() {
        return Err(format!(
            "{source}: no {} column for coordinate(s) {} (expected columns named like the coordinates)",
            kind.word(),
            lacking.join(", ")
        ));
    }
    if table.n_rows() != motion.time.len() {
        return Err(format!(
            "{source}: {} rows, but the motion {motion_source} has {}; the {} must be given at the motion's frames",
            table.n_rows(),
            motion.time.len(),
            kind.word()
        ));
    }
    let degrees = match units {
        AngleUnits::Degrees => true,
        AngleUnits::Radians => false,
        AngleUnits::FromHeader => table.in_degrees.unwrap_or(false),
    };
    let line_of = |row: usize| {
        table
            .source_line_of_row(row)
            .map_or_else(|| source.clone(), |l| format!("{source}:{l}"))
    };
    let mut frames = vec![vec![0.0; model.coordinates.len()]; table.n_rows()];
    for (row, frame) in frames.iter_mut().enumerate() {
        let (t, tm) = (table.time[row], motion.time[row]);
        if (t - tm).abs() > 1e-6 * tm.abs().max(1.0) {
            return Err(format!(
                "{}: time {t} differs from the motion's frame {} at {tm}: the {} must be given at the motion's frames",
                line_of(row),
                row + 1,
                kind.word()
            ));
        }
        for &(col, c) in &columns {
            let v = table.value(row, col);
            if !v.is_finite() {
                return Err(format!(
                    "{}: column '{}': value {v} is not a finite number",
                    line_of(row),
                    table.labels[col]
                ));
            }
            let angle = model.coordinates[c].motion_type == MotionType::Rotational;
            frame[c] = if angle && degrees { v.to_radians() } else { v };
        }
    }
    check_angle_unit(model, &frames, kind, motion, &source, degrees)?;
    Ok(frames)
}

/// The counterpart of the motion's "beyond 2π" test for derivatives (which have no natural
/// bound): the root-mean-square of the rotational speeds (accelerations) against that of the
/// motion's first (second) finite differences. A factor of about 57 either way means the file's
/// angles were read in the wrong unit.
fn check_angle_unit(
    model: &Model,
    frames: &[Vec<f64>],
    kind: Derivative,
    motion: &CoordinateTrajectory,
    source: &str,
    degrees: bool,
) -> Result<(), String> {
    let n = motion.time.len();
    if n < 3 {
        return Ok(());
    }
    let rotational: Vec<usize> = (0..model.coordinates.len())
        .filter(|&c| model.coordinates[c].motion_type == MotionType::Rotational && !motion.missing.contains(&c))
        .collect();
    let (mut given, mut estimate, mut count) = (0.0, 0.0, 0usize);
    for (i, frame) in frames.iter().enumerate().take(n - 1).skip(1) {
        let (t0, t1, t2) = (motion.time[i - 1], motion.time[i], motion.time[i + 1]);
        let (h0, h1) = (t1 - t0, t2 - t1);
        if h0 <= 0.0 || h1 <= 0.0 {
            return Ok(());
        }
        for &c in &rotational {
            let (q0, q1, q2) = (motion.frames[i - 1][c], motion.frames[i][c], motion.frames[i + 1][c]);
            let fd = match kind {
                Derivative::Speed => (q2 - q0) / (h0 + h1),
                Derivative::Acceleration => 2.0 * ((q2 - q1) / h1 - (q1 - q0) / h0) / (h0 + h1),
            };
            given += frame[c] * frame[c];
            estimate += fd * fd;
            count += 1;
        }
    }
    if count == 0 || estimate <= 1e-12 * count as f64 || given <= 1e-12 * count as f64 {
        return Ok(());
    }
    let ratio = (given / estimate).sqrt();
    let read_as = if degrees { "degrees" } else { "radians" };
    if ratio > UNIT_MISMATCH_FACTOR {
        return Err(format!(
            "{source}: the rotational {} are {ratio:.0}× larger than the motion's finite differences when read as {read_as}: they look like degrees; read them as degrees (--angles degrees, or inDegrees=yes in the header)",
            kind.word()
        ));
    }
    if ratio < 1.0 / UNIT_MISMATCH_FACTOR {
        return Err(format!(
            "{source}: the rotational {} are {:.0}× smaller than the motion's finite differences when read as {read_as}: they look like radians; read them as radians (--angles radians, or inDegrees=no in the header)",
            kind.word(),
            1.0 / ratio
        ));
    }
    Ok(())
}

/// Filters (optionally) and differentiates every coordinate of the motion: (q, u, u̇) per frame.
type States = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

fn differentiate_motion(
    model: &Model,
    motion: &CoordinateTrajectory,
    table: &Storage,
    cutoff: Option<f64>,
) -> Result<States, String> {
    let source = table.source();
    let n = motion.time.len();
    let nc = model.coordinates.len();
    let filter = match cutoff {
        Some(fc) if n >= 2 => {
            let step = uniform_step(&motion.time).map_err(|(row, step, mean)| {
                let at = table
                    .source_line_of_row(row + 1)
                    .map_or_else(|| source.to_string(), |l| format!("{source}:{l}"));
                format!(
                    "{at}: time step {step} s differs from the mean step {mean} s: the low-pass filter needs uniformly sampled frames (resample the motion, or turn filtering off with --lowpass -1)"
                )
            })?;
            Some(ButterworthLowpass::new(OPENSIM_FILTER_ORDER, fc, step).map_err(|e| format!("{source}: {e}"))?)
        }
        _ => None,
    };
    let mut q = motion.frames.clone();
    let mut u = vec![vec![0.0; nc]; n];
    let mut udot = vec![vec![0.0; nc]; n];
    for c in 0..nc {
        let column: Vec<f64> = motion.frames.iter().map(|f| f[c]).collect();
        let d = smooth_and_differentiate(&motion.time, &column, filter.as_ref())
            .map_err(|e| format!("{source}: coordinate '{}': {e}", model.coordinates[c].name))?;
        for i in 0..n {
            q[i][c] = d.value[i];
            u[i][c] = d.first[i];
            udot[i][c] = d.second[i];
        }
    }
    Ok((q, u, udot))
}

/// A motion read for a model: the table, its coordinates, and the name of its source.
pub(crate) struct LoadedMotion {
    pub table: Storage,
    pub motion: CoordinateTrajectory,
    pub source: String,
}

/// Reads the motion's coordinates for `model`, with notes on unmatched and missing columns.
pub(crate) fn load_motion(model: &Model, path: &Path, units: AngleUnits) -> Result<LoadedMotion, String> {
    let table = read_table(path)?;
    let motion = coordinates_from_storage(model, &table, units).map_err(|e| e.to_string())?;
    let motion_source = table.source().to_string();
    if motion.time.is_empty() {
        return Err(format!("{motion_source}: the motion has no frames"));
    }
    if !motion.unmatched_columns.is_empty() {
        eprintln!(
            "note: {} column(s) of {motion_source} name no coordinate of the model and are ignored: {}",
            motion.unmatched_columns.len(),
            motion.unmatched_columns.join(", ")
        );
    }
    if !motion.missing.is_empty() {
        let names: Vec<&str> = motion
            .missing
            .iter()
            .map(|&c| model.coordinates[c].name.as_str())
            .collect();
        eprintln!(
            "note: coordinates not in the motion keep their defaults: {}",
            names.join(", ")
        );
    }
    Ok(LoadedMotion {
        table,
        motion,
        source: motion_source,
    })
}

/// The result of inverse dynamics along a motion: per frame its time, the coordinates used
/// (filtered unless speeds and accelerations were given) and the generalized forces.
pub(crate) struct IdFrames {
    pub time: Vec<f64>,
    pub q: Vec<Vec<f64>>,
    pub tau: Vec<Vec<f64>>,
    /// The motion file, for messages.
    pub source: String,
}

/// The motion → (q, u, u̇, loads) → generalized forces pipeline of `sinew id`, with a progress
/// bar labelled `label`.
pub(crate) fn generalized_forces(
    input: &IdInput,
    model: &Model,
    tree: &MultibodyModel,
    label: &str,
) -> Result<IdFrames, String> {
    let units = angle_units(input.angles);
    let LoadedMotion {
        table,
        motion,
        source: motion_source,
    } = load_motion(model, &input.motion, units)?;

    let loads = match &input.external_loads {
        Some(path) => {
            let loads = ExternalLoads::load(path, model).map_err(|e| e.to_string())?;
            let (first, last) = loads.time_range();
            let outside = motion.time.iter().filter(|&&t| t < first || t > last).count();
            if outside > 0 {
                eprintln!(
                    "warning: {outside} of {} motion frames lie outside the load data's time range {first}..{last} s of {}; the loads hold their first or last values there",
                    motion.time.len(),
                    loads.data_file.display()
                );
            }
            Some(loads)
        }
        None => None,
    };

    let (q, u, udot) = match (&input.speeds, &input.accelerations) {
        (Some(speeds), Some(accelerations)) => {
            if input.lowpass.is_some_and(|f| f > 0.0) {
                eprintln!("note: --lowpass is not used: the speeds and accelerations are given");
            }
            let u = read_derivatives(model, speeds, Derivative::Speed, units, &motion, &motion_source)?;
            let udot = read_derivatives(
                model,
                accelerations,
                Derivative::Acceleration,
                units,
                &motion,
                &motion_source,
            )?;
            (motion.frames.clone(), u, udot)
        }
        (Some(_), None) => {
            return Err(
                "--speeds needs --accelerations too (give both, or neither to differentiate the motion)".to_string(),
            );
        }
        (None, Some(_)) => {
            return Err(
                "--accelerations needs --speeds too (give both, or neither to differentiate the motion)".to_string(),
            );
        }
        (None, None) => {
            let cutoff = input.lowpass.unwrap_or(DEFAULT_LOWPASS_HZ);
            if cutoff.is_nan() {
                return Err("--lowpass: NaN is not a frequency".to_string());
            }
            let cutoff = (cutoff > 0.0).then_some(cutoff);
            if cutoff.is_some() && motion.time.len() < 2 {
                eprintln!("note: a single frame cannot be filtered; speeds and accelerations are zero");
            }
            differentiate_motion(model, &motion, &table, cutoff)?
        }
    };

    let mut data = DynamicsData::new(tree);
    let mut kinematics = KinematicsData::new(model);
    let needs_poses = loads.as_ref().is_some_and(|l| l.needs_poses());
    let mut applied = Vec::new();
    let mut external: Vec<ExternalForce> = Vec::new();
    let mut taus = Vec::with_capacity(motion.time.len());
    let progress = ProgressBar::new(motion.time.len() as u64);
    progress.set_style(
        ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} frames")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    progress.set_message(label.to_string());
    for (i, &t) in motion.time.iter().enumerate() {
        let (qi, ui, ai) = (&q[i], &u[i], &udot[i]);
        if let Some(c) = (0..qi.len()).find(|&c| !(qi[c].is_finite() && ui[c].is_finite() && ai[c].is_finite())) {
            progress.finish_and_clear();
            return Err(format!(
                "{motion_source}: frame {} (time {t}): coordinate '{}' has a non-finite value, speed or acceleration",
                i + 1,
                model.coordinates[c].name
            ));
        }
        external.clear();
        if let Some(loads) = &loads {
            if needs_poses {
                update_kinematics(model, &mut kinematics, qi);
            }
            let poses = &kinematics.body_pose;
            loads.loads_at_into(
                t,
                |b| BodyPose {
                    rotation: poses[b].rotation,
                    origin: poses[b].translation,
                },
                &mut applied,
            );
            external.extend(applied.iter().map(|l| ExternalForce {
                body: l.body,
                point: l.point,
                force: l.force,
                torque: l.torque,
            }));
        }
        let tau = rnea(tree, &mut data, qi, ui, ai, &external);
        if let Some(c) = tau.iter().position(|v| !v.is_finite()) {
            progress.finish_and_clear();
            return Err(format!(
                "{motion_source}: frame {} (time {t}): the generalized force of '{}' is not finite",
                i + 1,
                model.coordinates[c].name
            ));
        }
        taus.push(tau.to_vec());
        progress.inc(1);
    }
    progress.finish_and_clear();
    Ok(IdFrames {
        time: motion.time,
        q,
        tau: taus,
        source: motion_source,
    })
}

/// The label of a coordinate's generalized force in `sinew id`'s output.
pub(crate) fn generalized_force_label(model: &Model, c: usize) -> String {
    let coordinate = &model.coordinates[c];
    match coordinate.motion_type {
        MotionType::Translational => format!("{}_force", coordinate.name),
        MotionType::Rotational | MotionType::Coupled => format!("{}_moment", coordinate.name),
    }
}

/// Runs `sinew id`.
pub fn run(args: IdArgs) -> Result<(), String> {
    let model = load_model(args.input.model.as_deref())?;
    let model_name = args
        .input
        .model
        .as_deref()
        .map_or_else(|| "the default model".to_string(), |p| p.display().to_string());
    let tree = MultibodyModel::from_model(&model).map_err(|e| format!("{model_name}: {e}"))?;
    let frames = generalized_forces(&args.input, &model, &tree, "inverse dynamics")?;

    let labels: Vec<String> = (0..model.coordinates.len())
        .map(|c| generalized_force_label(&model, c))
        .collect();
    let mut output = Storage::new("Inverse Dynamics", labels);
    output.in_degrees = Some(false);
    output.metadata.push((
        String::new(),
        "Units are S.I. units (second, meters, Newtons, ...)".to_string(),
    ));
    for (t, tau) in frames.time.iter().zip(&frames.tau) {
        output.push_row(*t, tau).map_err(|e| e.to_string())?;
    }
    output.write(&args.out).map_err(|e| e.to_string())?;
    eprintln!(
        "wrote {} ({} frames, {} generalized forces)",
        args.out.display(),
        output.n_rows(),
        output.labels.len()
    );
    Ok(())
}
