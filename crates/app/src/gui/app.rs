//! The eframe app: a top bar, the side panel (the motion, the repair with its progress line, what
//! is under the playhead, the legend), the timeline and a status bar at the bottom, and the 3-D
//! viewport in the middle. The UI thread never waits: the repair and the force passes run on
//! their own threads and are polled each frame.

use std::sync::Arc;
use std::time::Instant;

use eframe::egui::{self, Color32, RichText};
use eframe::egui_wgpu;
use glam::Vec3;
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::motion::SplineMotion;
use sinew_optim::project::Project;
use sinew_optim::repair::RepairSettings;

use super::bone_meshes::BoneMeshes;
use super::camera::OrbitCamera;
use super::colormap::{linear, viridis_color32};
use super::file_session::{Document, FileEvent, FileSession};
use super::forces::{AT_MAX_SHARE, ForceEvaluator, ForcesAt, MotionForces};
use super::frame_log::FrameLog;
use super::keyframe_editor::{DofSlider, EditCommand, KeyframeEditor};
use super::level_of_detail::order_by_detail;
use super::muscle_groups::MuscleGroupPanel;
use super::picking::{Pick, describe, force_unit, pick};
use super::plots::{self, PlotPanel, PlotView};
use super::pose_drag::PoseDrag;
use super::renderer::{self, Uniforms, ViewportCallback};
use super::scene::{ARROW_METRES_PER_UNIT, ARROW_MIN_TAU, BONE, SceneBuilder, SceneOptions, TAU_EXT, coordinates_at};
use super::solver_panel::{SolverAction, SolverPanel, SolverUpdate};
use super::timeline::{self, TimelineView};
use super::worker::{RepairWorker, WorkerEvent, start_repair};
use crate::report::evaluation::{SupportPhase, support_phases};

/// The kick example (assets/motions/kick.sinew.json), built into the binary so that `sinew`
/// opens it from any working directory.
pub const KICK_PROJECT: &str = include_str!("../../../../assets/motions/kick.sinew.json");
/// How the kick is named in the UI and in errors.
pub const KICK_SOURCE: &str = "assets/motions/kick.sinew.json";

/// Viewport colours (sRGB).
const SKY_TOP: [f32; 3] = [0.62, 0.65, 0.70];
const SKY_BOTTOM: [f32; 3] = [0.36, 0.38, 0.42];
const FLOOR: [f32; 3] = [0.40, 0.42, 0.45];
const GRID: [f32; 3] = [0.58, 0.61, 0.65];

/// Everything of a session that is not on the GPU: the project, its feasibility problem and the
/// motion it started with.
pub struct AppState {
    /// The project.
    pub project: Project,
    /// Where it came from (for the UI).
    pub source: String,
    /// Its feasibility problem (shared with the worker threads).
    pub problem: Arc<FeasibilityProblem>,
    /// The project's motion.
    pub original: SplineMotion,
    /// Repair settings from the project's solver section.
    pub settings: RepairSettings,
    /// The folder of the model file, where its bone meshes are looked for first (None: the
    /// built-in model).
    pub model_dir: Option<std::path::PathBuf>,
}

impl AppState {
    /// The built-in kick on the default model.
    pub fn kick() -> Result<Self, String> {
        let project = Project::from_json_str(KICK_PROJECT, KICK_SOURCE).map_err(|e| e.to_string())?;
        // The kick names the built-in default model: no file is read.
        let model = project.resolve_model(std::path::Path::new("."))?;
        Self::new(project, model, KICK_SOURCE.to_string())
    }

    /// This session's project with `change` applied, on the same model: the problem rebuilt
    /// (strength edits, rest conditions).
    pub fn rebuilt(&self, change: impl FnOnce(&mut Project)) -> Result<Self, String> {
        let mut project = self.project.clone();
        change(&mut project);
        let mut state = Self::new(project, self.problem.body.model.clone(), self.source.clone())?;
        state.model_dir.clone_from(&self.model_dir);
        Ok(state)
    }

    /// A session on `project` with its resolved `model`.
    pub fn new(project: Project, model: sinew_core::Model, source: String) -> Result<Self, String> {
        let (problem, original) = project.to_problem(model)?;
        let settings = project.repair_settings();
        Ok(Self {
            project,
            source,
            problem: Arc::new(problem),
            original,
            settings,
            model_dir: None,
        })
    }
}

/// The last repair iterate seen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// SQP iteration.
    pub iteration: u64,
    /// max K at the iterate (N²·m²).
    pub max_k: f64,
    /// Seconds since the repair started.
    pub elapsed: f64,
}

/// How the last repair ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// max K ≤ ε.
    pub feasible: bool,
    /// max K before (N²·m²).
    pub initial_max_k: f64,
    /// max K after.
    pub final_max_k: f64,
    /// SQP iterations.
    pub iterations: u64,
    /// Why it stopped.
    pub termination: String,
    /// Wall time (s).
    pub wall_seconds: f64,
    /// Whether the user cancelled it.
    pub cancelled: bool,
}

/// Whether the 3-D view can be drawn.
enum Viewport3d {
    /// The wgpu pipeline is installed: MSAA samples, the adapter in words.
    Ready(u32, String),
    /// No wgpu render state (a test without a renderer): the panel says so.
    Unavailable,
}

/// The desktop app.
pub struct SinewApp {
    state: AppState,
    motion: SplineMotion,
    version: u64,
    editor: KeyframeEditor,
    time: f64,
    playing: bool,
    camera: OrbitCamera,
    framed: bool,
    bounds: (Vec3, Vec3),
    builder: SceneBuilder,
    /// The model's bone meshes (shared with the renderer, uploaded once).
    bone_meshes: Arc<BoneMeshes>,
    q: Vec<f64>,
    options: SceneOptions,
    worker: Option<RepairWorker>,
    progress: Option<Progress>,
    outcome: Option<Outcome>,
    evaluator: Option<ForceEvaluator>,
    requested: Option<u64>,
    /// The fatigue repetition whose body the colours and K are evaluated with, and its lowest
    /// f^N (None: the project's body).
    colour_body: Option<(usize, f64)>,
    forces: Option<MotionForces>,
    forces_at: ForcesAt,
    /// What was clicked in the viewport (shown, with its values, in the side panel).
    selected: Option<Pick>,
    /// A ctrl-drag posing the selected keyframe.
    pose_drag: Option<PoseDrag>,
    /// The viewport's rectangle in the last frame (for the tests' pointer positions).
    #[cfg(test)]
    viewport_rect: Option<egui::Rect>,
    initial_max_k: Option<f64>,
    status: (String, bool),
    viewport: Viewport3d,
    frame_log: FrameLog,
    solver: SolverPanel,
    groups: MuscleGroupPanel,
    plots: PlotPanel,
    phases: Vec<SupportPhase>,
    files: FileSession,
}

impl SinewApp {
    /// The app on `state`; `render_state` is eframe's (or the test harness's) wgpu state.
    pub fn new(
        ctx: &egui::Context,
        state: AppState,
        render_state: Option<&egui_wgpu::RenderState>,
        started: Instant,
    ) -> Self {
        ctx.set_visuals(egui::Visuals::dark());
        let viewport = match render_state {
            Some(rs) => {
                let info = rs.adapter.get_info();
                let adapter = format!("{} ({:?})", info.name, info.backend);
                Viewport3d::Ready(renderer::install(rs), adapter)
            }
            None => Viewport3d::Unavailable,
        };
        let frame_log = FrameLog::new(started, FrameLog::enabled_by_env());
        let mut app = Self::on_state(ctx, state, viewport, frame_log, FileSession::detached());
        app.files.set_document(None, Some(app.motion.clone()));
        app
    }

    /// A fresh session on `state` that keeps the renderer, the frame log and the file side.
    fn on_state(
        ctx: &egui::Context,
        state: AppState,
        viewport: Viewport3d,
        frame_log: FrameLog,
        files: FileSession,
    ) -> Self {
        let mut builder = SceneBuilder::new(&state.problem);
        let bone_meshes = Arc::new(BoneMeshes::load(&state.problem.body.model, state.model_dir.as_deref()));
        builder.set_meshed_bodies(&bone_meshes.meshed);
        let bounds = builder.motion_bounds(&state.problem, &state.original);
        let (evaluator, status) = match ForceEvaluator::start(Arc::clone(&state.problem), ctx.clone()) {
            Ok(e) => (
                Some(e),
                match &bone_meshes.note {
                    Some(note) => (format!("Opened {}. {note}", state.source), false),
                    None => (format!("Opened {}.", state.source), false),
                },
            ),
            Err(e) => (None, (e, true)),
        };
        let sliders = DofSlider::for_model(&state.problem.body.model, &state.problem.dofs);
        let (keyframes, status) = match state.project.keyframe_poses() {
            Ok(k) => (k, status),
            Err(e) => (
                Vec::new(),
                (format!("The project's keyframes cannot be edited: {e}"), true),
            ),
        };
        let editor =
            KeyframeEditor::new(keyframes, sliders, state.original.control_points).with_at_rest(state.project.at_rest);
        let motion = state.original.clone();
        let q = state.problem.body.model.default_coordinates();
        let solver = SolverPanel::new(&state);
        let groups = MuscleGroupPanel::new(&state);
        let plots = PlotPanel::new(&state.problem.body.model);
        let phases = support_phases(&state.problem);
        Self {
            solver,
            groups,
            plots,
            phases,
            state,
            motion,
            version: 0,
            editor,
            time: 0.0,
            playing: false,
            camera: OrbitCamera::default(),
            framed: false,
            bounds,
            builder,
            bone_meshes,
            q,
            options: SceneOptions::default(),
            worker: None,
            progress: None,
            outcome: None,
            evaluator,
            requested: None,
            colour_body: None,
            forces: None,
            forces_at: ForcesAt::default(),
            selected: None,
            pose_drag: None,
            #[cfg(test)]
            viewport_rect: None,
            initial_max_k: None,
            status,
            viewport,
            frame_log,
            files,
        }
    }

    /// Replaces the session with `state` (an opened, imported or recovered project): the repair
    /// is cancelled, the force evaluator restarted on the new problem, the camera reframed.
    fn replace_state(&mut self, ctx: &egui::Context, state: AppState) {
        let viewport = std::mem::replace(&mut self.viewport, Viewport3d::Unavailable);
        let frame_log = std::mem::replace(&mut self.frame_log, FrameLog::new(Instant::now(), false));
        let files = std::mem::replace(&mut self.files, FileSession::detached());
        let options = self.options;
        // The old session drops here: its repair is cancelled, its force thread stopped.
        *self = Self::on_state(ctx, state, viewport, frame_log, files);
        self.options = options;
    }

    /// The file side (to attach the user's directories at start).
    pub fn files_mut(&mut self) -> &mut FileSession {
        &mut self.files
    }

    /// One frame of file handling and what it asks of the session.
    fn handle_files(&mut self, ctx: &egui::Context) {
        let events = self.files.frame(
            ctx,
            &Document {
                project: &self.state.project,
                motion: &self.motion,
                model: &self.state.problem.body.model,
                version: self.version,
            },
        );
        for event in events {
            match event {
                FileEvent::Replace(loaded) => {
                    let loaded = *loaded;
                    self.replace_state(ctx, loaded.state);
                    let saved = loaded.saved.then(|| self.motion.clone());
                    self.files.set_document(loaded.path, saved);
                    self.set_status(loaded.note, false);
                }
                FileEvent::Saved { project, source } => {
                    self.state.project = *project;
                    self.state.source = source;
                }
                FileEvent::Status(text, error) => self.set_status(text, error),
            }
        }
    }

    /// Moves the playhead to `t` seconds (clamped to [0, t_f]).
    pub fn set_time(&mut self, t: f64) {
        self.time = if t.is_finite() {
            t.clamp(0.0, self.motion.t_f)
        } else {
            0.0
        };
    }

    fn set_status(&mut self, text: impl Into<String>, error: bool) {
        self.status = (text.into(), error);
    }

    fn start_repair(&mut self, ctx: &egui::Context) {
        if self.worker.is_some() || self.solver.running() {
            return;
        }
        self.fresh_colours(ctx);
        match start_repair(
            Arc::clone(&self.state.problem),
            self.motion.clone(),
            self.state.settings.clone(),
            ctx.clone(),
        ) {
            Ok(w) => {
                self.worker = Some(w);
                self.editor.repair_started(&self.motion);
                self.progress = None;
                self.outcome = None;
                self.set_status("Repairing: every iterate is shown as it arrives.", false);
            }
            Err(e) => self.set_status(e, true),
        }
    }

    fn cancel_repair(&mut self) {
        if let Some(w) = &self.worker {
            w.cancel();
            self.set_status("Cancelling: the repair stops at its next check.", false);
        }
    }

    fn apply_motion_vector(&mut self, x: &[f64]) -> bool {
        let n = self.motion.control.len() + 1;
        if x.len() != n || !x.iter().all(|v| v.is_finite()) || x[n - 1] <= 0.0 {
            return false;
        }
        self.motion.set_from_vector(x);
        self.version += 1;
        self.time = self.time.min(self.motion.t_f);
        true
    }

    fn poll_worker(&mut self) {
        let Some(worker) = &mut self.worker else { return };
        let events = worker.poll();
        let elapsed = worker.elapsed().as_secs_f64();
        let cancelled = worker.cancel_requested();
        let mut latest: Option<Vec<f64>> = None;
        let mut ended = false;
        for event in events {
            match event {
                WorkerEvent::Iterate(p) => {
                    self.progress = Some(Progress {
                        iteration: p.iteration,
                        max_k: p.max_k,
                        elapsed,
                    });
                    latest = Some(p.x);
                }
                WorkerEvent::Finished(result) => {
                    self.worker = None;
                    self.frame_log.report("repair finished");
                    ended = true;
                    match result {
                        Ok(r) => {
                            let x = r.motion.to_vector();
                            if !self.apply_motion_vector(&x) {
                                self.set_status(
                                    "The repair returned a motion of another shape; kept the last iterate.",
                                    true,
                                );
                            }
                            latest = None;
                            let text = format!(
                                "{}: max K from {:.4e} to {:.4e} N²·m² in {} iterations ({:.2} s, {}).",
                                if r.feasible { "Feasible" } else { "Still infeasible" },
                                r.initial_max_k,
                                r.final_max_k,
                                r.iterations,
                                r.wall_seconds,
                                r.termination
                            );
                            self.outcome = Some(Outcome {
                                feasible: r.feasible,
                                initial_max_k: r.initial_max_k,
                                final_max_k: r.final_max_k,
                                iterations: r.iterations,
                                termination: r.termination,
                                wall_seconds: r.wall_seconds,
                                cancelled,
                            });
                            self.set_status(text, !r.feasible && !cancelled);
                        }
                        Err(e) => {
                            self.set_status(format!("The repair failed: {e}"), true);
                        }
                    }
                    break;
                }
            }
        }
        if let Some(x) = latest {
            self.apply_motion_vector(&x);
        }
        if ended {
            // Accepting the repair's motion is one undo step.
            let label = if cancelled { "Repair (cancelled)" } else { "Repair" };
            self.editor.repair_ended(&self.motion, label);
            self.sync_project();
        }
    }

    /// Applies an edit command: a running repair is stopped first (the motion it had reached is
    /// kept as one undo step), and a completed edit restarts it when "Repair while editing" is on.
    fn edit(&mut self, ctx: &egui::Context, command: EditCommand) {
        if command.edits() {
            self.interrupt_repair();
            self.fresh_colours(ctx);
        }
        let applied = self.editor.apply(command, &mut self.motion);
        if applied.changed {
            self.version += 1;
            self.time = self.time.min(self.motion.t_f);
            self.outcome = None;
            self.sync_project();
            if self.editor.at_rest() != self.state.project.at_rest {
                self.rebuild_at_rest(ctx);
            }
        }
        if let Some((text, error)) = applied.message {
            self.set_status(text, error);
        }
        if applied.settled && self.editor.repair_while_editing() {
            self.start_repair(ctx);
        }
    }

    /// Stops a running repair without waiting for it (its thread ends at its next check and its
    /// result is dropped); the iterate on display stays, as one undo step.
    fn interrupt_repair(&mut self) {
        if let Some(worker) = self.worker.take() {
            drop(worker);
            self.editor
                .repair_ended(&self.motion, "Repair (interrupted by an edit)");
            self.progress = None;
            self.sync_project();
        }
    }

    /// Keeps the project's keyframes and spline equal to what is edited and shown.
    fn sync_project(&mut self) {
        self.state.project.keyframes = self.editor.project_keyframes(&self.state.project.dofs);
        if let Err(e) = self.state.project.set_motion(&self.motion) {
            self.set_status(format!("The project does not take the motion: {e}"), true);
        }
    }

    fn poll_forces(&mut self) {
        let Some(evaluator) = &self.evaluator else { return };
        if self.requested != Some(self.version) {
            evaluator.request(self.version, &self.motion);
            self.requested = Some(self.version);
        }
        match evaluator.poll() {
            Some(Ok(f)) => {
                if f.version == 0 && self.initial_max_k.is_none() {
                    self.initial_max_k = Some(f.max_k());
                }
                self.forces = Some(f);
            }
            Some(Err(e)) => self.set_status(format!("Muscle forces not available: {e}"), true),
            None => {}
        }
    }

    fn advance_playback(&mut self, ui: &egui::Ui) {
        if !self.playing {
            return;
        }
        let dt = ui.input(|i| i.stable_dt).clamp(0.0, 0.1) as f64;
        let t_f = self.motion.t_f.max(1e-6);
        self.time += dt;
        if self.time > t_f {
            self.time = self.time.rem_euclid(t_f);
        }
        ui.ctx().request_repaint();
    }

    /// The whole UI (called by eframe's `App::ui` and by the tests' harness).
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let repairing = self.worker.is_some();
        let begun = self.frame_log.begin_frame(repairing);
        self.poll_worker();
        self.poll_solver(ui.ctx());
        self.poll_forces();
        self.handle_files(ui.ctx());
        if !ui.ctx().egui_wants_keyboard_input() {
            let (space, repair, cancel) = ui.input(|i| {
                (
                    i.key_pressed(egui::Key::Space),
                    i.modifiers.command && i.key_pressed(egui::Key::R),
                    i.key_pressed(egui::Key::Escape),
                )
            });
            if space {
                self.playing = !self.playing;
            }
            if repair {
                self.start_repair(ui.ctx());
            }
            if cancel {
                self.cancel_repair();
                self.solver_action(ui.ctx(), SolverAction::Cancel);
            }
        }
        let u = self.time / self.motion.t_f.max(1e-9);
        for command in self.editor.shortcuts(ui.ctx(), u) {
            self.edit(ui.ctx(), command);
        }
        self.advance_playback(ui);

        let bare = bare_panel_frame(ui.style());
        egui::Panel::top("sinew-top")
            .frame(bare)
            .show(ui, |ui| self.top_bar(ui));
        egui::Panel::bottom("sinew-status")
            .frame(bare)
            .exact_size(24.0)
            .show(ui, |ui| self.status_bar(ui));
        egui::Panel::bottom("sinew-timeline")
            .frame(bare)
            .show(ui, |ui| self.timeline(ui));
        self.plot_area(ui);
        egui::Panel::right("sinew-side")
            .frame(bare)
            .resizable(true)
            .default_size(320.0)
            .min_size(260.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.side_panel(ui));
            });
        egui::Panel::left("sinew-keyframes")
            .frame(bare)
            .resizable(true)
            .default_size(300.0)
            .min_size(220.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    let u = self.time / self.motion.t_f.max(1e-9);
                    for command in self.editor.panel(ui, u, self.motion.t_f) {
                        self.edit(ui.ctx(), command);
                    }
                });
            });
        egui::CentralPanel::no_frame().show(ui, |ui| self.viewport(ui));

        // Playing animates every frame. A repair repaints when an iterate arrives (the worker asks)
        // and ten times a second for its clock: on a software renderer, drawing flat out would
        // take the cores the solver needs.
        if self.playing {
            ui.ctx().request_repaint();
        } else if self.worker.is_some()
            || self.solver.running()
            || self.forces.as_ref().map(|f| f.version) != Some(self.version)
        {
            ui.ctx().request_repaint_after(std::time::Duration::from_millis(100));
        }
        self.frame_log.end_frame(begun, repairing);
    }

    fn top_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.label(RichText::new("Sinew").strong().size(17.0));
            ui.separator();
            ui.label(RichText::new(&self.state.source).monospace());
            ui.separator();
            ui.label(format!("model: {}", self.state.problem.body.model.name));
            ui.separator();
            let modified = self.files.modified(&self.motion);
            self.files.menu(ui, modified);
        });
    }

    fn status_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_centered(|ui| {
            let (text, error) = (&self.status.0, self.status.1);
            let color = if error {
                Color32::from_rgb(240, 110, 100)
            } else {
                ui.visuals().text_color()
            };
            ui.label(RichText::new(text).color(color));
        });
    }

    fn timeline(&mut self, ui: &mut egui::Ui) {
        ui.add_space(4.0);
        let sample_k: Option<Vec<f64>> = self.forces.as_ref().map(|f| f.samples.iter().map(|s| s.k).collect());
        let keyframes = self.editor.times();
        let action = timeline::show(
            ui,
            &TimelineView {
                time: self.time,
                t_f: self.motion.t_f,
                playing: self.playing,
                keyframes: &keyframes,
                selected: self.editor.selected(),
                sample_k: sample_k.as_deref(),
                epsilon: self.state.settings.epsilon,
            },
        );
        if action.toggle_play {
            self.playing = !self.playing;
        }
        if action.rewind {
            self.time = 0.0;
        }
        if let Some(t) = action.scrub_to {
            self.set_time(t);
            self.playing = false;
        }
        if let Some(i) = action.select {
            self.edit(ui.ctx(), EditCommand::Select(i));
        }
        if let Some((index, u)) = action.drag_keyframe {
            self.edit(ui.ctx(), EditCommand::Retime { index, u, live: true });
        }
        if action.drag_keyframe_end {
            self.edit(ui.ctx(), EditCommand::EndGesture);
        }
        ui.add_space(2.0);
    }

    fn side_panel(&mut self, ui: &mut egui::Ui) {
        let problem = Arc::clone(&self.state.problem);
        let eps = self.state.settings.epsilon;
        ui.add_space(6.0);
        ui.heading("Motion");
        egui::Grid::new("sinew-motion")
            .num_columns(2)
            .spacing([12.0, 3.0])
            .show(ui, |ui| {
                ui.label("degrees of freedom");
                ui.label(format!("{} DOFs", self.motion.dofs));
                ui.end_row();
                ui.label("spline");
                ui.label(format!(
                    "{} control points + t_f = {} variables",
                    self.motion.control_points,
                    problem.n_variables()
                ));
                ui.end_row();
                ui.label("keyframes");
                ui.label(format!("{}", self.editor.keyframes().len()));
                ui.end_row();
                ui.label("samples n_s");
                ui.label(format!("{}", problem.n_samples));
                ui.end_row();
                ui.label("t_f");
                ui.label(format!("{:.3} s", self.motion.t_f));
                ui.end_row();
            });

        ui.add_space(10.0);
        ui.heading("Feasibility repair");
        ui.horizontal(|ui| {
            let running = self.worker.is_some();
            let busy = running || self.solver.running();
            if ui
                .add_enabled(!busy, egui::Button::new(RichText::new("Repair").strong()))
                .on_hover_text("Drive max K to ε with the minimax SQP (paper §7), live (ctrl+R)")
                .clicked()
            {
                self.start_repair(ui.ctx());
            }
            if ui
                .add_enabled(running, egui::Button::new("Cancel"))
                .on_hover_text("Stop the repair and keep the best motion so far (Esc)")
                .clicked()
            {
                self.cancel_repair();
            }
            if ui
                .add_enabled(!busy && self.version != 0, egui::Button::new("Reset"))
                .on_hover_text("Back to the project's motion")
                .clicked()
            {
                self.progress = None;
                self.edit(ui.ctx(), EditCommand::Reset(self.state.original.clone()));
            }
        });
        let progress_line = match (&self.progress, &self.worker) {
            (Some(p), Some(w)) => format!(
                "iteration {} · max K {:.3e} N²·m² · ε = {eps} · {:.1} s",
                p.iteration,
                p.max_k,
                w.elapsed().as_secs_f64()
            ),
            (None, Some(w)) => format!("starting… ({:.1} s)", w.elapsed().as_secs_f64()),
            (Some(p), None) => format!(
                "iteration {} · max K {:.3e} N²·m² · ε = {eps} · {:.1} s",
                p.iteration, p.max_k, p.elapsed
            ),
            (None, None) => format!("not run · ε = {eps} N²·m²"),
        };
        ui.label(RichText::new(progress_line).monospace());
        if let Some(k0) = self.initial_max_k {
            ui.label(format!("the project's motion: max K = {k0:.3e} N²·m²"));
        }
        if let Some(o) = &self.outcome {
            let (text, color) = if o.feasible {
                (
                    format!("feasible: max K {:.3e} ≤ ε", o.final_max_k),
                    Color32::from_rgb(110, 200, 120),
                )
            } else if o.cancelled {
                (
                    format!("cancelled: best max K {:.3e}", o.final_max_k),
                    Color32::from_rgb(230, 180, 80),
                )
            } else {
                (
                    format!("infeasible: best max K {:.3e} > ε", o.final_max_k),
                    Color32::from_rgb(240, 110, 100),
                )
            };
            ui.label(RichText::new(text).color(color).strong());
            ui.label(format!(
                "{} iterations in {:.2} s ({})",
                o.iterations, o.wall_seconds, o.termination
            ));
        }

        self.solver_and_group_sections(ui);

        ui.add_space(10.0);
        ui.heading("At the playhead");
        // Said whether or not the tired body's force pass has arrived yet (switching bodies
        // restarts it, and the forces below wait for it).
        if let Some((r, lowest)) = self.colour_body {
            ui.label(
                RichText::new(format!(
                    "colours and K: the body of fatigue repetition {r} (lowest f^N {lowest:.4}); an edit or a new solve goes back to the fresh body"
                ))
                .color(Color32::from_rgb(240, 180, 90)),
            );
        }
        if let Some(forces) = &self.forces {
            let mut at = ForcesAt::default();
            forces.at(self.time, &mut at);
            let n = forces.samples.len();
            let k = at.k;
            let color = timeline::k_color(k, eps);
            ui.horizontal(|ui| {
                ui.label(format!("sample {} of {n}: K =", at.sample + 1));
                ui.label(RichText::new(format!("{k:.3e} N²·m²")).color(color).monospace());
            });
            let stale = forces.version != self.version;
            if stale {
                ui.label(RichText::new("(colours of an earlier iterate; updating)").weak());
            }
            let active = at.share.iter().enumerate().filter(|(_, s)| **s > 0.05).count();
            let at_max = at.at_max.iter().filter(|b| **b).count();
            ui.label(format!("{active} muscles above 5 % of f^max, {at_max} at f^max"));
            let coordinates = &self.state.problem.body.model.coordinates;
            let largest = at
                .tau_ext
                .iter()
                .enumerate()
                .filter(|(c, t)| *c < coordinates.len() && t.is_finite())
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
            match largest {
                Some((c, &t)) if t.abs() >= 1e-3 => {
                    let unit = force_unit(&coordinates[c]);
                    ui.label(format!("largest τ_ext: {} {t:+.2} {unit}", coordinates[c].name));
                }
                _ => {
                    ui.label("τ_ext: none (the muscles supply every torque)");
                }
            }
            if let Some(z) = at.zmp {
                ui.label(format!("ZMP (x, z) = ({:.3}, {:.3}) m", z.x, z.z));
            } else {
                ui.label("ZMP: the ground is not pressed");
            }
        } else {
            ui.label(RichText::new("computing muscle forces…").weak());
        }

        if let Some(p) = self.selected {
            ui.add_space(6.0);
            ui.horizontal_wrapped(|ui| {
                ui.label(RichText::new("Selected:").strong());
                let forces = self.forces.is_some().then_some(&self.forces_at);
                let com = self.builder.scene().com;
                ui.label(describe(p, &self.state.problem.body.model, &self.q, forces, com));
                if ui.small_button("×").on_hover_text("Clear the selection").clicked() {
                    self.selected = None;
                }
            });
        } else {
            ui.label(
                RichText::new("Point at a muscle, segment or arrow for its values; click to keep it here.").weak(),
            );
        }

        ui.add_space(10.0);
        ui.heading("Legend");
        self.legend(ui);

        ui.add_space(10.0);
        ui.heading("Show");
        ui.horizontal_wrapped(|ui| {
            ui.checkbox(&mut self.options.muscles, "muscles");
            ui.checkbox(&mut self.options.bones, "bones");
            ui.add_enabled(
                self.options.bones && self.bone_meshes.meshed.iter().any(|&m| m),
                egui::Checkbox::new(&mut self.options.bone_meshes, "bone meshes"),
            )
            .on_hover_text("The model's own bone meshes (gait2392's); off: capsules");
            ui.checkbox(&mut self.options.markers, "COM, ZMP, support");
            ui.checkbox(&mut self.options.torques, "τ_ext arrows");
        });
        if ui.button("Frame the motion").clicked() {
            self.framed = false;
        }
        if let Viewport3d::Ready(samples, adapter) = &self.viewport {
            ui.label(
                RichText::new(format!(
                    "3-D view: wgpu on {adapter}, {samples}× MSAA, {} bone mesh triangles",
                    self.bone_meshes.triangles()
                ))
                .weak()
                .small(),
            );
        }
    }

    /// Starts posing the selected keyframe from the grabbed body and point (ground), or says
    /// why not; the playhead moves to the keyframe.
    fn start_pose_drag(&mut self, problem: &FeasibilityProblem, grabbed: Option<(usize, glam::DVec3)>) {
        let Some((body, hit)) = grabbed else {
            self.set_status(
                "ctrl-drag a segment (a bone or a body part) to pose the keyframe.",
                false,
            );
            return;
        };
        let Some(index) = self.editor.selected() else {
            self.set_status(
                "Select a keyframe first (click its diamond on the timeline), then ctrl-drag a segment to pose it.",
                false,
            );
            return;
        };
        let Some(keyframe) = self.editor.keyframes().get(index) else {
            return;
        };
        let (u, pose) = (keyframe.u, keyframe.pose.clone());
        match PoseDrag::start(
            problem,
            &self.q,
            index,
            &pose,
            body,
            hit,
            self.camera.direction().as_dvec3(),
        ) {
            Ok(drag) => {
                self.pose_drag = Some(drag);
                self.playing = false;
                self.set_time(u * self.motion.t_f);
            }
            Err(e) => self.set_status(format!("Cannot pose keyframe {}: {e}.", index + 1), true),
        }
    }

    fn legend(&self, ui: &mut egui::Ui) {
        ui.label("Muscle colour: f / f^max, the force over the most the muscle can give now (at its fibre length and speed), on viridis:");
        let (rect, _) = ui.allocate_exact_size(egui::vec2(ui.available_width().min(260.0), 14.0), egui::Sense::hover());
        let painter = ui.painter_at(rect);
        let steps = 64;
        for i in 0..steps {
            let x0 = rect.left() + rect.width() * i as f32 / steps as f32;
            let x1 = rect.left() + rect.width() * (i + 1) as f32 / steps as f32 + 0.5;
            painter.rect_filled(
                egui::Rect::from_min_max(egui::pos2(x0, rect.top()), egui::pos2(x1, rect.bottom())),
                0.0,
                viridis_color32((i as f32 + 0.5) / steps as f32),
            );
        }
        ui.horizontal(|ui| {
            ui.label("0");
            ui.add_space((rect.width() - 50.0).max(0.0) * 0.5 - 8.0);
            ui.label("0.5");
            ui.add_space((rect.width() - 50.0).max(0.0) * 0.5 - 8.0);
            ui.label("1");
        });
        let swatch = |ui: &mut egui::Ui, color: Color32, text: &str| {
            ui.horizontal(|ui| {
                let (r, _) = ui.allocate_exact_size(egui::vec2(14.0, 14.0), egui::Sense::hover());
                ui.painter().circle_filled(r.center(), 6.0, color);
                ui.label(text);
            });
        };
        swatch(
            ui,
            Color32::from_rgb(235, 20, 10),
            &format!("red rim: at f^max (≥ {:.0} %)", AT_MAX_SHARE * 100.0),
        );
        swatch(
            ui,
            Color32::from_rgb(255, 140, 26),
            "centre of mass and its floor projection",
        );
        swatch(ui, Color32::from_rgb(230, 30, 50), "ZMP");
        swatch(ui, Color32::from_rgb(240, 240, 248), "support polygon");
        swatch(ui, Color32::from_rgb(168, 176, 189), "segments moved by joint torques");
        let [r, g, b] = TAU_EXT.map(|c| (c * 255.0).round() as u8);
        swatch(
            ui,
            Color32::from_rgb(r, g, b),
            &format!("τ_ext: {:.0} mm per N·m", ARROW_METRES_PER_UNIT * 1000.0),
        );
        ui.label(
            RichText::new(format!(
                "An arrow at a joint points along the torque the muscles cannot supply (right-hand rule); none below {ARROW_MIN_TAU} N·m."
            ))
            .weak(),
        );
    }

    fn viewport(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        #[cfg(test)]
        {
            self.viewport_rect = Some(rect);
        }
        let aspect = rect.width() / rect.height().max(1.0);
        if !self.framed && rect.width() > 10.0 && rect.height() > 10.0 {
            self.camera.frame(self.bounds.0, self.bounds.1, aspect);
            self.framed = true;
        }
        let posing = ui.input(|i| i.modifiers.command) || self.pose_drag.is_some();
        if !posing {
            self.camera.handle_input(ui, &response);
        }
        if response.double_clicked() {
            self.framed = false;
        }

        let problem = Arc::clone(&self.state.problem);
        coordinates_at(&problem, &self.motion, self.time, &mut self.q);
        let u = (self.time / self.motion.t_f.max(1e-9)).clamp(0.0, 1.0);
        let stance = problem.schedule.stance_at(u);
        let have_forces = if let Some(f) = &self.forces {
            f.at(self.time, &mut self.forces_at);
            true
        } else {
            false
        };
        let scene = self.builder.build(
            &problem.body.model,
            &problem.body.plan,
            &self.q,
            have_forces.then_some(&self.forces_at),
            (stance.left(), stance.right()),
            self.options,
        );
        let com = scene.com;
        // The camera ray through a pointer position.
        let ray_at = |camera: &OrbitCamera, pos: egui::Pos2| {
            let x = (pos.x - rect.left()) / rect.width().max(1.0) * 2.0 - 1.0;
            let y = 1.0 - (pos.y - rect.top()) / rect.height().max(1.0) * 2.0;
            camera.ray(x, y, aspect)
        };
        // What is under the pointer (and, on a click, the selection).
        let picked = response.hover_pos().filter(|_| !response.dragged()).and_then(|pos| {
            let (origin, direction) = ray_at(&self.camera, pos);
            pick(&scene.instances, origin, direction).and_then(|(i, _)| scene.labels.get(i).copied())
        });
        if response.clicked() {
            self.selected = picked;
        }
        // ctrl-drag on a segment poses the selected keyframe.
        let mut pose_edit = None;
        if posing && self.pose_drag.is_none() && response.drag_started_by(egui::PointerButton::Primary) {
            let grabbed = ui.input(|i| i.pointer.press_origin()).and_then(|pos| {
                let (origin, direction) = ray_at(&self.camera, pos);
                let (i, t) = pick(&scene.instances, origin, direction)?;
                match scene.labels.get(i)? {
                    Pick::Segment(b) | Pick::Joint(b) => Some((*b, (origin + t * direction).as_dvec3())),
                    _ => None,
                }
            });
            pose_edit = Some(grabbed);
        }
        let dragged_to = response
            .dragged()
            .then(|| response.interact_pointer_pos())
            .flatten()
            .map(|pos| ray_at(&self.camera, pos));

        match self.viewport {
            Viewport3d::Ready(..) => {
                let eye = self.camera.eye();
                let forward = -self.camera.direction();
                let right = forward.cross(Vec3::Y).normalize_or_zero();
                let light = (Vec3::Y * 1.0 - right * 0.55 - forward * 0.45).normalize_or_zero();
                let lin = |c: [f32; 3], a: f32| {
                    let l = linear(c);
                    [l[0], l[1], l[2], a]
                };
                let view_proj = self.camera.view_projection(aspect);
                let uniforms = Uniforms {
                    view_proj: view_proj.to_cols_array_2d(),
                    inv_view_proj: view_proj.inverse().to_cols_array_2d(),
                    eye: [eye.x, eye.y, eye.z, 1.0],
                    light_dir: [light.x, light.y, light.z, 0.0],
                    shadow: [com.x as f32, com.z as f32, 0.32, 0.55],
                    floor: [self.camera.target.x, self.camera.target.z, 6.0, 0.0],
                    sky_top: lin(SKY_TOP, 1.0),
                    sky_bottom: lin(SKY_BOTTOM, 1.0),
                    floor_color: lin(FLOOR, 0.96),
                    grid_color: lin(GRID, 0.9),
                    bone_color: lin(BONE, 1.0),
                };
                let ppp = ui.ctx().pixels_per_point();
                let size_px = [
                    (rect.width() * ppp).round().max(1.0) as u32,
                    (rect.height() * ppp).round().max(1.0) as u32,
                ];
                let focal_px = 0.5 * size_px[1] as f32 / (0.5 * self.camera.fov_y).tan();
                let mut instances = Vec::new();
                let drawn = scene.instances.get(scene.pick_only..).unwrap_or_default();
                let fine = order_by_detail(drawn, eye, focal_px, &mut instances);
                let bones = (!scene.bone_poses.is_empty()).then(|| Arc::clone(&self.bone_meshes));
                ui.painter().add(egui_wgpu::Callback::new_paint_callback(
                    rect,
                    ViewportCallback {
                        instances,
                        fine,
                        bones,
                        bone_poses: scene.bone_poses.clone(),
                        uniforms,
                        size_px,
                    },
                ));
            }
            Viewport3d::Unavailable => {
                ui.painter().rect_filled(rect, 0.0, Color32::from_gray(24));
                ui.painter().text(
                    rect.center(),
                    egui::Align2::CENTER_CENTER,
                    format!("3-D view off (no wgpu renderer) · {} instances", scene.instances.len()),
                    egui::FontId::proportional(14.0),
                    Color32::from_gray(160),
                );
            }
        }
        if let Some(p) = picked {
            let forces = have_forces.then_some(&self.forces_at);
            let text = describe(p, &problem.body.model, &self.q, forces, com);
            response.clone().on_hover_text_at_pointer(text);
        }
        if let Some(grabbed) = pose_edit {
            self.start_pose_drag(&problem, grabbed);
        }
        if let (Some(drag), Some((origin, direction))) = (&mut self.pose_drag, dragged_to)
            && let Some(target) = drag.target(origin, direction)
        {
            let pose = drag.update(&problem, target);
            let command = EditCommand::SetPose {
                index: drag.index,
                pose,
                what: drag.what(&problem).to_string(),
                live: true,
            };
            self.edit(ui.ctx(), command);
        }
        if self.pose_drag.is_some() && !response.dragged() {
            self.pose_drag = None;
            self.edit(ui.ctx(), EditCommand::EndGesture);
        }
        // Overlays: what is where, and how to move the camera.
        let painter = ui.painter_at(rect);
        painter.text(
            rect.left_bottom() + egui::vec2(10.0, -8.0),
            egui::Align2::LEFT_BOTTOM,
            "ctrl-drag a segment: pose the selected keyframe\ndrag: orbit · right-drag or shift-drag: pan · scroll: zoom · double-click: frame",
            egui::FontId::proportional(12.0),
            Color32::from_rgba_unmultiplied(24, 26, 30, 190),
        );
        let head = match (&self.worker, &self.progress) {
            _ if self.solver.running() => self.solver.headline().unwrap_or_default(),
            (Some(_), Some(p)) => format!("repairing · iteration {} · max K {:.3e}", p.iteration, p.max_k),
            (Some(_), None) => "repairing…".to_string(),
            _ => match &self.outcome {
                Some(o) if o.feasible => "repaired: feasible".to_string(),
                Some(_) => "repaired: best motion found".to_string(),
                None => "the project's motion".to_string(),
            },
        };
        painter.text(
            rect.left_top() + egui::vec2(10.0, 8.0),
            egui::Align2::LEFT_TOP,
            format!("t = {:.3} s   {head}", self.time),
            egui::FontId::monospace(13.0),
            Color32::from_rgba_unmultiplied(20, 22, 26, 230),
        );
    }
}

/// The hooks of the Optimize / Fatigue section ([`super::solver_panel`]), the muscle-group panel
/// ([`super::muscle_groups`]) and the plots ([`super::plots`]).
impl SinewApp {
    fn solver_action(&mut self, ctx: &egui::Context, action: SolverAction) {
        let started = match action {
            SolverAction::Cancel => {
                if self.solver.cancel() {
                    self.set_status("Cancelling: the solver stops at its next check.", false);
                }
                return;
            }
            _ if self.worker.is_some() => Err("the repair runs: wait for it or cancel it".to_string()),
            SolverAction::Optimize => self.solver.start_optimize(&self.state, &self.motion, ctx),
            SolverAction::Fatigue => self.solver.start_fatigue(&self.state, &self.motion, ctx),
        };
        if started.is_ok() && action == SolverAction::Optimize {
            self.fresh_colours(ctx);
        }
        match started {
            Ok(()) => self.set_status("Solving: every iterate is shown as it arrives.", false),
            Err(e) => self.set_status(e, true),
        }
    }

    fn poll_solver(&mut self, ctx: &egui::Context) {
        for update in self.solver.poll() {
            match update {
                SolverUpdate::Body { repetition, factors } => {
                    let mut problem = (*self.state.problem).clone();
                    if factors.len() == problem.body.fatigue.len() {
                        problem.body.fatigue.copy_from_slice(&factors);
                        self.restart_forces(Arc::new(problem), ctx);
                        let lowest = factors.iter().copied().fold(1.0, f64::min);
                        self.colour_body = Some((repetition, lowest));
                    }
                }
                SolverUpdate::Show(x) => {
                    self.apply_motion_vector(&x);
                }
                SolverUpdate::Finished { motion, status, error } => {
                    self.frame_log.report("solver finished");
                    if let Some(m) = motion
                        && !self.apply_motion_vector(&m.to_vector())
                    {
                        self.set_status(
                            "The solver returned a motion of another shape; kept the last iterate.",
                            true,
                        );
                        continue;
                    }
                    self.set_status(status, error);
                }
            }
        }
    }

    /// Replaces the session by `state` (the same project with other strength edits): the force
    /// evaluator restarts for its problem; the displayed motion stays.
    fn swap_edited_state(&mut self, state: AppState, ctx: &egui::Context) {
        self.phases = support_phases(&state.problem);
        self.builder = SceneBuilder::new(&state.problem);
        self.builder.set_meshed_bodies(&self.bone_meshes.meshed);
        self.state = state;
        self.initial_max_k = None;
        self.version += 1;
        self.colour_body = None;
        self.restart_forces(Arc::clone(&self.state.problem), ctx);
    }

    /// Evaluates the colours and K from now on with `problem`'s body.
    fn restart_forces(&mut self, problem: Arc<FeasibilityProblem>, ctx: &egui::Context) {
        self.forces = None;
        self.requested = None;
        match ForceEvaluator::start(problem, ctx.clone()) {
            Ok(e) => self.evaluator = Some(e),
            Err(e) => {
                self.evaluator = None;
                self.set_status(e, true);
            }
        }
    }

    /// Back to the project's (fresh) body for the colours, after a fatigue run showed a tired
    /// one: an edit or a new solve is about the project's body.
    fn fresh_colours(&mut self, ctx: &egui::Context) {
        if self.colour_body.take().is_some() {
            self.restart_forces(Arc::clone(&self.state.problem), ctx);
        }
    }

    /// The session rebuilt for the editor's rest conditions (an at-rest toggle, or its undo): the
    /// problem's tied control points change with them.
    fn rebuild_at_rest(&mut self, ctx: &egui::Context) {
        let at_rest = self.editor.at_rest();
        match self.state.rebuilt(|p| p.at_rest = at_rest) {
            Ok(state) => self.swap_edited_state(state, ctx),
            Err(e) => self.set_status(format!("Cannot set the rest conditions: {e}"), true),
        }
    }

    fn apply_group_edits(&mut self, ctx: &egui::Context) {
        let before = self.forces.as_ref().map(|f| f.max_k());
        match self.groups.edited_state(&self.state) {
            Ok((state, edits)) => {
                let n = edits.len();
                self.swap_edited_state(state, ctx);
                self.groups.mark_applied(edits);
                self.groups.max_k_before = before;
                self.set_status(
                    format!("Rebuilt the problem with {n} muscle-group edit(s); evaluating K per sample."),
                    false,
                );
            }
            Err(e) => self.set_status(format!("Cannot apply the muscle edits: {e}"), true),
        }
    }

    fn solver_and_group_sections(&mut self, ui: &mut egui::Ui) {
        let eps = self.state.settings.epsilon;
        ui.add_space(10.0);
        ui.heading("Optimize · Fatigue");
        if let Some(action) = self.solver.show(ui, self.worker.is_some(), eps) {
            self.solver_action(ui.ctx(), action);
        }
        ui.add_space(10.0);
        egui::CollapsingHeader::new(RichText::new("Muscle groups").heading())
            .id_salt("sinew-muscle-groups")
            .default_open(false)
            .show(ui, |ui| {
                let idle = self.worker.is_none() && !self.solver.running();
                let now = self
                    .forces
                    .as_ref()
                    .filter(|f| f.version == self.version)
                    .map(|f| f.max_k());
                if self.groups.show(ui, idle, now) {
                    self.apply_group_edits(ui.ctx());
                }
            });
    }

    fn plot_area(&mut self, ui: &mut egui::Ui) {
        let open = self.plots.open;
        let bare = bare_panel_frame(ui.style());
        let panel = egui::Panel::bottom("sinew-plots").frame(bare).resizable(open);
        let panel = if open {
            panel.default_size(plots::DEFAULT_HEIGHT).min_size(120.0)
        } else {
            panel
        };
        panel.show(ui, |ui| {
            self.plots.header(ui);
            if self.plots.open {
                let view = PlotView {
                    forces: self.forces.as_ref(),
                    epsilon: self.state.settings.epsilon,
                    time: self.time,
                    model: &self.state.problem.body.model,
                    phases: &self.phases,
                    fatigue: self.solver.repetitions_done(),
                };
                self.plots.show(ui, &view);
            }
        });
    }
}

/// What the tests look at.
#[cfg(test)]
impl SinewApp {
    /// Degrees of freedom of the motion.
    pub fn n_dofs(&self) -> usize {
        self.motion.dofs
    }

    /// Keyframe times as fractions of t_f.
    pub fn keyframes(&self) -> Vec<f64> {
        self.editor.times()
    }

    /// The keyframe editor (its keyframes, selection and history).
    pub fn editor(&self) -> &KeyframeEditor {
        &self.editor
    }

    /// The keyframe editor, to change its settings.
    pub fn editor_mut(&mut self) -> &mut KeyframeEditor {
        &mut self.editor
    }

    /// The project as edited (keyframes and spline kept in step with the display).
    pub fn project(&self) -> &Project {
        &self.state.project
    }

    /// Applies an edit command as the UI does.
    pub fn command(&mut self, ctx: &egui::Context, command: EditCommand) {
        self.edit(ctx, command);
    }

    /// The displayed motion.
    pub fn motion(&self) -> &SplineMotion {
        &self.motion
    }

    /// The project's motion.
    pub fn original_motion(&self) -> &SplineMotion {
        &self.state.original
    }

    /// Counts the changes of the displayed motion.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Whether a repair runs.
    pub fn repairing(&self) -> bool {
        self.worker.is_some()
    }

    /// The last iterate seen.
    pub fn progress(&self) -> Option<Progress> {
        self.progress
    }

    /// How the last repair ended.
    pub fn outcome(&self) -> Option<&Outcome> {
        self.outcome.as_ref()
    }

    /// Where a world point is drawn on the screen (points), from the last frame's viewport and
    /// camera.
    pub fn screen_position(&self, world: Vec3) -> Option<egui::Pos2> {
        let rect = self.viewport_rect?;
        let aspect = rect.width() / rect.height().max(1.0);
        let clip = self.camera.view_projection(aspect) * world.extend(1.0);
        (clip.w > 0.0).then(|| {
            let (x, y) = (clip.x / clip.w, clip.y / clip.w);
            egui::pos2(
                rect.left() + (x + 1.0) * 0.5 * rect.width(),
                rect.top() + (1.0 - y) * 0.5 * rect.height(),
            )
        })
    }

    /// The model.
    pub fn model(&self) -> &sinew_core::Model {
        &self.state.problem.body.model
    }

    /// The viewport's rectangle in the last frame.
    pub fn viewport_rect(&self) -> Option<egui::Rect> {
        self.viewport_rect
    }

    /// The scene last drawn.
    pub fn scene(&self) -> &super::scene::Scene {
        self.builder.scene()
    }

    /// What was clicked in the viewport.
    pub fn selected(&self) -> Option<Pick> {
        self.selected
    }

    /// Which fatigue repetition's body the colours are evaluated with, and its lowest f^N.
    pub fn colour_body(&self) -> Option<(usize, f64)> {
        self.colour_body
    }

    /// The force pass shown (its motion version).
    pub fn forces_version(&self) -> Option<u64> {
        self.forces.as_ref().map(|f| f.version)
    }

    /// ε (N²·m²).
    pub fn epsilon(&self) -> f64 {
        self.state.settings.epsilon
    }

    /// The status bar's text and whether it is an error.
    pub fn status(&self) -> (&str, bool) {
        (&self.status.0, self.status.1)
    }

    /// The Optimize / Fatigue section.
    pub fn solver_panel(&self) -> &SolverPanel {
        &self.solver
    }

    /// The Optimize / Fatigue section, to change its settings.
    pub fn solver_panel_mut(&mut self) -> &mut SolverPanel {
        &mut self.solver
    }

    /// The muscle-group panel, to change its settings.
    pub fn muscle_groups_mut(&mut self) -> &mut MuscleGroupPanel {
        &mut self.groups
    }

    /// The session (its project, where it came from, its problem and settings).
    pub fn state(&self) -> &AppState {
        &self.state
    }

    /// The force pass shown.
    pub fn forces(&self) -> Option<&MotionForces> {
        self.forces.as_ref()
    }

    /// The file side.
    pub fn files(&self) -> &FileSession {
        &self.files
    }

    /// Changes the displayed motion as an edit would (a new version).
    pub fn edit_motion(&mut self, edit: impl FnOnce(&mut SplineMotion)) {
        edit(&mut self.motion);
        self.version += 1;
    }
}

/// A panel's frame without its fill: the window is cleared to the panels' colour instead
/// ([`eframe::App::clear_color`] below). A fill is a textured, blended triangle pair over the
/// whole panel, and on a software rasterizer (lavapipe) those pixels were most of a frame's cost:
/// under Xvfb at 1280×800, a playing frame took 45 ms with the fills and 25 ms without.
fn bare_panel_frame(style: &egui::Style) -> egui::Frame {
    egui::Frame::side_top_panel(style).fill(egui::Color32::TRANSPARENT)
}

impl eframe::App for SinewApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }

    /// The panels' colour, which their frames no longer paint (see [`bare_panel_frame`]).
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn on_exit(&mut self) {
        if let Some(w) = &self.worker {
            w.cancel();
        }
        self.solver.cancel();
        self.files.on_exit();
        self.frame_log.report("at exit");
    }
}
