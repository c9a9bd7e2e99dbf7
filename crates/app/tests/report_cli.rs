//! `sinew report` end to end on the repaired kick: every figure is a PNG of the documented size
//! with real content (the colours of what it draws, the ε line a long horizontal run of its
//! colour), the glTF reads back with the motion's frames, index.md gives the numbers the
//! library computes; a fatigue report written here draws fatigue.png; bad input is a clear
//! error, no panic, and writes nothing.

mod common;
use common::{s, scratch, sinew_code as sinew};

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

use sinew_core::gltf_import::{GltfImportOptions, read_gltf};
use sinew_optim::feasibility::Evaluation;
use sinew_optim::motion_io::sample_coordinates;
use sinew_optim::project::Project;
use sinew_optim::sample::SampleWorkspace;

const KICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/motions/kick.sinew.json");

/// The report's colours (crates/app/src/report/canvas.rs).
const MOTION: [u8; 3] = [31, 119, 180];
const USER: [u8; 3] = [255, 127, 14];
const LIMIT: [u8; 3] = [220, 20, 60];
const PHASE_0: [u8; 3] = [44, 160, 44];
/// The first two member lines of a group (and of the fatigue figure's groups).
const MEMBER_0: [u8; 3] = [44, 160, 44];
const MEMBER_1: [u8; 3] = [148, 103, 189];
const BLACK: [u8; 3] = [0, 0, 0];

/// A decoded 8-bit RGB image.
struct Image {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Image {
    fn read(path: &Path) -> Image {
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap_or_else(|e| panic!("{path:?}: {e}")));
        let mut reader = png::Decoder::new(file).read_info().expect("PNG header");
        let mut rgb = vec![0; reader.output_buffer_size().expect("size")];
        let info = reader.next_frame(&mut rgb).expect("PNG data");
        assert_eq!(info.color_type, png::ColorType::Rgb, "{path:?}");
        assert_eq!(info.bit_depth, png::BitDepth::Eight, "{path:?}");
        rgb.truncate(info.buffer_size());
        Image {
            width: info.width as usize,
            height: info.height as usize,
            rgb,
        }
    }

    fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Pixels of exactly `colour`.
    fn count(&self, colour: [u8; 3]) -> usize {
        self.rgb.chunks_exact(3).filter(|p| *p == colour).count()
    }

    /// Pixels that are not white.
    fn inked(&self) -> usize {
        self.rgb.chunks_exact(3).filter(|p| *p != [255, 255, 255]).count()
    }

    /// The most pixels of `colour` in one row.
    fn longest_row(&self, colour: [u8; 3]) -> usize {
        (0..self.height)
            .map(|y| (0..self.width).filter(|&x| self.pixel(x, y) == colour).count())
            .max()
            .unwrap_or(0)
    }
}

/// Checks a figure's size and that it is not blank: at least `min_ink` of its pixels drawn, and
/// at least `min` pixels of each colour given.
fn check_figure(path: &Path, size: (usize, usize), min_ink: f64, colours: &[([u8; 3], usize)]) -> Image {
    let image = Image::read(path);
    assert_eq!((image.width, image.height), size, "{path:?}");
    let ink = image.inked() as f64 / (image.width * image.height) as f64;
    assert!(ink > min_ink, "{path:?}: only {:.2} % of the pixels drawn", 100.0 * ink);
    for &(colour, min) in colours {
        let n = image.count(colour);
        assert!(n >= min, "{path:?}: {n} pixels of {colour:?}, expected ≥ {min}");
    }
    image
}

/// The `| name | value … |` rows of index.md.
fn index_rows(text: &str) -> HashMap<String, String> {
    text.lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.trim().trim_matches('|').split('|').map(str::trim).collect();
            (cells.len() == 2).then(|| (cells[0].to_string(), cells[1].to_string()))
        })
        .collect()
}

/// max K of a project's spline through the library.
fn max_k_of(path: &Path) -> f64 {
    let (project, model) = Project::load_with_model(path).expect("project");
    let (problem, motion) = project.to_problem(model).expect("problem");
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem
        .evaluate_samples(&motion, &mut ws, false, &mut eval)
        .expect("evaluate");
    eval.max_k()
}

#[test]
fn report_of_the_repaired_kick_draws_every_figure() {
    let dir = scratch("report_cli_kick");
    let repaired = dir.join("k.sinew.json");
    let (code, err) = sinew(&["repair", KICK, "--out", s(&repaired)]);
    assert_eq!(code, Some(0), "{err}");
    let fatigue_json = dir.join("fatigue.json");
    // Five repetitions with the keys fatigue.rs reads, one left out and one null.
    std::fs::write(
        &fatigue_json,
        r#"{"command": "fatigue", "repetitions": [
            {"repetition": 1, "peak_height": 0.92, "max_k": 0.004, "lowest_fn": {"iliopsoas_r": 1.0, "quadriceps_r": 1.0}},
            {"repetition": 2, "peak_height": 0.90, "max_k": 0.006, "lowest_fn": {"iliopsoas_r": 0.93, "quadriceps_r": 0.96}},
            {"repetition": 3, "peak_height": 0.87, "max_k": null, "lowest_fn": {"iliopsoas_r": 0.88, "quadriceps_r": 0.93}},
            {"repetition": 4, "max_k": 0.008, "lowest_fn": {"iliopsoas_r": 0.84, "quadriceps_r": 0.91}},
            {"repetition": 5, "peak_height": 0.83, "max_k": 0.009, "lowest_fn": {"iliopsoas_r": 0.81, "quadriceps_r": 0.90}}
        ]}"#,
    )
    .expect("write fatigue report");
    let out = dir.join("report");
    let (code, err) = sinew(&[
        "report",
        s(&repaired),
        "--out-dir",
        s(&out),
        "--fatigue",
        s(&fatigue_json),
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // Progress: a line per step off a terminal.
    assert!(err.contains("[1/8] evaluating K at 19 samples"), "{err}");
    assert!(err.contains("wrote 7 files"), "{err}");

    // 34 DOFs: 6 panels a row, 6 rows of 300 × 210 under an 80 px header.
    let joints = check_figure(
        &out.join("joint_angles.png"),
        (1800, 80 + 6 * 210),
        0.05,
        &[(MOTION, 34 * 200), (USER, 34 * 100)],
    );
    // The keyframe dots of the user's motion: 2 per panel, filled discs of radius 4.
    assert!(joints.count(USER) > 34 * 200, "{}", joints.count(USER));

    let k = check_figure(
        &out.join("infeasibility.png"),
        (1200, 700),
        0.03,
        &[(MOTION, 500), (LIMIT, 1000)],
    );
    // The ε line: a dashed horizontal line across the plot, most of its 1000-odd px in one row.
    let run = k.longest_row(LIMIT);
    assert!(run > 500, "the longest row of the ε colour has {run} px");

    // Three default groups, 300 px each under a 60 px title; a line per member muscle.
    check_figure(
        &out.join("muscle_forces.png"),
        (1200, 60 + 3 * 300),
        0.03,
        &[(BLACK, 3000), (MEMBER_0, 1000), (MEMBER_1, 1000)],
    );

    // The support polygon of the kick's one phase (left foot) and its ZMP dots are phase 0's.
    check_figure(&out.join("zmp_path.png"), (1000, 1000), 0.02, &[(PHASE_0, 1000)]);

    // Peak height, max K and lowest f^N: three panels of 280 px under a 60 px title.
    check_figure(
        &out.join("fatigue.png"),
        (1200, 60 + 3 * 280),
        0.03,
        &[(MOTION, 400), (MEMBER_0, 200), (MEMBER_1, 200)],
    );

    // The glTF: the motion's frames at 60 fps.
    let (project, model) = Project::load_with_model(&repaired).expect("repaired");
    let (times, _) = sample_coordinates(&project, &model, 60.0).expect("sample");
    let anim = read_gltf(&out.join("motion.glb"), &GltfImportOptions::default()).expect("glTF reads back");
    assert_eq!(anim.times.len(), times.len());
    assert!((anim.times[anim.times.len() - 1] - project.spline.t_f).abs() < 1e-6);

    // index.md: the numbers of the library's own evaluation of the repaired motion.
    let index = std::fs::read_to_string(out.join("index.md")).expect("index.md");
    let rows = index_rows(&index);
    let max_k: f64 = rows["max K"].trim_end_matches(" N²·m²").parse().expect("max K");
    let expected = max_k_of(&repaired);
    assert!(
        (max_k - expected).abs() <= 1e-6 * expected.max(1.0),
        "{max_k} vs {expected}"
    );
    assert!(expected <= project.solver.epsilon);
    assert_eq!(rows["feasible (max K ≤ ε)"], "yes");
    let t_f: f64 = rows["t_f"].trim_end_matches(" s").parse().expect("t_f");
    assert!((t_f - project.spline.t_f).abs() < 1e-4, "{t_f}");
    for file in [
        "joint_angles.png",
        "infeasibility.png",
        "muscle_forces.png",
        "zmp_path.png",
        "fatigue.png",
        "motion.glb",
    ] {
        assert!(index.contains(&format!("]({file})")), "index.md lacks {file}:\n{index}");
    }
}

#[test]
fn chosen_groups_set_the_force_figure() {
    let dir = scratch("report_cli_groups");
    let out = dir.join("report");
    let (code, err) = sinew(&["report", KICK, "--out-dir", s(&out), "--groups", "vasti_r,glut_med_l"]);
    assert_eq!(code, Some(0), "{err}");
    check_figure(
        &out.join("muscle_forces.png"),
        (1200, 60 + 2 * 300),
        0.03,
        &[(BLACK, 2000), (MEMBER_0, 500), (MEMBER_1, 500)],
    );
    // The unrepaired kick is infeasible, and the index says so, and why: K's parts at its
    // largest add up to max K, mostly torque beyond strength.
    let rows = index_rows(&std::fs::read_to_string(out.join("index.md")).expect("index"));
    assert_eq!(rows["feasible (max K ≤ ε)"], "no");
    let (_, parts) = rows
        .iter()
        .find(|(k, _)| k.starts_with("K's parts at its largest"))
        .expect("a K's parts row");
    let part = |name: &str| -> f64 {
        let rest = &parts[parts.find(name).unwrap_or_else(|| panic!("{name} in {parts}")) + name.len()..];
        rest.trim_start()
            .split([',', ' '])
            .next()
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{name} in {parts}"))
    };
    let sum =
        part("torques beyond strength (τ_ext²)") + part("balance (s²)") + part("planted-foot slip beyond tolerance");
    let max_k: f64 = rows["max K"].trim_end_matches(" N²·m²").parse().expect("max K");
    assert!((sum - max_k).abs() < 1e-3 * (1.0 + max_k), "{parts} vs max K {max_k}");
    assert!(parts.contains("(largest: torques beyond strength"), "{parts}");
    assert!(!out.join("fatigue.png").exists());
}

#[test]
fn bad_input_is_a_clear_error_and_writes_nothing() {
    let dir = scratch("report_cli_bad");
    let out = dir.join("report");
    let missing = dir.join("nope.sinew.json");
    let not_a_dir = dir.join("file");
    std::fs::write(&not_a_dir, "x").expect("file");
    let bad_fatigue = dir.join("bad.json");
    std::fs::write(&bad_fatigue, r#"{"repetitions": [{"something": 1}]}"#).expect("bad fatigue");
    let under_file = not_a_dir.join("sub");
    let absent = dir.join("absent.json");
    let cases: [(Vec<&str>, &[&str]); 6] = [
        (vec!["report", s(&missing), "--out-dir", s(&out)], &["nope.sinew.json"]),
        (
            vec!["report", KICK, "--out-dir", s(&not_a_dir)],
            &["--out-dir", "not a directory"],
        ),
        (
            vec!["report", KICK, "--out-dir", s(&under_file)],
            &["--out-dir", "cannot create"],
        ),
        (
            vec!["report", KICK, "--out-dir", s(&out), "--groups", "iliopsoas_r,nope_r"],
            &["--groups nope_r", "no muscle group", "vasti_r"],
        ),
        (
            vec!["report", KICK, "--out-dir", s(&out), "--fatigue", s(&bad_fatigue)],
            &["bad.json", "peak_height"],
        ),
        (
            vec!["report", KICK, "--out-dir", s(&out), "--fatigue", s(&absent)],
            &["absent.json", "cannot read"],
        ),
    ];
    for (args, needles) in cases {
        let (code, err) = sinew(&args);
        assert_eq!(code, Some(1), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: one line: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: '{n}' not in: {err}");
        }
        assert!(!out.exists(), "{args:?} made the output directory");
    }
}

#[test]
fn help_lists_the_options() {
    let (code, _) = sinew(&["report", "--help"]);
    assert_eq!(code, Some(0));
    let out = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["report", "--help"])
        .output()
        .expect("help");
    let text = String::from_utf8_lossy(&out.stdout);
    for opt in ["--out-dir", "--groups", "--fatigue"] {
        assert!(text.contains(opt), "{opt} missing from:\n{text}");
    }
}
