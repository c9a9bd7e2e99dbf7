//! The timeline: play / pause, the time readout and t_f, and a track to scrub along, with the
//! project's keyframes as diamonds, the samples as ticks coloured by their K against ε (green
//! when feasible) and the playhead. A diamond is clicked to select its keyframe and dragged to
//! retime it (the editor keeps it between its neighbours); the selected one is drawn larger.

use eframe::egui::{self, Color32, Pos2, Rect, Sense, Stroke, StrokeKind, vec2};

/// What the user did with the timeline this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TimelineAction {
    /// A new time (s) from a click or drag on the track.
    pub scrub_to: Option<f64>,
    /// Play or pause was pressed.
    pub toggle_play: bool,
    /// Back to the start.
    pub rewind: bool,
    /// A keyframe diamond was clicked or began to be dragged.
    pub select: Option<usize>,
    /// A keyframe diamond is being dragged: its index and the pointer's normalized time.
    pub drag_keyframe: Option<(usize, f64)>,
    /// The drag of a keyframe diamond ended.
    pub drag_keyframe_end: bool,
}

/// What the timeline shows.
pub struct TimelineView<'a> {
    /// The current time (s).
    pub time: f64,
    /// The motion's end time (s).
    pub t_f: f64,
    /// Whether it is playing.
    pub playing: bool,
    /// Keyframe times as fractions of t_f.
    pub keyframes: &'a [f64],
    /// The selected keyframe.
    pub selected: Option<usize>,
    /// K of each sample (N²·m²), when known.
    pub sample_k: Option<&'a [f64]>,
    /// ε (N²·m²).
    pub epsilon: f64,
}

/// Colour of a sample tick: green at K ≤ ε, then amber to red over four decades above it.
pub fn k_color(k: f64, epsilon: f64) -> Color32 {
    if !k.is_finite() {
        return Color32::from_rgb(200, 40, 40);
    }
    if k <= epsilon {
        return Color32::from_rgb(70, 180, 90);
    }
    let x = ((k / epsilon.max(1e-12)).log10() / 4.0).clamp(0.0, 1.0) as f32;
    let lerp = |a: u8, b: u8| (a as f32 + (b as f32 - a as f32) * x).round() as u8;
    Color32::from_rgb(lerp(230, 210), lerp(170, 45), lerp(50, 40))
}

/// Draws the timeline; returns what the user did.
pub fn show(ui: &mut egui::Ui, view: &TimelineView<'_>) -> TimelineAction {
    let mut action = TimelineAction::default();
    let t_f = if view.t_f.is_finite() && view.t_f > 0.0 {
        view.t_f
    } else {
        1.0
    };
    ui.horizontal(|ui| {
        if ui.button("Start").on_hover_text("Back to the start").clicked() {
            action.rewind = true;
        }
        let label = if view.playing { "Pause" } else { "Play" };
        if ui
            .add_sized([64.0, 22.0], egui::Button::new(label))
            .on_hover_text("Play or pause the motion (space)")
            .clicked()
        {
            action.toggle_play = true;
        }
        ui.add_space(6.0);
        ui.label(
            egui::RichText::new(format!("t = {:.3} s", view.time))
                .monospace()
                .strong(),
        );
        ui.label(egui::RichText::new(format!("/ t_f = {t_f:.3} s")).monospace());
        ui.add_space(10.0);
        let height = 34.0;
        let width = ui.available_width().max(80.0);
        let (rect, response) = ui.allocate_exact_size(vec2(width, height), Sense::click_and_drag());
        let track = Rect::from_min_max(
            Pos2::new(rect.left() + 8.0, rect.top() + 4.0),
            Pos2::new(rect.right() - 8.0, rect.bottom() - 4.0),
        );
        let x_of = |t: f64| track.left() + (track.width() * (t / t_f).clamp(0.0, 1.0) as f32);
        if (response.clicked() || response.dragged())
            && let Some(pos) = response.interact_pointer_pos()
        {
            let s = ((pos.x - track.left()) / track.width().max(1.0)).clamp(0.0, 1.0);
            action.scrub_to = Some(s as f64 * t_f);
        }
        let painter = ui.painter_at(rect);
        let visuals = ui.visuals();
        painter.rect_filled(track, 4.0, visuals.extreme_bg_color);
        painter.rect_stroke(track, 4.0, visuals.widgets.noninteractive.bg_stroke, StrokeKind::Inside);
        // Ticks every 0.1 s, labelled every 0.5 s.
        let steps = (t_f / 0.1).floor().min(400.0) as usize;
        for i in 0..=steps {
            let t = i as f64 * 0.1;
            let x = x_of(t);
            let major = i % 5 == 0;
            let h = if major { 7.0 } else { 4.0 };
            painter.line_segment(
                [Pos2::new(x, track.bottom() - h), Pos2::new(x, track.bottom())],
                Stroke::new(1.0, visuals.weak_text_color()),
            );
            if major && i > 0 {
                painter.text(
                    Pos2::new(x, track.bottom() - 8.0),
                    egui::Align2::CENTER_BOTTOM,
                    format!("{t:.1}"),
                    egui::FontId::proportional(10.0),
                    visuals.weak_text_color(),
                );
            }
        }
        // The samples, coloured by K.
        if let Some(ks) = view.sample_k
            && ks.len() >= 2
        {
            let n = ks.len();
            for (i, &k) in ks.iter().enumerate() {
                let x = x_of(t_f * i as f64 / (n - 1) as f64);
                let r = Rect::from_center_size(Pos2::new(x, track.top() + 5.0), vec2(4.0, 6.0));
                painter.rect_filled(r, 1.0, k_color(k, view.epsilon));
            }
        }
        // Keyframes: each diamond its own widget, on top of the track (so it gets the pointer).
        let u_of = |x: f32| ((x - track.left()) / track.width().max(1.0)).clamp(0.0, 1.0) as f64;
        for (i, &u) in view.keyframes.iter().enumerate() {
            let x = x_of(u * t_f);
            let c = Pos2::new(x, track.center().y + 2.0);
            let selected = view.selected == Some(i);
            let hit = Rect::from_center_size(c, vec2(14.0, 18.0));
            let r = ui.interact(hit, ui.scope_id().with(("sinew-keyframe", i)), Sense::click_and_drag());
            let label = format!("Keyframe {} at {:.3} s", i + 1, u * t_f);
            r.widget_info(|| egui::WidgetInfo::selected(egui::Role::Button, true, selected, &label));
            if r.clicked() || r.drag_started() {
                action.select = Some(i);
            }
            if r.dragged()
                && let Some(pos) = r.interact_pointer_pos()
            {
                action.drag_keyframe = Some((i, u_of(pos.x)));
            }
            if r.drag_stopped() {
                action.drag_keyframe_end = true;
            }
            let hovered = r.hovered() || r.dragged();
            r.on_hover_text(format!("{label}: click to select, drag to retime"));
            let d = if selected { 8.0 } else if hovered { 7.0 } else { 6.0 };
            let (fill, stroke) = if selected {
                (Color32::from_rgb(255, 225, 120), Stroke::new(2.0, Color32::WHITE))
            } else {
                (Color32::from_rgb(240, 190, 60), Stroke::new(1.0, Color32::from_rgb(90, 60, 10)))
            };
            painter.add(egui::Shape::convex_polygon(
                vec![
                    Pos2::new(c.x, c.y - d),
                    Pos2::new(c.x + d, c.y),
                    Pos2::new(c.x, c.y + d),
                    Pos2::new(c.x - d, c.y),
                ],
                fill,
                stroke,
            ));
        }
        // The playhead.
        let x = x_of(view.time);
        painter.line_segment(
            [Pos2::new(x, rect.top()), Pos2::new(x, rect.bottom())],
            Stroke::new(2.0, visuals.selection.stroke.color),
        );
        response.on_hover_text("Click or drag to scrub; diamonds: keyframes (click to select, drag to retime); ticks: samples (green: K ≤ ε)");
    });
    action
}
