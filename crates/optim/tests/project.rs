//! The project file `*.sinew.json`: exact round trips, the shipped kick asset, and clear errors
//! (file, line, field) on corrupt, foreign or inconsistent files.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use sinew_core::default_model::{DEFAULT_MODEL_JSON, default_model};
use sinew_optim::at_rest::AtRest;
use sinew_optim::contact::Stance;
use sinew_optim::feasibility::{Evaluation, FeasibilityProblem};
use sinew_optim::gait::{gait_dofs, gait_keyframes, gait_motion, gait_schedule};
use sinew_optim::kick::{kick_dofs, kick_keyframes, kick_motion, kick_schedule};
use sinew_optim::project::{
    GAIT_SAMPLES, KICK_SAMPLES, MuscleEditSpec, Project, ProjectError, RunReport, STANDUP_SAMPLES,
};
use sinew_optim::sample::PLANTED_TOLERANCE;
use sinew_optim::standup::{standup_dofs, standup_keyframes, standup_motion, standup_schedule};

const KICK_ASSET: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/motions/kick.sinew.json");
const KICK_JSON: &str = include_str!("../../../assets/motions/kick.sinew.json");
const STANDUP_ASSET: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/motions/standup.sinew.json");
const STANDUP_JSON: &str = include_str!("../../../assets/motions/standup.sinew.json");
const GAIT_ASSET: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/motions/gait.sinew.json");
const GAIT_JSON: &str = include_str!("../../../assets/motions/gait.sinew.json");
/// How the shipped projects are regenerated.
const REGENERATE: &str = "cargo run -p sinew-optim --example write_example_projects -- assets/motions";

/// A fresh empty directory (removed on drop).
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        static N: AtomicU64 = AtomicU64::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("sinew-project-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }

    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn evaluate(problem: &FeasibilityProblem, motion: &sinew_optim::motion::SplineMotion) -> Evaluation {
    problem.evaluate_once(motion).unwrap()
}

/// Loads `text` as a project file named `name` in a fresh directory.
fn load_text(name: &str, text: &str) -> Result<Project, ProjectError> {
    let dir = TempDir::new("text");
    let path = dir.path(name);
    std::fs::write(&path, text).unwrap();
    Project::load(&path)
}

/// The error of loading the kick with `from` replaced by `to` (which must occur in it).
fn kick_error(from: &str, to: &str) -> ProjectError {
    assert!(KICK_JSON.contains(from), "the kick has no {from:?}");
    let text = KICK_JSON.replacen(from, to, 1);
    let err = load_text("bad.sinew.json", &text).expect_err("must be rejected");
    let line = err.to_string();
    assert!(!line.contains('\n'), "one line: {line}");
    assert!(line.contains("bad.sinew.json"), "names the file: {line}");
    err
}

/// The 1-based line of the first occurrence of `needle` in the kick.
fn kick_line(needle: &str) -> usize {
    KICK_JSON[..KICK_JSON.find(needle).unwrap()].matches('\n').count() + 1
}

#[test]
fn shipped_kick_is_up_to_date() {
    let fresh = Project::kick().unwrap();
    assert!(
        fresh.to_json_string().unwrap() == KICK_JSON,
        "assets/motions/kick.sinew.json is stale: run `{REGENERATE}`"
    );
    let (loaded, model) = Project::load_with_model(Path::new(KICK_ASSET)).unwrap();
    assert_eq!(loaded, fresh);
    // The same motion, problem and keyframes as sinew_optim::kick.
    let (problem, motion) = loaded.to_problem(model.clone()).unwrap();
    assert_eq!(motion, kick_motion(&model).unwrap());
    assert_eq!(loaded.keyframe_poses().unwrap(), kick_keyframes(&model).unwrap());
    assert_eq!(problem.dofs, kick_dofs(&model));
    assert_eq!(problem.schedule, kick_schedule());
    assert_eq!(problem.n_samples, KICK_SAMPLES);
    assert_eq!(loaded.spline.control_points, 6);
    assert_eq!(loaded.spline.t_f, 1.0);
    assert_eq!(loaded.keyframes.len(), 2);
    assert!(loaded.planted.is_none() && loaded.results.is_none() && loaded.muscle_edits.is_empty());
}

#[test]
fn the_kick_starts_at_rest_and_the_solvers_are_told_so() {
    let (loaded, model) = Project::load_with_model(Path::new(KICK_ASSET)).unwrap();
    assert_eq!(
        loaded.at_rest,
        AtRest {
            start: true,
            end: false
        }
    );
    let (problem, motion) = loaded.to_problem(model.clone()).unwrap();
    let m = motion.control_points;
    assert_eq!(problem.ties.len(), problem.dofs.len(), "one tie per DOF");
    assert!(problem.ties.iter().enumerate().all(|(d, &t)| t == (d * m, d * m + 1)));
    let basis = motion.basis();
    let n = motion.dofs;
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    motion.evaluate(&basis, 0.0, &mut q, &mut qd, &mut qdd);
    assert!(qd.iter().all(|v| v.abs() < 1e-12), "at rest at t = 0: {qd:?}");
    motion.evaluate(&basis, 1.0, &mut q, &mut qd, &mut qdd);
    assert!(qd.iter().any(|v| v.abs() > 0.1), "the end is free");
    // Asked to end at rest too: the stored spline is put at rest there, keeping the end posture.
    let text = KICK_JSON.replacen("\"end\": false", "\"end\": true", 1);
    let both = load_text("both.sinew.json", &text).unwrap();
    let (problem, rested) = both.to_problem(model.clone()).unwrap();
    assert_eq!(problem.ties.len(), 2 * problem.dofs.len());
    assert!(both.at_rest.holds(&rested, 0.0));
    let end_pose = |mo: &sinew_optim::motion::SplineMotion| mo.control.chunks(m).map(|c| c[m - 1]).collect::<Vec<_>>();
    assert_eq!(end_pose(&rested), end_pose(&motion));
    // A project without the field is free at both ends and poses no ties.
    let text = KICK_JSON.replacen("\"start\": true", "\"start\": false", 1);
    let free = load_text("free.sinew.json", &text).unwrap();
    assert!(free.at_rest.is_free() && !free.to_json_string().unwrap().contains("at_rest"));
    assert!(free.to_problem(model).unwrap().0.ties.is_empty());
    // An unknown condition names the field and its line.
    let err = kick_error("\"end\": false", "\"middle\": false");
    assert!(err.to_string().contains("unknown field `middle`"), "{err}");
    assert_eq!(err.line, Some(kick_line("\"end\": false")), "{err}");
}

/// The left and the right sole's vertices in the posture `pose` (values of `dofs`, others
/// default).
fn soles_at(model: &sinew_core::Model, dofs: &[usize], pose: &[f64]) -> (Vec<glam::DVec3>, Vec<glam::DVec3>) {
    let mut q = model.default_coordinates();
    for (&c, &v) in dofs.iter().zip(pose) {
        q[c] = v;
    }
    let mut kin = sinew_core::kinematics::KinematicsData::new(model);
    sinew_core::kinematics::update_kinematics(model, &mut kin, &q);
    let sole = |suffix: &str| {
        let s = model
            .soles
            .iter()
            .find(|s| model.bodies[s.body].name.ends_with(suffix))
            .unwrap();
        s.polygon.iter().map(|v| kin.point(s.body, *v)).collect::<Vec<_>>()
    };
    (sole("_l"), sole("_r"))
}

#[test]
fn shipped_standup_is_up_to_date() {
    let fresh = Project::standup().unwrap();
    assert!(
        fresh.to_json_string().unwrap() == STANDUP_JSON,
        "assets/motions/standup.sinew.json is stale: run `{REGENERATE}`"
    );
    let (loaded, model) = Project::load_with_model(Path::new(STANDUP_ASSET)).unwrap();
    assert_eq!(loaded, fresh);
    let (problem, motion) = loaded.to_problem(model.clone()).unwrap();
    assert_eq!(motion, standup_motion(&model).unwrap());
    assert_eq!(loaded.keyframe_poses().unwrap(), standup_keyframes(&model).unwrap());
    assert_eq!(problem.dofs, standup_dofs(&model));
    assert_eq!(problem.schedule, standup_schedule());
    assert_eq!(problem.n_samples, STANDUP_SAMPLES);
    assert_eq!(loaded.keyframes.len(), 2);
    // Both feet on the floor where they stand, within the fit's 2 mm, in both keyframes; the
    // crouch's hips and knees well flexed and its trunk leaning forward.
    let kf = loaded.keyframe_poses().unwrap();
    let (crouch_l, crouch_r) = soles_at(&model, &problem.dofs, &kf[0].pose);
    let (stand_l, stand_r) = soles_at(&model, &problem.dofs, &kf[1].pose);
    for (a, b) in crouch_l.iter().chain(&crouch_r).zip(stand_l.iter().chain(&stand_r)) {
        assert!(b.y.abs() < 1e-6, "standing sole vertex at height {}", b.y);
        assert!(
            (*a - *b).length() < 5e-3,
            "the crouch moves a sole vertex by {}",
            (*a - *b).length()
        );
    }
    let value = |k: usize, name: &str| {
        let c = model.coordinate_index(name).unwrap();
        kf[k].pose[problem.dofs.iter().position(|&d| d == c).unwrap()]
    };
    assert!(value(0, "hip_flexion_r") > 1.2 && value(0, "knee_angle_r") < -1.2);
    assert!(value(0, "pelvis_tilt") < -0.5, "the trunk leans forward");
    assert_eq!(value(1, "knee_angle_r"), 0.0);
}

#[test]
fn shipped_gait_is_up_to_date() {
    let fresh = Project::gait().unwrap();
    assert!(
        fresh.to_json_string().unwrap() == GAIT_JSON,
        "assets/motions/gait.sinew.json is stale: run `{REGENERATE}`"
    );
    let (loaded, model) = Project::load_with_model(Path::new(GAIT_ASSET)).unwrap();
    assert_eq!(loaded, fresh);
    let (problem, motion) = loaded.to_problem(model.clone()).unwrap();
    assert_eq!(motion, gait_motion(&model).unwrap());
    assert_eq!(loaded.keyframe_poses().unwrap(), gait_keyframes(&model).unwrap());
    assert_eq!(problem.dofs, gait_dofs(&model));
    assert_eq!(problem.schedule, gait_schedule());
    assert_eq!(problem.n_samples, GAIT_SAMPLES);
    assert_eq!(loaded.keyframes.len(), 4);
    // Double support, the right foot alone, double support.
    let stances: Vec<Stance> = problem.schedule.phases.iter().map(|p| p.stance).collect();
    assert_eq!(stances, [Stance::Both, Stance::Right, Stance::Both]);
    // The stored planted feet: the right sole at one place in every phase, where the first
    // keyframe has it; the left where the first keyframe has it before toe-off.
    let planted = &problem.planted;
    assert_eq!(planted.len(), 3);
    assert!(planted.iter().all(|p| p.right == planted[0].right));
    let kf = loaded.keyframe_poses().unwrap();
    let (left_first, right_first) = soles_at(&model, &problem.dofs, &kf[0].pose);
    assert_eq!(left_first.len(), planted[0].left.len());
    for (p, s) in planted[0]
        .left
        .iter()
        .zip(&left_first)
        .chain(planted[0].right.iter().zip(&right_first))
    {
        assert!((*p - *s).length() < 1e-5, "planted {p} vs keyframe {s}");
    }
    // In every keyframe the right sole is on its planted place.
    for k in &kf {
        let (_, right_sole) = soles_at(&model, &problem.dofs, &k.pose);
        for (p, s) in planted[0].right.iter().zip(&right_sole) {
            assert!((*p - *s).length() < 1e-5, "u = {}: right sole vertex {s} off {p}", k.u);
        }
    }
    // The left foot has stepped forward by the end.
    let step = planted[2].left[0].x - planted[0].left[0].x;
    assert!(step > 0.5, "step {step} m");
}

#[test]
fn round_trip_is_exact_bit_for_bit() {
    let mut project = Project::kick().unwrap();
    // Awkward floats: shortest round-trip forms, subnormals, huge and tiny magnitudes.
    let awkward = [
        0.1 + 0.2,
        1.0 / 3.0,
        5e-324,
        1.7976931348623157e308,
        -2.2250738585072014e-308,
        -0.0,
    ];
    let name = project.dofs[7].clone();
    if let Some((_, c)) = project.spline.control.0.iter_mut().find(|(n, _)| *n == name) {
        c.copy_from_slice(&awkward);
    }
    project.spline.t_f = std::f64::consts::E / 2.0;
    project.muscle_edits = vec![
        MuscleEditSpec {
            target: "vasti_r".into(),
            scale: 0.0,
        },
        MuscleEditSpec {
            target: "soleus_r".into(),
            scale: 1.0 / 7.0,
        },
    ];
    project.planted = Some(vec![sinew_optim::project::PlantedSpec {
        left: vec![
            [0.1, 0.0, -0.3],
            [1e-17, 0.0, std::f64::consts::PI],
            [0.2, 0.0, 0.1],
            [-0.1, 0.0, 0.0],
            [0.0, 0.0, 0.0],
        ],
        right: vec![[-0.05, 0.0, 0.2]; 5],
    }]);
    project.results = Some(RunReport {
        command: "repair".into(),
        objective: None,
        initial_objective: None,
        final_objective: None,
        repair_iterations: None,
        feasible: false,
        initial_max_k: 12345.678901234567,
        final_max_k: 0.1 + 0.7,
        epsilon: 1.0,
        iterations: 17,
        termination: "max K ≤ ε".into(),
        wall_seconds: 1.0 / 9.0,
        t_f: 0.3 + 0.6,
        n_samples: 3,
        per_sample_k: vec![1e-300, 2.5, 1.0 / 3.0],
    });
    let dir = TempDir::new("roundtrip");
    let path = dir.path("p.sinew.json");
    project.save(&path).unwrap();
    let again = Project::load(&path).unwrap();
    assert_eq!(again, project);
    let bits = |p: &Project| -> Vec<u64> {
        let mut v: Vec<u64> = p
            .spline
            .control
            .0
            .iter()
            .flat_map(|(_, c)| c.iter().map(|x| x.to_bits()))
            .collect();
        v.push(p.spline.t_f.to_bits());
        v.extend(p.results.as_ref().unwrap().per_sample_k.iter().map(|x| x.to_bits()));
        v
    };
    assert_eq!(
        bits(&again),
        bits(&project),
        "floats must round-trip bit for bit (-0.0 included)"
    );
    // Saving again writes the same bytes.
    let path2 = dir.path("q.sinew.json");
    again.save(&path2).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&path2).unwrap());
}

#[test]
fn the_problem_uses_the_edits_and_stored_planted_feet() {
    let project = Project::kick().unwrap();
    let model = default_model();
    let (problem, motion) = project.to_problem(model.clone()).unwrap();
    let base = evaluate(&problem, &motion).max_k();
    // Every muscle at 2 %: the same sketch is much less feasible.
    let mut weak = project.clone();
    weak.muscle_edits = model
        .muscles
        .iter()
        .map(|m| MuscleEditSpec {
            target: m.name.clone(),
            scale: 0.02,
        })
        .collect();
    let (weak_problem, _) = weak.to_problem(model.clone()).unwrap();
    assert!(weak_problem.body.edits.factors().iter().all(|&f| f == 0.02));
    let weak_k = evaluate(&weak_problem, &motion).max_k();
    assert!(weak_k > base, "weak {weak_k} vs {base}");
    // Groups: factors multiply.
    let mut grouped = project.clone();
    grouped.muscle_edits = vec![
        MuscleEditSpec {
            target: "quadriceps_r".into(),
            scale: 0.5,
        },
        MuscleEditSpec {
            target: "vasti_r".into(),
            scale: 0.5,
        },
    ];
    let edits = grouped.muscle_edits(&model).unwrap();
    let vas = model.muscle_index("vas_int_r").unwrap();
    let rf = model.muscle_index("rect_fem_r").unwrap();
    assert_eq!((edits.factor(vas), edits.factor(rf)), (0.25, 0.5));
    // Stored planted feet are used as they are.
    let mut planted = project.clone();
    planted.set_planted(&problem.planted);
    let (p2, _) = planted.to_problem(model).unwrap();
    assert_eq!(p2.planted, problem.planted);
    assert_eq!(evaluate(&p2, &motion).max_k(), base);
}

/// `solver.joint_limits` is written only when anatomical, is read back, names itself when
/// wrong, and bounds the problem: with it the kick's repair keeps every control point of the
/// stance hip within −30…120° and of the lumbar joint within −80…25°.
#[test]
fn anatomical_joint_limits_are_a_solver_setting_that_bounds_the_repair() {
    use sinew_optim::joint_limits::JointLimits;
    let project = Project::kick().unwrap();
    assert_eq!(project.solver.joint_limits, JointLimits::Model);
    assert!(!serde_json::to_string(&project).unwrap().contains("joint_limits"));
    let mut anatomical = project.clone();
    anatomical.solver.joint_limits = JointLimits::Anatomical;
    let text = serde_json::to_string(&anatomical).unwrap();
    assert!(text.contains("\"joint_limits\":\"anatomical\""), "{text}");
    let back: Project = serde_json::from_str(&text).unwrap();
    assert_eq!(back.solver.joint_limits, JointLimits::Anatomical);
    let bad = load_text("bad.sinew.json", &text.replace("\"anatomical\"", "\"loose\"")).unwrap_err();
    assert!(bad.to_string().contains("joint_limits"), "{bad}");
    // The bounds, and a short repair within them.
    let model = default_model();
    let mut small = anatomical.clone();
    small.solver.n_samples = 8;
    small.solver.max_iterations = 15;
    let (problem, sketch) = small.to_problem(model.clone()).unwrap();
    let (free, _) = project.to_problem(model.clone()).unwrap();
    let m = problem.control_points;
    let at = |name: &str| {
        let c = model.coordinate_index(name).unwrap();
        problem.dofs.iter().position(|&d| d == c).unwrap() * m
    };
    let (hip, lumbar) = (at("hip_flexion_l"), at("lumbar_extension"));
    assert!((problem.lower[hip].to_degrees() + 30.0).abs() < 1e-9);
    assert!(free.lower[hip].to_degrees() < -100.0, "the model's own range is wider");
    let settings = small.repair_settings();
    let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let repaired = sinew_optim::repair::repair(&problem, &sketch, &settings, cancel, |_| {}).unwrap();
    assert!(repaired.iterations > 0);
    let x = repaired.motion.to_vector();
    for (i, v) in x.iter().enumerate() {
        assert!(
            *v >= problem.lower[i] && *v <= problem.upper[i],
            "x[{i}] = {v} outside [{}, {}]",
            problem.lower[i],
            problem.upper[i]
        );
    }
    for k in 0..m {
        assert!(x[hip + k].to_degrees() >= -30.0 - 1e-9);
        assert!((-80.0 - 1e-9..=25.0 + 1e-9).contains(&x[lumbar + k].to_degrees()));
    }
}

/// `solver.planted_tolerance` reaches the problem, is written only when it differs from the
/// default, and changes K where a planted sole drifts: the gait sketch's stance sole drifts by
/// millimetres, so with no tolerance its planted part of K is larger at every sample where it
/// is not zero, and with the default it is smaller than the whole drift would make it.
#[test]
fn the_planted_tolerance_is_a_solver_setting() {
    let project = Project::gait().unwrap();
    assert_eq!(project.solver.planted_tolerance, PLANTED_TOLERANCE);
    let text = serde_json::to_string(&project).unwrap();
    assert!(!text.contains("planted_tolerance"), "the default is not written");
    let mut strict = project.clone();
    strict.solver.planted_tolerance = 0.0;
    let text = serde_json::to_string(&strict).unwrap();
    assert!(
        text.contains("\"planted_tolerance\":0.0"),
        "a setting that differs is written"
    );
    let back: Project = serde_json::from_str(&text).unwrap();
    assert_eq!(back.solver.planted_tolerance, 0.0);
    let model = default_model();
    let (problem, motion) = project.to_problem(model.clone()).unwrap();
    let (strict_problem, _) = strict.to_problem(model).unwrap();
    assert_eq!(problem.body.planted_tolerance, PLANTED_TOLERANCE);
    assert_eq!(strict_problem.body.planted_tolerance, 0.0);
    let (loose, whole) = (evaluate(&problem, &motion), evaluate(&strict_problem, &motion));
    let w2 = problem.body.weight.powi(2);
    let mut drifting = 0;
    for ((l, w), r) in loose.samples.iter().zip(&whole.samples).zip(&whole.planted_residuals) {
        let drift: f64 = r.iter().map(|v| v * v).sum();
        assert!(
            (w.planted - w2 * drift).abs() <= 1e-9 * w.planted.max(1.0),
            "no tolerance: the whole drift"
        );
        assert!(l.planted <= w.planted);
        if drift > 0.0 && r.iter().any(|v| v.abs() > PLANTED_TOLERANCE) {
            drifting += 1;
            assert!(l.planted < w.planted && l.k < w.k);
        }
    }
    assert!(drifting > 0, "the sketch's sole drifts beyond the tolerance somewhere");
}

#[test]
fn model_paths_resolve_relative_to_the_project() {
    let dir = TempDir::new("model");
    std::fs::create_dir_all(dir.path("models")).unwrap();
    std::fs::write(dir.path("models/body.json"), DEFAULT_MODEL_JSON).unwrap();
    let mut project = Project::kick().unwrap();
    project.model = "models/body.json".into();
    let path = dir.path("p.sinew.json");
    project.save(&path).unwrap();
    let (loaded, model) = Project::load_with_model(&path).unwrap();
    assert_eq!(model.muscles.len(), default_model().muscles.len());
    // Moved to another directory, the reference still resolves.
    let mut moved = loaded.clone();
    std::fs::create_dir_all(dir.path("out")).unwrap();
    moved.rebase_model(&dir.0, &dir.path("out"));
    let out = dir.path("out/p.sinew.json");
    moved.save(&out).unwrap();
    Project::load(&out).unwrap();
    // A missing model is an error naming the field and the path.
    project.model = "models/none.osim".into();
    project.save(&path).unwrap();
    let err = Project::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("field `model`") && err.contains("none.osim") && err.contains("not found"),
        "{err}"
    );
    assert!(err.contains("p.sinew.json:"), "{err}");
}

#[test]
fn corrupt_json_names_file_and_line() {
    let cut = &KICK_JSON[..KICK_JSON.len() / 2];
    let err = load_text("cut.sinew.json", cut).unwrap_err();
    assert!(err.line.is_some(), "{err}");
    assert!(err.to_string().starts_with(&format!("{}:", err.source)), "{err}");
    assert!(err.to_string().contains("not valid JSON"), "{err}");
    let err = kick_error("\"dofs\": [", "\"dofs\": [,");
    assert_eq!(err.line, Some(kick_line("\"dofs\": [")), "{err}");
    let err = load_text("empty.sinew.json", "").unwrap_err();
    assert!(err.to_string().contains("not valid JSON"), "{err}");
    let binary = load_text("bin.sinew.json", "\u{0}\u{1}\u{2}garbage").unwrap_err();
    assert!(binary.to_string().contains("not valid JSON"), "{binary}");
}

#[test]
fn foreign_files_are_not_projects() {
    let err = load_text("model.sinew.json", DEFAULT_MODEL_JSON)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("not a Sinew project") && err.contains("Sinew model"),
        "{err}"
    );
    for text in ["[1, 2, 3]", "42", "{\"format\": \"other\"}", "{}"] {
        let err = load_text("x.sinew.json", text).unwrap_err().to_string();
        assert!(err.contains("not a Sinew project"), "{text}: {err}");
    }
    let err = kick_error("\"format_version\": 1", "\"format_version\": 7").to_string();
    assert!(err.contains("newer Sinew"), "{err}");
}

#[test]
fn schema_errors_name_the_field_and_line() {
    // Unknown field.
    let err = kick_error("\"description\"", "\"colour\": 3,\n  \"description\"");
    assert!(err.to_string().contains("unknown field `colour`"), "{err}");
    assert_eq!(err.line, Some(kick_line("\"description\"")), "{err}");
    // Wrong type, nested: the path is named.
    let err = kick_error("\"u\": 1.0", "\"u\": \"late\"");
    assert_eq!(err.field.as_deref(), Some("keyframes[1].u"), "{err}");
    assert_eq!(err.line, Some(kick_line("\"u\": 1.0")), "{err}");
    // A number JSON can't hold as f64.
    let err = kick_error("\"t_f\": 1.0", "\"t_f\": 1e999");
    assert!(err.to_string().contains("out of range"), "{err}");
    assert_eq!(err.line, Some(kick_line("\"t_f\": 1.0")), "{err}");
    // Missing field.
    let err = kick_error("\"contact\"", "\"contact_schedule\"");
    assert!(err.to_string().contains("contact"), "{err}");
    // A DOF given twice in an object.
    let err = kick_error("\"pelvis_list\": [", "\"pelvis_tilt\": [");
    assert!(err.to_string().contains("appears twice"), "{err}");
}

#[test]
fn inconsistent_projects_are_errors_with_lines() {
    // An unknown DOF name (renamed everywhere): the model check.
    let text = KICK_JSON.replace("\"knee_angle_r\"", "\"knee_angle_x\"");
    let err = load_text("bad.sinew.json", &text).unwrap_err();
    assert_eq!(err.field.as_deref(), Some("dofs[9]"), "{err}");
    assert!(err.to_string().contains("no coordinate 'knee_angle_x'"), "{err}");
    assert_eq!(err.line, Some(kick_line("\"knee_angle_r\",")), "{err}");
    // Renamed in the DOF list only: the keyframes name a DOF the project lacks.
    let err = kick_error("\"knee_angle_r\",", "\"knee_angle_x\",");
    assert_eq!(err.field.as_deref(), Some("keyframes[0].values.knee_angle_r"), "{err}");
    // An unknown DOF in a keyframe (the second one): its line.
    let second = KICK_JSON.match_indices("\"knee_angle_r\": ").nth(1).unwrap().0;
    let text = format!(
        "{}\"knee_angle_q\": {}",
        &KICK_JSON[..second],
        &KICK_JSON[second + 16..]
    );
    let err = load_text("bad.sinew.json", &text).unwrap_err();
    assert_eq!(err.field.as_deref(), Some("keyframes[1].values.knee_angle_q"), "{err}");
    assert_eq!(err.line, Some(KICK_JSON[..second].matches('\n').count() + 1), "{err}");
    // Wrong number of control points.
    let err = kick_error("\"control_points\": 6", "\"control_points\": 7");
    assert!(err.to_string().contains("control points"), "{err}");
    // A DOF without control points.
    let at = KICK_JSON.find("\"pelvis_list\": [").unwrap();
    let end = at + KICK_JSON[at..].find(']').unwrap() + 1;
    let text = format!("{}\"pelvis_lost\": [1]{}", &KICK_JSON[..at], &KICK_JSON[end..]);
    let err = load_text("bad.sinew.json", &text).unwrap_err().to_string();
    assert!(err.contains("spline.control.pelvis_lost"), "{err}");
    // Bad numbers and ranges.
    assert!(
        kick_error("\"t_f\": 1.0", "\"t_f\": 9.0")
            .to_string()
            .contains("t_f_range")
    );
    assert!(
        kick_error("\"t_f\": 1.0", "\"t_f\": -1.0")
            .to_string()
            .contains("positive")
    );
    assert!(
        kick_error("\"u\": 1.0", "\"u\": 1.5")
            .to_string()
            .contains("outside [0, 1]")
    );
    assert!(
        kick_error("\"u\": 1.0", "\"u\": 0.0")
            .to_string()
            .contains("two keyframes")
    );
    assert!(
        kick_error("\"n_samples\": 19", "\"n_samples\": 1")
            .to_string()
            .contains("solver.n_samples")
    );
    assert!(
        kick_error("\"epsilon\": 1.0", "\"epsilon\": 0.0")
            .to_string()
            .contains("solver.epsilon")
    );
    for bad in ["-0.001", "0.5"] {
        let err = kick_error(
            "\"epsilon\": 1.0",
            &format!("\"epsilon\": 1.0, \"planted_tolerance\": {bad}"),
        )
        .to_string();
        assert!(err.contains("solver.planted_tolerance"), "{err}");
    }
    assert!(
        kick_error("\"stance\": \"left\"", "\"stance\": \"hands\"")
            .to_string()
            .contains("stance")
    );
    assert!(kick_error("\"end\": 1.0", "\"end\": 0.5").to_string().contains("cover"));
    // Edits: an unknown target, a negative factor.
    let err = kick_error(
        "\"muscle_edits\": []",
        "\"muscle_edits\": [{\"target\": \"wings\", \"scale\": 0.5}]",
    );
    assert!(err.to_string().contains("no muscle or muscle group 'wings'"), "{err}");
    let err = kick_error(
        "\"muscle_edits\": []",
        "\"muscle_edits\": [{\"target\": \"vasti_r\", \"scale\": -1}]",
    );
    assert_eq!(err.field.as_deref(), Some("muscle_edits[0].scale"), "{err}");
    // Planted feet for the wrong number of phases.
    let err = kick_error("\"spline\"", "\"planted\": [],\n  \"spline\"");
    assert!(err.to_string().contains("contact phases"), "{err}");
}

#[test]
fn non_finite_values_are_never_saved() {
    let mut project = Project::kick().unwrap();
    project.spline.control.0[3].1[2] = f64::NAN;
    let dir = TempDir::new("nan");
    let path = dir.path("p.sinew.json");
    let err = project.save(&path).unwrap_err();
    assert!(
        err.contains("spline.control.pelvis_tx") && err.contains("finite"),
        "{err}"
    );
    assert!(!path.exists());
    assert!(project.to_problem(default_model()).is_err());
    let mut project = Project::kick().unwrap();
    project.keyframes[0].values.0[0].1 = f64::INFINITY;
    assert!(project.save(&path).unwrap_err().contains("keyframes[0].values"));
    let missing = load_text("none.sinew.json", "{}");
    assert!(missing.is_err());
    let err = Project::load(&dir.path("does-not-exist.sinew.json"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("cannot read"), "{err}");
}
