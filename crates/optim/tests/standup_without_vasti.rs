//! The paper's stand-up with the right vasti removed (§9.2, Fig. 10b): the shipped stand-up,
//! repaired intact and with `vasti_r` (vastus medialis, intermedius and lateralis of the right
//! leg) at zero strength. Both repair to max K ≤ ε; without the right knee's main extensors the
//! body carries more of its weight on the left foot: its centre of mass goes towards the left
//! foot (−z) compared with the intact stand-up — 62 mm at the most instead of 18 mm, 9.8 mm
//! instead of 3.6 mm on average — and its pelvis by 1.8 mm on average (the trunk does most of
//! the leaning).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sinew_core::default_model::default_model;
use sinew_optim::feasibility::Evaluation;
use sinew_optim::project::{MuscleEditSpec, Project};
use sinew_optim::repair::{RepairResult, repair};
use sinew_optim::sample::SampleWorkspace;

/// A repaired stand-up's lateral figures (m, +z towards the right foot).
struct Outcome {
    result: RepairResult,
    /// Mean lateral position of the centre of mass over the samples.
    mean_com_z: f64,
    /// Its leftmost position.
    min_com_z: f64,
    /// Mean lateral position of the pelvis (pelvis_tz) over the samples.
    mean_pelvis_z: f64,
    /// The largest force of a right vastus in the crouch, the first sample (N).
    max_vasti_r_force: f64,
}

fn repaired(project: &Project) -> Outcome {
    let model = default_model();
    let (problem, motion) = project.to_problem(model.clone()).unwrap();
    let settings = project.repair_settings();
    let result = repair(&problem, &motion, &settings, Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut scratch = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem
        .evaluate(&result.motion, &mut ws, &mut scratch, false, &mut eval)
        .unwrap();
    let n = eval.samples.len() as f64;
    let mean_com_z = eval.samples.iter().map(|s| s.com.z).sum::<f64>() / n;
    let min_com_z = eval.samples.iter().map(|s| s.com.z).fold(f64::INFINITY, f64::min);
    let tz = model.coordinate_index("pelvis_tz").unwrap();
    let d = problem.dofs.iter().position(|&c| c == tz).unwrap();
    let basis = sinew_optim::bspline::CubicBasis::new(result.motion.control_points).unwrap();
    let nd = problem.dofs.len();
    let (mut q, mut qd, mut qdd) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
    let mut pelvis = 0.0;
    for i in 0..problem.n_samples {
        result
            .motion
            .evaluate(&basis, problem.sample_u(i), &mut q, &mut qd, &mut qdd);
        pelvis += q[d];
    }
    // The right vasti's forces in the crouch (the first sample, static, in a fresh workspace).
    let mut first = SampleWorkspace::new(&problem.body);
    problem.sample_k(&result.motion, 0, &mut first).unwrap();
    let vasti = model.group("vasti_r").unwrap();
    let max_vasti_r_force = vasti.muscles.iter().map(|&m| first.forces[m].abs()).fold(0.0, f64::max);
    Outcome {
        result,
        mean_com_z,
        min_com_z,
        mean_pelvis_z: pelvis / problem.n_samples as f64,
        max_vasti_r_force,
    }
}

#[test]
fn without_the_right_vasti_the_stand_up_leans_on_the_left_foot() {
    let intact_project = Project::standup().unwrap();
    let mut weak_project = intact_project.clone();
    weak_project.muscle_edits.push(MuscleEditSpec {
        target: "vasti_r".into(),
        scale: 0.0,
    });
    let intact = repaired(&intact_project);
    let weak = repaired(&weak_project);
    for (name, o) in [("intact", &intact), ("without vasti_r", &weak)] {
        eprintln!(
            "stand-up {name}: max K {:.1} → {:.4} in {} iterations ({:.2} s, {}); COM z mean {:+.1} mm, \
             leftmost {:+.1} mm; mean pelvis z {:+.1} mm; right vasti force {:.1} N",
            o.result.initial_max_k,
            o.result.final_max_k,
            o.result.iterations,
            o.result.wall_seconds,
            o.result.termination,
            1e3 * o.mean_com_z,
            1e3 * o.min_com_z,
            1e3 * o.mean_pelvis_z,
            o.max_vasti_r_force
        );
    }
    let eps = intact_project.solver.epsilon;
    assert!(
        intact.result.initial_max_k > 10.0 * eps,
        "the sketch must need repairing"
    );
    assert!(intact.result.feasible && intact.result.final_max_k <= eps);
    assert!(weak.result.feasible && weak.result.final_max_k <= eps);
    assert!(
        intact.max_vasti_r_force > 100.0,
        "the crouch needs the vasti: {} N",
        intact.max_vasti_r_force
    );
    assert_eq!(weak.max_vasti_r_force, 0.0, "removed muscles exert no force");
    // The intact stand-up (a symmetric sketch) stays near the middle between the feet (the hip
    // joints are 8.4 cm to either side): within 2.5 cm. Not exactly in the middle — the repair finds
    // a feasible motion near the sketch, not a unique one, and its lateral drift has been 1 to
    // 16 mm as the solver's rounding changed — while the weakened body's lean below is several
    // times larger.
    assert!(
        intact.mean_com_z.abs() < 0.025,
        "intact mean COM z {}",
        intact.mean_com_z
    );
    // Without the right vasti the body leans over the left foot (−z) on its way up — by several
    // centimetres at the most (paper Fig. 10b) — and on average over the motion.
    let peak_shift = weak.min_com_z - intact.min_com_z;
    assert!(
        peak_shift < -0.02,
        "leftmost COM {} m vs {} m intact",
        weak.min_com_z,
        intact.min_com_z
    );
    let mean_shift = weak.mean_com_z - intact.mean_com_z;
    assert!(
        mean_shift < -0.003,
        "mean COM shift {mean_shift} m is not towards the left foot"
    );
    // The pelvis itself moves less than the centre of mass (the trunk leans over the left leg
    // too), but the same way.
    assert!(
        weak.mean_pelvis_z < intact.mean_pelvis_z - 0.001,
        "mean pelvis z {} vs {} intact",
        weak.mean_pelvis_z,
        intact.mean_pelvis_z
    );
}
