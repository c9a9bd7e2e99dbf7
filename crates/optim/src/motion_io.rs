//! OpenSim motions in and out: a project's spline motion as a coordinate table (`.mot`/`.sto`,
//! through [`Storage`]) and a project built from one.
//!
//! **Export** ([`export_storage`]) samples the spline over `[0, t_f]` at a frame rate, always
//! including `t = t_f`, and writes every model coordinate in model order: the project's DOFs from
//! the spline, the other independent coordinates at their model defaults, dependent coordinates
//! from their couplers. Radians by default; with `degrees` the rotational coordinates (only:
//! translations and OpenSim `coupled` coordinates are not angles) are converted and the header
//! says `inDegrees=yes`. [`Storage`] prints numbers so that they parse back to the same bits, so
//! a radian export read back with [`coordinates_from_storage`] gives the sampled values exactly.
//!
//! **Import** ([`project_from_storage`]) reads the table's coordinates with
//! [`coordinates_from_storage`] (degree handling, missing columns at their defaults, the 2π check
//! on radian readings), takes N keyframes at evenly spaced u = 0, 1/(N−1), …, 1 of the motion's
//! time span by **linear interpolation** between the two frames around each keyframe time
//! (exactly the frame where a keyframe time falls on one, so u = 0 and u = 1 are the first and
//! last frames bit for bit), and fits the spline to them ([`SplineMotion::from_keyframes`]).
//! The DOFs are the model's independent coordinates in model order; t_f is the motion's
//! duration (last time − first time; the motion is shifted to start at t = 0); the contact
//! schedule is one stance throughout. Every frame is kept as the project's `reference` (the
//! dense θ_u of the closeness objective, times shifted to start at 0).

use sinew_core::Model;
use sinew_core::coordinate_table::{AngleUnits, coordinates_from_storage};
use sinew_core::model::MotionType;
use sinew_core::storage::Storage;

use crate::at_rest::AtRest;
use crate::contact::{ContactSchedule, Stance};
use crate::motion::{Keyframe, SplineMotion};
use crate::project::{ByDof, DEFAULT_SAMPLES, DEFAULT_T_F_RANGE, Project, ReferenceTrajectory};

/// The default export frame rate (frames per second).
pub const DEFAULT_FPS: f64 = 60.0;
/// The most rows an export writes.
pub const MAX_EXPORT_ROWS: usize = 10_000_000;
/// The most control points per DOF an import fits (the fit solves a dense system of that size).
pub const MAX_IMPORT_CONTROL_POINTS: usize = 1000;
/// A sample closer than this to t_f (s) is replaced by t_f itself.
const END_TIME_TOLERANCE: f64 = 1e-9;

/// The title OpenSim's IK tool writes, used for exported tables.
pub const EXPORT_TABLE_NAME: &str = "Coordinates";

/// A table of every model coordinate (model order) at the given times: `frames[r]` is a full
/// model coordinate vector in radians and metres. With `degrees`, rotational coordinates are
/// written in degrees and the header says so.
pub fn trajectory_storage(model: &Model, time: &[f64], frames: &[Vec<f64>], degrees: bool) -> Result<Storage, String> {
    if time.len() != frames.len() {
        return Err(format!("{} times for {} frames", time.len(), frames.len()));
    }
    let n = model.coordinates.len();
    let labels = model.coordinates.iter().map(|c| c.name.clone()).collect();
    let mut table = Storage::new(EXPORT_TABLE_NAME, labels);
    table.in_degrees = Some(degrees);
    table.metadata = vec![
        (
            String::new(),
            "Units are S.I. units (second, meters, Newtons, ...)".into(),
        ),
        (
            String::new(),
            if degrees {
                "Angles are in degrees."
            } else {
                "Angles are in radians."
            }
            .into(),
        ),
    ];
    let mut row = vec![0.0; n];
    for (r, (&t, q)) in time.iter().zip(frames).enumerate() {
        if q.len() != n {
            return Err(format!("frame {r} has {} values, the model {n} coordinates", q.len()));
        }
        for (c, (out, &v)) in row.iter_mut().zip(q).enumerate() {
            let angle = model.coordinates[c].motion_type == MotionType::Rotational;
            *out = if degrees && angle { v.to_degrees() } else { v };
        }
        table.push_row(t, &row).map_err(|e| e.message)?;
    }
    Ok(table)
}

/// The export times: `0, 1/fps, 2/fps, …` up to `t_f`, with `t_f` itself as the last time.
pub fn sample_times(t_f: f64, fps: f64) -> Result<Vec<f64>, String> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(format!(
            "the frame rate must be a positive number of frames per second, got {fps}"
        ));
    }
    if !(t_f.is_finite() && t_f > 0.0) {
        return Err(format!("t_f must be a positive number of seconds, got {t_f}"));
    }
    // Finite or +∞ (both factors are finite and positive).
    let frames = (t_f * fps).floor();
    if frames + 2.0 > MAX_EXPORT_ROWS as f64 {
        return Err(format!(
            "{fps} frames per second over {t_f} s is more than {MAX_EXPORT_ROWS} rows"
        ));
    }
    let mut times: Vec<f64> = (0..=frames as usize)
        .map(|i| i as f64 / fps)
        .filter(|&t| t < t_f - END_TIME_TOLERANCE)
        .collect();
    times.push(t_f);
    Ok(times)
}

/// The project's spline motion sampled at `fps` over `[0, t_f]` (see the module doc): the times
/// ([`sample_times`]) and, for each, every model coordinate in model order (radians and metres;
/// the project's DOFs from the spline, the other independent coordinates at their defaults,
/// dependent coordinates from their couplers). `model` is the project's model.
pub fn sample_coordinates(project: &Project, model: &Model, fps: f64) -> Result<(Vec<f64>, Vec<Vec<f64>>), String> {
    let dofs = project
        .dof_indices(model)
        .map_err(|(f, m)| format!("field `{f}`: {m}"))?;
    let motion = project.motion()?;
    if !(motion.t_f.is_finite() && motion.t_f > 0.0) {
        return Err(format!("spline.t_f {} is not a positive number of seconds", motion.t_f));
    }
    if motion.control.iter().any(|c| !c.is_finite()) {
        return Err("the spline has a non-finite control point".into());
    }
    let basis = crate::bspline::CubicBasis::new(motion.control_points)?;
    let times = sample_times(motion.t_f, fps)?;
    let defaults = model.default_coordinates();
    let n_dofs = dofs.len();
    let (mut q, mut qd, mut qdd) = (vec![0.0; n_dofs], vec![0.0; n_dofs], vec![0.0; n_dofs]);
    let mut frames = Vec::with_capacity(times.len());
    for &t in &times {
        let u = (t / motion.t_f).clamp(0.0, 1.0);
        motion.evaluate(&basis, u, &mut q, &mut qd, &mut qdd);
        let mut full = defaults.clone();
        for (&c, &v) in dofs.iter().zip(&q) {
            full[c] = v;
        }
        model.apply_couplers(&mut full);
        frames.push(full);
    }
    Ok((times, frames))
}

/// The project's spline motion sampled at `fps` over `[0, t_f]` (see the module doc) as a table
/// of every model coordinate. `model` is the project's model.
pub fn export_storage(project: &Project, model: &Model, fps: f64, degrees: bool) -> Result<Storage, String> {
    let (times, frames) = sample_coordinates(project, model, fps)?;
    trajectory_storage(model, &times, &frames, degrees)
}

/// How [`project_from_storage`] builds a project.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportSettings {
    /// How the table's angles are read.
    pub units: AngleUnits,
    /// Number of keyframes N (≥ 2, ≤ `control_points`), at u = 0, 1/(N−1), …, 1.
    pub keyframes: usize,
    /// Control points per DOF of the fitted spline (≥ 4).
    pub control_points: usize,
    /// The stance of the (constant) contact schedule.
    pub stance: Stance,
    /// The project's `model` field: `"default"` or a path relative to the project file.
    pub model_ref: String,
    /// The project's rest conditions (the keyframe fit keeps them).
    pub at_rest: AtRest,
}

impl Default for ImportSettings {
    fn default() -> Self {
        Self {
            units: AngleUnits::FromHeader,
            keyframes: 2,
            control_points: 6,
            stance: Stance::Both,
            model_ref: crate::project::DEFAULT_MODEL_REF.into(),
            at_rest: AtRest::default(),
        }
    }
}

/// A project built from a table, with what the reading noticed.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportedMotion {
    /// The project.
    pub project: Project,
    /// Independent model coordinates the table lacks (kept at their defaults), by name.
    pub missing: Vec<String>,
    /// Table columns that name no model coordinate (ignored).
    pub unmatched_columns: Vec<String>,
    /// Whether the angles were read as degrees.
    pub degrees: bool,
    /// Frames in the table.
    pub frames: usize,
}

/// The full model coordinates at time `t` by linear interpolation of `frames` at `time`
/// (strictly increasing; `t` within their span); exactly a frame where `t` is one.
fn interpolate(time: &[f64], frames: &[Vec<f64>], t: f64) -> Vec<f64> {
    // The first frame at or after t.
    let hi = time.partition_point(|&x| x < t).min(time.len() - 1);
    if time[hi] == t || hi == 0 {
        return frames[hi].clone();
    }
    let lo = hi - 1;
    let w = (t - time[lo]) / (time[hi] - time[lo]);
    frames[lo]
        .iter()
        .zip(&frames[hi])
        .map(|(a, b)| (1.0 - w) * a + w * b)
        .collect()
}

/// Builds a project from a coordinate table (see the module doc). Solver settings are the
/// defaults, except that n_s is at most the table's frame count (a short motion is not sampled
/// more finely than its data) and `t_f_range` is widened to `[min(0.3, t_f/2), max(3, 2 t_f)]`
/// when t_f is outside the default range.
pub fn project_from_storage(
    model: &Model,
    storage: &Storage,
    settings: &ImportSettings,
) -> Result<ImportedMotion, String> {
    let n_k = settings.keyframes;
    if n_k < 2 {
        return Err(format!(
            "{n_k} keyframe(s): at least 2 are needed, the first and last frames at u = 0 and u = 1"
        ));
    }
    if n_k > settings.control_points {
        return Err(format!(
            "{n_k} keyframes but only {} control points per DOF: raise the control points",
            settings.control_points
        ));
    }
    if settings.control_points > MAX_IMPORT_CONTROL_POINTS {
        return Err(format!(
            "{} control points per DOF: at most {MAX_IMPORT_CONTROL_POINTS}",
            settings.control_points
        ));
    }
    crate::bspline::CubicBasis::new(settings.control_points)?;
    let source = if storage.source().is_empty() {
        "the table"
    } else {
        storage.source()
    };
    if storage.n_rows() < 2 {
        return Err(format!(
            "{source}: {} frame(s): a motion needs at least 2",
            storage.n_rows()
        ));
    }
    // Storage times are finite.
    if let Some(r) = storage.time.windows(2).position(|w| w[1] <= w[0]) {
        let line = storage
            .source_line_of_row(r + 1)
            .map(|l| format!(":{l}"))
            .unwrap_or_default();
        return Err(format!(
            "{source}{line}: time {} does not increase after {}",
            storage.time[r + 1],
            storage.time[r]
        ));
    }
    let trajectory = coordinates_from_storage(model, storage, settings.units).map_err(|e| e.to_string())?;
    let time = &trajectory.time;
    let (t0, t1) = (time[0], time[time.len() - 1]);
    let t_f = t1 - t0;
    if !(t_f.is_finite() && t_f > 0.0) {
        return Err(format!("{source}: the motion lasts {t_f} s"));
    }
    let dofs = model.independent_coordinates();
    let keyframes: Vec<Keyframe> = (0..n_k)
        .map(|k| {
            let u = if k + 1 == n_k { 1.0 } else { k as f64 / (n_k - 1) as f64 };
            let t = if k + 1 == n_k { t1 } else { t0 + u * t_f };
            let q = interpolate(time, &trajectory.frames, t);
            Keyframe {
                u,
                pose: dofs.iter().map(|&c| q[c]).collect(),
            }
        })
        .collect();
    let motion = SplineMotion::from_keyframes_at_rest(&keyframes, settings.control_points, t_f, settings.at_rest)?;
    let mut project = Project::new(
        &settings.model_ref,
        model,
        &dofs,
        &keyframes,
        ContactSchedule::constant(settings.stance),
        &motion,
    )?;
    project.at_rest = settings.at_rest;
    // Every frame, as the closeness objective's θ_u (eqs 36–37): the keyframes and the spline
    // through them keep only a few of them.
    project.reference = Some(ReferenceTrajectory {
        times: time.iter().map(|t| t - t0).collect(),
        values: ByDof(
            project
                .dofs
                .iter()
                .cloned()
                .zip(dofs.iter().map(|&c| trajectory.frames.iter().map(|q| q[c]).collect()))
                .collect(),
        ),
    });
    project.solver.n_samples = DEFAULT_SAMPLES.min(time.len());
    let [lo, hi] = DEFAULT_T_F_RANGE;
    if !(lo..=hi).contains(&t_f) {
        project.solver.t_f_range = [lo.min(0.5 * t_f), hi.max(2.0 * t_f)];
    }
    project.description = format!(
        "Imported from {source}: {} frames over {t_f} s, {n_k} keyframes (linear interpolation at evenly spaced times), \
         {} control points per DOF.",
        time.len(),
        settings.control_points
    );
    project.check().map_err(|(f, m)| format!("field `{f}`: {m}"))?;
    Ok(ImportedMotion {
        project,
        missing: trajectory
            .missing
            .iter()
            .map(|&c| model.coordinates[c].name.clone())
            .collect(),
        unmatched_columns: trajectory.unmatched_columns,
        degrees: trajectory.degrees,
        frames: time.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use sinew_core::default_model::default_model;

    fn kick_export(degrees: bool) -> (Model, Project, Storage) {
        let model = default_model();
        let project = Project::kick().unwrap();
        let table = export_storage(&project, &model, DEFAULT_FPS, degrees).unwrap();
        (model, project, table)
    }

    #[test]
    fn sample_times_end_at_t_f() {
        assert_eq!(sample_times(1.0, 4.0).unwrap(), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        let t = sample_times(0.9, 4.0).unwrap();
        assert_eq!(t, vec![0.0, 0.25, 0.5, 0.75, 0.9]);
        assert_eq!(sample_times(0.1, 1.0).unwrap(), vec![0.0, 0.1]);
        assert!(sample_times(1.0, 0.0).is_err());
        assert!(sample_times(1.0, f64::NAN).is_err());
        assert!(sample_times(1.0, 1e300).is_err());
        assert!(sample_times(0.0, 60.0).is_err());
    }

    #[test]
    fn export_has_every_coordinate_and_the_spline_ends() {
        let (model, project, table) = kick_export(false);
        assert_eq!(table.labels.len(), model.coordinates.len());
        assert_eq!(table.n_rows(), 61);
        assert_eq!(table.time[60], 1.0);
        assert_eq!(table.in_degrees, Some(false));
        for kf in &project.keyframes {
            let row = if kf.u == 0.0 { 0 } else { table.n_rows() - 1 };
            for (name, v) in &kf.values.0 {
                let col = table.column_index(name).unwrap();
                assert!((table.value(row, col) - v).abs() < 1e-12, "{name} at u {}", kf.u);
            }
        }
    }

    #[test]
    fn degrees_convert_rotations_only() {
        let (model, _, rad) = kick_export(false);
        let (_, _, deg) = kick_export(true);
        assert_eq!(deg.in_degrees, Some(true));
        for (c, coord) in model.coordinates.iter().enumerate() {
            for r in 0..rad.n_rows() {
                let want = if coord.motion_type == MotionType::Rotational {
                    rad.value(r, c).to_degrees()
                } else {
                    rad.value(r, c)
                };
                assert_eq!(deg.value(r, c), want, "{}", coord.name);
            }
        }
    }

    #[test]
    fn radian_text_round_trips_bit_for_bit() {
        let (model, _, table) = kick_export(false);
        let text = table.to_sto_string();
        let (back, _) = Storage::parse(&text, "kick.mot").unwrap();
        let traj = coordinates_from_storage(&model, &back, AngleUnits::FromHeader).unwrap();
        let again = trajectory_storage(&model, &traj.time, &traj.frames, false).unwrap();
        assert_eq!(again.to_sto_string(), text);
    }

    #[test]
    fn reimport_recovers_the_kick() {
        let (model, kick, table) = kick_export(false);
        let (back, _) = Storage::parse(&table.to_sto_string(), "kick.mot").unwrap();
        let imported = project_from_storage(&model, &back, &ImportSettings::default()).unwrap();
        let p = &imported.project;
        assert_eq!(p.dofs, kick.dofs);
        assert_eq!(p.spline.t_f, 1.0);
        assert_eq!(p.keyframes.len(), 2);
        for (a, b) in p.keyframes.iter().zip(&kick.keyframes) {
            assert_eq!(a.u, b.u);
            for ((na, va), (nb, vb)) in a.values.0.iter().zip(&b.values.0) {
                assert_eq!(na, nb);
                assert!((va - vb).abs() < 1e-12, "{na}: {va} vs {vb}");
            }
        }
        // The spline: the free fit of those keyframes (a coordinate table carries no rest
        // conditions, so the kick's start at rest is not recovered).
        assert!(p.at_rest.is_free());
        let free = SplineMotion::from_keyframes(&kick.keyframe_poses().unwrap(), 6, 1.0).unwrap();
        assert_eq!(p.motion().unwrap().control.len(), free.control.len());
        for (a, b) in p.motion().unwrap().control.iter().zip(&free.control) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        assert!(imported.missing.is_empty());
        assert!(imported.unmatched_columns.is_empty());
        // Every frame is the reference, exactly as exported.
        let reference = p.reference.as_ref().expect("a reference trajectory");
        assert_eq!(reference.times, back.time);
        for (name, values) in &reference.values.0 {
            let column = back.column_by_label(name).expect("an exported column");
            assert_eq!(&values[..], column, "{name}");
        }
    }

    #[test]
    fn keyframes_interpolate_between_frames() {
        let model = default_model();
        let mut table = Storage::new("t", vec!["knee_angle_r".into()]);
        table.in_degrees = Some(false);
        for (t, v) in [(0.5, 0.0), (1.0, -1.0), (1.5, -0.5)] {
            table.push_row(t, &[v]).unwrap();
        }
        let settings = ImportSettings {
            keyframes: 5,
            ..ImportSettings::default()
        };
        let imported = project_from_storage(&model, &table, &settings).unwrap();
        let knee: Vec<f64> = imported
            .project
            .keyframes
            .iter()
            .map(|k| *k.values.get("knee_angle_r").unwrap())
            .collect();
        assert_eq!(knee, vec![0.0, -0.5, -1.0, -0.75, -0.5]);
        assert_eq!(imported.project.spline.t_f, 1.0);
        assert_eq!(imported.project.solver.n_samples, 3);
        assert!(imported.missing.len() > 10);
    }

    #[test]
    fn bad_tables_and_settings_are_errors() {
        let model = default_model();
        let mut table = Storage::new("t", vec!["knee_angle_r".into()]);
        table.push_row(0.0, &[0.0]).unwrap();
        assert!(project_from_storage(&model, &table, &ImportSettings::default()).is_err());
        table.push_row(0.0, &[0.0]).unwrap();
        let e = project_from_storage(&model, &table, &ImportSettings::default()).unwrap_err();
        assert!(e.contains("does not increase"), "{e}");
        let mut ok = Storage::new("t", vec!["knee_angle_r".into()]);
        ok.push_row(0.0, &[0.0]).unwrap();
        ok.push_row(1.0, &[f64::NAN]).unwrap();
        let e = project_from_storage(&model, &ok, &ImportSettings::default()).unwrap_err();
        assert!(e.contains("not a finite number"), "{e}");
        let mut good = Storage::new("t", vec!["knee_angle_r".into()]);
        good.push_row(0.0, &[0.0]).unwrap();
        good.push_row(1.0, &[0.1]).unwrap();
        for (keyframes, control_points) in [(1, 6), (7, 6), (2, 3)] {
            let s = ImportSettings {
                keyframes,
                control_points,
                ..ImportSettings::default()
            };
            assert!(
                project_from_storage(&model, &good, &s).is_err(),
                "{keyframes} {control_points}"
            );
        }
    }

    #[test]
    fn long_motions_widen_the_t_f_range() {
        let model = default_model();
        let mut table = Storage::new("t", vec!["knee_angle_r".into()]);
        table.push_row(0.5, &[0.0]).unwrap();
        table.push_row(4.0, &[0.1]).unwrap();
        let p = project_from_storage(&model, &table, &ImportSettings::default())
            .unwrap()
            .project;
        assert_eq!(p.spline.t_f, 3.5);
        assert_eq!(p.solver.t_f_range, [0.3, 7.0]);
    }
}
