//! Headless tests of the desktop app's files (egui_kittest, no renderer): save and reopen give
//! the same project, bad files leave the current project in place with the error in the status
//! bar, autosave writes the recovery file and a restart recovers it, dropped files open or
//! import by extension, exports, the shortcuts and the recent list.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use sinew_optim::motion::SplineMotion;
use sinew_optim::project::Project;

use super::app::AppState;
use super::app_dirs::AppDirs;
use super::test_harness::{Host, harness_with, step_until};

const SIZE: egui::Vec2 = egui::vec2(1100.0, 700.0);

/// The kick, with the user's directories in `dirs` (autosave every `interval`), or detached.
fn harness(dirs: Option<(AppDirs, Duration)>) -> Harness<'static, Host> {
    let state = AppState::kick().expect("the built-in kick");
    let mut h = harness_with(state, SIZE, None, move |app| {
        if let Some((dirs, interval)) = dirs {
            app.files_mut().attach(dirs, interval, false);
        }
    });
    h.step();
    h
}

/// Steps until the file job that was just asked for has finished.
fn finish_job(h: &mut Harness<'_, Host>) {
    h.step();
    assert!(
        step_until(h, Duration::from_secs(60), |a| !a.files().busy()),
        "the file job did not finish"
    );
    h.step();
}

/// A fresh directory under the system temp dir (removed on drop).
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let d = std::env::temp_dir().join(format!("sinew-gui-files-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("temp dir");
        Self(d)
    }

    fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A file dropped onto the window (its path only).
#[derive(Debug)]
struct Dropped(PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &Path {
        &self.0
    }

    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

fn drop_file(h: &mut Harness<'_, Host>, path: PathBuf) {
    h.input_mut().dropped_files.push(std::sync::Arc::new(Dropped(path)));
}

fn same_bits(a: &SplineMotion, b: &SplineMotion) -> bool {
    a.control_points == b.control_points
        && a.dofs == b.dofs
        && a.t_f.to_bits() == b.t_f.to_bits()
        && a.control.len() == b.control.len()
        && a.control
            .iter()
            .zip(&b.control)
            .all(|(x, y)| x.to_bits() == y.to_bits())
}

/// An edit with values that need all 17 significant digits.
fn awkward_edit(m: &mut SplineMotion) {
    for (i, c) in m.control.iter_mut().enumerate() {
        *c += (i as f64 + 1.0) * std::f64::consts::PI * 1e-7 + 1e-13 / 3.0;
    }
    m.t_f *= 1.0 + 1.0 / 7.0;
    // Still at rest at the start, as the kick's project asks (opening puts a motion at rest).
    sinew_optim::kick::KICK_AT_REST.apply(m);
}

#[test]
fn save_and_reopen_give_the_same_project_bit_for_bit() {
    let dir = TempDir::new("save");
    let dirs = AppDirs::in_dir(&dir.0);
    let mut h = harness(Some((dirs.clone(), Duration::from_secs(3600))));
    assert!(!h.state().app().files().modified(h.state().app().motion()));
    h.state_mut().app_mut().edit_motion(awkward_edit);
    h.step();
    h.get_by_label("* modified");
    let edited = h.state().app().motion().clone();

    // ctrl+S without a file asks for one: the path window opens.
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::S);
    h.run_steps(2);
    h.get_by_label_contains("Path (Sinew project");
    // (The repair's Cancel is there too, disabled.)
    h.query_all_by_label("Cancel")
        .find(|n| !n.accesskit_node().is_disabled())
        .expect("the window's Cancel")
        .click();
    h.run_steps(2);
    assert!(h.query_by_label_contains("Path (Sinew project").is_none());

    let path = dir.join("edited.sinew.json");
    h.state_mut().app_mut().files_mut().request_save_as(&path);
    h.run_steps(2);
    let app = h.state().app();
    assert!(!app.status().1, "{}", app.status().0);
    assert!(app.status().0.starts_with("Saved "), "{}", app.status().0);
    eprintln!("gui save: {}", app.status().0);
    assert!(!app.files().modified(app.motion()), "saved: no unsaved changes");
    assert!(h.query_by_label("* modified").is_none());
    let saved = Project::load(&path).expect("the saved file is a valid project");
    assert!(same_bits(&saved.motion().expect("its motion"), &edited));
    assert_eq!(app.state().project, saved, "the app's project is what was written");

    // Reopened in a fresh app: the same project, the same motion to the bit.
    let mut h2 = harness(Some((dirs.clone(), Duration::from_secs(3600))));
    h2.state_mut().app_mut().files_mut().request_open(&path);
    finish_job(&mut h2);
    let app2 = h2.state().app();
    assert!(!app2.status().1, "{}", app2.status().0);
    eprintln!("gui open: {}", app2.status().0);
    assert_eq!(app2.state().project, saved);
    assert!(same_bits(app2.motion(), &edited), "the reopened motion differs");
    assert!(same_bits(app2.original_motion(), &edited));
    assert!(!app2.files().modified(app2.motion()));
    assert_eq!(app2.files().path(), Some(path.as_path()));
    assert_eq!(app2.state().source, path.display().to_string());
    // Both saves and opens went on the recent list, kept in the config dir.
    assert_eq!(
        app2.files().recent().first().map(|p| p.ends_with("edited.sinew.json")),
        Some(true)
    );
    assert!(dirs.config.join("recent.json").is_file());

    // ctrl+S saves to the file it came from; a second edit and a save change it on disk.
    h2.state_mut().app_mut().edit_motion(|m| m.t_f *= 0.9);
    h2.step();
    h2.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::S);
    h2.run_steps(2);
    let app2 = h2.state().app();
    assert!(app2.status().0.starts_with("Saved "), "{}", app2.status().0);
    let again = Project::load(&path).expect("valid");
    assert!(same_bits(&again.motion().expect("motion"), app2.motion()));
    assert!((again.spline.t_f - 0.9 * edited.t_f).abs() < 1e-12);
}

#[test]
fn bad_files_show_the_error_and_keep_the_current_project() {
    let dir = TempDir::new("bad");
    let kick = super::app::KICK_PROJECT;
    let corrupt = dir.join("corrupt.sinew.json");
    std::fs::write(&corrupt, &kick[..kick.len() / 2]).expect("write");
    let png = dir.join("picture.sinew.json");
    let mut png_bytes = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec();
    png_bytes.extend((0..200u8).map(|b| b.wrapping_mul(37)));
    std::fs::write(&png, &png_bytes).expect("write");
    let other = dir.join("other.sinew.json");
    std::fs::write(&other, "{\n  \"recent\": [\"a\", \"b\"],\n  \"width\": 3\n}\n").expect("write");
    let unknown_model = dir.join("unknown-model.sinew.json");
    std::fs::write(
        &unknown_model,
        kick.replacen("\"model\": \"default\"", "\"model\": \"models/nowhere.osim\"", 1),
    )
    .expect("write");
    let bad_field = dir.join("bad-field.sinew.json");
    std::fs::write(&bad_field, kick.replacen("\"t_f\": 1.0", "\"t_f\": -1.0", 1)).expect("write");
    assert_ne!(std::fs::read_to_string(&bad_field).unwrap(), kick, "the edit applied");
    let missing = dir.join("missing.sinew.json");

    let mut h = harness(None);
    h.state_mut().app_mut().edit_motion(awkward_edit);
    h.state_mut()
        .app_mut()
        .files_mut()
        .request_save_as(&dir.join("current.sinew.json"));
    h.run_steps(2);
    let source = h.state().app().state().source.clone();
    let motion = h.state().app().motion().clone();
    let cases: [(&Path, &[&str]); 6] = [
        (&corrupt, &["corrupt.sinew.json:", "not valid JSON"]),
        (&png, &["picture.sinew.json", "cannot read"]),
        (&other, &["other.sinew.json:1: field `format`", "not a Sinew project"]),
        (
            &unknown_model,
            &["unknown-model.sinew.json:", "field `model`", "nowhere.osim"],
        ),
        (&bad_field, &["bad-field.sinew.json:", "t_f"]),
        (&missing, &["missing.sinew.json", "cannot read"]),
    ];
    for (file, words) in cases {
        h.state_mut().app_mut().files_mut().request_open(file);
        finish_job(&mut h);
        let app = h.state().app();
        let (text, error) = app.status();
        assert!(error, "{}: no error shown: {text}", file.display());
        for w in words {
            assert!(text.contains(w), "{}: the status `{text}` lacks `{w}`", file.display());
        }
        assert!(!text.contains('\n'));
        assert_eq!(app.state().source, source, "the current project was replaced");
        assert!(same_bits(app.motion(), &motion));
        h.get_by_label(text);
    }
    // The corrupt file's error has its line.
    h.state_mut().app_mut().files_mut().request_open(&corrupt);
    finish_job(&mut h);
    let text = h.state().app().status().0.to_string();
    let line: usize = text
        .split(':')
        .nth(1)
        .and_then(|l| l.trim().parse().ok())
        .unwrap_or_else(|| panic!("no line in {text}"));
    assert!(line > 1, "{text}");
    // A dropped file of another kind is refused in words.
    drop_file(&mut h, dir.join("photo.png"));
    h.run_steps(2);
    let (text, error) = h.state().app().status();
    assert!(error && text.contains("photo.png: not a file Sinew opens"), "{text}");
}

#[test]
fn autosave_writes_the_recovery_file_and_a_restart_recovers_it() {
    let dir = TempDir::new("autosave");
    let dirs = AppDirs::in_dir(&dir.0);
    let interval = Duration::from_millis(150);
    let project_path = dir.join("work.sinew.json");
    let mut h = harness(Some((dirs.clone(), interval)));
    h.state_mut().app_mut().files_mut().request_save_as(&project_path);
    h.run_steps(2);
    let recovery = h.state().app().files().recovery_file().expect("attached");
    // Nothing to autosave while nothing changed.
    let t = Instant::now();
    while t.elapsed() < 4 * interval {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(!recovery.exists(), "autosaved without changes");
    // An edit is autosaved within the interval (and a bit).
    std::thread::sleep(Duration::from_millis(20));
    h.state_mut().app_mut().edit_motion(awkward_edit);
    let edited = h.state().app().motion().clone();
    let edited_at = Instant::now();
    assert!(
        step_until(&mut h, Duration::from_secs(20), |_| recovery.exists()
            && dirs.state.join("recovery.json").exists()),
        "no recovery file"
    );
    let waited = edited_at.elapsed();
    assert!(waited >= interval, "autosaved after {waited:?}, before the interval");
    std::thread::sleep(Duration::from_millis(100));
    let copy = Project::load(&recovery).expect("the recovery file is a valid project");
    assert!(same_bits(&copy.motion().expect("motion"), &edited));
    // "Crash": the app goes without its exit; a new one offers the copy.
    drop(h);
    let mut h = harness(Some((dirs.clone(), interval)));
    h.run_steps(2);
    assert!(h.state().app().files().recovery_offered());
    h.get_by_label_contains("did not close cleanly");
    h.get_by_label_contains("work.sinew.json");
    h.get_by_label("Recover").click();
    finish_job(&mut h);
    let app = h.state().app();
    assert!(!app.status().1, "{}", app.status().0);
    assert!(same_bits(app.motion(), &edited), "the recovered motion differs");
    assert!(app.files().modified(app.motion()), "recovered changes are unsaved");
    assert_eq!(app.files().path(), Some(project_path.as_path()));
    assert_eq!(app.state().project.model, "default");
    h.get_by_label("* modified");
    // Saving removes the recovery.
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::S);
    h.run_steps(2);
    assert!(
        h.state().app().status().0.starts_with("Saved "),
        "{}",
        h.state().app().status().0
    );
    assert!(!recovery.exists(), "the save left the recovery file");
    let saved = Project::load(&project_path).expect("valid");
    assert!(same_bits(&saved.motion().expect("motion"), &edited));
    // A copy older than its project is not offered (and is cleared away).
    std::fs::create_dir_all(&dirs.state).unwrap();
    std::fs::write(&recovery, super::app::KICK_PROJECT).unwrap();
    std::fs::write(
        dirs.state.join("recovery.json"),
        format!("{{\"project_path\": {:?}}}", project_path.display().to_string()),
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(20));
    std::fs::write(&project_path, std::fs::read(&project_path).unwrap()).unwrap();
    let h = harness(Some((dirs.clone(), interval)));
    assert!(!h.state().app().files().recovery_offered());
    assert!(!recovery.exists());
    // A clean exit removes the copy.
    drop(h);
    let mut h = harness(Some((dirs.clone(), interval)));
    h.state_mut().app_mut().edit_motion(awkward_edit);
    assert!(step_until(&mut h, Duration::from_secs(20), |_| recovery.exists()));
    std::thread::sleep(Duration::from_millis(100));
    eframe::App::on_exit(h.state_mut().app_mut());
    assert!(!recovery.exists(), "a clean exit left the recovery file");
}

#[test]
fn dropped_motion_files_import_and_exports_write_the_displayed_motion() {
    let dir = TempDir::new("import");
    let mut h = harness(None);
    h.state_mut().app_mut().edit_motion(|m| m.t_f = 1.25);
    let mot = dir.join("kick.mot");
    h.state_mut().app_mut().files_mut().request_export(&mot);
    finish_job(&mut h);
    let (text, error) = h.state().app().status();
    assert!(
        !error && text.starts_with("wrote ") && text.contains("frames over 1.25 s"),
        "{text}"
    );
    let table = sinew_core::storage::Storage::read(&mot).expect("a valid .mot");
    assert_eq!(table.n_rows(), 76, "60 fps over 1.25 s, both ends");
    let glb = dir.join("kick.glb");
    h.state_mut().app_mut().files_mut().request_export(&glb);
    finish_job(&mut h);
    assert!(!h.state().app().status().1, "{}", h.state().app().status().0);
    assert_eq!(&std::fs::read(&glb).expect("written")[..4], b"glTF");

    // Dropped while there are unsaved changes: asked first.
    drop_file(&mut h, mot.clone());
    h.run_steps(2);
    h.get_by_label_contains("Discard them and import");
    h.get_by_label("Discard changes").click();
    finish_job(&mut h);
    let app = h.state().app();
    assert!(!app.status().1, "{}", app.status().0);
    assert!(app.status().0.starts_with("Imported "), "{}", app.status().0);
    assert!(app.state().source.contains("kick.mot"), "{}", app.state().source);
    assert!((app.motion().t_f - 1.25).abs() < 1e-9, "t_f {}", app.motion().t_f);
    assert!(app.files().modified(app.motion()), "an import is not saved yet");
    assert_eq!(app.files().path(), None);
    assert_eq!(app.state().project.keyframes.len(), 2);
    assert_eq!(
        app.state().project.reference.as_ref().map(|r| r.times.len()),
        Some(76),
        "every frame as the reference"
    );
}

/// Asks the window to close, as the window manager's close button does, and runs a frame.
fn request_close(h: &mut Harness<'_, Host>) {
    h.input_mut()
        .viewports
        .entry(egui::ViewportId::ROOT)
        .or_default()
        .events
        .push(egui::ViewportEvent::Close);
    h.step();
}

/// Whether the last frame sent `command` to the window.
fn sent(h: &Harness<'_, Host>, command: &egui::ViewportCommand) -> bool {
    h.output()
        .viewport_output
        .get(&egui::ViewportId::ROOT)
        .is_some_and(|v| v.commands.contains(command))
}

#[test]
fn closing_with_unsaved_changes_asks_first() {
    let dir = TempDir::new("close");
    let mut h = harness(None);
    // Nothing unsaved: the close goes through, nothing asked.
    request_close(&mut h);
    assert!(!sent(&h, &egui::ViewportCommand::CancelClose));
    assert!(!h.state().app().files().asking_to_close());

    // A never-saved edit: the close is held back and the question asked; Cancel keeps the window.
    h.state_mut().app_mut().edit_motion(|m| m.t_f *= 0.9);
    request_close(&mut h);
    assert!(sent(&h, &egui::ViewportCommand::CancelClose));
    h.step();
    assert!(h.state().app().files().asking_to_close());
    h.get_by_label("The displayed motion has never been saved.");
    h.get_by_label("Save as…");
    h.query_all_by_label("Cancel")
        .find(|n| !n.accesskit_node().is_disabled())
        .expect("the question's Cancel")
        .click();
    h.run_steps(2);
    assert!(!h.state().app().files().asking_to_close());
    assert!(h.query_by_label("Close without saving").is_none());

    // Saved to a file, then edited again: "Save and close" writes the edit and closes.
    let path = dir.join("closing.sinew.json");
    h.state_mut().app_mut().files_mut().request_save_as(&path);
    h.run_steps(2);
    h.state_mut().app_mut().edit_motion(|m| m.t_f *= 0.9);
    let edited = h.state().app().motion().clone();
    request_close(&mut h);
    assert!(sent(&h, &egui::ViewportCommand::CancelClose));
    h.step();
    h.get_by_label("Save and close").click();
    h.step();
    assert!(sent(&h, &egui::ViewportCommand::Close), "closes after saving");
    let saved = Project::load(&path).expect("the saved file");
    assert!(
        same_bits(&saved.motion().expect("its motion"), &edited),
        "the edit was saved"
    );
    assert!(!h.state().app().files().modified(h.state().app().motion()));

    // A new window on that file, an unsaved edit: "Close without saving" closes, the close that
    // follows is let through, and the file keeps what was saved.
    let mut h = harness(None);
    h.state_mut().app_mut().files_mut().request_open(&path);
    finish_job(&mut h);
    h.state_mut().app_mut().edit_motion(|m| m.t_f *= 0.9);
    request_close(&mut h);
    assert!(sent(&h, &egui::ViewportCommand::CancelClose));
    h.step();
    h.get_by_label_contains("changes not saved to");
    h.get_by_label("Close without saving").click();
    h.step();
    assert!(sent(&h, &egui::ViewportCommand::Close));
    request_close(&mut h);
    assert!(
        !sent(&h, &egui::ViewportCommand::CancelClose),
        "the chosen close is not held back"
    );
    let on_disk = Project::load(&path).expect("the saved file");
    assert!(
        same_bits(&on_disk.motion().expect("its motion"), &edited),
        "the discarded edit was not saved"
    );
}
