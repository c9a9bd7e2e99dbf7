//! `sinew so`: static optimization along a motion, as OpenSim's StaticOptimization does it with
//! `use_muscle_physiology = false` (min Σ a² with F = a·F0, the paper's criterion since
//! PCSA ∝ F0; activations in [--activation-min, 1]).
//!
//! - Generalized forces come from the same pipeline as `sinew id` (coordinates, optional
//!   filtering and differentiation, external loads, RNEA); moment arms from the muscle geometry
//!   at each frame's coordinates (the filtered ones when filtering).
//! - Precomputed inputs replace the computed ones: `--generalized-forces ID.sto` (columns
//!   `<coordinate>_moment`/`_force` as `sinew id` writes them, or the bare coordinate names) and
//!   `--moment-arms DIR` (`MomentArm_<coordinate>.sto` with a column per muscle, as
//!   `sinew analyze muscles` writes them). Their rows must be the motion's frames. With
//!   `--generalized-forces`, the motion supplies only the frame times and the coordinates (used
//!   unfiltered, for the moment arms and the residuals' Jacobian); speeds, accelerations,
//!   external loads and filtering are not used.
//! - Which muscle crosses which coordinate is the model's (its geometry), also with
//!   `--moment-arms`; disabled muscles are left out.
//! - `--residuals weak` (the default) adds OpenSim's six weak pelvis residual actuators (optimal
//!   force 1): FX FY FZ at the root body's centre of mass along −x, −y, −z of ground and MX MY MZ
//!   about them. They take the root's six generalized forces, which no muscle acts on, exactly;
//!   they do not change the muscles' solution. `--residuals none` leaves those torques unmet.
//! - Torques of coordinates that no muscle (nor residual) acts on are reported as unmet (a
//!   warning with the largest value per coordinate); they are not balanced.
//! - Frames whose torques the muscles cannot make within the bounds are left out of the output
//!   and listed; the command fails only when no frame could be solved.
//! - Output: DIR/activation.sto and DIR/force.sto, a column per muscle named as in the model
//!   (then FX FY FZ MX MY MZ with weak residuals: their forces, and as "activations" their
//!   controls, the same numbers since the optimal force is 1).

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use sinew_core::Model;
use sinew_core::storage::Storage;
use sinew_dynamics::forward_kinematics::forward_kinematics_positions;
use sinew_dynamics::{DynamicsData, MultibodyModel};
use sinew_muscle::{GeometryPlan, MuscleGeometry};
use sinew_optim::static_optimization::{
    CrossingPattern, RESIDUAL_NAMES, SoOptions, SoStatus, StaticOptimization, WeakResiduals,
};

use super::inverse_dynamics::{
    IdInput, angle_units, generalized_force_label, generalized_forces, load_motion, read_table,
};
use crate::model_source::load_model;

/// Unmet torques below this (N·m or N) are not reported.
const UNMET_TOLERANCE: f64 = 1e-6;

/// Residual actuators.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ResidualsArg {
    /// OpenSim's six weak pelvis residuals (optimal force 1): FX FY FZ MX MY MZ.
    Weak,
    /// None: the pelvis' generalized forces are reported as unmet.
    None,
}

/// Arguments of `sinew so`.
#[derive(Args, Debug)]
pub struct SoArgs {
    #[command(flatten)]
    pub input: IdInput,
    /// Precomputed generalized forces (.sto) replacing inverse dynamics: columns
    /// <coordinate>_moment / <coordinate>_force (as `sinew id` writes) or the coordinate names,
    /// rows at the motion's frames. The motion then gives only frame times and coordinates.
    #[arg(long, value_name = "ID.sto")]
    pub generalized_forces: Option<PathBuf>,
    /// Directory of precomputed moment arms replacing the geometry's: MomentArm_<coordinate>.sto
    /// (a column per muscle, rows at the motion's frames), as `sinew analyze muscles` writes.
    #[arg(long, value_name = "DIR")]
    pub moment_arms: Option<PathBuf>,
    /// Lower activation bound (OpenSim's 0.01); the upper bound is 1.
    #[arg(long, default_value_t = 0.01, allow_hyphen_values = true, value_name = "A")]
    pub activation_min: f64,
    /// Residual actuators on the pelvis.
    #[arg(long, value_enum, default_value = "weak")]
    pub residuals: ResidualsArg,
    /// Output directory (created if needed) for activation.sto and force.sto.
    #[arg(long)]
    pub out_dir: PathBuf,
}

/// Time of a table row matches a motion frame's.
fn same_time(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * b.abs().max(1.0)
}

/// Checks that `table` has the motion's frames.
fn check_rows(table: &Storage, time: &[f64], motion_source: &str, what: &str) -> Result<(), String> {
    let source = table.source();
    if table.n_rows() != time.len() {
        return Err(format!(
            "{source}: {} rows, but the motion {motion_source} has {}; the {what} must be given at the motion's frames",
            table.n_rows(),
            time.len()
        ));
    }
    for (row, (&t, &tm)) in table.time.iter().zip(time).enumerate() {
        if !same_time(t, tm) {
            let at = table
                .source_line_of_row(row)
                .map_or_else(|| source.to_string(), |l| format!("{source}:{l}"));
            return Err(format!(
                "{at}: time {t} differs from the motion's frame {} at {tm}: the {what} must be given at the motion's frames",
                row + 1
            ));
        }
    }
    Ok(())
}

/// A finite value of a table, or an error naming where.
fn finite(table: &Storage, row: usize, col: usize) -> Result<f64, String> {
    let v = table.value(row, col);
    if v.is_finite() {
        return Ok(v);
    }
    let source = table.source();
    let at = table
        .source_line_of_row(row)
        .map_or_else(|| source.to_string(), |l| format!("{source}:{l}"));
    Err(format!(
        "{at}: column '{}': value {v} is not a finite number",
        table.labels[col]
    ))
}

/// Reads precomputed generalized forces: per frame, a value per coordinate (NaN where the file
/// has no column; the coordinates in `needed` must have one).
fn read_generalized_forces(
    model: &Model,
    path: &Path,
    time: &[f64],
    motion_source: &str,
    needed: &[usize],
) -> Result<Vec<Vec<f64>>, String> {
    let table = read_table(path)?;
    let source = table.source().to_string();
    let nc = model.coordinates.len();
    let mut column = vec![None; nc];
    for (c, slot) in column.iter_mut().enumerate() {
        let label = generalized_force_label(model, c);
        *slot = table
            .column_index(&label)
            .or_else(|| table.column_index(&model.coordinates[c].name));
    }
    let lacking: Vec<String> = needed
        .iter()
        .filter(|&&c| column[c].is_none())
        .map(|&c| generalized_force_label(model, c))
        .collect();
    if !lacking.is_empty() {
        return Err(format!(
            "{source}: no column for the generalized force(s) {} (expected columns named as `sinew id` writes them)",
            lacking.join(", ")
        ));
    }
    check_rows(&table, time, motion_source, "generalized forces")?;
    let mut frames = vec![vec![f64::NAN; nc]; time.len()];
    for (row, frame) in frames.iter_mut().enumerate() {
        for (c, col) in column.iter().enumerate() {
            if let Some(col) = *col {
                frame[c] = finite(&table, row, col)?;
            }
        }
    }
    Ok(frames)
}

/// Reads precomputed moment arms: `arms[frame][c][j]` for the j-th muscle of the pattern's DOF c.
fn read_moment_arms(
    model: &Model,
    dir: &Path,
    pattern: &CrossingPattern,
    muscle_of: &[usize],
    time: &[f64],
    motion_source: &str,
) -> Result<Vec<Vec<Vec<f64>>>, String> {
    if !dir.is_dir() {
        return Err(format!("{}: not a directory (--moment-arms)", dir.display()));
    }
    let mut arms: Vec<Vec<Vec<f64>>> = (0..time.len())
        .map(|_| pattern.muscles_of_dof.iter().map(|ms| vec![0.0; ms.len()]).collect())
        .collect();
    for (c, ms) in pattern.muscles_of_dof.iter().enumerate() {
        if ms.is_empty() {
            continue;
        }
        let name = &model.coordinates[c].name;
        let path = dir.join(format!("MomentArm_{name}.sto"));
        if !path.is_file() {
            return Err(format!(
                "{}: missing: muscles cross '{name}', so its moment arms are needed",
                path.display()
            ));
        }
        let table = read_table(&path)?;
        let mut cols = Vec::with_capacity(ms.len());
        let mut lacking = Vec::new();
        for &k in ms {
            let muscle = &model.muscles[muscle_of[k]].name;
            match table.column_index(muscle) {
                Some(col) => cols.push(col),
                None => lacking.push(muscle.as_str()),
            }
        }
        if !lacking.is_empty() {
            return Err(format!(
                "{}: no column for muscle(s) {} (which cross '{name}')",
                table.source(),
                lacking.join(", ")
            ));
        }
        check_rows(&table, time, motion_source, "moment arms")?;
        for (row, frame) in arms.iter_mut().enumerate() {
            for (j, &col) in cols.iter().enumerate() {
                frame[c][j] = finite(&table, row, col)?;
            }
        }
    }
    Ok(arms)
}

/// The frames to solve: times, coordinates and generalized forces.
struct Frames {
    time: Vec<f64>,
    q: Vec<Vec<f64>>,
    tau: Vec<Vec<f64>>,
    source: String,
}

/// Runs `sinew so`.
pub fn run(args: SoArgs) -> Result<(), String> {
    let model = load_model(args.input.model.as_deref())?;
    let model_name = args
        .input
        .model
        .as_deref()
        .map_or_else(|| "the default model".to_string(), |p| p.display().to_string());
    let a_min = args.activation_min;
    if !(a_min.is_finite() && (0.0..1.0).contains(&a_min)) {
        return Err(format!("--activation-min {a_min}: must be in [0, 1)"));
    }
    let plan = GeometryPlan::new(&model).map_err(|e| format!("{model_name}: {e}"))?;
    let weak = matches!(args.residuals, ResidualsArg::Weak);
    let needs_tree = args.generalized_forces.is_none() || weak;
    let tree = if needs_tree {
        Some(MultibodyModel::from_model(&model).map_err(|e| format!("{model_name}: {e}"))?)
    } else {
        None
    };
    let mut residuals = match (&tree, weak) {
        (Some(tree), true) => {
            let root = tree
                .bodies
                .iter()
                .position(|b| b.parent.is_none() && b.joint.nv() == 6)
                .ok_or_else(|| {
                    format!(
                        "{model_name}: --residuals weak needs a body joined to ground by six coordinates (the pelvis); none is (use --residuals none)"
                    )
                })?;
            let point = model.bodies[root].mass_center;
            Some(WeakResiduals::new(tree, root, point).map_err(|e| e.to_string())?)
        }
        _ => None,
    };
    let residual_dofs: Vec<usize> = residuals.as_ref().map_or_else(Vec::new, |r| r.coordinates().collect());

    // The crossing pattern over the enabled muscles; the residuals' coordinates are theirs.
    let muscle_of: Vec<usize> = (0..model.muscles.len()).filter(|&m| model.muscles[m].enabled).collect();
    if muscle_of.is_empty() {
        return Err(format!("{model_name}: the model has no enabled muscle"));
    }
    let nc = model.coordinates.len();
    let mut muscles_of_dof = vec![Vec::new(); nc];
    for (k, &m) in muscle_of.iter().enumerate() {
        for c in plan.crossed_coordinates(m) {
            if !residual_dofs.contains(&c) {
                muscles_of_dof[c].push(k);
            }
        }
    }
    let pattern = CrossingPattern {
        n_muscles: muscle_of.len(),
        muscles_of_dof,
    };
    let f0: Vec<f64> = muscle_of
        .iter()
        .map(|&m| model.muscles[m].max_isometric_force)
        .collect();
    if let Some(k) = f0.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(format!(
            "{model_name}: muscle '{}' has max_isometric_force {}; static optimization needs it positive",
            model.muscles[muscle_of[k]].name, f0[k]
        ));
    }
    let options = SoOptions {
        activation_min: a_min,
        activation_max: 1.0,
    };
    let mut so = StaticOptimization::new(pattern.clone(), &f0, options).map_err(|e| e.to_string())?;

    // Frames: generalized forces from a file or from inverse dynamics.
    let frames = match &args.generalized_forces {
        Some(path) => {
            let i = &args.input;
            if i.speeds.is_some() || i.accelerations.is_some() || i.external_loads.is_some() || i.lowpass.is_some() {
                eprintln!(
                    "note: --speeds, --accelerations, --external-loads and --lowpass are not used: the generalized forces are given"
                );
            }
            let loaded = load_motion(&model, &i.motion, angle_units(i.angles))?;
            let mut needed: Vec<usize> = (0..nc).filter(|&c| !pattern.muscles_of_dof[c].is_empty()).collect();
            needed.extend(&residual_dofs);
            needed.sort_unstable();
            let tau = read_generalized_forces(&model, path, &loaded.motion.time, &loaded.source, &needed)?;
            Frames {
                time: loaded.motion.time,
                q: loaded.motion.frames,
                tau,
                source: loaded.source,
            }
        }
        None => {
            let Some(tree) = tree.as_ref() else {
                return Err("internal: no dynamics tree".to_string());
            };
            let id = generalized_forces(&args.input, &model, tree, "inverse dynamics")?;
            Frames {
                time: id.time,
                q: id.q,
                tau: id.tau,
                source: id.source,
            }
        }
    };
    let given_arms = match &args.moment_arms {
        Some(dir) => Some(read_moment_arms(
            &model,
            dir,
            &pattern,
            &muscle_of,
            &frames.time,
            &frames.source,
        )?),
        None => None,
    };

    std::fs::create_dir_all(&args.out_dir).map_err(|e| format!("{}: cannot create: {e}", args.out_dir.display()))?;
    let mut labels: Vec<String> = muscle_of.iter().map(|&m| model.muscles[m].name.clone()).collect();
    if residuals.is_some() {
        labels.extend(RESIDUAL_NAMES.iter().map(|s| s.to_string()));
    }
    let mut activation = Storage::new("Static Optimization activations", labels.clone());
    let mut force = Storage::new("Static Optimization forces", labels);
    for table in [&mut activation, &mut force] {
        table.in_degrees = Some(false);
        table.metadata.push((
            String::new(),
            "Units are S.I. units (second, meters, Newtons, ...)".to_string(),
        ));
    }

    let mut geometry = MuscleGeometry::new(&model, &plan);
    let mut arms: Vec<Vec<f64>> = pattern.muscles_of_dof.iter().map(|ms| vec![0.0; ms.len()]).collect();
    let mut data = tree.as_ref().map(DynamicsData::new);
    let mut tau_dofs = vec![0.0; nc];
    let mut act_row = Vec::new();
    let mut force_row = Vec::new();
    let mut infeasible: Vec<String> = Vec::new();
    let mut unmet_max = vec![0.0f64; nc];
    let mut objective_sum = 0.0;
    let n = frames.time.len();
    let progress = ProgressBar::new(n as u64);
    progress.set_style(
        ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} frames")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    progress.set_message("static optimization");
    for i in 0..n {
        let (t, q, tau) = (frames.time[i], &frames.q[i], &frames.tau[i]);
        let frame_name = format!("frame {} (time {t})", i + 1);
        match &given_arms {
            Some(given) => arms.clone_from(&given[i]),
            None => {
                if let Some(c) = q.iter().position(|v| !v.is_finite()) {
                    progress.finish_and_clear();
                    return Err(format!(
                        "{}: {frame_name}: coordinate '{}' is not finite",
                        frames.source, model.coordinates[c].name
                    ));
                }
                geometry.update(&model, &plan, q);
                for (c, ms) in pattern.muscles_of_dof.iter().enumerate() {
                    for (j, &k) in ms.iter().enumerate() {
                        arms[c][j] = geometry.moment_arm(&plan, muscle_of[k], c);
                    }
                }
            }
        }
        // Coordinates absent from a generalized-forces file count as zero unless muscles or
        // residuals need them (checked when reading).
        for (c, v) in tau_dofs.iter_mut().enumerate() {
            *v = if tau[c].is_finite() { tau[c] } else { 0.0 };
        }
        let residual_values = match (&mut residuals, tree.as_ref(), data.as_mut()) {
            (Some(r), Some(tree), Some(data)) => {
                if let Some(c) = q.iter().position(|v| !v.is_finite()) {
                    progress.finish_and_clear();
                    return Err(format!(
                        "{}: {frame_name}: coordinate '{}' is not finite",
                        frames.source, model.coordinates[c].name
                    ));
                }
                forward_kinematics_positions(tree, data, q);
                match r.solve(tree, data, &tau_dofs) {
                    Ok(s) => Some(s),
                    Err(e) => {
                        progress.finish_and_clear();
                        return Err(format!("{}: {frame_name}: {e}", frames.source));
                    }
                }
            }
            _ => None,
        };
        let solution = match so.solve(&tau_dofs, &arms) {
            Ok(s) => s,
            Err(e) => {
                progress.finish_and_clear();
                return Err(format!("{}: {frame_name}: {e}", frames.source));
            }
        };
        for &(c, v) in &solution.unmet {
            if !residual_dofs.contains(&c) {
                unmet_max[c] = unmet_max[c].max(v.abs());
            }
        }
        match &solution.status {
            SoStatus::Solved => {}
            SoStatus::Infeasible { dofs } => {
                let names: Vec<&str> = dofs.iter().map(|&c| model.coordinates[c].name.as_str()).collect();
                infeasible.push(format!(
                    "{frame_name}: the muscles cannot make the torques of {} within activations [{a_min}, 1]",
                    names.join(", ")
                ));
                progress.inc(1);
                continue;
            }
            SoStatus::SolverFailed { dofs, reason } => {
                let names: Vec<&str> = dofs.iter().map(|&c| model.coordinates[c].name.as_str()).collect();
                infeasible.push(format!(
                    "{frame_name}: the QP solver stopped ({reason}) for {}",
                    names.join(", ")
                ));
                progress.inc(1);
                continue;
            }
        }
        objective_sum += solution.objective;
        act_row.clear();
        act_row.extend_from_slice(&solution.activations);
        force_row.clear();
        force_row.extend_from_slice(&solution.forces);
        if let Some(s) = residual_values {
            act_row.extend_from_slice(&s);
            force_row.extend_from_slice(&s);
        }
        activation.push_row(t, &act_row).map_err(|e| e.to_string())?;
        force.push_row(t, &force_row).map_err(|e| e.to_string())?;
        progress.inc(1);
    }
    progress.finish_and_clear();

    let unmet: Vec<String> = (0..nc)
        .filter(|&c| unmet_max[c] > UNMET_TOLERANCE)
        .map(|c| format!("{} (up to {:.4})", model.coordinates[c].name, unmet_max[c]))
        .collect();
    if !unmet.is_empty() {
        eprintln!(
            "warning: no muscle{} acts on these coordinates, whose generalized forces are left unmet: {}",
            if residuals.is_some() { " nor residual" } else { "" },
            unmet.join(", ")
        );
    }
    if !infeasible.is_empty() {
        eprintln!(
            "warning: {} of {n} frames have no solution and are left out of the output:",
            infeasible.len()
        );
        for line in &infeasible {
            eprintln!("  {line}");
        }
    }
    let solved = activation.n_rows();
    if solved == 0 {
        return Err(format!(
            "{}: no frame could be solved (see the warnings above); nothing written",
            frames.source
        ));
    }
    for (table, file) in [(&activation, "activation.sto"), (&force, "force.sto")] {
        table.write(&args.out_dir.join(file)).map_err(|e| e.to_string())?;
    }
    let blocks: Vec<String> = so.blocks().map(|(m, d)| format!("{}×{}", m.len(), d.len())).collect();
    eprintln!(
        "wrote activation.sto and force.sto to {} ({solved} of {n} frames, {} muscles in blocks of muscles×DOFs {}{}; mean Σa² {:.6})",
        args.out_dir.display(),
        muscle_of.len(),
        blocks.join(", "),
        if residuals.is_some() { ", residuals FX..MZ" } else { "" },
        objective_sum / solved as f64
    );
    Ok(())
}
