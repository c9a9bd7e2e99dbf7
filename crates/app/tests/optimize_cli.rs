//! `sinew optimize` end to end: the shipped kick (infeasible as sketched, so repaired first)
//! kicks higher while staying feasible (checked again through the library from the written
//! project); closeness to the keyframes, then effort, from an already feasible project do not
//! increase their objectives and run no repair; bad objectives are one-line errors.

mod common;
use common::{read_json, s, scratch, sinew};

use std::path::Path;

use serde_json::Value;
use sinew_optim::feasibility::Evaluation;
use sinew_optim::objective::{BodyPoint, Objective};
use sinew_optim::project::Project;
use sinew_optim::sample::SampleWorkspace;

const KICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/motions/kick.sinew.json");

fn f(r: &Value, key: &str) -> f64 {
    r[key].as_f64().unwrap_or_else(|| panic!("{key} is not a number: {r}"))
}

/// max K of a project's spline and the height objective of ankle_r, through the library.
fn max_k_and_ankle_objective(path: &Path) -> (f64, f64) {
    let (project, model) = Project::load_with_model(path).unwrap();
    let point = BodyPoint::parse(&model, "ankle_r").unwrap();
    let (problem, motion) = project.to_problem(model).unwrap();
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut scratch = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem
        .evaluate(&motion, &mut ws, &mut scratch, false, &mut eval)
        .unwrap();
    let j = Objective::Height { point }
        .evaluate(&problem, &motion, &mut ws, None)
        .unwrap();
    (eval.max_k(), j)
}

/// The report's keys, its feasibility and its per-sample K against ε.
fn check_report(r: &Value, objective: &str, n_samples: usize) {
    for key in [
        "command",
        "initial_max_k",
        "final_max_k",
        "epsilon",
        "iterations",
        "wall_seconds",
        "t_f",
        "feasible",
        "per_sample_k",
        "objective",
        "initial_objective",
        "final_objective",
        "termination",
    ] {
        assert!(r.get(key).is_some(), "report lacks {key}: {r}");
    }
    assert_eq!(r["command"], "optimize");
    assert_eq!(r["objective"], objective);
    assert_eq!(r["feasible"], Value::Bool(true), "{r}");
    let eps = f(r, "epsilon");
    assert!(f(r, "final_max_k") <= eps, "{r}");
    let per_sample = r["per_sample_k"].as_array().unwrap();
    assert_eq!(per_sample.len(), n_samples);
    assert!(per_sample.iter().all(|k| k.as_f64().unwrap() <= eps), "{r}");
    assert!(f(r, "wall_seconds") > 0.0 && f(r, "t_f") > 0.0);
}

#[test]
fn help_lists_the_options() {
    let (code, out, _) = sinew(&["optimize", "--help"]);
    assert_eq!(code, Some(0));
    for opt in [
        "Usage",
        "--objective",
        "--out",
        "--report",
        "--samples",
        "--epsilon",
        "--max-iterations",
        "--weights",
        "effort",
        "closeness",
        "height:<point>",
    ] {
        assert!(out.contains(opt), "{opt}: {out}");
    }
    let (_, top, _) = sinew(&["--help"]);
    assert!(top.contains("optimize"), "{top}");
}

#[test]
fn the_kick_is_repaired_then_kicks_higher() {
    let dir = scratch("optimize_height");
    let (out, report) = (dir.join("kick_high.sinew.json"), dir.join("report.json"));
    let t0 = std::time::Instant::now();
    let (code, _, err) = sinew(&[
        "optimize",
        KICK,
        "--objective",
        "height:ankle_r",
        "--samples",
        "10",
        "--max-iterations",
        "10",
        "--out",
        s(&out),
        "--report",
        s(&report),
    ]);
    eprintln!("{err}");
    eprintln!("sinew optimize took {:.1} s", t0.elapsed().as_secs_f64());
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("repairing it first"),
        "the kick is not feasible as sketched: {err}"
    );
    assert!(err.contains("\niteration "), "optimization progress on stderr: {err}");
    let r = read_json(&report);
    check_report(&r, "height:ankle_r", 10);
    assert!(f(&r, "initial_max_k") > 100.0 * f(&r, "epsilon"), "{r}");
    assert!(r["repair_iterations"].as_u64().unwrap() >= 1);
    let iterations = r["iterations"].as_u64().unwrap();
    assert!((1..=10).contains(&iterations), "{r}");
    // J is minus the ankle's (soft) greatest height: it goes at least 5 mm higher.
    let (j0, j1) = (f(&r, "initial_objective"), f(&r, "final_objective"));
    assert!(j1 < j0 - 0.005, "the ankle should go higher: J {j0} → {j1}");
    // The written project holds the result; re-evaluated through the library it is feasible and
    // has the reported objective.
    let project = Project::load(&out).unwrap();
    let stored = project.results.clone().unwrap();
    assert_eq!(stored.command, "optimize");
    assert_eq!(stored.final_objective, Some(j1));
    assert_eq!(project.solver.n_samples, 10);
    assert_eq!(project.spline.t_f, f(&r, "t_f"));
    assert!(project.planted.is_some());
    let (k, j) = max_k_and_ankle_objective(&out);
    assert!(k <= f(&r, "epsilon"), "re-evaluated max K {k} > ε");
    assert!((k - f(&r, "final_max_k")).abs() <= 1e-9 * k.max(1.0), "{k} vs {r}");
    assert!((j - j1).abs() <= 1e-9, "{j} vs {j1}");
    // The user's keyframes are kept.
    assert_eq!(project.keyframes, Project::load(Path::new(KICK)).unwrap().keyframes);
}

#[test]
fn closeness_and_effort_do_not_increase() {
    let dir = scratch("optimize_closeness");
    // A feasible start: the kick repaired at 10 samples.
    let repaired = dir.join("repaired.sinew.json");
    let (code, _, err) = sinew(&["repair", KICK, "--samples", "10", "--out", s(&repaired)]);
    assert_eq!(code, Some(0), "{err}");

    let (close, report) = (dir.join("close.sinew.json"), dir.join("close.json"));
    let (code, _, err) = sinew(&[
        "optimize",
        s(&repaired),
        "--objective",
        "closeness",
        "--weights",
        "hip_flexion_r=2, knee_angle_r=0.5",
        "--max-iterations",
        "5",
        "--out",
        s(&close),
        "--report",
        s(&report),
    ]);
    eprintln!("{err}");
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("repairing"), "a feasible project is not repaired: {err}");
    let r = read_json(&report);
    check_report(&r, "closeness", 10);
    assert!(r.get("repair_iterations").is_none(), "{r}");
    let (j0, j1) = (f(&r, "initial_objective"), f(&r, "final_objective"));
    assert!(j0 > 0.0 && j1 <= j0, "closeness J {j0} → {j1}");
    assert!(f(&r, "initial_max_k") <= f(&r, "epsilon"));

    let (effort, report) = (dir.join("effort.sinew.json"), dir.join("effort.json"));
    let (code, _, err) = sinew(&[
        "optimize",
        s(&close),
        "--objective",
        "effort",
        "--max-iterations",
        "1",
        "--out",
        s(&effort),
        "--report",
        s(&report),
    ]);
    eprintln!("{err}");
    assert_eq!(code, Some(0), "{err}");
    let r = read_json(&report);
    check_report(&r, "effort", 10);
    let (j0, j1) = (f(&r, "initial_objective"), f(&r, "final_objective"));
    // Not above the start, to the rounding of re-evaluating the same motion (when the one
    // iteration's step is rejected, J comes back a few ulps off).
    assert!(j0 > 0.0 && j1 <= j0 * (1.0 + 1e-12), "effort J {j0} → {j1}");
}

#[test]
fn bad_objectives_are_one_line_errors() {
    let dir = scratch("optimize_bad");
    let out = dir.join("out.sinew.json");
    let cases: [(&[&str], &str); 9] = [
        (&["--objective", "height:nowhere"], "'nowhere' is neither a joint name"),
        (&["--objective", "speed"], "unknown objective 'speed'"),
        (&["--objective", "height:foot_r:1,2"], "three finite numbers"),
        (
            &["--objective", "height:foot_r:1,x,2"],
            "'x' in 'foot_r:1,x,2' is not a number",
        ),
        (&["--objective", "height:shin:0,0,0"], "no segment named 'shin'"),
        (&["--objective", "height:"], "height needs a point"),
        (&["--objective", "closeness", "--weights", "hip=2"], "no DOF 'hip'"),
        (
            &["--objective", "closeness", "--weights", "knee_angle_r=-1"],
            "knee_angle_r",
        ),
        (
            &["--objective", "effort", "--weights", "knee_angle_r=1"],
            "only used with --objective closeness",
        ),
    ];
    for (extra, expected) in cases {
        let mut args = vec!["optimize", KICK, "--out", s(&out)];
        args.extend_from_slice(extra);
        let (code, _, err) = sinew(&args);
        assert_eq!(code, Some(1), "{extra:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{extra:?}: {err}");
        assert!(err.starts_with("error: "), "{extra:?}: {err}");
        assert!(err.contains(expected), "{extra:?}: {err}");
        let option = if extra.contains(&"--weights") {
            "--weights"
        } else {
            "--objective"
        };
        assert!(err.contains(option), "{extra:?}: {err}");
    }
    // Bad overrides name the option.
    for (extra, option) in [
        (["--samples", "1"], "--samples"),
        (["--epsilon", "nan"], "--epsilon"),
        (["--max-iterations", "0"], "--max-iterations"),
        (["--planted-tolerance", "0.5"], "--planted-tolerance"),
    ] {
        let mut args = vec!["optimize", KICK, "--out", s(&out), "--objective", "effort"];
        args.extend_from_slice(&extra);
        let (code, _, err) = sinew(&args);
        assert_eq!(code, Some(1), "{extra:?}: {err}");
        assert!(err.contains(option) && err.lines().count() == 1, "{extra:?}: {err}");
    }
    // A missing project.
    let (code, _, err) = sinew(&[
        "optimize",
        s(&dir.join("none.sinew.json")),
        "--objective",
        "effort",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, Some(1));
    assert!(err.contains("cannot read") && err.lines().count() == 1, "{err}");
    assert!(!out.exists());
}
