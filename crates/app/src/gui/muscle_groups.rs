//! The muscle-group panel: for each muscle group of the model (the groups `sinew report` and
//! `sinew repair --remove/--scale` name) a strength factor 0–2 on F0 and a remove box (paper §9:
//! a weakened, missing or trained muscle). Apply turns them into the project's strength edits
//! (`MuscleEditSpec { target, scale }`, on top of the project's own; factors multiply, so a
//! muscle in two edited groups gets both) and rebuilds the session's feasibility problem with the
//! edited body ([`AppState::rebuilt`]).

use eframe::egui::{self, RichText};
use sinew_optim::project::MuscleEditSpec;

use super::app::AppState;

/// The factor range of the sliders.
pub const SCALE_RANGE: std::ops::RangeInclusive<f64> = 0.0..=2.0;

/// One group's setting.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupSetting {
    /// The group's name.
    pub name: String,
    /// How many muscles it has.
    pub muscles: usize,
    /// Factor on F0 of its muscles.
    pub scale: f64,
    /// Removed (factor 0, exactly zero force).
    pub removed: bool,
}

/// The panel: the project's own edits, a setting per group and the edits last applied.
pub struct MuscleGroupPanel {
    base: Vec<MuscleEditSpec>,
    groups: Vec<GroupSetting>,
    applied: Vec<MuscleEditSpec>,
    filter: String,
    /// max K of the displayed motion before the last Apply, for "was … now …".
    pub max_k_before: Option<f64>,
}

impl MuscleGroupPanel {
    /// The panel for `state`'s model, every group at factor 1.
    pub fn new(state: &AppState) -> Self {
        let groups = state
            .problem
            .body
            .model
            .groups
            .iter()
            .filter(|g| !g.muscles.is_empty())
            .map(|g| GroupSetting {
                name: g.name.clone(),
                muscles: g.muscles.len(),
                scale: 1.0,
                removed: false,
            })
            .collect();
        Self {
            base: state.project.muscle_edits.clone(),
            groups,
            applied: Vec::new(),
            filter: String::new(),
            max_k_before: None,
        }
    }

    /// Sets a group's remove box; false when the model has no such group.
    #[cfg(test)]
    pub fn set_removed(&mut self, group: &str, removed: bool) -> bool {
        match self.groups.iter_mut().find(|g| g.name == group) {
            Some(g) => {
                g.removed = removed;
                true
            }
            None => false,
        }
    }

    /// Sets a group's factor (clamped to [`SCALE_RANGE`]); false when the model has no such
    /// group.
    #[cfg(test)]
    pub fn set_scale(&mut self, group: &str, scale: f64) -> bool {
        match self.groups.iter_mut().find(|g| g.name == group) {
            Some(g) => {
                g.scale = if scale.is_finite() {
                    scale.clamp(*SCALE_RANGE.start(), *SCALE_RANGE.end())
                } else {
                    1.0
                };
                true
            }
            None => false,
        }
    }

    /// The edits the settings stand for: a removed group at 0, a scaled one at its factor.
    pub fn edits(&self) -> Vec<MuscleEditSpec> {
        self.groups
            .iter()
            .filter_map(|g| {
                let scale = if g.removed { 0.0 } else { g.scale };
                (scale != 1.0).then(|| MuscleEditSpec {
                    target: g.name.clone(),
                    scale,
                })
            })
            .collect()
    }

    /// The session rebuilt with the settings' edits on top of the project's own (the project
    /// and its motion otherwise unchanged).
    pub fn edited_state(&self, state: &AppState) -> Result<(AppState, Vec<MuscleEditSpec>), String> {
        let edits = self.edits();
        let all = self.base.iter().cloned().chain(edits.iter().cloned()).collect();
        let rebuilt = state.rebuilt(|p| p.muscle_edits = all)?;
        Ok((rebuilt, edits))
    }

    /// Records that `edits` were applied.
    pub fn mark_applied(&mut self, edits: Vec<MuscleEditSpec>) {
        self.applied = edits;
    }

    /// Draws the panel; true when Apply was clicked. `enabled`: no solver runs. `max_k_now`:
    /// max K of the displayed motion by the current body, when known.
    pub fn show(&mut self, ui: &mut egui::Ui, enabled: bool, max_k_now: Option<f64>) -> bool {
        let mut apply = false;
        let pending = self.edits() != self.applied;
        ui.horizontal(|ui| {
            if ui
                .add_enabled(enabled && pending, egui::Button::new("Apply edits"))
                .on_hover_text("Rebuild the feasibility problem with the edited body and evaluate K per sample")
                .clicked()
            {
                apply = true;
            }
            if ui
                .add_enabled(
                    self.groups.iter().any(|g| g.removed || g.scale != 1.0),
                    egui::Button::new("All at 1"),
                )
                .clicked()
            {
                for g in &mut self.groups {
                    g.removed = false;
                    g.scale = 1.0;
                }
            }
        });
        let edited = self.applied.len();
        ui.label(if edited == 0 {
            "body: as the project defines it".to_string()
        } else {
            let names: Vec<String> = self
                .applied
                .iter()
                .map(|e| {
                    if e.scale == 0.0 {
                        format!("−{}", e.target)
                    } else {
                        format!("{}×{}", e.target, e.scale)
                    }
                })
                .collect();
            format!("body edits: {}", names.join(", "))
        });
        if let (Some(before), Some(now)) = (self.max_k_before, max_k_now)
            && edited > 0
        {
            ui.label(format!(
                "max K of the displayed motion: {before:.3e} -> {now:.3e} N²·m²"
            ));
        }
        ui.horizontal(|ui| {
            let label = ui.label("filter");
            ui.add(egui::TextEdit::singleline(&mut self.filter).desired_width(120.0))
                .labelled_by(label.id);
        });
        let filter = self.filter.trim().to_lowercase();
        egui::ScrollArea::vertical()
            .id_salt("sinew-groups-scroll")
            .max_height(220.0)
            .show(ui, |ui| {
                egui::Grid::new("sinew-groups")
                    .num_columns(3)
                    .spacing([8.0, 2.0])
                    .show(ui, |ui| {
                        for g in self
                            .groups
                            .iter_mut()
                            .filter(|g| filter.is_empty() || g.name.to_lowercase().contains(&filter))
                        {
                            let label = ui
                                .label(RichText::new(&g.name).monospace())
                                .on_hover_text(format!("{} muscles", g.muscles));
                            ui.add_enabled(
                                !g.removed,
                                egui::Slider::new(&mut g.scale, SCALE_RANGE).fixed_decimals(2),
                            )
                            .labelled_by(label.id);
                            ui.checkbox(&mut g.removed, "remove");
                            ui.end_row();
                        }
                    });
            });
        apply
    }
}
