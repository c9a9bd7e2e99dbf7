//! The plots under the viewport, in tabs (egui_plot 0.38, the release for egui 0.37): K per
//! sample against ε on a log scale, f / f^max over time of chosen muscles (a muscle picker), the
//! ZMP path in the support polygons (top view, equal scales) and, after a Fatigue run, each
//! muscle group's lowest f^N over the repetitions. The series are the pure functions below, from
//! the display's force pass ([`MotionForces`], the same per-sample evaluation as the repair's) and
//! the fatigue run's reports, so that what is drawn is what the library computed.

use eframe::egui::{self, Color32, RichText};
use egui_plot::{HLine, Legend, Line, LineStyle, MarkerShape, Plot, PlotPoints, Points, Polygon, VLine};
use sinew_core::Model;
use sinew_optim::fatigue_retarget::RepetitionReport;

use super::forces::MotionForces;
use crate::report::evaluation::SupportPhase;
use crate::report::muscle_forces::DEFAULT_GROUPS;

/// K below this (N²·m²) is drawn at this value on the log scale (log 0 is −∞).
pub const K_FLOOR: f64 = 1e-9;
/// How many groups the fatigue plot draws (the most tired at the last repetition).
pub const FATIGUE_GROUPS_SHOWN: usize = 6;
/// Default height of the plot area (points).
pub const DEFAULT_HEIGHT: f32 = 210.0;

/// Line colours (Tableau 10).
const PALETTE: [Color32; 8] = [
    Color32::from_rgb(78, 121, 167),
    Color32::from_rgb(242, 142, 43),
    Color32::from_rgb(225, 87, 89),
    Color32::from_rgb(118, 183, 178),
    Color32::from_rgb(89, 161, 79),
    Color32::from_rgb(237, 201, 72),
    Color32::from_rgb(176, 122, 161),
    Color32::from_rgb(255, 157, 167),
];

/// (t, Kᵢ) per sample.
pub fn k_series(forces: &MotionForces) -> Vec<[f64; 2]> {
    forces.samples.iter().map(|s| [s.t, s.k]).collect()
}

/// (t, log₁₀ max(Kᵢ, [`K_FLOOR`])): the K plot's line.
pub fn k_log_series(forces: &MotionForces) -> Vec<[f64; 2]> {
    k_series(forces)
        .into_iter()
        .map(|[t, k]| [t, k.max(K_FLOOR).log10()])
        .collect()
}

/// (t, f / f^max) of muscle `m` at the samples where f^max > 0 (a removed muscle has none).
pub fn force_share_series(forces: &MotionForces, m: usize) -> Vec<[f64; 2]> {
    forces
        .samples
        .iter()
        .filter_map(|s| {
            let (f, max) = (*s.force.get(m)?, *s.max.get(m)?);
            (max > 0.0).then(|| [s.t, f / max])
        })
        .collect()
}

/// The ZMP at the samples where the ground is pressed, as the top view draws it: (z, x) m, the
/// body's right (+z) to the right and forward (x) up.
pub fn zmp_series(forces: &MotionForces) -> Vec<[f64; 2]> {
    forces
        .samples
        .iter()
        .filter_map(|s| s.zmp)
        .map(|p| [p.z, p.x])
        .collect()
}

/// One support polygon as the top view draws it, (z, x) m.
pub fn support_outline(phase: &SupportPhase) -> Vec<[f64; 2]> {
    phase.outline.iter().map(|p| [p.y, p.x]).collect()
}

/// Each drawn group's lowest f^N over the repetitions: (repetition, f^N), starting fresh
/// (repetition 0, f^N = 1), for the [`FATIGUE_GROUPS_SHOWN`] groups lowest after the last
/// repetition; then the lowest f^N of any muscle, named "lowest of all".
pub fn fatigue_series(reports: &[RepetitionReport]) -> Vec<(String, Vec<[f64; 2]>)> {
    let Some(last) = reports.last() else {
        return Vec::new();
    };
    let mut groups: Vec<_> = last.group_fatigue.iter().collect();
    groups.sort_by(|a, b| a.lowest.total_cmp(&b.lowest));
    let mut out: Vec<(String, Vec<[f64; 2]>)> = groups
        .iter()
        .take(FATIGUE_GROUPS_SHOWN)
        .map(|g| {
            let mut points = vec![[0.0, 1.0]];
            points.extend(reports.iter().filter_map(|r| {
                r.group_fatigue
                    .iter()
                    .find(|x| x.group == g.group)
                    .map(|x| [r.repetition as f64, x.lowest])
            }));
            (g.group.clone(), points)
        })
        .collect();
    let mut lowest = vec![[0.0, 1.0]];
    lowest.extend(reports.iter().map(|r| [r.repetition as f64, r.lowest_fatigue]));
    out.push(("lowest of all".into(), lowest));
    out
}

/// The plot tabs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlotTab {
    /// K per sample.
    K,
    /// f / f^max over time.
    Forces,
    /// The ZMP path.
    Zmp,
    /// Fatigue over repetitions.
    Fatigue,
}

impl PlotTab {
    const ALL: [PlotTab; 4] = [Self::K, Self::Forces, Self::Zmp, Self::Fatigue];

    fn label(self) -> &'static str {
        match self {
            Self::K => "K per sample",
            Self::Forces => "Forces",
            Self::Zmp => "ZMP path",
            Self::Fatigue => "Fatigue",
        }
    }
}

/// What the plots draw this frame.
pub struct PlotView<'a> {
    /// The display's force pass.
    pub forces: Option<&'a MotionForces>,
    /// ε (N²·m²).
    pub epsilon: f64,
    /// The playhead (s).
    pub time: f64,
    /// The model (muscle names).
    pub model: &'a Model,
    /// The support polygon of each contact phase.
    pub phases: &'a [SupportPhase],
    /// The last fatigue run's repetitions.
    pub fatigue: &'a [RepetitionReport],
}

/// The plot area's state: whether it is open, the tab, the chosen muscles.
pub struct PlotPanel {
    /// Whether the plots are shown.
    pub open: bool,
    /// The tab shown.
    pub tab: PlotTab,
    /// The muscles of the force plot (model indices).
    pub muscles: Vec<usize>,
}

impl PlotPanel {
    /// Open on K, with the first muscle of each of the report's default groups
    /// ([`DEFAULT_GROUPS`]) that the model has.
    pub fn new(model: &Model) -> Self {
        let muscles = DEFAULT_GROUPS
            .iter()
            .filter_map(|g| model.group(g))
            .filter_map(|g| g.muscles.first().copied())
            .collect();
        Self {
            open: true,
            tab: PlotTab::K,
            muscles,
        }
    }

    /// The header row (the tabs and the open/close toggle).
    pub fn header(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let arrow = if self.open { "Hide plots" } else { "Show plots" };
            if ui
                .selectable_label(false, RichText::new(arrow).strong())
                .on_hover_text("Show or hide the plots")
                .clicked()
            {
                self.open = !self.open;
            }
            if self.open {
                ui.separator();
                for tab in PlotTab::ALL {
                    ui.selectable_value(&mut self.tab, tab, tab.label());
                }
            }
        });
    }

    /// Draws the open tab.
    pub fn show(&mut self, ui: &mut egui::Ui, view: &PlotView<'_>) {
        match self.tab {
            PlotTab::K => k_plot(ui, view),
            PlotTab::Forces => self.force_plot(ui, view),
            PlotTab::Zmp => zmp_plot(ui, view),
            PlotTab::Fatigue => fatigue_plot(ui, view),
        }
    }

    fn force_plot(&mut self, ui: &mut egui::Ui, view: &PlotView<'_>) {
        let names = &view.model.muscles;
        ui.horizontal_wrapped(|ui| {
            let mut add = None;
            let label = ui.label("muscles");
            egui::ComboBox::from_id_salt("sinew-muscle-picker")
                .selected_text("add a muscle…")
                .height(300.0)
                .show_ui(ui, |ui| {
                    for (m, muscle) in names.iter().enumerate() {
                        if !self.muscles.contains(&m) && ui.selectable_label(false, &muscle.name).clicked() {
                            add = Some(m);
                        }
                    }
                })
                .response
                .labelled_by(label.id);
            if let Some(m) = add {
                self.muscles.push(m);
            }
            let mut remove = None;
            for (k, &m) in self.muscles.iter().enumerate() {
                let name = names.get(m).map(|x| x.name.as_str()).unwrap_or("?");
                let text = RichText::new(format!("{name} ×")).color(PALETTE[k % PALETTE.len()]);
                if ui.small_button(text).on_hover_text("Remove from the plot").clicked() {
                    remove = Some(k);
                }
            }
            if let Some(k) = remove {
                self.muscles.remove(k);
            }
        });
        let Some(forces) = view.forces else {
            ui.label(RichText::new("computing muscle forces…").weak());
            return;
        };
        Plot::new("sinew-force-plot")
            .legend(Legend::default())
            .x_axis_label("t (s)")
            .y_axis_label("f / f^max")
            .include_x(0.0)
            .include_x(forces.t_f)
            .include_y(0.0)
            .include_y(1.05)
            .show(ui, |plot| {
                for (k, &m) in self.muscles.iter().enumerate() {
                    let Some(muscle) = names.get(m) else { continue };
                    let points = force_share_series(forces, m);
                    if points.is_empty() {
                        continue;
                    }
                    plot.line(
                        Line::new(muscle.name.clone(), PlotPoints::from(points))
                            .color(PALETTE[k % PALETTE.len()])
                            .width(2.0),
                    );
                }
                plot.vline(VLine::new("t", view.time).color(Color32::from_gray(160)));
            });
    }
}

fn k_plot(ui: &mut egui::Ui, view: &PlotView<'_>) {
    let Some(forces) = view.forces else {
        ui.label(RichText::new("computing K per sample…").weak());
        return;
    };
    let eps = view.epsilon.max(K_FLOOR).log10();
    Plot::new("sinew-k-plot")
        .legend(Legend::default())
        .x_axis_label("t (s)")
        .y_axis_label("K (N²·m², log scale)")
        .y_axis_formatter(|mark, _| {
            if (mark.value - mark.value.round()).abs() < 1e-9 {
                format!("1e{}", mark.value.round())
            } else {
                String::new()
            }
        })
        .include_x(0.0)
        .include_x(forces.t_f)
        .include_y(eps - 1.0)
        .include_y(eps + 1.0)
        .show(ui, |plot| {
            let series = k_log_series(forces);
            let feasible: Vec<[f64; 2]> = series.iter().copied().filter(|p| p[1] <= eps).collect();
            let above: Vec<[f64; 2]> = series.iter().copied().filter(|p| p[1] > eps).collect();
            plot.line(
                Line::new("K", PlotPoints::from(series))
                    .color(Color32::from_rgb(78, 121, 167))
                    .width(2.0),
            );
            plot.points(
                Points::new("K ≤ ε", PlotPoints::from(feasible))
                    .color(Color32::from_rgb(70, 180, 90))
                    .radius(3.5)
                    .shape(MarkerShape::Circle),
            );
            plot.points(
                Points::new("K > ε", PlotPoints::from(above))
                    .color(Color32::from_rgb(225, 87, 89))
                    .radius(3.5)
                    .shape(MarkerShape::Circle),
            );
            plot.hline(
                HLine::new(format!("ε = {}", view.epsilon), eps)
                    .color(Color32::from_rgb(240, 190, 60))
                    .style(LineStyle::dashed_loose()),
            );
            plot.vline(VLine::new("t", view.time).color(Color32::from_gray(160)));
        });
}

fn zmp_plot(ui: &mut egui::Ui, view: &PlotView<'_>) {
    let Some(forces) = view.forces else {
        ui.label(RichText::new("computing the ZMP…").weak());
        return;
    };
    Plot::new("sinew-zmp-plot")
        .legend(Legend::default())
        .data_aspect(1.0)
        .x_axis_label("z (m), +z to the body's right")
        .y_axis_label("x (m), forward")
        .show(ui, |plot| {
            for (k, phase) in view.phases.iter().enumerate() {
                if phase.outline.len() < 3 {
                    continue;
                }
                let colour = PALETTE[k % PALETTE.len()];
                plot.polygon(
                    Polygon::new(
                        format!("support {k} (u {:.2}–{:.2})", phase.start, phase.end),
                        PlotPoints::from(support_outline(phase)),
                    )
                    .stroke(egui::Stroke::new(2.0, colour))
                    .fill_color(colour.gamma_multiply(0.15)),
                );
            }
            let path = zmp_series(forces);
            plot.line(
                Line::new("ZMP in time order", PlotPoints::from(path.clone()))
                    .color(Color32::from_gray(200))
                    .width(1.0),
            );
            plot.points(
                Points::new("ZMP at the samples", PlotPoints::from(path))
                    .color(Color32::from_rgb(230, 30, 50))
                    .radius(3.0)
                    .filled(true),
            );
        });
}

fn fatigue_plot(ui: &mut egui::Ui, view: &PlotView<'_>) {
    if view.fatigue.is_empty() {
        ui.label(RichText::new("run Fatigue ×N to see the muscle groups tire over the repetitions").weak());
        return;
    }
    let series = fatigue_series(view.fatigue);
    let n = view.fatigue.len();
    Plot::new("sinew-fatigue-plot")
        .legend(Legend::default())
        .x_axis_label("repetition")
        .y_axis_label("lowest f^N of the group")
        .include_x(0.0)
        .include_x(n as f64)
        .include_y(1.0)
        .show(ui, |plot| {
            let last = series.len().saturating_sub(1);
            for (k, (name, points)) in series.into_iter().enumerate() {
                let line = Line::new(name, PlotPoints::from(points));
                plot.line(if k == last {
                    line.color(Color32::WHITE).width(3.0)
                } else {
                    line.color(PALETTE[k % PALETTE.len()]).width(1.5)
                });
            }
        });
}
