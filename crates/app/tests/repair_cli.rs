//! `sinew repair` end to end: the shipped kick repairs to max K ≤ ε (checked again through the
//! library from the written project), an impossible request exits with status 2 and still
//! writes the best motion found, bad input is a one-line error.

mod common;
use common::{read_json, s, scratch, sinew};

use std::path::Path;

use serde_json::Value;
use sinew_optim::feasibility::Evaluation;
use sinew_optim::project::{MuscleEditSpec, Project};
use sinew_optim::sample::SampleWorkspace;

const KICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/motions/kick.sinew.json");

/// max K of a project's spline, evaluated through the library.
fn max_k_of(path: &Path) -> f64 {
    let (project, model) = Project::load_with_model(path).unwrap();
    let (problem, motion) = project.to_problem(model).unwrap();
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut scratch = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem
        .evaluate(&motion, &mut ws, &mut scratch, false, &mut eval)
        .unwrap();
    eval.max_k()
}

#[test]
fn help_lists_the_options() {
    let (code, out, _) = sinew(&["repair", "--help"]);
    assert_eq!(code, Some(0));
    for opt in [
        "Usage",
        "--out",
        "--report",
        "--samples",
        "--epsilon",
        "--max-iterations",
        "--at-rest",
        "--joint-limits",
    ] {
        assert!(out.contains(opt), "{opt}: {out}");
    }
    let (_, top, _) = sinew(&["--help"]);
    assert!(top.contains("repair"), "{top}");
}

#[test]
fn the_kick_repairs_to_epsilon() {
    let dir = scratch("repair_kick");
    let (out, report) = (dir.join("kick_repaired.sinew.json"), dir.join("report.json"));
    let t0 = std::time::Instant::now();
    let (code, _, err) = sinew(&[
        "repair",
        KICK,
        "--out",
        s(&out),
        "--report",
        s(&report),
        "--samples",
        "20",
    ]);
    eprintln!("{err}");
    eprintln!("sinew repair took {:.1} s", t0.elapsed().as_secs_f64());
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("iteration"), "progress on stderr: {err}");
    let r = read_json(&report);
    for key in [
        "initial_max_k",
        "final_max_k",
        "epsilon",
        "iterations",
        "wall_seconds",
        "t_f",
        "feasible",
        "per_sample_k",
        "objective",
        "termination",
    ] {
        assert!(r.get(key).is_some(), "report lacks {key}: {r}");
    }
    assert_eq!(r["feasible"], Value::Bool(true));
    assert!(r["objective"].is_null());
    let (eps, final_k) = (r["epsilon"].as_f64().unwrap(), r["final_max_k"].as_f64().unwrap());
    assert_eq!(eps, 1.0);
    assert!(final_k <= eps, "{r}");
    assert!(r["initial_max_k"].as_f64().unwrap() > 100.0 * eps);
    let per_sample = r["per_sample_k"].as_array().unwrap();
    // 20 asked for, 22 used: rounded up so that the samples fall on the knots of the 3-span splines.
    assert_eq!(per_sample.len(), 22);
    assert!(per_sample.iter().all(|k| k.as_f64().unwrap() <= eps));
    assert!(r["iterations"].as_u64().unwrap() >= 1);
    // The written project holds the repaired motion and the report; re-evaluated through the
    // library it is feasible.
    let project = Project::load(&out).unwrap();
    let stored = project.results.clone().unwrap();
    assert!(stored.feasible && stored.final_max_k == final_k);
    assert_eq!(project.solver.n_samples, 20, "the --samples override is written");
    assert_eq!(project.spline.t_f, r["t_f"].as_f64().unwrap());
    assert!(project.planted.is_some());
    let k = max_k_of(&out);
    assert!(k <= eps, "re-evaluated max K {k} > ε");
    assert!(
        (k - final_k).abs() <= 1e-9 * final_k.max(1.0),
        "{k} vs reported {final_k}"
    );
    // The user's keyframes are kept.
    assert_eq!(project.keyframes, Project::load(Path::new(KICK)).unwrap().keyframes);
}

#[test]
fn an_impossible_request_exits_2_and_keeps_the_best_motion() {
    // The kick with every muscle at 2 % of its strength, given 4 SQP iterations: max K stays in
    // the thousands (about 3600 at 10 samples). Given 200 iterations the solver gets this one
    // down to about 1.55 N²·m² (it lowers the leg and aligns the body over the stance foot), so
    // this checks the infeasible outcome, not a proof that no motion exists.
    let dir = scratch("repair_impossible");
    let mut weak = Project::load(Path::new(KICK)).unwrap();
    let model = sinew_core::default_model::default_model();
    weak.muscle_edits = model
        .muscles
        .iter()
        .map(|m| MuscleEditSpec {
            target: m.name.clone(),
            scale: 0.02,
        })
        .collect();
    let input = dir.join("weak.sinew.json");
    weak.save(&input).unwrap();
    let (out, report) = (dir.join("weak_out.sinew.json"), dir.join("weak_report.json"));
    let (code, _, err) = sinew(&[
        "repair",
        s(&input),
        "--out",
        s(&out),
        "--report",
        s(&report),
        "--samples",
        "10",
        "--max-iterations",
        "4",
    ]);
    eprintln!("{err}");
    assert_eq!(code, Some(2), "{err}");
    let last = err.lines().last().unwrap_or_default();
    assert!(last.starts_with("infeasible: best max K = "), "{err}");
    assert!(last.contains("(ε = 1)"), "{last}");
    let r = read_json(&report);
    assert_eq!(r["feasible"], Value::Bool(false));
    let (initial, best) = (r["initial_max_k"].as_f64().unwrap(), r["final_max_k"].as_f64().unwrap());
    assert!(best > 1000.0 * r["epsilon"].as_f64().unwrap(), "{r}");
    assert!(best <= initial, "the best motion is kept: {best} > {initial}");
    assert!(last.contains(&format!("{best}")), "{last}");
    assert_eq!(r["per_sample_k"].as_array().unwrap().len(), 10);
    // OUT is written: the best motion, the report, the edits.
    let project = Project::load(&out).unwrap();
    let stored = project.results.clone().unwrap();
    assert!(!stored.feasible && stored.final_max_k == best);
    assert_eq!(project.muscle_edits.len(), model.muscles.len());
    let k = max_k_of(&out);
    assert!((k - best).abs() <= 1e-9 * best, "{k} vs {best}");
}

/// Five iterations of `sinew repair` on the kick at `samples` samples into `out`, with `extra`
/// options; it may end feasible or not (status 0 or 2).
fn brief_repair(out: &Path, samples: usize, extra: &[&str]) {
    let samples = samples.to_string();
    let mut args = vec![
        "repair",
        KICK,
        "--out",
        s(out),
        "--samples",
        &samples,
        "--max-iterations",
        "5",
    ];
    args.extend_from_slice(extra);
    let (code, _, err) = sinew(&args);
    assert!(code == Some(0) || code == Some(2), "{err}");
}

#[test]
fn at_rest_on_the_command_line_is_kept_by_the_repair_and_stored() {
    // The kick starts at rest; `--at-rest both` makes it end at rest too. A few iterations are
    // enough: every step keeps the tied control points equal. A planted-foot tolerance given
    // alongside is stored with the solver settings.
    let dir = scratch("repair_at_rest");
    let out = dir.join("rested.sinew.json");
    brief_repair(&out, 10, &["--at-rest", "both", "--planted-tolerance", "0.003"]);
    let project = Project::load(&out).unwrap();
    assert_eq!(project.solver.planted_tolerance, 0.003);
    assert!(
        project.at_rest.start && project.at_rest.end,
        "stored: {:?}",
        project.at_rest
    );
    let motion = project.motion().unwrap();
    assert!(
        project.at_rest.holds(&motion, 0.0),
        "the repaired spline is at rest at both ends"
    );
    let original = Project::load(Path::new(KICK)).unwrap().motion().unwrap();
    assert_ne!(motion.control, original.control, "the repair moved the motion");
    // `none` frees both ends; an unknown value is a one-line error naming the choices.
    let freed = dir.join("free.sinew.json");
    let (code, _, err) = sinew(&[
        "repair",
        KICK,
        "--out",
        s(&freed),
        "--samples",
        "10",
        "--max-iterations",
        "1",
        "--at-rest",
        "none",
    ]);
    assert!(code == Some(0) || code == Some(2), "{err}");
    assert!(Project::load(&freed).unwrap().at_rest.is_free());
    let (code, _, err) = sinew(&["repair", KICK, "--out", s(&freed), "--at-rest", "middle"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--at-rest") && err.contains("start") && err.contains("both"),
        "{err}"
    );
}

#[test]
fn anatomical_joint_limits_on_the_command_line_bound_the_repair_and_are_stored() {
    let dir = scratch("repair_joint_limits");
    let out = dir.join("anatomical.sinew.json");
    brief_repair(&out, 8, &["--joint-limits", "anatomical"]);
    let (project, model) = Project::load_with_model(&out).unwrap();
    assert_eq!(
        project.solver.joint_limits,
        sinew_optim::joint_limits::JointLimits::Anatomical
    );
    // Every control point of the written spline within the narrowed bounds (the stance hip
    // extends at most 30°).
    let (problem, motion) = project.to_problem(model).unwrap();
    let x = motion.to_vector();
    assert!(
        x.iter()
            .zip(&problem.lower)
            .zip(&problem.upper)
            .all(|((v, l), u)| l <= v && v <= u)
    );
    let hip = problem.body.model.coordinate_index("hip_flexion_l").unwrap();
    let d = problem.dofs.iter().position(|&c| c == hip).unwrap();
    assert!((problem.lower[d * motion.control_points].to_degrees() + 30.0).abs() < 1e-9);
    let (code, _, err) = sinew(&["repair", KICK, "--out", s(&out), "--joint-limits", "loose"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--joint-limits") && err.contains("anatomical"), "{err}");
}

#[test]
fn bad_input_is_a_one_line_error() {
    let dir = scratch("repair_bad");
    let out = dir.join("out.sinew.json");
    // Corrupt JSON: file and line.
    let text = std::fs::read_to_string(KICK).unwrap();
    let corrupt = dir.join("corrupt.sinew.json");
    std::fs::write(&corrupt, text.replacen("\"keyframes\": [", "\"keyframes\": [}", 1)).unwrap();
    let (code, _, err) = sinew(&["repair", s(&corrupt), "--out", s(&out)]);
    assert_eq!(code, Some(1));
    assert_eq!(err.lines().count(), 1, "{err}");
    let line = text[..text.find("\"keyframes\": [").unwrap()].matches('\n').count() + 1;
    assert!(
        err.starts_with(&format!("error: {}:{line}:", corrupt.display())),
        "{err}"
    );
    assert!(!out.exists());
    // A foreign file (the default model).
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/models/sinew_default.json");
    let (code, _, err) = sinew(&["repair", s(&model), "--out", s(&out)]);
    assert_eq!(code, Some(1));
    assert!(err.contains("not a Sinew project") && err.lines().count() == 1, "{err}");
    // A missing file.
    let (code, _, err) = sinew(&["repair", s(&dir.join("none.sinew.json")), "--out", s(&out)]);
    assert_eq!(code, Some(1));
    assert!(err.contains("cannot read") && err.lines().count() == 1, "{err}");
    // Bad overrides name the option.
    let (code, _, err) = sinew(&["repair", KICK, "--out", s(&out), "--samples", "1"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("--samples") && err.lines().count() == 1, "{err}");
    let (code, _, err) = sinew(&["repair", KICK, "--out", s(&out), "--epsilon=-1"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("--epsilon"), "{err}");
    let (code, _, err) = sinew(&["repair", KICK, "--out", s(&out), "--epsilon", "nan"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("--epsilon"), "{err}");
    for bad in ["--planted-tolerance=-0.001", "--planted-tolerance=1"] {
        let (code, _, err) = sinew(&["repair", KICK, "--out", s(&out), bad]);
        assert_eq!(code, Some(1), "{bad}: {err}");
        assert!(err.contains("--planted-tolerance") && err.lines().count() == 1, "{err}");
    }
    assert!(!out.exists());
    // An unwritable output: an error, not a panic.
    let (code, _, err) = sinew(&[
        "repair",
        KICK,
        "--out",
        s(&dir.join("no/such/dir/out.sinew.json")),
        "--samples",
        "2",
        "--max-iterations",
        "1",
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.lines().last().unwrap_or_default().contains("cannot write"), "{err}");
}

/// `--remove` and `--scale` are added to the project's edits, recorded in the written project
/// and applied: removed muscles carry exactly zero force; an unknown name is an error naming
/// the option.
#[test]
fn muscle_edits_on_the_command_line_are_applied_and_recorded() {
    let dir = scratch("repair_edits");
    let out = dir.join("edited.sinew.json");
    let (code, _, err) = sinew(&[
        "repair",
        KICK,
        "--out",
        s(&out),
        "--samples",
        "6",
        "--max-iterations",
        "2",
        "--remove",
        "vasti_r",
        "--scale",
        "glut_max_r=0.5",
    ]);
    assert!(matches!(code, Some(0) | Some(2)), "{err}");
    let written = Project::load(&out).unwrap();
    let original = Project::load(Path::new(KICK)).unwrap();
    let n = original.muscle_edits.len();
    assert_eq!(written.muscle_edits[..n], original.muscle_edits[..]);
    assert_eq!(
        written.muscle_edits[n..],
        [
            MuscleEditSpec {
                target: "vasti_r".into(),
                scale: 0.0
            },
            MuscleEditSpec {
                target: "glut_max_r".into(),
                scale: 0.5
            }
        ]
    );
    let (project, model) = Project::load_with_model(&out).unwrap();
    let (problem, motion) = project.to_problem(model.clone()).unwrap();
    let vasti = &model.group("vasti_r").unwrap().muscles;
    let glut = &model.group("glut_max_r").unwrap().muscles;
    assert!(!vasti.is_empty() && !glut.is_empty());
    for &m in vasti {
        assert!(problem.body.edits.is_removed(m));
    }
    for &m in glut {
        assert_eq!(problem.body.edits.factor(m), 0.5);
    }
    let mut ws = SampleWorkspace::new(&problem.body);
    for i in 0..problem.n_samples {
        problem.sample_k(&motion, i, &mut ws).unwrap();
        for &m in vasti {
            assert_eq!(ws.forces[m], 0.0, "sample {i}: {} pulls", model.muscles[m].name);
        }
    }
    let (code, _, err) = sinew(&["repair", KICK, "--out", s(&out), "--remove", "nosuch"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("--remove nosuch"), "{err}");
    let (code, _, err) = sinew(&["repair", KICK, "--out", s(&out), "--scale", "vasti_r=-2"]);
    assert_eq!(code, Some(2), "clap's usage error: {err}");
    assert!(err.contains("--scale"), "{err}");
}
