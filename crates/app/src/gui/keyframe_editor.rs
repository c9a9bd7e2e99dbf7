//! The keyframe editor: the edit commands (from the timeline's markers, the editor panel and the
//! keyboard), applied to the keyframes with the motion refitted after each ([`keyframe_set`]),
//! with undo and redo ([`History`]). A gesture (a marker or slider drag) is applied live frame by
//! frame and becomes one undo step when it ends. The panel has Add / Delete / Undo / Redo, the
//! "Repair while editing" checkbox and, for the selected keyframe, its time and one slider per DOF
//! within the model coordinate's range (angles in degrees).
//!
//! A refit is a 2·m × 2·m LU and one solve per DOF (microseconds for the shipped projects), so
//! every frame of a drag refits at once; the last and the longest refit times are kept and shown.

use std::time::{Duration, Instant};

use eframe::egui::{self, Key, RichText, SliderClamping};
use sinew_core::Model;
use sinew_core::model::MotionType;
use sinew_optim::at_rest::AtRest;
use sinew_optim::motion::{Keyframe, SplineMotion};
use sinew_optim::project::{ByDof, ProjectKeyframe};

use super::history::{EditState, History};
use super::keyframe_set::{self, pose_at, retime_range};

/// One DOF's slider: its name and range, and whether it is an angle (shown in degrees).
#[derive(Clone, Debug, PartialEq)]
pub struct DofSlider {
    /// The model coordinate's name.
    pub name: String,
    /// Its physiological range (rad or m).
    pub range: [f64; 2],
    /// Whether it is an angle.
    pub angle: bool,
}

impl DofSlider {
    /// The sliders of the model coordinates `dofs` (indices into the model's coordinates).
    pub fn for_model(model: &Model, dofs: &[usize]) -> Vec<Self> {
        dofs.iter()
            .filter_map(|&c| model.coordinates.get(c))
            .map(|c| Self {
                name: c.name.clone(),
                range: c.range,
                angle: c.motion_type == MotionType::Rotational,
            })
            .collect()
    }
}

/// What the user asked for.
#[derive(Clone, Debug, PartialEq)]
pub enum EditCommand {
    /// Select keyframe i.
    Select(usize),
    /// Add a keyframe at normalized time u with the displayed motion's pose there.
    Add {
        /// Normalized time.
        u: f64,
    },
    /// Delete the selected keyframe.
    DeleteSelected,
    /// Move keyframe `index` to `u`; `live` while a drag runs (clamped between the neighbours),
    /// otherwise checked and refused when out of range.
    Retime {
        /// Which keyframe.
        index: usize,
        /// The new normalized time.
        u: f64,
        /// Part of a drag.
        live: bool,
    },
    /// Set DOF `dof` of keyframe `index` to `value` (rad or m); `live` while a drag runs.
    SetValue {
        /// Which keyframe.
        index: usize,
        /// Which DOF (motion order).
        dof: usize,
        /// The value.
        value: f64,
        /// Part of a drag.
        live: bool,
    },
    /// Set every DOF of keyframe `index` (motion order; rad or m), as a pose drag in the viewport
    /// does; `live` while the drag runs. `what` names the dragged point for the undo history.
    SetPose {
        /// Which keyframe.
        index: usize,
        /// The pose, one value per DOF.
        pose: Vec<f64>,
        /// The dragged point, e.g. "foot_r".
        what: String,
        /// Part of a drag.
        live: bool,
    },
    /// A drag ended: its live changes become one undo step.
    EndGesture,
    /// Undo the newest step.
    Undo,
    /// Redo the newest undone step.
    Redo,
    /// Back to the project's keyframes and this motion (the project's).
    Reset(SplineMotion),
    /// Start and/or end the motion at rest: the displayed motion is put at rest there (its end
    /// postures kept) and every later refit and repair keeps it.
    SetAtRest(AtRest),
}

impl EditCommand {
    /// Whether the command may change the keyframes or the motion (a running repair is stopped
    /// first).
    pub fn edits(&self) -> bool {
        !matches!(self, Self::Select(_) | Self::EndGesture)
    }
}

/// What applying a command did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Applied {
    /// The motion changed.
    pub changed: bool,
    /// An edit was completed (a one-shot edit, or the end of a drag that changed something):
    /// the moment to restart the repair.
    pub settled: bool,
    /// For the status bar: the text and whether it is an error.
    pub message: Option<(String, bool)>,
}

impl Applied {
    fn error(text: impl Into<String>) -> Self {
        Self {
            message: Some((text.into(), true)),
            ..Self::default()
        }
    }
}

/// The keyframes being edited, the selection, the history and the pending gesture.
pub struct KeyframeEditor {
    keyframes: Vec<Keyframe>,
    initial: Vec<Keyframe>,
    selected: Option<usize>,
    history: History,
    gesture: Option<(String, EditState)>,
    gesture_note: Option<String>,
    repair_before: Option<EditState>,
    repair_while_editing: bool,
    sliders: Vec<DofSlider>,
    control_points: usize,
    at_rest: AtRest,
    last_refit: Option<Duration>,
    longest_refit: Duration,
}

impl KeyframeEditor {
    /// An editor on `keyframes` (sorted here by u) of a motion with `control_points` per DOF and
    /// one slider per DOF.
    pub fn new(mut keyframes: Vec<Keyframe>, sliders: Vec<DofSlider>, control_points: usize) -> Self {
        keyframes.sort_by(|a, b| a.u.total_cmp(&b.u));
        Self {
            initial: keyframes.clone(),
            keyframes,
            selected: None,
            history: History::default(),
            gesture: None,
            gesture_note: None,
            repair_before: None,
            repair_while_editing: true,
            sliders,
            control_points,
            at_rest: AtRest::default(),
            last_refit: None,
            longest_refit: Duration::ZERO,
        }
    }

    /// The editor refitting motions at rest where `at_rest` asks (the project's conditions).
    pub fn with_at_rest(mut self, at_rest: AtRest) -> Self {
        self.at_rest = at_rest;
        self
    }

    /// The rest conditions every refit keeps (the session's problem is rebuilt when they change).
    pub fn at_rest(&self) -> AtRest {
        self.at_rest
    }

    /// The keyframes, sorted by u.
    pub fn keyframes(&self) -> &[Keyframe] {
        &self.keyframes
    }

    /// Their normalized times.
    pub fn times(&self) -> Vec<f64> {
        self.keyframes.iter().map(|k| k.u).collect()
    }

    /// The selected keyframe.
    pub fn selected(&self) -> Option<usize> {
        self.selected
    }

    /// The undo and redo stacks.
    #[cfg(test)]
    pub fn history(&self) -> &History {
        &self.history
    }

    /// The state the running (or last) repair started from, until it ends.
    #[cfg(test)]
    pub fn repair_start(&self) -> Option<&EditState> {
        self.repair_before.as_ref()
    }

    /// Whether a settled edit restarts the repair.
    pub fn repair_while_editing(&self) -> bool {
        self.repair_while_editing
    }

    /// Turns restarting the repair after edits on or off.
    #[cfg(test)]
    pub fn set_repair_while_editing(&mut self, on: bool) {
        self.repair_while_editing = on;
    }

    /// The last and the longest refit so far.
    pub fn refit_times(&self) -> (Option<Duration>, Duration) {
        (self.last_refit, self.longest_refit)
    }

    /// The keyframes as the project stores them (values by DOF name; `names` in motion order).
    pub fn project_keyframes(&self, names: &[String]) -> Vec<ProjectKeyframe> {
        self.keyframes
            .iter()
            .map(|k| ProjectKeyframe {
                u: k.u,
                values: ByDof(names.iter().cloned().zip(k.pose.iter().copied()).collect()),
            })
            .collect()
    }

    fn state(&self, motion: &SplineMotion) -> EditState {
        EditState {
            keyframes: self.keyframes.clone(),
            motion: motion.clone(),
            at_rest: self.at_rest,
        }
    }

    fn restore(&mut self, state: EditState, motion: &mut SplineMotion) {
        self.keyframes = state.keyframes;
        *motion = state.motion;
        self.at_rest = state.at_rest;
        if self.selected.is_some_and(|i| i >= self.keyframes.len()) {
            self.selected = None;
        }
    }

    /// A repair starts from `motion`.
    pub fn repair_started(&mut self, motion: &SplineMotion) {
        self.repair_before = Some(self.state(motion));
    }

    /// The repair that started last ended (finished, cancelled or interrupted) with `motion`
    /// displayed: that is one undo step, named `label`, when it changed the motion.
    pub fn repair_ended(&mut self, motion: &SplineMotion, label: &str) {
        if let Some(before) = self.repair_before.take()
            && before.motion != *motion
        {
            self.history.record(label, before);
        }
    }

    /// The keyframes with `change` applied, and their refitted motion (over `t_f`), timed.
    fn refitted(
        &mut self,
        t_f: f64,
        change: impl FnOnce(&mut Vec<Keyframe>) -> Result<(), String>,
    ) -> Result<(Vec<Keyframe>, SplineMotion), String> {
        let mut keyframes = self.keyframes.clone();
        change(&mut keyframes)?;
        let start = Instant::now();
        let motion = keyframe_set::refit(&keyframes, self.control_points, t_f, self.at_rest)?;
        let took = start.elapsed();
        self.last_refit = Some(took);
        self.longest_refit = self.longest_refit.max(took);
        Ok((keyframes, motion))
    }

    /// One complete edit: applied, refitted and recorded as one undo step.
    fn one_shot(
        &mut self,
        label: String,
        motion: &mut SplineMotion,
        change: impl FnOnce(&mut Vec<Keyframe>) -> Result<(), String>,
    ) -> Applied {
        let before = self.state(motion);
        match self.refitted(motion.t_f, change) {
            Ok((keyframes, refit)) => {
                self.keyframes = keyframes;
                *motion = refit;
                let ms = self.last_refit.unwrap_or_default().as_secs_f64() * 1e3;
                let text = format!("{label} (motion refitted in {ms:.2} ms).");
                self.history.record(label, before);
                Applied {
                    changed: true,
                    settled: true,
                    message: Some((text, false)),
                }
            }
            Err(e) => Applied::error(format!("{label}: refused: {e}.")),
        }
    }

    /// One frame of a drag: applied and refitted; the undo step is made when it ends.
    fn live(
        &mut self,
        label: String,
        motion: &mut SplineMotion,
        change: impl FnOnce(&mut Vec<Keyframe>) -> Result<(), String>,
    ) -> Applied {
        if self.gesture.is_none() {
            self.gesture = Some((label.clone(), self.state(motion)));
        }
        match self.refitted(motion.t_f, change) {
            Ok((keyframes, refit)) => {
                let changed = keyframes != self.keyframes;
                self.keyframes = keyframes;
                if changed {
                    *motion = refit;
                }
                Applied {
                    changed,
                    ..Applied::default()
                }
            }
            Err(e) => Applied::error(format!("{label}: refused: {e}.")),
        }
    }

    fn end_gesture(&mut self, motion: &SplineMotion) -> Applied {
        let Some((label, before)) = self.gesture.take() else {
            return Applied::default();
        };
        if before.keyframes == self.keyframes && before.motion == *motion {
            return Applied::default();
        }
        let ms = self.longest_refit.as_secs_f64() * 1e3;
        let text = match self.gesture_note.take() {
            Some(note) => format!("{label}: {note}."),
            None => format!("{label} (longest refit so far {ms:.2} ms)."),
        };
        self.history.record(label, before);
        Applied {
            changed: false,
            settled: true,
            message: Some((text, false)),
        }
    }

    /// Applies `command` to the keyframes and `motion` (the displayed motion).
    pub fn apply(&mut self, command: EditCommand, motion: &mut SplineMotion) -> Applied {
        let t_f = motion.t_f;
        match command {
            EditCommand::Select(i) => {
                if i < self.keyframes.len() {
                    self.selected = Some(i);
                    Applied::default()
                } else {
                    Applied::error(format!("there is no keyframe {}", i.saturating_add(1)))
                }
            }
            EditCommand::Add { u } => {
                let u = if u.is_finite() { u.clamp(0.0, 1.0) } else { u };
                let pose = pose_at(motion, u);
                let m = self.control_points;
                let mut index = None;
                let label = format!("Add a keyframe at {:.3} s", u * t_f);
                let applied = self.one_shot(label, motion, |k| {
                    index = Some(keyframe_set::add(k, u, pose, m)?);
                    Ok(())
                });
                if applied.changed {
                    self.selected = index;
                }
                applied
            }
            EditCommand::DeleteSelected => {
                let Some(i) = self.selected else {
                    return Applied::error("Delete: select a keyframe first (click its diamond)");
                };
                let label = format!("Delete keyframe {}", i.saturating_add(1));
                let applied = self.one_shot(label, motion, |k| keyframe_set::delete(k, i));
                if applied.changed {
                    self.selected = None;
                }
                applied
            }
            EditCommand::Retime { index, u, live: true } => {
                let label = format!("Retime keyframe {}", index.saturating_add(1));
                let Some((lo, hi)) = retime_range(&self.keyframes, index) else {
                    let mut probe = self.keyframes.clone();
                    let e = keyframe_set::retime(&mut probe, index, u).err().unwrap_or_default();
                    return Applied::error(format!("{label}: refused: {e}."));
                };
                let clamped = if u.is_finite() {
                    u.clamp(lo, hi)
                } else {
                    self.keyframes[index].u
                };
                let mut applied = self.live(label, motion, |k| keyframe_set::retime(k, index, clamped));
                self.gesture_note = (clamped != u).then(|| {
                    format!(
                        "stops at {:.3} s: keyframes stay {} of t_f apart and in order",
                        clamped * t_f,
                        keyframe_set::MIN_GAP
                    )
                });
                if let Some(note) = &self.gesture_note
                    && applied.message.is_none()
                {
                    applied.message = Some((format!("Keyframe {} {note}.", index.saturating_add(1)), false));
                }
                applied
            }
            EditCommand::Retime { index, u, live: false } => {
                let label = format!("Retime keyframe {} to {:.3} s", index.saturating_add(1), u * t_f);
                self.one_shot(label, motion, |k| keyframe_set::retime(k, index, u))
            }
            EditCommand::SetValue {
                index,
                dof,
                value,
                live,
            } => {
                let name = self.sliders.get(dof).map_or("?", |s| s.name.as_str());
                let label = format!("Set {name} of keyframe {}", index.saturating_add(1));
                let change = |k: &mut Vec<Keyframe>| keyframe_set::set_value(k, index, dof, value);
                if live {
                    self.live(label, motion, change)
                } else {
                    self.one_shot(label, motion, change)
                }
            }
            EditCommand::SetPose {
                index,
                pose,
                what,
                live,
            } => {
                let label = format!("Drag {what} of keyframe {}", index.saturating_add(1));
                let change = |k: &mut Vec<Keyframe>| keyframe_set::set_pose(k, index, &pose);
                if live {
                    self.live(label, motion, change)
                } else {
                    self.one_shot(label, motion, change)
                }
            }
            EditCommand::EndGesture => self.end_gesture(motion),
            EditCommand::Undo | EditCommand::Redo => {
                let ended = self.end_gesture(motion);
                let current = self.state(motion);
                let undo = command == EditCommand::Undo;
                let step = if undo {
                    self.history.undo(current)
                } else {
                    self.history.redo(current)
                };
                match step {
                    Some((label, state)) => {
                        self.restore(state, motion);
                        Applied {
                            changed: true,
                            settled: false,
                            message: Some((format!("{}: {label}.", if undo { "Undone" } else { "Redone" }), false)),
                        }
                    }
                    None => Applied {
                        message: Some((format!("Nothing to {}.", if undo { "undo" } else { "redo" }), false)),
                        ..ended
                    },
                }
            }
            EditCommand::SetAtRest(rest) => {
                self.end_gesture(motion);
                if rest == self.at_rest {
                    return Applied::default();
                }
                let m = motion.control_points;
                if let Err(e) = rest.check_room(self.keyframes.len(), m) {
                    return Applied::error(e);
                }
                let before = self.state(motion);
                self.at_rest = rest;
                rest.apply(motion);
                let what = rest
                    .describe()
                    .map_or("is free at both ends".to_string(), str::to_string);
                self.history.record(format!("The motion {what}"), before);
                Applied {
                    changed: true,
                    settled: true,
                    message: Some((format!("The motion {what} (undo with ctrl+Z)."), false)),
                }
            }
            EditCommand::Reset(original) => {
                self.end_gesture(motion);
                let before = self.state(motion);
                self.keyframes = self.initial.clone();
                *motion = original;
                self.selected = None;
                self.history.record("Reset to the project's motion", before);
                Applied {
                    changed: true,
                    settled: false,
                    message: Some((
                        "Back to the project's motion and keyframes (undo with ctrl+Z).".into(),
                        false,
                    )),
                }
            }
        }
    }

    /// The keyboard: K adds a keyframe at `u`, Delete deletes the selected one, ctrl+Z undoes,
    /// ctrl+shift+Z and ctrl+Y redo (not while a text field has the keyboard).
    pub fn shortcuts(&self, ctx: &egui::Context, u: f64) -> Vec<EditCommand> {
        if ctx.text_edit_focused() {
            return Vec::new();
        }
        ctx.input(|i| {
            let mut out = Vec::new();
            let command = i.modifiers.command;
            if !command && i.key_pressed(Key::K) {
                out.push(EditCommand::Add { u });
            }
            if i.key_pressed(Key::Delete) {
                out.push(EditCommand::DeleteSelected);
            }
            if command && i.key_pressed(Key::Z) {
                out.push(if i.modifiers.shift {
                    EditCommand::Redo
                } else {
                    EditCommand::Undo
                });
            }
            if command && i.key_pressed(Key::Y) {
                out.push(EditCommand::Redo);
            }
            out
        })
    }

    /// The editor panel; `u` is the playhead (normalized), `t_f` the motion's end time (s).
    pub fn panel(&mut self, ui: &mut egui::Ui, u: f64, t_f: f64) -> Vec<EditCommand> {
        let mut out = Vec::new();
        ui.add_space(6.0);
        ui.heading("Keyframes");
        ui.horizontal_wrapped(|ui| {
            let full = self.keyframes.len() >= self.control_points;
            if ui
                .add_enabled(!full, egui::Button::new("Add keyframe"))
                .on_hover_text("A keyframe at the playhead with the displayed pose there (K)")
                .on_disabled_hover_text(format!(
                    "At most {} keyframes (the control points)",
                    self.control_points
                ))
                .clicked()
            {
                out.push(EditCommand::Add { u });
            }
            let can_delete = self.selected.is_some() && self.keyframes.len() > 2;
            if ui
                .add_enabled(can_delete, egui::Button::new("Delete keyframe"))
                .on_hover_text("Delete the selected keyframe (Delete); two always stay")
                .clicked()
            {
                out.push(EditCommand::DeleteSelected);
            }
        });
        ui.horizontal(|ui| {
            let undo_hint = self
                .history
                .next_undo()
                .map_or("nothing to undo".to_string(), |l| l.to_string());
            if ui
                .add_enabled(self.history.undo_len() > 0, egui::Button::new("Undo"))
                .on_hover_text(format!("{undo_hint} (ctrl+Z)"))
                .clicked()
            {
                out.push(EditCommand::Undo);
            }
            let redo_hint = self
                .history
                .next_redo()
                .map_or("nothing to redo".to_string(), |l| l.to_string());
            if ui
                .add_enabled(self.history.redo_len() > 0, egui::Button::new("Redo"))
                .on_hover_text(format!("{redo_hint} (ctrl+shift+Z, ctrl+Y)"))
                .clicked()
            {
                out.push(EditCommand::Redo);
            }
            ui.label(
                RichText::new(format!(
                    "{} / {} steps",
                    self.history.undo_len(),
                    self.history.undo_len() + self.history.redo_len()
                ))
                .weak(),
            );
        });
        ui.checkbox(&mut self.repair_while_editing, "Repair while editing")
            .on_hover_text("After each edit (at the end of a drag), repair the edited motion");
        if let (Some(last), longest) = self.refit_times() {
            ui.label(
                RichText::new(format!(
                    "refit: last {:.3} ms, longest {:.3} ms",
                    last.as_secs_f64() * 1e3,
                    longest.as_secs_f64() * 1e3
                ))
                .weak()
                .small(),
            );
        }
        ui.horizontal(|ui| {
            let (mut start, mut end) = (self.at_rest.start, self.at_rest.end);
            let hint = "Every DOF's velocity zero there (the first or last two control points equal); every \
                        refit and repair keeps it";
            ui.checkbox(&mut start, "Start at rest").on_hover_text(hint);
            ui.checkbox(&mut end, "End at rest").on_hover_text(hint);
            if (start, end) != (self.at_rest.start, self.at_rest.end) {
                out.push(EditCommand::SetAtRest(AtRest { start, end }));
            }
        });
        ui.add_space(6.0);
        let Some(index) = self.selected.filter(|&i| i < self.keyframes.len()) else {
            ui.label(RichText::new("Click a diamond on the timeline to edit its keyframe.").weak());
            return out;
        };
        ui.label(
            RichText::new(format!(
                "Keyframe {} of {}",
                index.saturating_add(1),
                self.keyframes.len()
            ))
            .strong(),
        );
        let kf_u = self.keyframes[index].u;
        if keyframe_set::is_pinned(&self.keyframes, index) {
            ui.label(format!(
                "at {:.3} s: pinned (the motion's {} posture)",
                kf_u * t_f,
                if kf_u == 0.0 { "first" } else { "last" }
            ));
        } else {
            ui.horizontal(|ui| {
                let label = ui.label("keyframe time");
                let mut seconds = kf_u * t_f;
                let r = ui
                    .add(
                        egui::DragValue::new(&mut seconds)
                            .speed(0.002)
                            .suffix(" s")
                            .max_decimals(4),
                    )
                    .labelled_by(label.id);
                if r.changed() && t_f > 0.0 {
                    out.push(EditCommand::Retime {
                        index,
                        u: seconds / t_f,
                        live: r.dragged() || r.drag_stopped(),
                    });
                }
                if r.drag_stopped() {
                    out.push(EditCommand::EndGesture);
                }
            });
        }
        for (dof, slider) in self.sliders.iter().enumerate() {
            let Some(&value) = self.keyframes[index].pose.get(dof) else {
                continue;
            };
            let (scale, suffix) = if slider.angle {
                (180.0 / std::f64::consts::PI, "°")
            } else {
                (1.0, " m")
            };
            let (lo, hi) = (slider.range[0] * scale, slider.range[1] * scale);
            let mut shown = value * scale;
            let r = ui.add(
                egui::Slider::new(&mut shown, lo.min(hi)..=hi.max(lo))
                    .text(slider.name.as_str())
                    .suffix(suffix)
                    .clamping(SliderClamping::Edits)
                    .max_decimals(3),
            );
            if r.changed() {
                let value = if slider.angle { shown.to_radians() } else { shown };
                out.push(EditCommand::SetValue {
                    index,
                    dof,
                    value,
                    live: r.dragged() || r.drag_stopped(),
                });
            }
            if r.drag_stopped() {
                out.push(EditCommand::EndGesture);
            }
        }
        out
    }
}
