//! The desktop app's file handling: the document's file and whether it has unsaved changes,
//! Open / Save / Save As / Import / Export (menu, ctrl+O, ctrl+S, ctrl+shift+S, files dropped
//! onto the window), the dialogs (the desktop's zenity or kdialog, or the app's own path
//! window), the recent files, autosave and the recovery offer at start.
//!
//! The UI thread never waits on a file: opening, importing, exporting and native dialogs run as
//! [`FileJob`]s; saving writes one JSON text atomically (milliseconds) on the UI thread, the
//! autosave on its own thread. Any error goes to the status bar and the current project stays.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use eframe::egui::{self, Color32, RichText};
use sinew_core::Model;
use sinew_optim::motion::SplineMotion;
use sinew_optim::project::Project;

use super::app_dirs::AppDirs;
use super::autosave::{Autosave, PendingRecovery, RecoveryMeta, pending_recovery, remove_recovery};
use super::file_job::FileJob;
use super::file_kind::{Purpose, dropped_purpose, project_path_for_save};
use super::native_dialog::{self, NO_DIALOG_BELOW};
use super::path_entry::{PathEntry, PathEntryAction};
use super::project_file::{self, Loaded};
use super::recent_files::RecentFiles;
use crate::commands::{ExportOptions, export_motion};

/// What the app shows, for the file commands.
pub struct Document<'a> {
    /// The project (its spline as last opened or saved).
    pub project: &'a Project,
    /// The displayed motion (what is saved and exported).
    pub motion: &'a SplineMotion,
    /// The project's model (for exports).
    pub model: &'a Model,
    /// Counts the motion's changes.
    pub version: u64,
}

/// What the app has to do after a frame of file handling.
pub enum FileEvent {
    /// Replace the session with a project that was opened, imported or recovered.
    Replace(Box<Loaded>),
    /// The project was saved (with the displayed motion and its model path for where it is now).
    Saved {
        /// The project as written.
        project: Box<Project>,
        /// Its file, for the top bar.
        source: String,
    },
    /// A line for the status bar (true: an error).
    Status(String, bool),
}

/// A file command waiting for the next frame.
#[derive(Clone, Debug, PartialEq)]
enum Request {
    Save,
    Choose(Purpose),
    Path(Purpose, PathBuf),
}

/// Where closing the window stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Closing {
    /// Not asked to close.
    No,
    /// Asked to close with unsaved changes: the question is shown, the close held back.
    Asking,
    /// The user chose to close (saved, or discarding the changes): let the next close through.
    Allowed,
}

/// A running file job.
enum Job {
    Load(FileJob<Loaded>, Option<PathBuf>),
    Export(FileJob<String>),
    Pick(Purpose, FileJob<Option<PathBuf>>),
}

/// The file side of the app.
pub struct FileSession {
    dirs: Option<AppDirs>,
    path: Option<PathBuf>,
    saved_motion: Option<SplineMotion>,
    recent: RecentFiles,
    autosave: Option<Autosave>,
    offer: Option<PendingRecovery>,
    job: Option<Job>,
    entry: Option<PathEntry>,
    confirm: Option<Request>,
    closing: Closing,
    native: bool,
    requests: Vec<Request>,
}

impl FileSession {
    /// No config or state directory (no recent list kept, no autosave), the app's own path
    /// window: what the app starts with, and what tests get unless they attach directories.
    pub fn detached() -> Self {
        Self {
            dirs: None,
            path: None,
            saved_motion: None,
            recent: RecentFiles::in_memory(),
            autosave: None,
            offer: None,
            job: None,
            entry: None,
            confirm: None,
            closing: Closing::No,
            native: false,
            requests: Vec::new(),
        }
    }

    /// Keeps the recent files in `dirs.config` and autosaves every `interval` into `dirs.state`
    /// (a recovery found there is offered); `native` lets the file commands try native dialogs.
    pub fn attach(&mut self, dirs: AppDirs, interval: Duration, native: bool) {
        self.recent = RecentFiles::load(&dirs.config);
        self.autosave = Some(Autosave::new(&dirs.state, interval));
        self.offer = pending_recovery(&dirs.state);
        self.dirs = Some(dirs);
        self.native = native;
    }

    /// The document now shown: its file, and the motion that file holds (None: not saved).
    pub fn set_document(&mut self, path: Option<PathBuf>, saved_motion: Option<SplineMotion>) {
        self.path = path;
        self.saved_motion = saved_motion;
        if let Some(a) = &mut self.autosave {
            a.restart();
        }
    }

    /// Whether `motion` differs from what the document's file holds.
    pub fn modified(&self, motion: &SplineMotion) -> bool {
        self.saved_motion.as_ref() != Some(motion)
    }

    /// The top bar's File menu, the busy line and the unsaved-changes marker.
    pub fn menu(&mut self, ui: &mut egui::Ui, modified: bool) {
        let before = self.requests.len();
        ui.menu_button("File", |ui| {
            let idle = self.job.is_none();
            let mut item = |ui: &mut egui::Ui, text: &str, shortcut: &str, r: Request| {
                let b = egui::Button::new(text).shortcut_text(shortcut);
                if ui.add_enabled(idle, b).clicked() {
                    self.requests.push(r);
                }
            };
            item(ui, "Open…", "Ctrl+O", Request::Choose(Purpose::Open));
            item(ui, "Save", "Ctrl+S", Request::Save);
            item(ui, "Save As…", "Ctrl+Shift+S", Request::Choose(Purpose::SaveAs));
            ui.separator();
            item(ui, "Import motion…", "", Request::Choose(Purpose::Import));
            item(ui, "Export motion…", "", Request::Choose(Purpose::Export));
            ui.separator();
            let recent = self.recent.entries().to_vec();
            ui.add_enabled_ui(idle && !recent.is_empty(), |ui| {
                ui.menu_button("Open recent", |ui| {
                    for p in recent {
                        if ui.button(p.display().to_string()).clicked() {
                            self.requests.push(Request::Path(Purpose::Open, p));
                        }
                    }
                });
            });
        });
        if self.requests.len() != before {
            ui.ctx().request_repaint();
        }
        if modified {
            ui.label(RichText::new("* modified").color(Color32::from_rgb(230, 180, 80)))
                .on_hover_text("Unsaved changes (autosaved for recovery every 30 s)");
        }
        if let Some(what) = self.job_what() {
            ui.spinner();
            ui.label(RichText::new(what).weak());
        }
    }

    fn job_what(&self) -> Option<String> {
        let (what, elapsed) = match self.job.as_ref()? {
            Job::Load(j, _) => (j.what(), j.elapsed()),
            Job::Export(j) => (j.what(), j.elapsed()),
            Job::Pick(_, j) => (j.what(), j.elapsed()),
        };
        Some(format!("{what} ({:.1} s)", elapsed.as_secs_f64()))
    }

    /// One frame of file handling: shortcuts, dropped files, finished jobs, the commands asked
    /// for, autosave and the file windows. Returns what the app must do.
    pub fn frame(&mut self, ctx: &egui::Context, doc: &Document<'_>) -> Vec<FileEvent> {
        let mut events = Vec::new();
        self.hold_close(ctx, doc);
        self.read_input(ctx, &mut events);
        self.poll_job(&mut events);
        let requests = std::mem::take(&mut self.requests);
        for r in requests {
            self.handle(ctx, r, doc, &mut events);
        }
        self.autosave(doc, &mut events);
        self.windows(ctx, doc, &mut events);
        self.close_window(ctx, doc, &mut events);
        if self.job.is_some() {
            ctx.request_repaint_after(Duration::from_millis(100));
        }
        events
    }

    /// A close of the window with unsaved changes is held back and the user asked first.
    fn hold_close(&mut self, ctx: &egui::Context, doc: &Document<'_>) {
        if !ctx.input(|i| i.viewport().close_requested()) || self.closing == Closing::Allowed {
            return;
        }
        if self.modified(doc.motion) {
            ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
            self.closing = Closing::Asking;
        }
    }

    /// The question asked before a close would lose unsaved changes.
    fn close_window(&mut self, ctx: &egui::Context, doc: &Document<'_>, events: &mut Vec<FileEvent>) {
        if self.closing != Closing::Asking {
            return;
        }
        enum Answer {
            Save,
            SaveAs,
            Discard,
            Cancel,
        }
        let mut answer = None;
        let named = self.path.clone();
        egui::Window::new("Close with unsaved changes?")
            .collapsible(false)
            .resizable(false)
            .anchor(egui::Align2::CENTER_CENTER, egui::Vec2::ZERO)
            .show(ctx, |ui| {
                ui.label(match &named {
                    Some(p) => format!("The displayed motion has changes not saved to {}.", p.display()),
                    None => "The displayed motion has never been saved.".to_string(),
                });
                ui.horizontal(|ui| {
                    if named.is_some() {
                        if ui.button("Save and close").clicked() {
                            answer = Some(Answer::Save);
                        }
                    } else if ui.button("Save as…").clicked() {
                        answer = Some(Answer::SaveAs);
                    }
                    if ui.button("Close without saving").clicked() {
                        answer = Some(Answer::Discard);
                    }
                    if ui.button("Cancel").clicked() {
                        answer = Some(Answer::Cancel);
                    }
                });
            });
        match answer {
            Some(Answer::Save) => {
                if let Some(p) = named {
                    self.save_to(&p, doc, events);
                }
                if self.modified(doc.motion) {
                    // Not saved (the status bar says why): the window stays open.
                    self.closing = Closing::No;
                } else {
                    self.closing = Closing::Allowed;
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                }
            }
            Some(Answer::SaveAs) => {
                self.closing = Closing::No;
                self.requests.push(Request::Choose(Purpose::SaveAs));
            }
            Some(Answer::Discard) => {
                self.closing = Closing::Allowed;
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            }
            Some(Answer::Cancel) => self.closing = Closing::No,
            None => {}
        }
    }

    fn read_input(&mut self, ctx: &egui::Context, events: &mut Vec<FileEvent>) {
        let (save_as, save, open, dropped) = ctx.input_mut(|i| {
            let save_as = i.consume_key(egui::Modifiers::COMMAND | egui::Modifiers::SHIFT, egui::Key::S);
            let save = i.consume_key(egui::Modifiers::COMMAND, egui::Key::S);
            let open = i.consume_key(egui::Modifiers::COMMAND, egui::Key::O);
            (save_as, save, open, std::mem::take(&mut i.raw.dropped_files))
        });
        if save_as {
            self.requests.push(Request::Choose(Purpose::SaveAs));
        } else if save {
            self.requests.push(Request::Save);
        }
        if open {
            self.requests.push(Request::Choose(Purpose::Open));
        }
        for file in dropped {
            let path = file.path().to_path_buf();
            if path.as_os_str().is_empty() {
                continue;
            }
            match dropped_purpose(&path) {
                Some(p) => self.requests.push(Request::Path(p, path)),
                None => events.push(FileEvent::Status(
                    format!(
                        "{}: not a file Sinew opens (projects: *.sinew.json; motions: .gltf, .glb, .vrm, .bvh, .mot, .sto)",
                        path.display()
                    ),
                    true,
                )),
            }
        }
    }

    fn poll_job(&mut self, events: &mut Vec<FileEvent>) {
        let Some(job) = &self.job else { return };
        match job {
            Job::Load(j, opened) => {
                let Some(result) = j.poll() else { return };
                let opened = opened.clone();
                self.job = None;
                match result {
                    Ok(loaded) => {
                        if let Some(p) = &opened
                            && let Err(e) = self.recent.push(p)
                        {
                            events.push(FileEvent::Status(format!("recent files: {e}"), true));
                        }
                        if let Some(a) = &mut self.autosave {
                            a.restart();
                        }
                        events.push(FileEvent::Replace(Box::new(loaded)));
                    }
                    Err(e) => {
                        if let Some(p) = &opened
                            && !p.exists()
                        {
                            // A recent file that is gone: off the list.
                            let _ = self
                                .recent
                                .remove(&std::path::absolute(p).unwrap_or_else(|_| p.clone()));
                        }
                        events.push(FileEvent::Status(e, true));
                    }
                }
            }
            Job::Export(j) => {
                let Some(result) = j.poll() else { return };
                self.job = None;
                events.push(match result {
                    Ok(text) => FileEvent::Status(text, false),
                    Err(e) => FileEvent::Status(format!("Not exported: {e}"), true),
                });
            }
            Job::Pick(purpose, j) => {
                let Some(result) = j.poll() else { return };
                let (purpose, elapsed) = (*purpose, j.elapsed());
                self.job = None;
                match result {
                    Ok(Some(path)) => self.requests.push(Request::Path(purpose, path)),
                    Ok(None) if elapsed < NO_DIALOG_BELOW => {
                        // Nothing was shown: no dialog here. The app's own window from now on.
                        self.native = false;
                        self.entry = Some(PathEntry::new(purpose, &self.start_path(purpose)));
                        events.push(FileEvent::Status(
                            "No native file dialog showed here: type the path.".into(),
                            false,
                        ));
                    }
                    Ok(None) => {}
                    Err(e) => {
                        // The dialog program failed: the app's own window from now on.
                        self.native = false;
                        self.entry = Some(PathEntry::new(purpose, &self.start_path(purpose)));
                        events.push(FileEvent::Status(format!("File dialog: {e}; type the path."), true));
                    }
                }
            }
        }
    }

    /// Where a dialog for `purpose` starts.
    fn start_path(&self, purpose: Purpose) -> PathBuf {
        let cwd = std::env::current_dir().unwrap_or_default();
        let dir = self
            .path
            .as_ref()
            .and_then(|p| p.parent().map(Path::to_path_buf))
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(cwd);
        match purpose {
            Purpose::Open | Purpose::Import => dir.join(""),
            Purpose::SaveAs => self.path.clone().unwrap_or_else(|| dir.join("untitled.sinew.json")),
            Purpose::Export => {
                let stem = self
                    .path
                    .as_ref()
                    .and_then(|p| p.file_name())
                    .map(|n| {
                        n.to_string_lossy()
                            .trim_end_matches(".json")
                            .trim_end_matches(".sinew")
                            .to_string()
                    })
                    .unwrap_or_else(|| "motion".into());
                dir.join(format!("{stem}.glb"))
            }
        }
    }

    fn handle(&mut self, ctx: &egui::Context, request: Request, doc: &Document<'_>, events: &mut Vec<FileEvent>) {
        if let Some(j) = self.job_what() {
            events.push(FileEvent::Status(
                format!("Busy: {j}; try again when it is done."),
                true,
            ));
            return;
        }
        match request {
            Request::Save => match self.path.clone() {
                Some(p) => self.save_to(&p, doc, events),
                None => self.requests.push(Request::Choose(Purpose::SaveAs)),
            },
            Request::Choose(purpose) => {
                let start = self.start_path(purpose);
                if self.native {
                    let (dir, name) = if purpose.writes() {
                        (
                            start.parent().map(Path::to_path_buf).unwrap_or_default(),
                            start.file_name().map(|n| n.to_string_lossy().into_owned()),
                        )
                    } else {
                        (start, None)
                    };
                    self.job = Some(Job::Pick(
                        purpose,
                        FileJob::spawn(format!("{}…", purpose.title()), ctx, move || {
                            native_dialog::pick(purpose, &dir, name.as_deref())
                        }),
                    ));
                } else {
                    self.entry = Some(PathEntry::new(purpose, &start));
                }
            }
            Request::Path(purpose @ (Purpose::Open | Purpose::Import), path) => {
                if self.modified(doc.motion) {
                    // Asked first (the window below); the answer loads it.
                    self.confirm = Some(Request::Path(purpose, path));
                    return;
                }
                self.load(ctx, purpose, path);
            }
            Request::Path(Purpose::SaveAs, path) => self.save_to(&project_path_for_save(&path), doc, events),
            Request::Path(Purpose::Export, path) => {
                let project = match project_file::project_for(doc.project, doc.motion, self.path.as_deref(), &path) {
                    Ok(p) => p,
                    Err(e) => {
                        events.push(FileEvent::Status(format!("Not exported: {e}"), true));
                        return;
                    }
                };
                let model = doc.model.clone();
                let what = format!("exporting {}", path.display());
                self.job = Some(Job::Export(FileJob::spawn(what, ctx, move || {
                    export_motion(
                        &project,
                        &model,
                        "the displayed motion",
                        &path,
                        &ExportOptions::default(),
                    )
                })));
            }
        }
    }

    fn load(&mut self, ctx: &egui::Context, purpose: Purpose, path: PathBuf) {
        let opened = (purpose == Purpose::Open).then(|| path.clone());
        let what = match purpose {
            Purpose::Import => format!("importing {}", path.display()),
            _ => format!("opening {}", path.display()),
        };
        let job = FileJob::spawn(what, ctx, move || match purpose {
            Purpose::Import => project_file::import_motion(&path),
            _ => project_file::open_project(&path),
        });
        self.job = Some(Job::Load(job, opened));
    }

    fn save_to(&mut self, path: &Path, doc: &Document<'_>, events: &mut Vec<FileEvent>) {
        let start = Instant::now();
        let saved = project_file::project_for(doc.project, doc.motion, self.path.as_deref(), path)
            .and_then(|p| project_file::save_project(&p, path).map(|bytes| (p, bytes)));
        match saved {
            Ok((project, bytes)) => {
                self.path = Some(path.to_path_buf());
                self.saved_motion = Some(doc.motion.clone());
                if let Some(a) = &mut self.autosave {
                    a.clear();
                }
                events.push(FileEvent::Saved {
                    project: Box::new(project),
                    source: path.display().to_string(),
                });
                let mut line = format!(
                    "Saved {} ({bytes} bytes, {:.0} ms).",
                    path.display(),
                    start.elapsed().as_secs_f64() * 1e3
                );
                if let Err(e) = self.recent.push(path) {
                    line.push_str(&format!(" Recent files: {e}"));
                }
                events.push(FileEvent::Status(line, false));
            }
            Err(e) => events.push(FileEvent::Status(e, true)),
        }
    }

    fn autosave(&mut self, doc: &Document<'_>, events: &mut Vec<FileEvent>) {
        if self.offer.is_some() {
            // The copy on disk is the last session's work until the user answers.
            return;
        }
        let modified = self.modified(doc.motion);
        let Some(autosave) = &mut self.autosave else { return };
        let meta = RecoveryMeta {
            project_path: self
                .path
                .as_ref()
                .map(|p| std::path::absolute(p).unwrap_or_else(|_| p.clone())),
        };
        let file = autosave.recovery_file();
        let from = self.path.as_deref();
        let error = autosave.tick(modified, doc.version, &meta, || {
            project_file::project_for(doc.project, doc.motion, from, &file)?.to_json_string()
        });
        if let Some(e) = error {
            events.push(FileEvent::Status(e, true));
        }
    }

    fn windows(&mut self, ctx: &egui::Context, doc: &Document<'_>, events: &mut Vec<FileEvent>) {
        if let Some(offer) = &self.offer {
            let mut answer = None;
            let age = offer.written.elapsed().map(|d| d.as_secs()).unwrap_or(0);
            let of = offer
                .meta
                .project_path
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "a project that was never saved".into());
            egui::Window::new("Recover unsaved changes?")
                .collapsible(false)
                .resizable(false)
                .anchor(egui::Align2::CENTER_CENTER, egui::Vec2::ZERO)
                .show(ctx, |ui| {
                    ui.label(format!(
                        "Sinew did not close cleanly: unsaved changes to {of}, autosaved {} ago, were found.",
                        age_words(age)
                    ));
                    ui.horizontal(|ui| {
                        if ui.button("Recover").clicked() {
                            answer = Some(true);
                        }
                        if ui.button("Discard").clicked() {
                            answer = Some(false);
                        }
                    });
                });
            match answer {
                Some(true) if self.job.is_none() => {
                    let offer = self.offer.take().expect("offered");
                    let job = FileJob::spawn("recovering", ctx, move || {
                        project_file::recover(&offer.file, offer.meta.project_path.as_deref())
                    });
                    self.job = Some(Job::Load(job, None));
                }
                Some(false) => {
                    self.offer = None;
                    if let Some(d) = &self.dirs {
                        remove_recovery(&d.state);
                    }
                    events.push(FileEvent::Status("Discarded the recovered changes.".into(), false));
                }
                _ => {}
            }
        }
        if let Some(pending) = &self.confirm {
            let mut answer = None;
            let what = match pending {
                Request::Path(Purpose::Import, p) => format!("import {}", p.display()),
                Request::Path(_, p) => format!("open {}", p.display()),
                _ => "go on".into(),
            };
            egui::Window::new("Unsaved changes")
                .collapsible(false)
                .resizable(false)
                .anchor(egui::Align2::CENTER_CENTER, egui::Vec2::ZERO)
                .show(ctx, |ui| {
                    ui.label(format!(
                        "The displayed motion has unsaved changes. Discard them and {what}?"
                    ));
                    ui.horizontal(|ui| {
                        if ui.button("Discard changes").clicked() {
                            answer = Some(true);
                        }
                        if ui.button("Cancel").clicked() {
                            answer = Some(false);
                        }
                    });
                });
            match answer {
                Some(true) => {
                    if let Some(Request::Path(purpose, path)) = self.confirm.clone() {
                        self.load(ctx, purpose, path);
                    }
                    self.confirm = None;
                }
                Some(false) => self.confirm = None,
                None => {}
            }
        }
        if let Some(entry) = &mut self.entry {
            let purpose = entry.purpose;
            match entry.show(ctx, self.recent.entries()) {
                PathEntryAction::Open => {}
                PathEntryAction::Cancelled => self.entry = None,
                PathEntryAction::Chosen(path) => {
                    self.entry = None;
                    self.handle(ctx, Request::Path(purpose, path), doc, events);
                }
            }
        }
    }

    /// At a clean exit: the recovery is no longer needed (unless it was never answered).
    pub fn on_exit(&mut self) {
        if self.offer.is_none()
            && let Some(a) = &mut self.autosave
        {
            a.clear();
        }
    }
}

/// What the tests look at and ask for.
#[cfg(test)]
impl FileSession {
    /// The document's file.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The recent files, newest first.
    pub fn recent(&self) -> &[PathBuf] {
        self.recent.entries()
    }

    /// The recovery file autosave writes (None when detached).
    pub fn recovery_file(&self) -> Option<PathBuf> {
        self.autosave.as_ref().map(Autosave::recovery_file)
    }

    /// Whether a recovery is offered.
    pub fn recovery_offered(&self) -> bool {
        self.offer.is_some()
    }

    /// Whether the question before closing with unsaved changes is shown.
    pub fn asking_to_close(&self) -> bool {
        self.closing == Closing::Asking
    }

    /// Whether a file job runs.
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }

    /// Asks for `path` to be opened (as from the recent list or a dropped file).
    pub fn request_open(&mut self, path: &Path) {
        self.requests.push(Request::Path(Purpose::Open, path.to_path_buf()));
    }

    /// Asks for the document to be saved to `path`.
    pub fn request_save_as(&mut self, path: &Path) {
        self.requests.push(Request::Path(Purpose::SaveAs, path.to_path_buf()));
    }

    /// Asks for the motion to be exported to `path`.
    pub fn request_export(&mut self, path: &Path) {
        self.requests.push(Request::Path(Purpose::Export, path.to_path_buf()));
    }
}

fn age_words(seconds: u64) -> String {
    match seconds {
        0..=119 => format!("{seconds} s"),
        120..=7199 => format!("{} min", seconds / 60),
        _ => format!("{} h", seconds / 3600),
    }
}
