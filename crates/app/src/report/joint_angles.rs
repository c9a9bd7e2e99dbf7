//! Figure 1, `joint_angles.png`: every DOF of the project's motion (blue) against the user's
//! motion (orange) over normalized time u = t/t_f, one small panel per DOF, angles in degrees
//! and translations in metres. The user's motion is the project's dense `reference` trajectory
//! when it has one (its frames, times normalized by the last), else the smoothest spline through
//! its keyframes (`SplineMotion::from_keyframes_at_rest` with the project's control points and
//! rest conditions, dots at the keyframes): the θ_u that `sinew optimize --objective closeness` compares against, at equal u
//! as it does (the motion's t_f may differ from the user's).
//!
//! Layout: [`COLUMNS`] panels a row (fewer when the project has fewer DOFs), each
//! [`PANEL_SIZE`], under a [`HEADER_HEIGHT`] strip with the title and the legend.

use std::path::Path;

use plotters::prelude::*;
use sinew_core::Model;
use sinew_core::model::MotionType;
use sinew_optim::motion::{Keyframe, SplineMotion};
use sinew_optim::project::Project;

use super::canvas::{
    CAPTION_SIZE, FONT, GRID_COLOUR, LABEL_SIZE, MOTION_COLOUR, USER_COLOUR, draw_legend, fixed, padded_range,
    plot_error, titled, write_png,
};

/// Panels per row.
pub const COLUMNS: usize = 6;
/// One panel (px).
pub const PANEL_SIZE: (u32, u32) = (300, 210);
/// The title and legend strip (px).
pub const HEADER_HEIGHT: u32 = 80;
/// Points per curve.
const CURVE_POINTS: usize = 201;

/// The figure's size for `n_dofs` DOFs.
pub fn figure_size(n_dofs: usize) -> (u32, u32) {
    let cols = n_dofs.clamp(1, COLUMNS);
    let rows = n_dofs.div_ceil(cols).max(1);
    (cols as u32 * PANEL_SIZE.0, HEADER_HEIGHT + rows as u32 * PANEL_SIZE.1)
}

/// The user's motion as drawn: per DOF, values at normalized times.
struct UserMotion {
    /// What it is, for the legend.
    label: String,
    /// Normalized times.
    u: Vec<f64>,
    /// `values[d][i]`: DOF d at `u[i]` (model units).
    values: Vec<Vec<f64>>,
    /// Keyframes to mark (none for a reference trajectory).
    keyframes: Vec<Keyframe>,
}

/// Values of every DOF of `motion` at `u` (DOF-major).
fn sample_spline(motion: &SplineMotion, u: &[f64]) -> Vec<Vec<f64>> {
    let basis = motion.basis();
    let n = motion.dofs;
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut out = vec![Vec::with_capacity(u.len()); n];
    for &x in u {
        motion.evaluate(&basis, x, &mut q, &mut qd, &mut qdd);
        for (column, &v) in out.iter_mut().zip(&q) {
            column.push(v);
        }
    }
    out
}

fn user_motion(project: &Project, curve_u: &[f64]) -> Result<UserMotion, String> {
    if let Some(r) = &project.reference {
        let last = r.times[r.times.len() - 1];
        let values = project
            .dofs
            .iter()
            .map(|d| {
                r.values
                    .get(d)
                    .cloned()
                    .ok_or_else(|| format!("field `reference.values`: no values for DOF '{d}'"))
            })
            .collect::<Result<Vec<_>, String>>()?;
        return Ok(UserMotion {
            label: format!("the user's reference trajectory ({} frames)", r.times.len()),
            u: r.times.iter().map(|t| t / last).collect(),
            values,
            keyframes: Vec::new(),
        });
    }
    let keyframes = project.keyframe_poses()?;
    let spline = SplineMotion::from_keyframes_at_rest(
        &keyframes,
        project.spline.control_points,
        project.spline.t_f,
        project.at_rest,
    )
    .map_err(|e| format!("the keyframe-interpolated motion: {e}"))?;
    Ok(UserMotion {
        label: format!("the user's motion: {} keyframes (dots) interpolated", keyframes.len()),
        u: curve_u.to_vec(),
        values: sample_spline(&spline, curve_u),
        keyframes,
    })
}

/// Writes the figure to `path`.
pub fn write(path: &Path, project: &Project, model: &Model) -> Result<(), String> {
    let dofs = project
        .dof_indices(model)
        .map_err(|(f, m)| format!("field `{f}`: {m}"))?;
    let motion = project.motion()?;
    let curve_u: Vec<f64> = (0..CURVE_POINTS)
        .map(|i| i as f64 / (CURVE_POINTS - 1) as f64)
        .collect();
    let curve = sample_spline(&motion, &curve_u);
    let user = user_motion(project, &curve_u)?;
    write_png(path, figure_size(dofs.len()), |root| {
        let (header, body) = root.split_vertically(HEADER_HEIGHT);
        let legend = titled(
            &header,
            "Joint angles: the motion against the user's motion, over t / t_f",
        )?;
        draw_legend(
            &legend,
            &[
                (
                    MOTION_COLOUR,
                    3,
                    format!("the project's motion (t_f = {:.3} s)", motion.t_f),
                ),
                (USER_COLOUR, 3, user.label.clone()),
            ],
        )?;
        let cols = dofs.len().clamp(1, COLUMNS);
        let rows = dofs.len().div_ceil(cols).max(1);
        let panels = body.split_evenly((rows, cols));
        for (d, (&c, area)) in dofs.iter().zip(&panels).enumerate() {
            let coordinate = &model.coordinates[c];
            let (scale, unit, min_span) = match coordinate.motion_type {
                MotionType::Rotational => (180.0 / std::f64::consts::PI, "°", 2.0),
                MotionType::Translational => (1.0, "m", 0.02),
                MotionType::Coupled => (1.0, "", 0.02),
            };
            let mine: Vec<(f64, f64)> = curve_u.iter().zip(&curve[d]).map(|(&u, &v)| (u, v * scale)).collect();
            let theirs: Vec<(f64, f64)> = user
                .u
                .iter()
                .zip(&user.values[d])
                .map(|(&u, &v)| (u, v * scale))
                .collect();
            let marks: Vec<(f64, f64)> = user.keyframes.iter().map(|k| (k.u, k.pose[d] * scale)).collect();
            let (lo, hi) = padded_range(mine.iter().chain(&theirs).map(|p| p.1), min_span);
            let caption = if unit.is_empty() {
                coordinate.name.clone()
            } else {
                format!("{} ({unit})", coordinate.name)
            };
            let mut chart = ChartBuilder::on(area)
                .caption(caption, (FONT, CAPTION_SIZE))
                .margin(6)
                .x_label_area_size(22)
                .y_label_area_size(46)
                .build_cartesian_2d(0.0..1.0, lo..hi)
                .map_err(plot_error)?;
            chart
                .configure_mesh()
                .x_labels(5)
                .y_labels(5)
                .x_label_formatter(&|v| format!("{v:.1}"))
                .y_label_formatter(&|v| tick_label(*v, hi - lo))
                .label_style((FONT, LABEL_SIZE))
                .light_line_style(GRID_COLOUR.mix(0.5))
                .bold_line_style(GRID_COLOUR)
                .draw()
                .map_err(plot_error)?;
            chart
                .draw_series(LineSeries::new(theirs, USER_COLOUR.stroke_width(2)))
                .map_err(plot_error)?;
            chart
                .draw_series(marks.into_iter().map(|p| Circle::new(p, 4, USER_COLOUR.filled())))
                .map_err(plot_error)?;
            chart
                .draw_series(LineSeries::new(mine, MOTION_COLOUR.stroke_width(2)))
                .map_err(plot_error)?;
        }
        Ok(())
    })
}

/// A tick label with as many decimals as a span of `span` needs.
fn tick_label(v: f64, span: f64) -> String {
    let decimals = if span >= 20.0 {
        0
    } else if span >= 2.0 {
        1
    } else if span >= 0.2 {
        2
    } else {
        3
    };
    fixed(v, decimals)
}
