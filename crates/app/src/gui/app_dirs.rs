//! Where the desktop app keeps its own files: the recent-files list in the user's config
//! directory and the autosave recovery file in the user's state directory, after the XDG Base
//! Directory Specification (`$XDG_CONFIG_HOME`, default `~/.config`; `$XDG_STATE_HOME`, default
//! `~/.local/state`), each with a `sinew` subdirectory. Tests pass their own directories.

use std::path::PathBuf;

/// The app's configuration and state directories.
#[derive(Clone, Debug, PartialEq)]
pub struct AppDirs {
    /// Settings that persist (the recent files): `$XDG_CONFIG_HOME/sinew`.
    pub config: PathBuf,
    /// What a crash leaves behind (the recovery file): `$XDG_STATE_HOME/sinew`.
    pub state: PathBuf,
}

impl AppDirs {
    /// Both directories in `root` (tests).
    #[cfg(test)]
    pub fn in_dir(root: &std::path::Path) -> Self {
        Self {
            config: root.join("config"),
            state: root.join("state"),
        }
    }

    /// The user's directories from the environment, or `None` when neither an XDG variable nor
    /// `$HOME` says where they are.
    pub fn from_env() -> Option<Self> {
        Self::from_vars(|name| std::env::var_os(name).map(PathBuf::from))
    }

    /// As [`AppDirs::from_env`], reading the variables through `var`.
    pub fn from_vars(var: impl Fn(&str) -> Option<PathBuf>) -> Option<Self> {
        // The specification: a relative path in an XDG variable is invalid and ignored.
        let xdg = |name: &str| var(name).filter(|p| p.is_absolute());
        let home = var("HOME").filter(|p| p.is_absolute());
        let config = xdg("XDG_CONFIG_HOME").or_else(|| home.as_ref().map(|h| h.join(".config")))?;
        let state = xdg("XDG_STATE_HOME").or_else(|| home.as_ref().map(|h| h.join(".local").join("state")))?;
        Some(Self {
            config: config.join("sinew"),
            state: state.join("sinew"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<PathBuf> + 'a {
        move |name| pairs.iter().find(|(n, _)| *n == name).map(|(_, v)| PathBuf::from(v))
    }

    #[test]
    fn xdg_variables_win_over_home_and_relative_ones_are_ignored() {
        let d = AppDirs::from_vars(vars(&[
            ("HOME", "/h"),
            ("XDG_CONFIG_HOME", "/c"),
            ("XDG_STATE_HOME", "rel"),
        ]))
        .expect("dirs");
        assert_eq!(d.config, PathBuf::from("/c/sinew"));
        assert_eq!(d.state, PathBuf::from("/h/.local/state/sinew"));
        let d = AppDirs::from_vars(vars(&[("HOME", "/h")])).expect("dirs");
        assert_eq!(d.config, PathBuf::from("/h/.config/sinew"));
        assert_eq!(AppDirs::from_vars(vars(&[])), None);
    }
}
