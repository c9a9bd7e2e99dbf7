//! The recent-files list: the last [`MAX_RECENT`] projects opened or saved, newest first, kept
//! in `recent.json` in the app's config directory (written atomically).

use std::path::{Path, PathBuf};

use sinew_core::atomic_write::write_atomic;

/// How many files the list keeps.
pub const MAX_RECENT: usize = 8;

/// The list and where it is kept.
#[derive(Clone, Debug, Default)]
pub struct RecentFiles {
    file: Option<PathBuf>,
    entries: Vec<PathBuf>,
}

impl RecentFiles {
    /// A list that is not kept anywhere.
    pub fn in_memory() -> Self {
        Self::default()
    }

    /// The list kept in `config_dir/recent.json` (empty when the file is missing or unreadable:
    /// a damaged list is not worth an error).
    pub fn load(config_dir: &Path) -> Self {
        let file = config_dir.join("recent.json");
        let entries = std::fs::read_to_string(&file)
            .ok()
            .and_then(|t| serde_json::from_str::<Vec<PathBuf>>(&t).ok())
            .unwrap_or_default();
        let mut list = Self {
            file: Some(file),
            entries: Vec::new(),
        };
        for e in entries.into_iter().rev() {
            list.insert(e);
        }
        list
    }

    /// Newest first.
    pub fn entries(&self) -> &[PathBuf] {
        &self.entries
    }

    fn insert(&mut self, path: PathBuf) {
        self.entries.retain(|p| p != &path);
        self.entries.insert(0, path);
        self.entries.truncate(MAX_RECENT);
    }

    /// Puts `path` (made absolute) first and writes the list.
    pub fn push(&mut self, path: &Path) -> Result<(), String> {
        self.insert(std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()));
        self.write()
    }

    /// Takes `path` off the list (e.g. it no longer opens) and writes the list.
    pub fn remove(&mut self, path: &Path) -> Result<(), String> {
        self.entries.retain(|p| p != path);
        self.write()
    }

    fn write(&self) -> Result<(), String> {
        let Some(file) = &self.file else { return Ok(()) };
        let text = serde_json::to_string_pretty(&self.entries).map_err(|e| e.to_string())?;
        if let Some(dir) = file.parent() {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
        }
        write_atomic(file, text.as_bytes()).map_err(|e| format!("{}: cannot write: {e}", file.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_last_eight_newest_first_without_repeats_across_restarts() {
        let dir = std::env::temp_dir().join(format!("sinew-recent-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut list = RecentFiles::load(&dir);
        assert!(list.entries().is_empty());
        for i in 0..10 {
            list.push(&dir.join(format!("p{i}.sinew.json"))).expect("written");
        }
        list.push(&dir.join("p5.sinew.json")).expect("written");
        let again = RecentFiles::load(&dir);
        let names: Vec<String> = again
            .entries()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            ["p5", "p9", "p8", "p7", "p6", "p4", "p3", "p2"].map(|n| format!("{n}.sinew.json"))
        );
        std::fs::write(dir.join("recent.json"), b"{not json").unwrap();
        assert!(RecentFiles::load(&dir).entries().is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
