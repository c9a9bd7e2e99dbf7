//! Killing `sinew` in the middle of saving never damages the project file: `sinew save-loop`
//! saves a large project (a 4000 fps import of the kick: every frame in `reference`) to one
//! path over and over, with the desktop app's save, alternating two versions; it is SIGKILLed at
//! random moments, many times, and after each kill the file must be exactly one of the two
//! versions (byte for byte, and a valid project), with no pile of temporary files.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Instant, SystemTime};

use sinew_optim::project::Project;

fn sinew(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(args)
        .output()
        .expect("run sinew");
    assert!(
        out.status.success(),
        "sinew {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The temporary files of saves to `target` (write_atomic's `.NAME.tmp-PID-N`).
fn temps(target: &Path) -> Vec<String> {
    let prefix = format!(".{}.tmp-", target.file_name().unwrap().to_string_lossy());
    std::fs::read_dir(target.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&prefix))
        .collect()
}

/// What save k writes (see `sinew save-loop`).
fn version_text(project: &Project, k: u64) -> String {
    let mut p = project.clone();
    p.description = format!("{} [save {}]", p.description, k % 2);
    p.to_json_string().unwrap()
}

/// xorshift64*: the kill moments.
struct Rng(u64);

impl Rng {
    fn next_unit(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn a_kill_during_a_save_leaves_the_old_or_the_new_file_whole() {
    let dir = scratch("save_kill");
    let kick = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/motions/kick.sinew.json");
    let mot = dir.join("kick4000.mot");
    let big = dir.join("big.sinew.json");
    sinew(&[
        "export",
        kick.to_str().unwrap(),
        "--out",
        mot.to_str().unwrap(),
        "--fps",
        "4000",
    ]);
    sinew(&["import", mot.to_str().unwrap(), "--out", big.to_str().unwrap()]);
    let project = Project::load(&big).expect("the big project");
    let versions = [version_text(&project, 0), version_text(&project, 1)];
    assert!(
        versions[0].len() > 2_000_000,
        "not a large project: {} bytes",
        versions[0].len()
    );

    let target = dir.join("target.sinew.json");
    let (big_s, target_s) = (big.to_str().unwrap(), target.to_str().unwrap());
    sinew(&["save-loop", big_s, "--out", target_s, "--times", "1"]);
    assert_eq!(std::fs::read_to_string(&target).unwrap(), versions[0]);

    // How long one process takes to start and save once (the kills fall from its start up to
    // several saves later).
    let t = Instant::now();
    sinew(&["save-loop", big_s, "--out", target_s, "--times", "3"]);
    let three = t.elapsed();
    let seed = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
        | 1;
    let mut rng = Rng(seed);
    let kills = 40;
    let (mut mid_write, mut most_temps, mut seen) = (0, 0, [false; 2]);
    for i in 0..kills {
        let mut child = Command::new(env!("CARGO_BIN_EXE_sinew"))
            .args(["save-loop", big_s, "--out", target_s])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn sinew save-loop");
        let wait = three.mul_f64(0.2 + 1.5 * rng.next_unit());
        std::thread::sleep(wait);
        child.kill().expect("SIGKILL");
        let status = child.wait().expect("reap");
        assert!(
            status.code().is_none(),
            "kill {i}: the save loop ended on its own: {status}"
        );
        let left = temps(&target);
        if !left.is_empty() {
            mid_write += 1;
        }
        most_temps = most_temps.max(left.len());
        let text = std::fs::read_to_string(&target).unwrap_or_else(|e| panic!("kill {i} (seed {seed}): {e}"));
        let which = versions.iter().position(|v| *v == text);
        assert!(
            which.is_some(),
            "kill {i} after {wait:?} (seed {seed}): the file is neither version ({} bytes; versions {} and {})",
            text.len(),
            versions[0].len(),
            versions[1].len()
        );
        seen[which.unwrap()] = true;
        let parsed = Project::from_json_str(&text, "target").expect("a valid project");
        assert_eq!(parsed.spline, project.spline);
    }
    eprintln!(
        "save kill: {kills} kills (seed {seed}), {mid_write} left a temporary file (killed mid-write), \
         at most {most_temps} temporary file(s) at once; one process saving 3× took {three:?}"
    );
    assert!(seen[0] && seen[1], "the kills never let a save through: {seen:?}");
    assert!(mid_write > 0, "no kill landed in a write");
    assert!(most_temps <= 2, "temporary files pile up: {most_temps}");
    // The next save clears the killed writers' temporary files.
    sinew(&["save-loop", big_s, "--out", target_s, "--times", "1"]);
    assert_eq!(temps(&target), Vec::<String>::new());
    assert_eq!(std::fs::read_to_string(&target).unwrap(), versions[0]);
}
