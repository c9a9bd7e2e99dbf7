//! Figure 3, `muscle_forces.png`: f/f^max over time of the muscles of chosen groups, one panel
//! per group: a line per member muscle and, thick and black, the group's Σf / Σf^max. Forces
//! and f^max are the feasibility QP's at each sample (f^max from Hill equilibrium at a = 1 with
//! the fibre velocity of the forward-repeated fibre lengths, after the strength edits); a muscle
//! with f^max = 0 (removed) has no line.

use std::path::Path;

use plotters::prelude::*;
use sinew_core::Model;

use super::canvas::{
    CAPTION_SIZE, FONT, GRID_COLOUR, LABEL_SIZE, LegendEntry, PALETTE, draw_legend_column, plot_error, titled,
    write_png,
};
use super::evaluation::MotionReport;

/// The groups drawn without `--groups`, for the kick (paper §9.1): the kicking (right) leg's
/// hip flexors and knee extensors, and the supporting (left) leg's plantarflexors. Those the
/// model lacks are left out.
pub const DEFAULT_GROUPS: [&str; 3] = ["iliopsoas_r", "quadriceps_r", "soleus_gastroc_l"];
/// Width (px).
pub const WIDTH: u32 = 1200;
/// One group's panel height (px).
pub const PANEL_HEIGHT: u32 = 300;
/// The title strip (px).
pub const HEADER_HEIGHT: u32 = 60;
/// Room right of each panel's plot for its legend (px).
const LEGEND_WIDTH: u32 = 230;

/// The figure's size for `n_groups` groups.
pub fn figure_size(n_groups: usize) -> (u32, u32) {
    (WIDTH, HEADER_HEIGHT + n_groups.max(1) as u32 * PANEL_HEIGHT)
}

/// The groups to draw: `requested` (each must be a muscle group of `model`; the error names
/// the group and lists the model's), or [`DEFAULT_GROUPS`] that `model` has. An empty list is
/// an error.
pub fn resolve_groups(requested: Option<&[String]>, model: &Model) -> Result<Vec<String>, String> {
    let names: Vec<String> = match requested {
        Some(list) => {
            let list: Vec<String> = list
                .iter()
                .map(|g| g.trim().to_string())
                .filter(|g| !g.is_empty())
                .collect();
            if list.is_empty() {
                return Err("--groups: no group named".into());
            }
            if let Some(bad) = list.iter().find(|g| model.group(g).is_none()) {
                let known: Vec<&str> = model.groups.iter().map(|g| g.name.as_str()).collect();
                return Err(format!(
                    "--groups {bad}: the model has no muscle group of that name (groups: {})",
                    if known.is_empty() {
                        "none".to_string()
                    } else {
                        known.join(", ")
                    }
                ));
            }
            list
        }
        None => DEFAULT_GROUPS
            .iter()
            .filter(|g| model.group(g).is_some())
            .map(|g| g.to_string())
            .collect(),
    };
    if names.is_empty() {
        return Err(format!(
            "the model has none of the default muscle groups ({}): name some with --groups",
            DEFAULT_GROUPS.join(", ")
        ));
    }
    Ok(names)
}

/// Writes the figure for `groups` (names of `model`'s muscle groups) to `path`.
pub fn write(path: &Path, report: &MotionReport, model: &Model, groups: &[String]) -> Result<(), String> {
    let t_f = report.t_f;
    write_png(path, figure_size(groups.len()), |root| {
        let body = titled(root, "Muscle force / f^max over time, by group")?;
        let panels = body.split_evenly((groups.len().max(1), 1));
        for (name, area) in groups.iter().zip(&panels) {
            let group = model
                .group(name)
                .ok_or_else(|| format!("the model has no muscle group '{name}'"))?;
            let mut chart = ChartBuilder::on(area)
                .caption(name.as_str(), (FONT, CAPTION_SIZE + 2))
                .margin(12)
                .margin_right(LEGEND_WIDTH)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(0.0..t_f, 0.0..1.05)
                .map_err(plot_error)?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc("f / f^max")
                .x_labels(10)
                .y_labels(6)
                .x_label_formatter(&|v| format!("{v:.2}"))
                .y_label_formatter(&|v| format!("{v:.1}"))
                .label_style((FONT, LABEL_SIZE + 1))
                .axis_desc_style((FONT, LABEL_SIZE + 1))
                .light_line_style(GRID_COLOUR.mix(0.5))
                .bold_line_style(GRID_COLOUR)
                .draw()
                .map_err(plot_error)?;
            let mut legend: Vec<LegendEntry> = Vec::new();
            for (k, &m) in group.muscles.iter().enumerate() {
                let colour = PALETTE[k % PALETTE.len()];
                let points: Vec<(f64, f64)> = (0..report.n_samples())
                    .filter(|&i| report.max_forces[i][m] > 0.0)
                    .map(|i| (report.times[i], report.forces[i][m] / report.max_forces[i][m]))
                    .collect();
                if points.is_empty() {
                    continue;
                }
                chart
                    .draw_series(LineSeries::new(points, colour.stroke_width(2)))
                    .map_err(plot_error)?;
                legend.push((colour, 3, model.muscles[m].name.clone()));
            }
            let total: Vec<(f64, f64)> = (0..report.n_samples())
                .filter_map(|i| {
                    let (f, max) = group.muscles.iter().fold((0.0, 0.0), |(f, max), &m| {
                        (f + report.forces[i][m], max + report.max_forces[i][m])
                    });
                    (max > 0.0).then(|| (report.times[i], f / max))
                })
                .collect();
            chart
                .draw_series(LineSeries::new(total, BLACK.stroke_width(4)))
                .map_err(plot_error)?;
            legend.push((BLACK, 4, "group: Σf / Σf^max".to_string()));
            let (width, _) = area.dim_in_pixel();
            draw_legend_column(area, (width as i32 - LEGEND_WIDTH as i32 + 20, 50), &legend)?;
        }
        Ok(())
    })
}
