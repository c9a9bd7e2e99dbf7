//! `sinew fatigue` end to end on the shipped kick (paper §9.1), kept small for CI: 3 repetitions
//! at 10 samples with 10 optimization iterations (`--samples 10 --max-iterations 10`). The
//! report and the files agree with each other and with the library: each repetition's max K is
//! that of its motion by the body as tired as fatigue.sto says it was, feasibility is reported
//! as max K ≤ ε, the muscles that work hardest tire from repetition to repetition while muscles
//! that never pass the pH model's threshold stay fresh, a rest recovers, and bad input is a
//! one-line error naming the option. The paper's finding over 100 repetitions (the kick ending
//! lower) does not hold yet and is not tested here: see issue #6's notes.

mod common;
use common::{read_json, s, scratch, sinew_code as sinew};

use std::path::Path;
use std::process::Command;

use serde_json::Value;
use sinew_core::storage::Storage;
use sinew_optim::feasibility::Evaluation;
use sinew_optim::objective::BodyPoint;
use sinew_optim::project::Project;
use sinew_optim::sample::SampleWorkspace;

const KICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/motions/kick.sinew.json");

fn f(r: &Value, key: &str) -> f64 {
    r[key].as_f64().unwrap_or_else(|| panic!("{key} is not a number: {r}"))
}

/// A small run of the kick: (exit code, stderr, report).
fn run_kick(dir: &Path, extra: &[&str]) -> (Option<i32>, String, Value) {
    let mut args = vec![
        "fatigue",
        KICK,
        "--samples",
        "10",
        "--max-iterations",
        "10",
        "--out-dir",
        s(dir),
    ];
    args.extend_from_slice(extra);
    let (code, err) = sinew(&args);
    eprintln!("{err}");
    let report = read_json(&dir.join("report.json"));
    (code, err, report)
}

/// Row r of a storage table.
fn row(table: &Storage, r: usize) -> Vec<f64> {
    (0..table.labels.len()).map(|c| table.column(c)[r]).collect()
}

#[test]
fn help_lists_the_options() {
    let out = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["fatigue", "--help"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8_lossy(&out.stdout);
    for opt in [
        "--repeat",
        "--model",
        "ph",
        "3cc",
        "--rest",
        "--objective",
        "height:<point>",
        "--out-dir",
        "--report",
        "--samples",
        "--epsilon",
        "--max-iterations",
        "--cold-start",
        "--always-optimize",
        "--remove",
        "--scale",
    ] {
        assert!(text.contains(opt), "{opt}: {text}");
    }
    let top = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&top.stdout).contains("fatigue"));
}

#[test]
fn the_kick_tires_and_the_report_tells_the_truth() {
    let dir = scratch("fatigue_kick");
    let copy = dir.join("copy.json");
    let t0 = std::time::Instant::now();
    let (code, err, r) = run_kick(&dir, &["--repeat", "3", "--report", s(&copy)]);
    eprintln!("sinew fatigue took {:.1} s", t0.elapsed().as_secs_f64());
    assert_eq!(read_json(&copy), r, "--report is a copy of report.json");
    assert_eq!(r["command"], "fatigue");
    assert_eq!(r["fatigue_model"], "ph");
    assert_eq!(r["objective"], "height:ankle_r");
    assert_eq!(r["tracked_point"], "ankle_r");
    assert_eq!(r["n_samples"], 10);
    let eps = f(&r, "epsilon");
    let reps = r["repetitions"].as_array().unwrap();
    assert_eq!(reps.len(), 3);
    // Progress: one line per repetition.
    assert!(err.matches("repetition ").count() >= 3, "{err}");
    let mut all_feasible = true;
    for (i, rep) in reps.iter().enumerate() {
        assert_eq!(rep["repetition"], i + 1);
        for key in [
            "objective",
            "peak_height",
            "max_k",
            "feasible",
            "t_f",
            "repair_iterations",
            "optimize_iterations",
            "termination",
            "group_fatigue",
            "lowest_fatigue",
            "wall_seconds",
        ] {
            assert!(rep.get(key).is_some(), "repetition {} lacks {key}: {rep}", i + 1);
        }
        let feasible = rep["feasible"].as_bool().unwrap();
        assert_eq!(feasible, f(rep, "max_k") <= eps, "{rep}");
        all_feasible &= feasible;
        // The peak lies above the floor and below a standing person's hip.
        let h = f(rep, "peak_height");
        assert!(h > 0.1 && h < 1.2, "{rep}");
        // The height objective is minus the soft maximum, within a few mm above the true peak.
        assert!(
            -f(rep, "objective") >= h - 1e-9 && -f(rep, "objective") < h + 0.01,
            "{rep}"
        );
    }
    assert_eq!(r["all_feasible"], Value::Bool(all_feasible));
    assert_eq!(code, Some(if all_feasible { 0 } else { 2 }), "{err}");
    // The first repetition repairs the sketched kick (infeasible) and optimizes it.
    assert!(reps[0]["repair_iterations"].as_u64().unwrap() > 0);
    assert!(reps[0]["optimize_iterations"].as_u64().unwrap() > 0);

    // fatigue.sto: fresh at 0, then one row per repetition, the clock advancing by t_f.
    let table = Storage::read(&dir.join("fatigue.sto")).unwrap();
    assert_eq!(table.time.len(), 4);
    assert_eq!(table.labels.len(), 86);
    assert!(row(&table, 0).iter().all(|v| *v == 1.0));
    let mut clock = 0.0;
    for (i, rep) in reps.iter().enumerate() {
        clock += f(rep, "t_f");
        assert!(
            (table.time[i + 1] - clock).abs() < 1e-9,
            "{} vs {clock}",
            table.time[i + 1]
        );
        assert!(row(&table, i + 1).iter().all(|v| (0.0..=1.0).contains(v)));
        let lowest = row(&table, i + 1).into_iter().fold(1.0, f64::min);
        assert!((f(rep, "lowest_fatigue") - lowest).abs() < 1e-15);
    }
    // The hardest-working muscle tires at every repetition; the single-support leg's gluteus
    // medius (holding the pelvis level on one leg) is among those that tire.
    let lowest: Vec<f64> = reps.iter().map(|rep| f(rep, "lowest_fatigue")).collect();
    assert!(
        lowest[0] < 1.0 && lowest[1] < lowest[0] && lowest[2] < lowest[1],
        "{lowest:?}"
    );
    let worst = (0..86)
        .min_by(|&a, &b| table.column(a)[3].total_cmp(&table.column(b)[3]))
        .unwrap();
    let series = table.column(worst);
    assert!(
        series[1] < 1.0 && series[2] < series[1] && series[3] < series[2],
        "{series:?}"
    );
    // Each repetition's lowest group f^N is the lowest f^N of fatigue.sto's row after it, and
    // it falls from repetition to repetition.
    let lowest_group = |rep: &Value| {
        rep["group_fatigue"]
            .as_array()
            .unwrap()
            .iter()
            .map(|g| f(g, "lowest"))
            .fold(f64::INFINITY, f64::min)
    };
    for (r, rep) in reps.iter().enumerate() {
        let row_min = (0..86).map(|m| table.column(m)[r + 1]).fold(f64::INFINITY, f64::min);
        assert!(
            (lowest_group(rep) - row_min).abs() < 1e-9,
            "repetition {}: {} vs {row_min}",
            r + 1,
            lowest_group(rep)
        );
    }
    assert!(lowest_group(&reps[2]) < lowest_group(&reps[0]) && lowest_group(&reps[0]) < 1.0);
    // Below the pH model's threshold (a ≤ 0.5) a muscle does not tire: most of the body's
    // muscles never get there in a kick.
    let fresh = (0..86).filter(|&m| table.column(m)[3] == 1.0).count();
    assert!(fresh >= 40, "only {fresh} muscles stayed fresh");

    // The last project reproduces the last repetition through the library, evaluated by the
    // body as tired as it was when it performed it (the row before the last).
    let last = dir.join("last_repetition.sinew.json");
    let (project, model) = Project::load_with_model(&last).unwrap();
    assert_eq!(project.results.as_ref().unwrap().command, "fatigue");
    let point = BodyPoint::parse(&model, "ankle_r").unwrap();
    let (mut problem, motion) = project.to_problem(model).unwrap();
    let factors = row(&table, 2);
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut scratch_ws = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem.body.fatigue.copy_from_slice(&factors);
    problem
        .evaluate(&motion, &mut ws, &mut scratch_ws, false, &mut eval)
        .unwrap();
    let reported = f(&reps[2], "max_k");
    assert!(
        (eval.max_k() - reported).abs() <= 1e-9 * reported.max(1.0),
        "library max K {} vs reported {reported}",
        eval.max_k()
    );
    let peak = sinew_optim::fatigue_retarget::peak_height(&problem, &motion, &point, &mut ws).unwrap();
    assert!((peak - f(&reps[2], "peak_height")).abs() < 1e-12);
    // A repetition that kept the previous motion did so because the tired body can still
    // perform it: checked above for the last one; and then it is the same motion.
    for i in 1..3 {
        if reps[i]["optimize_iterations"] == 0 && reps[i]["repair_iterations"] == 0 {
            assert!(reps[i]["termination"].as_str().unwrap().contains("kept"), "{}", reps[i]);
            assert_eq!(reps[i]["peak_height"], reps[i - 1]["peak_height"]);
            assert_eq!(reps[i]["t_f"], reps[i - 1]["t_f"]);
        }
    }

    // A rest recovers: the same first repetition followed by 120 s of rest ends fresher in every
    // muscle, strictly so in those that tired.
    let rested_dir = scratch("fatigue_kick_rest");
    let (_, _, rested) = run_kick(&rested_dir, &["--repeat", "1", "--rest", "120"]);
    let rep = &rested["repetitions"][0];
    assert_eq!(rep["peak_height"], reps[0]["peak_height"], "the same first repetition");
    let rested_table = Storage::read(&rested_dir.join("fatigue.sto")).unwrap();
    assert!((rested_table.time[1] - (f(rep, "t_f") + 120.0)).abs() < 1e-9);
    for m in 0..86 {
        let (tired, after_rest) = (table.column(m)[1], rested_table.column(m)[1]);
        assert!(after_rest >= tired, "{}: {tired} → {after_rest}", table.labels[m]);
        if tired < 1.0 {
            assert!(after_rest > tired, "{}: no recovery from {tired}", table.labels[m]);
        }
    }
}

#[test]
fn bad_input_is_a_clear_error() {
    let dir = scratch("fatigue_bad");
    let out = s(&dir);
    let cases: [(&[&str], &str); 9] = [
        (&["--repeat", "0"], "--repeat"),
        (&["--repeat", "2", "--rest", "-1"], "--rest"),
        (&["--repeat", "2", "--rest", "nan"], "--rest"),
        (&["--repeat", "2", "--model", "lactate"], "--model"),
        (&["--repeat", "2", "--objective", "jump"], "--objective"),
        (&["--repeat", "2", "--point", "nowhere"], "--point"),
        (&["--repeat", "2", "--samples", "1"], "--samples"),
        (&["--repeat", "2", "--remove", "no_such_muscle"], "--remove"),
        (&["--repeat", "2", "--max-iterations", "0"], "--max-iterations"),
    ];
    for (extra, option) in cases {
        let mut args = vec!["fatigue", KICK, "--out-dir", out];
        args.extend_from_slice(extra);
        let (code, err) = sinew(&args);
        assert!(matches!(code, Some(1) | Some(2)), "{extra:?}: exit {code:?}: {err}");
        assert!(err.contains(option), "{extra:?}: the error should name {option}: {err}");
        assert!(!err.contains("panicked"), "{extra:?}: {err}");
        assert!(
            !dir.join("report.json").exists(),
            "{extra:?}: nothing is written on bad input"
        );
    }
    let (code, err) = sinew(&[
        "fatigue",
        "/nonexistent/kick.sinew.json",
        "--repeat",
        "1",
        "--out-dir",
        out,
    ]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("/nonexistent/kick.sinew.json") && !err.contains("panicked"),
        "{err}"
    );
    let (code, err) = sinew(&["fatigue", KICK, "--out-dir", out]);
    assert!(code == Some(2) && err.contains("--repeat"), "{err}");
}
