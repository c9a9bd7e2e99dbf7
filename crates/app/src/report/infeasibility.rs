//! Figure 2, `infeasibility.png`: K at each sample over time (log scale, N²·m²) with ε as a
//! dashed line in [`LIMIT_COLOUR`]; samples above ε are drawn as larger orange dots; K's three
//! parts (torques beyond strength, balance, planted-foot slip: [`KParts`]) as thin lines, so
//! the figure says why a sample is infeasible. A value of 0 (exactly feasible) is drawn on the
//! axis floor (see [`log_range`]).

use std::path::Path;

use plotters::prelude::*;

use super::canvas::{
    CAPTION_SIZE, FONT, GRID_COLOUR, LABEL_SIZE, LIMIT_COLOUR, MOTION_COLOUR, USER_COLOUR, draw_legend, log_label,
    log_range, plot_error, titled, write_png,
};
use super::evaluation::{KParts, MotionReport};

/// Colours of K's parts, in [`KParts::NAMES`] order (green, purple, brown of the tab10 palette).
const PART_COLOURS: [RGBColor; 3] = [RGBColor(44, 160, 44), RGBColor(148, 103, 189), RGBColor(140, 86, 75)];

/// The figure's size (px).
pub const FIGURE_SIZE: (u32, u32) = (1200, 700);

/// Writes the figure to `path`.
pub fn write(path: &Path, report: &MotionReport) -> Result<(), String> {
    let (lo, hi) = log_range(report.k.iter().copied().chain([report.epsilon]));
    let t_f = report.t_f;
    write_png(path, FIGURE_SIZE, |root| {
        let (header, plot) = root.split_vertically(80);
        let legend = titled(
            &header,
            &format!(
                "Infeasibility K per sample: max K = {:.4} N²·m², ε = {} ({})",
                report.max_k(),
                report.epsilon,
                if report.feasible() { "feasible" } else { "infeasible" }
            ),
        )?;
        let mut entries = vec![
            (MOTION_COLOUR, 3, format!("K at the {} samples", report.n_samples())),
            (LIMIT_COLOUR, 3, format!("ε = {} N²·m²", report.epsilon)),
        ];
        for (colour, name) in PART_COLOURS.iter().zip(KParts::SHORT_NAMES) {
            entries.push((*colour, 2, name.to_string()));
        }
        let above = report.k.iter().filter(|k| **k > report.epsilon).count();
        if above > 0 {
            entries.push((USER_COLOUR, 3, format!("K > ε ({above} samples)")));
        }
        draw_legend(&legend, &entries)?;
        let mut chart = ChartBuilder::on(&plot)
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..t_f, (lo..hi).log_scale())
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc("K (N²·m²)")
            .x_labels(10)
            .y_labels(12)
            .x_label_formatter(&|v| format!("{v:.2}"))
            .y_label_formatter(&|v| log_label(*v))
            .label_style((FONT, LABEL_SIZE + 2))
            .axis_desc_style((FONT, CAPTION_SIZE))
            .light_line_style(GRID_COLOUR.mix(0.5))
            .bold_line_style(GRID_COLOUR)
            .draw()
            .map_err(plot_error)?;
        let points: Vec<(f64, f64)> = report
            .times
            .iter()
            .zip(&report.k)
            .map(|(&t, &k)| (t, k.max(lo)))
            .collect();
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, report.epsilon), (t_f, report.epsilon)],
                12,
                8,
                LIMIT_COLOUR.stroke_width(3),
            ))
            .map_err(plot_error)?;
        for (part, colour) in PART_COLOURS.iter().enumerate() {
            let values: Vec<(f64, f64)> = report
                .times
                .iter()
                .zip(&report.k_parts)
                .map(|(&t, p)| (t, p.values()[part].max(lo)))
                .collect();
            chart
                .draw_series(LineSeries::new(values.clone(), colour.stroke_width(1)))
                .map_err(plot_error)?;
            chart
                .draw_series(values.iter().map(|&p| Cross::new(p, 4, colour.stroke_width(1))))
                .map_err(plot_error)?;
        }
        chart
            .draw_series(LineSeries::new(points.clone(), MOTION_COLOUR.stroke_width(2)))
            .map_err(plot_error)?;
        chart
            .draw_series(points.iter().zip(&report.k).map(|(&p, &k)| {
                if k > report.epsilon {
                    Circle::new(p, 6, USER_COLOUR.filled())
                } else {
                    Circle::new(p, 4, MOTION_COLOUR.filled())
                }
            }))
            .map_err(plot_error)?;
        Ok(())
    })
}
