//! Native file dialogs through the XDG desktop portal (the `rfd` crate over D-Bus, no GTK),
//! each on its own thread (the portal call blocks until the user answers). Where no portal and
//! no zenity answers, rfd returns no path at once; a "cancel" faster than a person can give one
//! ([`NO_DIALOG_BELOW`]) means there was no dialog, and the app switches to its own window.

use std::path::{Path, PathBuf};
use std::time::Duration;

use super::file_kind::Purpose;

/// A dialog closed without a path sooner than this never showed.
pub const NO_DIALOG_BELOW: Duration = Duration::from_millis(300);

/// Whether a native dialog may work: a D-Bus session bus is announced, and `SINEW_FILE_DIALOG`
/// is not `builtin` (which asks for the app's own window).
pub fn available() -> bool {
    if std::env::var("SINEW_FILE_DIALOG").is_ok_and(|v| v == "builtin") {
        return false;
    }
    std::env::var_os("DBUS_SESSION_BUS_ADDRESS").is_some()
        || std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| Path::new(&d).join("bus").exists())
}

/// Shows the dialog for `purpose` starting in `dir` (with `name` for a save); blocks until the
/// user answers. None: cancelled, or no dialog could be shown.
pub fn pick(purpose: Purpose, dir: &Path, name: Option<&str>) -> Option<PathBuf> {
    let (filter_name, exts) = purpose.filter();
    let mut dialog = rfd::FileDialog::new()
        .set_title(purpose.title())
        .add_filter(filter_name, exts);
    if dir.is_dir() {
        dialog = dialog.set_directory(dir);
    }
    if let Some(n) = name {
        dialog = dialog.set_file_name(n);
    }
    if purpose.writes() {
        dialog.save_file()
    } else {
        dialog.pick_file()
    }
}
