//! Native file dialogs: the desktop's own dialog program (`kdialog` on KDE, `zenity` elsewhere:
//! GNOME, Xfce and most others ship one of the two), run as a child process on its own thread
//! (it blocks until the user answers). No GUI toolkit or D-Bus crate is linked for it. Where
//! neither program is installed, or no display is set, the app uses its own path window; a
//! "cancel" faster than a person can give one ([`NO_DIALOG_BELOW`]) means the dialog never
//! showed, and the app switches to its own window too.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use super::file_kind::Purpose;

/// A dialog closed without a path sooner than this never showed.
pub const NO_DIALOG_BELOW: Duration = Duration::from_millis(300);

/// The dialog programs Sinew knows how to drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Program {
    /// GNOME's (and most desktops') `zenity`.
    Zenity,
    /// KDE's `kdialog`.
    Kdialog,
}

impl Program {
    fn executable(self) -> &'static str {
        match self {
            Program::Zenity => "zenity",
            Program::Kdialog => "kdialog",
        }
    }
}

/// Whether `name` is an executable file in one of `path`'s directories.
fn on_path(name: &str, path: &std::ffi::OsStr) -> bool {
    std::env::split_paths(path).any(|dir| {
        let f = dir.join(name);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            f.metadata()
                .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        }
        #[cfg(not(unix))]
        {
            f.is_file()
        }
    })
}

/// Which program to use given the environment: none without a display or with
/// `SINEW_FILE_DIALOG=builtin` (which asks for the app's own window); on KDE `kdialog` first.
pub fn choose(
    dialog_var: Option<&str>,
    has_display: bool,
    desktop: &str,
    installed: impl Fn(Program) -> bool,
) -> Option<Program> {
    if dialog_var == Some("builtin") || !has_display {
        return None;
    }
    let order = if desktop.to_ascii_lowercase().contains("kde") {
        [Program::Kdialog, Program::Zenity]
    } else {
        [Program::Zenity, Program::Kdialog]
    };
    order.into_iter().find(|p| installed(*p))
}

/// The program this process would use, if any.
pub fn program() -> Option<Program> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    let has_display = std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some();
    choose(
        std::env::var("SINEW_FILE_DIALOG").ok().as_deref(),
        has_display,
        &std::env::var("XDG_CURRENT_DESKTOP").unwrap_or_default(),
        |p| on_path(p.executable(), &path),
    )
}

/// Whether a native dialog may work here.
pub fn available() -> bool {
    program().is_some()
}

/// The command line that asks `program` for a path for `purpose`, starting in `dir` (with `name`
/// proposed for a file about to be written).
pub fn arguments(program: Program, purpose: Purpose, dir: &Path, name: Option<&str>) -> Vec<OsString> {
    let (filter_name, exts) = purpose.filter();
    let patterns: Vec<String> = exts.iter().map(|e| format!("*.{e}")).collect();
    let start = match name {
        Some(n) => dir.join(n),
        // A trailing separator: start inside the folder rather than on it.
        None => {
            let mut s = dir.as_os_str().to_os_string();
            s.push("/");
            PathBuf::from(s)
        }
    };
    let mut args: Vec<OsString> = Vec::new();
    match program {
        Program::Zenity => {
            args.push("--file-selection".into());
            args.push(format!("--title={}", purpose.title()).into());
            if purpose.writes() {
                args.push("--save".into());
                args.push("--confirm-overwrite".into());
            }
            let mut f = OsString::from("--filename=");
            f.push(start.as_os_str());
            args.push(f);
            args.push(format!("--file-filter={filter_name} | {}", patterns.join(" ")).into());
            args.push("--file-filter=All files | *".into());
        }
        Program::Kdialog => {
            args.push("--title".into());
            args.push(purpose.title().into());
            args.push(
                if purpose.writes() {
                    "--getsavefilename"
                } else {
                    "--getopenfilename"
                }
                .into(),
            );
            args.push(start.into_os_string());
            args.push(format!("{filter_name} ({})", patterns.join(" ")).into());
        }
    }
    args
}

/// Reads a dialog program's answer: exit 0 with the path on stdout; exit 1 is a cancel;
/// anything else is an error.
pub fn answer(code: Option<i32>, stdout: &[u8], stderr: &[u8]) -> Result<Option<PathBuf>, String> {
    match code {
        Some(0) => {
            let text = String::from_utf8_lossy(stdout);
            let line = text.lines().next().unwrap_or("").trim_end_matches('\r');
            if line.is_empty() {
                Ok(None)
            } else {
                Ok(Some(PathBuf::from(line)))
            }
        }
        Some(1) => Ok(None),
        other => {
            let why = String::from_utf8_lossy(stderr);
            let why = why.lines().last().unwrap_or("").trim();
            Err(match other {
                Some(c) => format!("the dialog program exited with status {c}: {why}"),
                None => format!("the dialog program was killed: {why}"),
            })
        }
    }
}

/// Shows the dialog for `purpose`; blocks until the user answers. `Ok(None)`: cancelled, or no
/// dialog program here; `Err`: the program failed.
pub fn pick(purpose: Purpose, dir: &Path, name: Option<&str>) -> Result<Option<PathBuf>, String> {
    let Some(program) = program() else { return Ok(None) };
    let out = Command::new(program.executable())
        .args(arguments(program, purpose, dir, name))
        .output()
        .map_err(|e| format!("could not run {}: {e}", program.executable()))?;
    answer(out.status.code(), &out.stdout, &out.stderr)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_program_follows_the_desktop_and_what_is_installed() {
        let both = |_: Program| true;
        assert_eq!(choose(None, true, "GNOME", both), Some(Program::Zenity));
        assert_eq!(choose(None, true, "KDE", both), Some(Program::Kdialog));
        assert_eq!(
            choose(None, true, "KDE", |p| p == Program::Zenity),
            Some(Program::Zenity)
        );
        assert_eq!(
            choose(None, true, "XFCE", |p| p == Program::Kdialog),
            Some(Program::Kdialog)
        );
        assert_eq!(choose(None, true, "GNOME", |_| false), None);
        assert_eq!(choose(None, false, "GNOME", both), None);
        assert_eq!(choose(Some("builtin"), true, "GNOME", both), None);
    }

    #[test]
    fn zenity_is_asked_to_save_with_the_proposed_name_and_the_filter() {
        let a = arguments(Program::Zenity, Purpose::Export, Path::new("/tmp/x"), Some("kick.gltf"));
        let a: Vec<String> = a.iter().map(|s| s.to_string_lossy().into_owned()).collect();
        assert!(a.contains(&"--save".to_string()), "{a:?}");
        assert!(a.contains(&"--filename=/tmp/x/kick.gltf".to_string()), "{a:?}");
        assert!(
            a.iter()
                .any(|s| s.starts_with("--file-filter=") && s.contains("*.gltf") && s.contains("*.mot"))
        );
        let o = arguments(Program::Zenity, Purpose::Open, Path::new("/tmp/x"), None);
        let o: Vec<String> = o.iter().map(|s| s.to_string_lossy().into_owned()).collect();
        assert!(!o.contains(&"--save".to_string()));
        assert!(o.contains(&"--filename=/tmp/x/".to_string()), "{o:?}");
    }

    #[test]
    fn kdialog_gets_an_open_or_save_request_and_a_filter() {
        let a = arguments(Program::Kdialog, Purpose::Import, Path::new("/m"), None);
        let a: Vec<String> = a.iter().map(|s| s.to_string_lossy().into_owned()).collect();
        assert_eq!(a[2], "--getopenfilename");
        assert!(
            a.last().is_some_and(|f| f.contains("*.bvh") && f.ends_with(')')),
            "{a:?}"
        );
        let s = arguments(Program::Kdialog, Purpose::SaveAs, Path::new("/m"), Some("p.sinew.json"));
        assert_eq!(s[2].to_string_lossy(), "--getsavefilename");
        assert_eq!(s[3].to_string_lossy(), "/m/p.sinew.json");
    }

    #[test]
    fn answers_are_a_path_a_cancel_or_an_error() {
        assert_eq!(
            answer(Some(0), b"/home/u/kick.gltf\n", b""),
            Ok(Some(PathBuf::from("/home/u/kick.gltf")))
        );
        assert_eq!(answer(Some(1), b"", b""), Ok(None));
        assert_eq!(answer(Some(0), b"\n", b""), Ok(None));
        let e = answer(Some(255), b"", b"Gtk-WARNING: cannot open display: :9\n").unwrap_err();
        assert!(e.contains("255") && e.contains("cannot open display"), "{e}");
    }
}
