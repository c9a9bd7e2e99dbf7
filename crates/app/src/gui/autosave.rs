//! Autosave: while a project has unsaved changes, every [`AUTOSAVE_INTERVAL`] a copy goes to a
//! recovery file in the app's state directory, written atomically on its own thread. A save or a
//! clean exit removes it; one left by a crash, newer than its project file, is offered back at
//! the next start ([`pending_recovery`]).
//!
//! The recovery is two files: `recovery.sinew.json`, a complete project (its model path made
//! absolute, so that it opens from the state directory), and `recovery.json`, which project file
//! it belongs to (`{"project_path": "/…/x.sinew.json"}`, or null for an unsaved one). The
//! second is written first: a crash between the two leaves an old project with the new path's
//! name, which is still the newest copy of the work.

use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

use serde::{Deserialize, Serialize};
use sinew_core::atomic_write::write_atomic;

/// How often unsaved changes are copied to the recovery file.
pub const AUTOSAVE_INTERVAL: Duration = Duration::from_secs(30);
/// The recovery project's file name in the state directory.
pub const RECOVERY_PROJECT: &str = "recovery.sinew.json";
/// The recovery's note of which project it belongs to.
pub const RECOVERY_META: &str = "recovery.json";

/// What `recovery.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecoveryMeta {
    /// The project file the unsaved changes belong to (None: never saved).
    pub project_path: Option<PathBuf>,
}

/// A recovery file found at start.
#[derive(Clone, Debug, PartialEq)]
pub struct PendingRecovery {
    /// The recovery project.
    pub file: PathBuf,
    /// The project it belongs to.
    pub meta: RecoveryMeta,
    /// When it was written.
    pub written: SystemTime,
}

/// The autosave clock and its writer.
pub struct Autosave {
    dir: PathBuf,
    interval: Duration,
    since: Instant,
    was_modified: bool,
    written_version: Option<u64>,
    writing: Option<JoinHandle<Result<(), String>>>,
}

impl Autosave {
    /// Autosaves into `state_dir` every `interval`.
    pub fn new(state_dir: &Path, interval: Duration) -> Self {
        Self {
            dir: state_dir.to_path_buf(),
            interval,
            since: Instant::now(),
            was_modified: false,
            written_version: None,
            writing: None,
        }
    }

    /// The recovery project's path.
    pub fn recovery_file(&self) -> PathBuf {
        self.dir.join(RECOVERY_PROJECT)
    }

    /// Called every frame: when `modified` has held for the interval and the document (counted
    /// by `version`) changed since the last copy, `text` makes the copy's project JSON and a
    /// thread writes it. Returns the error of a finished write, if it failed.
    pub fn tick(
        &mut self,
        modified: bool,
        version: u64,
        meta: &RecoveryMeta,
        text: impl FnOnce() -> Result<String, String>,
    ) -> Option<String> {
        let mut error = None;
        if self.writing.as_ref().is_some_and(|w| w.is_finished())
            && let Some(w) = self.writing.take()
        {
            error = w
                .join()
                .unwrap_or_else(|_| Err("the autosave thread failed".into()))
                .err();
        }
        let now = Instant::now();
        if !modified || !self.was_modified {
            // The interval counts from the first frame that sees the changes.
            self.since = now;
        }
        self.was_modified = modified;
        if !modified {
            return error;
        }
        if now.duration_since(self.since) < self.interval
            || self.writing.is_some()
            || self.written_version == Some(version)
        {
            return error;
        }
        self.since = now;
        self.written_version = Some(version);
        let (dir, meta) = (self.dir.clone(), meta.clone());
        match text().and_then(|t| Ok((t, serde_json::to_string_pretty(&meta).map_err(|e| e.to_string())?))) {
            Ok((project, meta)) => {
                let spawned = std::thread::Builder::new()
                    .name("sinew-autosave".into())
                    .spawn(move || write_recovery(&dir, &meta, &project));
                match spawned {
                    Ok(handle) => self.writing = Some(handle),
                    Err(e) => error = Some(format!("cannot start the autosave thread: {e}")),
                }
            }
            Err(e) => error = Some(format!("autosave: {e}")),
        }
        error
    }

    /// Starts the clock again for a new document.
    pub fn restart(&mut self) {
        self.since = Instant::now();
        self.was_modified = false;
        self.written_version = None;
    }

    /// Removes the recovery (after a save or at a clean exit), waiting for a write in progress.
    pub fn clear(&mut self) {
        if let Some(w) = self.writing.take() {
            let _ = w.join();
        }
        self.written_version = None;
        remove_recovery(&self.dir);
    }
}

/// Writes the recovery's two files into `dir` (created if needed).
fn write_recovery(dir: &Path, meta: &str, project: &str) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
    for (name, text) in [(RECOVERY_META, meta), (RECOVERY_PROJECT, project)] {
        let path = dir.join(name);
        write_atomic(&path, text.as_bytes()).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    }
    Ok(())
}

/// Removes the recovery files in `state_dir` (those that are there).
pub fn remove_recovery(state_dir: &Path) {
    for name in [RECOVERY_PROJECT, RECOVERY_META] {
        let _ = std::fs::remove_file(state_dir.join(name));
    }
}

/// The recovery in `state_dir` worth offering: both files there and the copy newer than its
/// project file (or the project file gone, or never saved). An older copy (its project was
/// saved after it) or an unreadable note is removed and `None` comes back.
pub fn pending_recovery(state_dir: &Path) -> Option<PendingRecovery> {
    let file = state_dir.join(RECOVERY_PROJECT);
    let written = std::fs::metadata(&file).and_then(|m| m.modified()).ok()?;
    let meta = std::fs::read_to_string(state_dir.join(RECOVERY_META))
        .ok()
        .and_then(|t| serde_json::from_str::<RecoveryMeta>(&t).ok());
    let Some(meta) = meta else {
        remove_recovery(state_dir);
        return None;
    };
    let project_time = meta
        .project_path
        .as_ref()
        .and_then(|p| std::fs::metadata(p).and_then(|m| m.modified()).ok());
    if project_time.is_some_and(|t| t >= written) {
        remove_recovery(state_dir);
        return None;
    }
    Some(PendingRecovery { file, meta, written })
}
