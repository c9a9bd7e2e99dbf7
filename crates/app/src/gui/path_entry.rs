//! The app's own file window, for when no native dialog can be shown (no zenity or kdialog,
//! no display, or `SINEW_FILE_DIALOG=builtin`): a path typed or pasted, the recent files to
//! pick from, and the files of the path's directory that fit the command.

use std::path::{Path, PathBuf};

use eframe::egui;

use super::file_kind::{Purpose, extension};

/// How many directory entries the window lists.
const MAX_LISTED: usize = 40;

/// An open path-entry window.
pub struct PathEntry {
    /// What the path is for.
    pub purpose: Purpose,
    text: String,
    listing: (String, Vec<PathBuf>),
}

/// What the window did this frame.
pub enum PathEntryAction {
    /// Still open.
    Open,
    /// Closed without a path.
    Cancelled,
    /// The chosen path.
    Chosen(PathBuf),
}

impl PathEntry {
    /// The window for `purpose`, starting at `start` (a file or a directory).
    pub fn new(purpose: Purpose, start: &Path) -> Self {
        Self {
            purpose,
            text: start.display().to_string(),
            listing: (String::new(), Vec::new()),
        }
    }

    /// The files of the typed path's directory that fit the command (listed again when the
    /// directory changes).
    fn refresh_listing(&mut self) {
        let typed = Path::new(&self.text);
        let dir = if typed.is_dir() {
            typed.to_path_buf()
        } else {
            typed.parent().map(Path::to_path_buf).unwrap_or_default()
        };
        let key = dir.display().to_string();
        if self.listing.0 == key {
            return;
        }
        let (_, exts) = self.purpose.filter();
        let mut files: Vec<PathBuf> = std::fs::read_dir(if key.is_empty() { Path::new(".") } else { &dir })
            .map(|rd| {
                rd.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.is_dir() || extension(p).is_some_and(|x| exts.contains(&x.as_str())))
                    .collect()
            })
            .unwrap_or_default();
        files.sort();
        files.truncate(MAX_LISTED);
        self.listing = (key, files);
    }

    /// Shows the window; `recent` are offered as shortcuts.
    pub fn show(&mut self, ctx: &egui::Context, recent: &[PathBuf]) -> PathEntryAction {
        self.refresh_listing();
        let mut action = PathEntryAction::Open;
        let mut open = true;
        let (filter_name, _) = self.purpose.filter();
        egui::Window::new(self.purpose.title())
            .id(egui::Id::unique("sinew-path-entry"))
            .open(&mut open)
            .collapsible(false)
            .resizable(true)
            .default_width(520.0)
            .show(ctx, |ui| {
                ui.label(format!("Path ({filter_name}):"));
                let edit = ui.add(
                    egui::TextEdit::singleline(&mut self.text)
                        .desired_width(f32::INFINITY)
                        .id_salt("sinew-path-entry-text"),
                );
                let entered = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                ui.horizontal(|ui| {
                    let ok = if self.purpose.writes() { "Save" } else { "Open" };
                    if ui.button(ok).clicked() || entered {
                        let t = self.text.trim();
                        if !t.is_empty() {
                            action = PathEntryAction::Chosen(PathBuf::from(t));
                        }
                    }
                    if ui.button("Cancel").clicked() {
                        action = PathEntryAction::Cancelled;
                    }
                });
                let mut pick = None;
                if !recent.is_empty() && matches!(self.purpose, Purpose::Open) {
                    ui.separator();
                    ui.label("Recent:");
                    for p in recent {
                        if ui.selectable_label(false, p.display().to_string()).clicked() {
                            pick = Some(p.clone());
                        }
                    }
                }
                if !self.listing.1.is_empty() {
                    ui.separator();
                    ui.label(format!(
                        "In {}:",
                        if self.listing.0.is_empty() {
                            "."
                        } else {
                            &self.listing.0
                        }
                    ));
                    egui::ScrollArea::vertical().max_height(200.0).show(ui, |ui| {
                        for p in &self.listing.1 {
                            let name = p
                                .file_name()
                                .map(|n| n.to_string_lossy().into_owned())
                                .unwrap_or_default();
                            let label = if p.is_dir() { format!("{name}/") } else { name };
                            if ui.selectable_label(false, label).clicked() {
                                pick = Some(p.clone());
                            }
                        }
                    });
                }
                if let Some(p) = pick {
                    self.text = p.display().to_string();
                    if p.is_dir() {
                        self.text.push(std::path::MAIN_SEPARATOR);
                    }
                }
            });
        if !open {
            action = PathEntryAction::Cancelled;
        }
        action
    }
}
