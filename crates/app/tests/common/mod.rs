//! What the command-line tests share: running the `sinew` binary, a fresh scratch directory per
//! test, paths as `&str` for arguments, the `tests/data` fixtures (and their CSV tables), and
//! reading a JSON report. Each test binary uses only some of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `sinew args…`: its exit code (None when killed by a signal), stdout and stderr.
pub fn sinew(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(args)
        .output()
        .expect("run sinew");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// [`sinew`] with whether it succeeded (exit code 0) in place of the code.
pub fn sinew_ok(args: &[&str]) -> (bool, String, String) {
    let (code, out, err) = sinew(args);
    (code == Some(0), out, err)
}

/// [`sinew`] without its stdout.
pub fn sinew_code(args: &[&str]) -> (Option<i32>, String) {
    let (code, _, err) = sinew(args);
    (code, err)
}

/// An empty directory `name` under Cargo's test scratch directory (emptied if it exists).
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// A path as a command-line argument.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A file of the repository's `tests/data` (the fixtures with their origins and licences).
pub fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data").join(rel)
}

/// A comma-separated fixture under `tests/data`: its header and its non-empty rows.
pub fn csv(rel: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(data(rel)).expect("read the CSV fixture");
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header line")
        .split(',')
        .map(str::to_string)
        .collect();
    (
        header,
        lines
            .filter(|l| !l.is_empty())
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect(),
    )
}

/// A JSON file's contents.
pub fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("read the JSON file")).expect("valid JSON")
}
