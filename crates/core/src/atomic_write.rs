//! Crash-safe file replacement: [`write_atomic`] writes a whole file so that
//! readers (and the file system after a crash) see either the old contents
//! or the new ones, never a half-written mixture.

use std::fs::{self, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Distinguishes temporary files created by concurrent calls in one process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Longest part of the target's file name copied into the temporary name, so
/// that the temporary name stays within common file-name limits (255 bytes).
const MAX_NAME_IN_TEMP: usize = 128;

/// Writes `bytes` to `path` atomically.
///
/// The data goes to a new temporary file in the same directory (named
/// `.NAME.tmp-PID-COUNTER`), which is flushed to disk and then renamed over
/// `path`; finally the directory itself is synced so the rename is durable
/// (best effort: failures of that last step are ignored). If `path` already
/// exists its permissions are copied to the new file (best effort).
///
/// On any error the temporary file is removed and the previous contents of
/// `path`, if any, are left untouched. If `path` is a symbolic link, the link
/// itself is replaced by a regular file.
///
/// # Errors
///
/// Returns the underlying I/O error, e.g. when the directory does not exist or
/// is not writable, when `path` names a directory, or when `path` has no file
/// name component ([`io::ErrorKind::InvalidInput`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let tmp = temp_path_for(path)?;
    let result = write_and_rename(&tmp, path, bytes);
    if result.is_err() {
        // The temporary file may or may not exist at this point; either way
        // there is nothing more useful to do with a failure to remove it.
        let _ = fs::remove_file(&tmp);
    }
    result?;
    sync_parent_dir(path);
    Ok(())
}

/// The directory holding `path` (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    }
}

/// A fresh, unique temporary path next to `path`.
fn temp_path_for(path: &Path) -> io::Result<PathBuf> {
    let file_name = path.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("cannot write {}: path has no file name", path.display()),
        )
    })?;
    let name = file_name.to_string_lossy();
    let mut cut = name.len().min(MAX_NAME_IN_TEMP);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    let counter = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp_name = format!(".{}.tmp-{}-{counter}", &name[..cut], std::process::id());
    Ok(parent_dir(path).join(tmp_name))
}

/// Creates `tmp`, fills and syncs it, then renames it over `target`.
fn write_and_rename(tmp: &Path, target: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut file = OpenOptions::new().write(true).create_new(true).open(tmp)?;
    if let Ok(existing) = fs::metadata(target)
        && existing.is_file()
    {
        // Keep e.g. a private (0600) file private; not essential for correctness.
        let _ = file.set_permissions(existing.permissions());
    }
    file.write_all(bytes)?;
    file.sync_all()?;
    drop(file);
    fs::rename(tmp, target)
}

/// Makes the rename durable by syncing the containing directory (Unix only;
/// elsewhere, and on any failure, this does nothing).
fn sync_parent_dir(path: &Path) {
    #[cfg(unix)]
    {
        if let Ok(dir) = fs::File::open(parent_dir(path)) {
            let _ = dir.sync_all();
        }
    }
    #[cfg(not(unix))]
    {
        let _ = path;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh empty directory under the system temp dir, removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> Self {
            static N: AtomicU64 = AtomicU64::new(0);
            let n = N.fetch_add(1, Ordering::Relaxed);
            let dir = std::env::temp_dir().join(format!("sinew-atomic-{tag}-{}-{n}", std::process::id()));
            let _ = fs::remove_dir_all(&dir);
            fs::create_dir_all(&dir).expect("create temp dir");
            TempDir(dir)
        }

        /// Names of the entries in the directory, sorted.
        fn entries(&self) -> Vec<String> {
            let mut names: Vec<String> = fs::read_dir(&self.0)
                .expect("read temp dir")
                .map(|e| e.expect("dir entry").file_name().to_string_lossy().into_owned())
                .collect();
            names.sort();
            names
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    #[test]
    fn writes_a_new_file_and_leaves_no_temporary() {
        let dir = TempDir::new("new");
        let target = dir.0.join("out.sto");
        write_atomic(&target, b"hello\n").expect("write");
        assert_eq!(fs::read(&target).expect("read back"), b"hello\n");
        assert_eq!(dir.entries(), vec!["out.sto".to_string()]);
    }

    #[test]
    fn writes_an_empty_file() {
        let dir = TempDir::new("empty");
        let target = dir.0.join("empty.txt");
        write_atomic(&target, b"").expect("write");
        assert_eq!(fs::read(&target).expect("read back"), b"");
    }

    #[test]
    fn overwrites_an_existing_file_completely() {
        let dir = TempDir::new("overwrite");
        let target = dir.0.join("out.sto");
        fs::write(&target, b"a much longer old content that must disappear").expect("seed");
        write_atomic(&target, b"new").expect("write");
        assert_eq!(fs::read(&target).expect("read back"), b"new");
        assert_eq!(dir.entries(), vec!["out.sto".to_string()]);
    }

    #[test]
    fn missing_directory_is_an_error_and_creates_nothing() {
        let dir = TempDir::new("missing");
        let target = dir.0.join("no_such_dir").join("out.sto");
        let err = write_atomic(&target, b"data").expect_err("must fail");
        assert_eq!(err.kind(), io::ErrorKind::NotFound);
        assert!(!target.exists());
        assert!(dir.entries().is_empty(), "left behind: {:?}", dir.entries());
    }

    #[test]
    fn failed_rename_keeps_the_old_target_and_removes_the_temporary() {
        // The target is a non-empty directory: the rename must fail, and the
        // directory with its contents must survive untouched.
        let dir = TempDir::new("isdir");
        let target = dir.0.join("target");
        fs::create_dir(&target).expect("create target dir");
        fs::write(target.join("keep.txt"), b"old").expect("seed");
        assert!(write_atomic(&target, b"new").is_err());
        assert!(target.is_dir());
        assert_eq!(fs::read(target.join("keep.txt")).expect("read"), b"old");
        assert_eq!(dir.entries(), vec!["target".to_string()]);
    }

    #[test]
    fn path_without_file_name_is_invalid_input() {
        let err = write_atomic(Path::new("/"), b"x").expect_err("must fail");
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        let err = write_atomic(Path::new("some/dir/.."), b"x").expect_err("must fail");
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
    }

    #[test]
    fn temporary_names_are_unique_hidden_and_bounded() {
        let long = "n".repeat(250);
        let a = temp_path_for(Path::new("dir/out.sto")).expect("temp a");
        let b = temp_path_for(Path::new("dir/out.sto")).expect("temp b");
        assert_ne!(a, b);
        assert_eq!(a.parent(), Some(Path::new("dir")));
        let a_name = a.file_name().and_then(|n| n.to_str()).expect("utf-8 name");
        assert!(a_name.starts_with(".out.sto.tmp-"), "{a_name}");
        let c = temp_path_for(Path::new(&long)).expect("temp c");
        assert_eq!(c.parent(), Some(Path::new(".")));
        let c_len = c.file_name().map(|n| n.len()).unwrap_or(usize::MAX);
        assert!(c_len < 200, "temporary name too long: {c_len}");
    }

    #[test]
    fn concurrent_writers_leave_one_complete_version() {
        let dir = TempDir::new("threads");
        let target = dir.0.join("shared.txt");
        let contents: Vec<Vec<u8>> = (0..8u8).map(|i| vec![b'a' + i; 10_000]).collect();
        std::thread::scope(|scope| {
            for bytes in &contents {
                let target = &target;
                scope.spawn(move || {
                    for _ in 0..5 {
                        write_atomic(target, bytes).expect("concurrent write");
                    }
                });
            }
        });
        let got = fs::read(&target).expect("read back");
        assert!(contents.contains(&got), "file holds a mixture of writes");
        assert_eq!(dir.entries(), vec!["shared.txt".to_string()]);
    }

    #[cfg(unix)]
    #[test]
    fn keeps_the_permissions_of_an_existing_file() {
        use std::os::unix::fs::PermissionsExt;
        let dir = TempDir::new("perms");
        let target = dir.0.join("private.txt");
        fs::write(&target, b"old").expect("seed");
        fs::set_permissions(&target, fs::Permissions::from_mode(0o600)).expect("chmod");
        write_atomic(&target, b"new").expect("write");
        let mode = fs::metadata(&target).expect("metadata").permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        assert_eq!(fs::read(&target).expect("read back"), b"new");
    }
}
