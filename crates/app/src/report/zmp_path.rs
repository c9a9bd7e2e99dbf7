//! Figure 4, `zmp_path.png`: top view of the floor (forward x up the page, the body's right +z
//! to the right, equal scales): each contact phase's support polygon (the hull of its
//! supporting soles' planted vertices, filled lightly in the phase's colour), the ZMP at every
//! sample where the ground is pressed (dots in the colour of the sample's phase, joined in time
//! order; a sample whose ZMP lies outside the support polygon it is measured against is a red
//! cross) and the centre of mass projected on the floor (grey rings).

use std::path::Path;

use glam::DVec2;
use plotters::prelude::*;

use plotters::style::text_anchor::{HPos, Pos, VPos};
use sinew_optim::contact::Stance;

use super::canvas::{CAPTION_SIZE, FONT, GRID_COLOUR, LABEL_SIZE, PALETTE, fixed, plot_error, titled, write_png};
use super::evaluation::MotionReport;

/// The figure's size (px).
pub const FIGURE_SIZE: (u32, u32) = (1000, 1000);
const HEADER_HEIGHT: u32 = 60;
const MARGIN: u32 = 20;
const X_LABEL_AREA: u32 = 50;
const Y_LABEL_AREA: u32 = 80;
/// Space around the data (m).
const PADDING: f64 = 0.05;
/// A ZMP outside the support polygon.
const OUTSIDE_COLOUR: RGBColor = RGBColor(214, 39, 40);
/// The centre of mass.
const COM_COLOUR: RGBColor = RGBColor(150, 150, 150);

/// The axis ranges (horizontal z, vertical x) around `points` with equal metres per pixel on
/// a `width` × `height` plot.
fn equal_scale_ranges(points: &[DVec2], width: f64, height: f64) -> ((f64, f64), (f64, f64)) {
    let (mut x_lo, mut x_hi, mut z_lo, mut z_hi) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in points.iter().filter(|p| p.is_finite()) {
        x_lo = x_lo.min(p.x);
        x_hi = x_hi.max(p.x);
        z_lo = z_lo.min(p.y);
        z_hi = z_hi.max(p.y);
    }
    if x_lo > x_hi {
        (x_lo, x_hi, z_lo, z_hi) = (0.0, 0.0, 0.0, 0.0);
    }
    let (x_lo, x_hi, z_lo, z_hi) = (x_lo - PADDING, x_hi + PADDING, z_lo - PADDING, z_hi + PADDING);
    let per_pixel = ((z_hi - z_lo) / width).max((x_hi - x_lo) / height);
    let (zc, xc) = (0.5 * (z_lo + z_hi), 0.5 * (x_lo + x_hi));
    let (hz, hx) = (0.5 * per_pixel * width, 0.5 * per_pixel * height);
    ((zc - hz, zc + hz), (xc - hx, xc + hx))
}

/// Writes the figure to `path`.
pub fn write(path: &Path, report: &MotionReport) -> Result<(), String> {
    let mut all: Vec<DVec2> = report.phases.iter().flat_map(|p| p.outline.iter().copied()).collect();
    all.extend(report.zmp.iter().flatten());
    all.extend(&report.com);
    let plot_w = (FIGURE_SIZE.0 - 2 * MARGIN - Y_LABEL_AREA) as f64;
    let plot_h = (FIGURE_SIZE.1 - HEADER_HEIGHT - 2 * MARGIN - X_LABEL_AREA) as f64;
    let ((z_lo, z_hi), (x_lo, x_hi)) = equal_scale_ranges(&all, plot_w, plot_h);
    let title = format!("ZMP path (top view): {}", report.zmp_summary());
    // (z, x) as drawn.
    let at = |p: DVec2| (p.y, p.x);
    write_png(path, FIGURE_SIZE, |root| {
        let (header, body) = root.split_vertically(HEADER_HEIGHT);
        titled(&header, &title)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(z_lo..z_hi, x_lo..x_hi)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("z (m), +z to the body's right")
            .y_desc("x (m), forward")
            .x_labels(10)
            .y_labels(10)
            .x_label_formatter(&|v| fixed(*v, 2))
            .y_label_formatter(&|v| fixed(*v, 2))
            .label_style((FONT, LABEL_SIZE + 1))
            .axis_desc_style((FONT, CAPTION_SIZE))
            .light_line_style(GRID_COLOUR.mix(0.5))
            .bold_line_style(GRID_COLOUR)
            .draw()
            .map_err(plot_error)?;
        for (k, phase) in report.phases.iter().enumerate() {
            if phase.outline.len() < 3 {
                continue;
            }
            let colour = PALETTE[k % PALETTE.len()];
            let ring: Vec<(f64, f64)> = phase.outline.iter().map(|&p| at(p)).collect();
            chart
                .draw_series(std::iter::once(Polygon::new(ring.clone(), colour.mix(0.15))))
                .map_err(plot_error)?;
            let mut closed = ring;
            closed.push(closed[0]);
            chart
                .draw_series(std::iter::once(PathElement::new(closed, colour.stroke_width(3))))
                .map_err(plot_error)?
                .label(format!(
                    "support, phase {k}: {} (u {:.2} to {:.2})",
                    stance_name(phase.stance),
                    phase.start,
                    phase.end
                ))
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], colour.stroke_width(3)));
        }
        chart
            .draw_series(
                report
                    .com
                    .iter()
                    .map(|&p| Circle::new(at(p), 5, COM_COLOUR.stroke_width(1))),
            )
            .map_err(plot_error)?
            .label("centre of mass (floor projection)")
            .legend(|(x, y)| Circle::new((x + 12, y), 5, COM_COLOUR.stroke_width(1)));
        let path_points: Vec<(f64, f64)> = report.zmp.iter().flatten().map(|&p| at(p)).collect();
        chart
            .draw_series(LineSeries::new(path_points, BLACK.mix(0.6).stroke_width(1)))
            .map_err(plot_error)?
            .label("ZMP, in time order")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], BLACK.mix(0.6).stroke_width(1)));
        for (i, zmp) in report.zmp.iter().enumerate() {
            let Some(p) = zmp else { continue };
            let colour = PALETTE[report.phase_of_sample[i] % PALETTE.len()];
            if report.zmp_distance[i] > 0.0 {
                chart
                    .draw_series(std::iter::once(Cross::new(at(*p), 7, OUTSIDE_COLOUR.stroke_width(3))))
                    .map_err(plot_error)?;
            } else {
                chart
                    .draw_series(std::iter::once(Circle::new(at(*p), 5, colour.filled())))
                    .map_err(plot_error)?;
            }
        }
        // Where the path starts (label to the left) and ends (to the right).
        let ends = [
            (report.zmp.iter().flatten().next(), "start", HPos::Right, -10),
            (report.zmp.iter().flatten().last(), "end", HPos::Left, 10),
        ];
        for (p, label, h_pos, dx) in ends {
            let Some(&p) = p else { continue };
            let style = (FONT, LABEL_SIZE + 3)
                .into_text_style(&body)
                .pos(Pos::new(h_pos, VPos::Center));
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at(at(p)) + Text::new(label.to_string(), (dx, 0), style),
                ))
                .map_err(plot_error)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font((FONT, LABEL_SIZE + 1))
            .draw()
            .map_err(plot_error)?;
        Ok(())
    })
}

/// A stance in words.
fn stance_name(stance: Stance) -> &'static str {
    match stance {
        Stance::None => "flight",
        Stance::Left => "left foot",
        Stance::Right => "right foot",
        Stance::Both => "both feet",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_scale_ranges_have_equal_metres_per_pixel_and_hold_the_points() {
        let pts = [DVec2::new(0.0, 0.0), DVec2::new(0.3, 0.1)];
        let ((z0, z1), (x0, x1)) = equal_scale_ranges(&pts, 800.0, 400.0);
        assert!(((z1 - z0) / 800.0 - (x1 - x0) / 400.0).abs() < 1e-12);
        for p in pts {
            assert!(p.y > z0 && p.y < z1 && p.x > x0 && p.x < x1);
        }
    }
}
