//! The side panel's Optimize and Fatigue ×N section: the objective picker (effort, closeness,
//! height of a point), the iteration limit, N, the rest and the fatigue model; the buttons start
//! a job on the solver thread ([`super::solver_worker`]) and Cancel (or Escape) stops it. While
//! it runs, a progress line (iteration, max K, objective; for fatigue the repetition i/N) and
//! every iterate for the viewport; after a fatigue run, its repetitions for the fatigue plot.

use eframe::egui::{self, Color32, RichText};
use sinew_optim::fatigue_retarget::{FatigueSettings, RepetitionReport, Stage};
use sinew_optim::motion::SplineMotion;
use sinew_optim::objective::{BodyPoint, Objective};

use super::app::AppState;
use super::solver_jobs::{FatigueJob, FatigueModelChoice, JobResult, ObjectiveChoice, OptimizeJob};
use super::solver_worker::{SolverEvent, SolverIterate, SolverWorker, start_job};

/// Which job runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JobKind {
    /// An optimization.
    Optimize,
    /// A fatigue run.
    Fatigue,
}

/// What the user asked for this frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverAction {
    /// Start an optimization of the displayed motion.
    Optimize,
    /// Start a fatigue run of the displayed motion.
    Fatigue,
    /// Stop the job.
    Cancel,
}

/// What the app should do after a poll.
#[derive(Clone, Debug, PartialEq)]
pub enum SolverUpdate {
    /// Show this iterate x (the newest of the poll).
    Show(Vec<f64>),
    /// The motions shown from now on are performed by this (tired) body: colour and evaluate
    /// them with it.
    Body {
        /// 1-based fatigue repetition.
        repetition: usize,
        /// f^N per muscle, model order.
        factors: Vec<f64>,
    },
    /// The job ended: the motion to show (when it produced one) and the status bar's line.
    Finished {
        /// The resulting motion.
        motion: Option<SplineMotion>,
        /// The status bar's text.
        status: String,
        /// Whether it is an error or an infeasible result.
        error: bool,
    },
}

/// The section's settings, its job and what the last job produced.
pub struct SolverPanel {
    /// The picked objective.
    pub objective: ObjectiveChoice,
    /// The height objective's point.
    pub point: String,
    /// The closeness weights, one per project DOF (M = diag, eqs 36–37).
    pub closeness_weights: Vec<f64>,
    /// The project's DOF names (the weights' rows).
    dof_names: Vec<String>,
    /// Iteration limit of each optimization.
    pub max_iterations: u64,
    /// N of Fatigue ×N.
    pub repetitions: usize,
    /// Rest after each repetition (s).
    pub rest_seconds: f64,
    /// The fatigue model.
    pub fatigue_model: FatigueModelChoice,
    job: Option<(JobKind, SolverWorker)>,
    last: Option<SolverIterate>,
    repetitions_done: Vec<RepetitionReport>,
    outcome: Option<JobResult>,
}

impl SolverPanel {
    /// The defaults: effort, the project's iteration limit, N = 3 with no rest, the pH model.
    pub fn new(state: &AppState) -> Self {
        Self {
            objective: ObjectiveChoice::Effort,
            point: "ankle_r".into(),
            closeness_weights: vec![1.0; state.project.dofs.len()],
            dof_names: state.project.dofs.clone(),
            max_iterations: state.settings.max_iterations.clamp(1, 50),
            repetitions: 3,
            rest_seconds: 0.0,
            fatigue_model: FatigueModelChoice::Ph,
            job: None,
            last: None,
            repetitions_done: Vec::new(),
            outcome: None,
        }
    }

    /// Whether a job runs.
    pub fn running(&self) -> bool {
        self.job.is_some()
    }

    /// Which job runs.
    pub fn running_kind(&self) -> Option<JobKind> {
        self.job.as_ref().map(|(k, _)| *k)
    }

    /// The newest iterate seen.
    #[cfg(test)]
    pub fn last_iterate(&self) -> Option<&SolverIterate> {
        self.last.as_ref()
    }

    /// The repetitions of the current (or last) fatigue run, as they finished.
    pub fn repetitions_done(&self) -> &[RepetitionReport] {
        &self.repetitions_done
    }

    /// What the last job produced.
    #[cfg(test)]
    pub fn outcome(&self) -> Option<&JobResult> {
        self.outcome.as_ref()
    }

    /// Starts an optimization of `motion` on `state`'s problem.
    pub fn start_optimize(
        &mut self,
        state: &AppState,
        motion: &SplineMotion,
        ctx: &egui::Context,
    ) -> Result<(), String> {
        if self.job.is_some() {
            return Err("a solver job runs already".into());
        }
        let (objective, objective_name) = self.objective.build(
            &self.point,
            &self.closeness_weights,
            &state.project,
            &state.problem.body.model,
        )?;
        let job = OptimizeJob {
            problem: std::sync::Arc::clone(&state.problem),
            start: motion.clone(),
            objective,
            objective_name,
            repair: state.settings.clone(),
            max_iterations: self.max_iterations.max(1),
        };
        let worker = start_job("sinew-optimize", job.into_job(), ctx.clone())?;
        self.begin(JobKind::Optimize, worker);
        Ok(())
    }

    /// Starts a fatigue run of `motion` on `state`'s project.
    pub fn start_fatigue(
        &mut self,
        state: &AppState,
        motion: &SplineMotion,
        ctx: &egui::Context,
    ) -> Result<(), String> {
        if self.job.is_some() {
            return Err("a solver job runs already".into());
        }
        let model = &state.problem.body.model;
        let (objective, _) = self
            .objective
            .build(&self.point, &self.closeness_weights, &state.project, model)?;
        // The tracked point: the height objective's, else ankle_r when the model has it (as
        // `sinew fatigue`).
        let point = match &objective {
            Objective::Height { point } => Some(point.clone()),
            _ => BodyPoint::parse(model, "ankle_r").ok(),
        };
        let settings = FatigueSettings {
            repetitions: self.repetitions,
            rest_seconds: self.rest_seconds,
            repair: state.settings.clone(),
            max_iterations: self.max_iterations.max(1),
            warm_start: true,
            keep_feasible_optimum: true,
        };
        settings.check()?;
        let job = FatigueJob {
            project: state.project.clone(),
            model: model.clone(),
            start: motion.clone(),
            objective,
            point,
            fatigue_model: self.fatigue_model,
            settings,
        };
        let worker = start_job("sinew-fatigue", job.into_job(), ctx.clone())?;
        self.begin(JobKind::Fatigue, worker);
        self.repetitions_done.clear();
        Ok(())
    }

    fn begin(&mut self, kind: JobKind, worker: SolverWorker) {
        self.job = Some((kind, worker));
        self.last = None;
        self.outcome = None;
    }

    /// Asks the job to stop; true when one runs.
    pub fn cancel(&self) -> bool {
        match &self.job {
            Some((_, w)) => {
                w.cancel();
                true
            }
            None => false,
        }
    }

    /// Drains the job's events (never waits).
    pub fn poll(&mut self) -> Vec<SolverUpdate> {
        let Some((_, worker)) = &mut self.job else {
            return Vec::new();
        };
        let events = worker.poll();
        let mut out = Vec::new();
        let mut latest: Option<Vec<f64>> = None;
        for event in events {
            match event {
                SolverEvent::Iterate(it) => {
                    latest = Some(it.x.clone());
                    self.last = Some(it);
                }
                SolverEvent::Repetition(r) => self.repetitions_done.push(r),
                SolverEvent::Body { repetition, factors } => out.push(SolverUpdate::Body { repetition, factors }),
                SolverEvent::Finished(result) => {
                    self.job = None;
                    latest = None;
                    out.push(match result {
                        Ok(r) => {
                            let update = finished_update(&r);
                            self.outcome = Some(r);
                            update
                        }
                        Err(e) => SolverUpdate::Finished {
                            motion: None,
                            status: format!("The solver failed: {e}"),
                            error: true,
                        },
                    });
                    break;
                }
            }
        }
        if let Some(x) = latest {
            out.insert(0, SolverUpdate::Show(x));
        }
        out
    }

    /// The progress line while a job runs (or of its last iterate), with ε when given.
    pub fn progress_line(&self, epsilon: Option<f64>) -> String {
        let elapsed = self.job.as_ref().map(|(_, w)| w.elapsed().as_secs_f64());
        let Some(it) = &self.last else {
            return match elapsed {
                Some(s) => format!("starting… ({s:.1} s)"),
                None => "not run".into(),
            };
        };
        let mut line = String::new();
        if let Some((r, n)) = it.repetition {
            line.push_str(&format!("repetition {r}/{n} · "));
        }
        line.push_str(match it.stage {
            Stage::Repair => "repair ",
            Stage::Optimize => "",
        });
        line.push_str(&format!("iteration {}", it.iteration));
        if let Some(k) = it.max_k {
            line.push_str(&format!(" · max K {k:.3e}"));
        }
        if let Some(j) = it.objective {
            line.push_str(&format!(" · J {j:.5}"));
        }
        if let Some(eps) = epsilon {
            line.push_str(&format!(" · ε = {eps}"));
        }
        if let Some(s) = elapsed {
            line.push_str(&format!(" · {s:.1} s"));
        }
        line
    }

    /// The viewport's headline while a job runs.
    pub fn headline(&self) -> Option<String> {
        let (kind, _) = self.job.as_ref()?;
        let what = match kind {
            JobKind::Optimize => "optimizing",
            JobKind::Fatigue => "fatigue run",
        };
        Some(match &self.last {
            Some(_) => format!("{what} · {}", self.progress_line(None)),
            None => format!("{what}…"),
        })
    }

    /// The closeness weights, one row per DOF, with a reset.
    fn weights_ui(&mut self, ui: &mut egui::Ui) {
        if self.closeness_weights.len() != self.dof_names.len() {
            self.closeness_weights = vec![1.0; self.dof_names.len()];
        }
        let changed = self.closeness_weights.iter().filter(|w| **w != 1.0).count();
        let title = if changed == 0 {
            "closeness weights (all 1)".to_string()
        } else {
            format!("closeness weights ({changed} changed)")
        };
        egui::CollapsingHeader::new(title)
            .id_salt("sinew-closeness-weights")
            .show(ui, |ui| {
                ui.label(
                    RichText::new(
                        "M = diag(w) in ∫ Δθ · M Δθ dt (eqs 36–37): 0 frees a DOF from the sketch, \
                         a larger w holds it closer.",
                    )
                    .weak(),
                );
                if ui.add_enabled(changed > 0, egui::Button::new("all 1")).clicked() {
                    self.closeness_weights.fill(1.0);
                }
                egui::ScrollArea::vertical()
                    .max_height(220.0)
                    .id_salt("sinew-closeness-weights-scroll")
                    .show(ui, |ui| {
                        egui::Grid::new("sinew-closeness-weights-grid")
                            .num_columns(2)
                            .spacing([10.0, 2.0])
                            .show(ui, |ui| {
                                for (name, w) in self.dof_names.iter().zip(self.closeness_weights.iter_mut()) {
                                    let label = ui.label(format!("{name} weight"));
                                    ui.add(egui::DragValue::new(w).range(0.0..=100.0).speed(0.05))
                                        .labelled_by(label.id);
                                    ui.end_row();
                                }
                            });
                    });
            });
    }

    /// Draws the section; `blocked` says the repair runs (no job may start).
    pub fn show(&mut self, ui: &mut egui::Ui, blocked: bool, epsilon: f64) -> Option<SolverAction> {
        let mut action = None;
        let running = self.job.is_some();
        let idle = !running && !blocked;
        ui.add_enabled_ui(!running, |ui| {
            egui::Grid::new("sinew-solver-settings")
                .num_columns(2)
                .spacing([10.0, 4.0])
                .show(ui, |ui| {
                    let label = ui.label("objective");
                    egui::ComboBox::from_id_salt("sinew-objective")
                        .selected_text(self.objective.label())
                        .show_ui(ui, |ui| {
                            for c in ObjectiveChoice::ALL {
                                ui.selectable_value(&mut self.objective, c, c.label());
                            }
                        })
                        .response
                        .labelled_by(label.id);
                    ui.end_row();
                    if self.objective == ObjectiveChoice::Height {
                        let label = ui.label("point");
                        ui.add(egui::TextEdit::singleline(&mut self.point).desired_width(120.0))
                            .labelled_by(label.id)
                            .on_hover_text("A joint's centre (ankle_r) or segment:x,y,z in that segment's frame");
                        ui.end_row();
                    }
                    let label = ui.label("max iterations");
                    ui.add(egui::DragValue::new(&mut self.max_iterations).range(1..=1000))
                        .labelled_by(label.id);
                    ui.end_row();
                    let label = ui.label("repetitions N");
                    ui.add(egui::DragValue::new(&mut self.repetitions).range(1..=200))
                        .labelled_by(label.id);
                    ui.end_row();
                    let label = ui.label("rest");
                    ui.add(
                        egui::DragValue::new(&mut self.rest_seconds)
                            .range(0.0..=600.0)
                            .speed(0.5)
                            .suffix(" s"),
                    )
                    .labelled_by(label.id);
                    ui.end_row();
                    let label = ui.label("fatigue model");
                    egui::ComboBox::from_id_salt("sinew-fatigue-model")
                        .selected_text(self.fatigue_model.label())
                        .show_ui(ui, |ui| {
                            for c in [FatigueModelChoice::Ph, FatigueModelChoice::ThreeCompartment] {
                                ui.selectable_value(&mut self.fatigue_model, c, c.label());
                            }
                        })
                        .response
                        .labelled_by(label.id);
                    ui.end_row();
                });
            if self.objective == ObjectiveChoice::Closeness {
                self.weights_ui(ui);
            }
        });
        ui.horizontal(|ui| {
            if ui
                .add_enabled(idle, egui::Button::new(RichText::new("Optimize").strong()))
                .on_hover_text(
                    "Minimize the objective with every Kᵢ ≤ ε (paper §8), from the displayed motion; \
                     repaired first when it is not feasible",
                )
                .clicked()
            {
                action = Some(SolverAction::Optimize);
            }
            let fatigue_label = format!("Fatigue ×{}", self.repetitions);
            if ui
                .add_enabled(idle, egui::Button::new(fatigue_label))
                .on_hover_text(
                    "Perform the displayed motion N times with a tiring body (paper §9.1): each repetition \
                     retargetted by the fatigued body",
                )
                .clicked()
            {
                action = Some(SolverAction::Fatigue);
            }
            if ui
                .add_enabled(running, egui::Button::new("Cancel solver"))
                .on_hover_text("Stop the solver and keep the best motion so far (Esc)")
                .clicked()
            {
                action = Some(SolverAction::Cancel);
            }
        });
        if running || self.last.is_some() {
            ui.label(RichText::new(self.progress_line(Some(epsilon))).monospace());
        }
        if self.running_kind() == Some(JobKind::Fatigue) || matches!(self.outcome, Some(JobResult::Fatigue(_))) {
            ui.label(
                RichText::new("(the viewport's colours are the fresh body's forces)")
                    .weak()
                    .small(),
            );
        }
        if let Some(r) = &self.outcome {
            let (text, color) = outcome_line(r);
            ui.label(RichText::new(text).color(color).strong());
            for line in outcome_details(r) {
                ui.label(line);
            }
        }
        action
    }
}

fn outcome_line(r: &JobResult) -> (String, Color32) {
    let good = Color32::from_rgb(110, 200, 120);
    let warn = Color32::from_rgb(230, 180, 80);
    let bad = Color32::from_rgb(240, 110, 100);
    match r {
        JobResult::Optimized(o) => {
            let text = format!(
                "{}{}: max K {:.3e} {} ε",
                if o.cancelled { "cancelled, " } else { "" },
                o.objective_name,
                o.final_max_k,
                if o.feasible { "≤" } else { ">" }
            );
            (
                text,
                if !o.feasible {
                    bad
                } else if o.cancelled {
                    warn
                } else {
                    good
                },
            )
        }
        JobResult::Fatigue(f) => {
            let done = f.run.repetitions.len();
            let all = f.run.repetitions.iter().all(|r| r.feasible);
            let text = if f.run.cancelled {
                format!("cancelled after {done} of {} repetitions", f.requested)
            } else {
                format!(
                    "{done} repetitions, {}",
                    if all { "all feasible" } else { "some infeasible" }
                )
            };
            (
                text,
                if f.run.cancelled {
                    warn
                } else if all {
                    good
                } else {
                    bad
                },
            )
        }
    }
}

fn outcome_details(r: &JobResult) -> Vec<String> {
    match r {
        JobResult::Optimized(o) => {
            let mut lines = Vec::new();
            if let (Some(j0), Some(j1)) = (o.initial_objective, o.final_objective) {
                lines.push(format!("J {j0:.5} -> {j1:.5}"));
            }
            let repair = o
                .repair_iterations
                .map(|n| format!("{n} repair + "))
                .unwrap_or_default();
            lines.push(format!(
                "{repair}{} iterations in {:.2} s ({})",
                o.iterations, o.wall_seconds, o.termination
            ));
            lines
        }
        JobResult::Fatigue(f) => {
            let reps = &f.run.repetitions;
            let mut lines = Vec::new();
            if let (Some(a), Some(b)) = (reps.first(), reps.last()) {
                lines.push(format!("J {:.5} -> {:.5}", a.objective, b.objective));
                if let (Some(h0), Some(h1)) = (a.peak_height, b.peak_height) {
                    lines.push(format!("peak height {h0:.4} -> {h1:.4} m"));
                }
                lines.push(format!(
                    "lowest f^N {:.4} after repetition {}",
                    b.lowest_fatigue, b.repetition
                ));
            }
            lines.push(format!("{:.1} s", f.wall_seconds));
            lines
        }
    }
}

fn finished_update(r: &JobResult) -> SolverUpdate {
    match r {
        JobResult::Optimized(o) => {
            let j = match (o.initial_objective, o.final_objective) {
                (Some(a), Some(b)) => format!(", J {a:.5} -> {b:.5}"),
                _ => String::new(),
            };
            SolverUpdate::Finished {
                motion: Some(o.motion.clone()),
                status: format!(
                    "{} {}{j}: max K {:.4e} N²·m² ({} iterations, {:.2} s, {}).",
                    if o.feasible { "Optimized" } else { "Not feasible:" },
                    o.objective_name,
                    o.final_max_k,
                    o.iterations,
                    o.wall_seconds,
                    o.termination
                ),
                error: !o.feasible,
            }
        }
        JobResult::Fatigue(f) => {
            let reps = &f.run.repetitions;
            let all = reps.iter().all(|r| r.feasible);
            let lowest = reps.last().map(|r| r.lowest_fatigue).unwrap_or(1.0);
            SolverUpdate::Finished {
                motion: (!reps.is_empty()).then(|| f.run.last_motion.clone()),
                status: format!(
                    "Fatigue: {} of {} repetitions{} in {:.1} s, lowest f^N {lowest:.4}; showing the last repetition.",
                    reps.len(),
                    f.requested,
                    if f.run.cancelled { " (cancelled)" } else { "" },
                    f.wall_seconds
                ),
                error: !all,
            }
        }
    }
}
