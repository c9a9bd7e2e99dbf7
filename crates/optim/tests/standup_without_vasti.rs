//! The paper's stand-up with the right vasti removed (§9.2, Fig. 10b): the shipped stand-up
//! repaired intact, then retargeted to the body with `vasti_r` (vastus medialis, intermedius
//! and lateralis of the right leg) at zero strength — the intact result repaired again for the
//! weakened body. Both reach max K ≤ ε, and stay within 10 ε at 4× denser samples; the right
//! vasti carry no force; the weakened stand-up costs more effort (eq 35: the remaining muscles
//! work nearer their limits); and at its leftmost the centre of mass sits further towards the
//! left foot (−z) than in the intact stand-up (the figures are printed).
//!
//! Why retargetting, not a second repair from the sketch: the repair finds *a* feasible motion
//! near its start, not a unique one, and from the symmetric sketch its lateral drift moved with
//! the sampling and the planted-foot tolerance. Why only the leftmost centre of mass among the
//! lateral figures: the means are path-dependent too. With the step QP of a2ef7fe (faer, ties as
//! equality rows) the weakened stand-up's mean COM z was 2.7 mm left of the intact one's and its
//! mean pelvis z 2.7 mm left; with the same problem solved along a different path (the tied
//! variables eliminated, QDLDL) they are 2.3 and 2.2 mm *right* of it, while the leftmost COM
//! moved left in both (−7.1 and −5.3 mm) and the effort rose in both (7.21 vs 4.79, 6.69 vs
//! 4.66).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sinew_core::default_model::default_model;
use sinew_optim::motion::SplineMotion;
use sinew_optim::objective::Objective;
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
    /// The largest force of a right vastus over the motion (N; each sample solved static, in a
    /// fresh workspace).
    max_vasti_r_force: f64,
    /// max K of the repaired motion at 4× denser samples (3 more between each two).
    dense_max_k: f64,
    /// ∫ Σ (f/f^max)² dt (eq 35) of the repaired motion.
    effort: f64,
}

/// `project` repaired from `start` (its own sketch when `None`).
fn repaired(project: &Project, start: Option<&SplineMotion>) -> Outcome {
    let model = default_model();
    let (problem, sketch) = project.to_problem(model.clone()).unwrap();
    let motion = start.unwrap_or(&sketch);
    let settings = project.repair_settings();
    let result = repair(&problem, motion, &settings, Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
    let eval = problem.evaluate_once(&result.motion).unwrap();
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
    let vasti = model.group("vasti_r").unwrap();
    let mut max_vasti_r_force = 0.0f64;
    for i in 0..problem.n_samples {
        let mut fresh = SampleWorkspace::new(&problem.body);
        problem.sample_k(&result.motion, i, &mut fresh).unwrap();
        max_vasti_r_force = vasti
            .muscles
            .iter()
            .map(|&m| fresh.forces[m].abs())
            .fold(max_vasti_r_force, f64::max);
    }
    let mut dense_project = project.clone();
    dense_project.solver.n_samples = 4 * (problem.n_samples - 1) + 1;
    let (dense, _) = dense_project.to_problem(model.clone()).unwrap();
    assert_eq!(dense.n_samples, dense_project.solver.n_samples);
    let dense_eval = dense.evaluate_once(&result.motion).unwrap();
    let effort = Objective::Effort
        .evaluate(&problem, &result.motion, &mut SampleWorkspace::new(&problem.body), None)
        .unwrap();
    Outcome {
        effort,
        dense_max_k: dense_eval.max_k(),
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
    let intact = repaired(&intact_project, None);
    // Physiological retargetting: the intact stand-up, repaired for the weakened body.
    let weak = repaired(&weak_project, Some(&intact.result.motion));
    for (name, o) in [("intact", &intact), ("without vasti_r", &weak)] {
        eprintln!(
            "stand-up {name}: max K {:.1} → {:.4} in {} iterations ({:.2} s, {}); COM z mean {:+.1} mm, \
             leftmost {:+.1} mm; mean pelvis z {:+.1} mm; right vasti force {:.1} N at the most; \
             max K at 4× denser samples {:.3}; effort {:.3}",
            o.result.initial_max_k,
            o.result.final_max_k,
            o.result.iterations,
            o.result.wall_seconds,
            o.result.termination,
            1e3 * o.mean_com_z,
            1e3 * o.min_com_z,
            1e3 * o.mean_pelvis_z,
            o.max_vasti_r_force,
            o.dense_max_k,
            o.effort
        );
    }
    let eps = intact_project.solver.epsilon;
    assert!(
        intact.result.initial_max_k > 10.0 * eps,
        "the sketch must need repairing"
    );
    assert!(intact.result.feasible && intact.result.final_max_k <= eps);
    assert!(weak.result.feasible && weak.result.final_max_k <= eps);
    // Feasible between the samples too (they include the spline's knots, where q̈ has its kinks).
    for (name, o) in [("intact", &intact), ("without vasti_r", &weak)] {
        assert!(
            o.dense_max_k <= 10.0 * eps,
            "{name}: max K {} at 4× denser samples",
            o.dense_max_k
        );
    }
    assert!(
        intact.max_vasti_r_force > 100.0,
        "standing up needs the right vasti: {} N",
        intact.max_vasti_r_force
    );
    assert_eq!(weak.max_vasti_r_force, 0.0, "removed muscles exert no force");
    // The same stand-up with the knee's main extensors gone asks more of the muscles left.
    assert!(
        weak.effort > 1.2 * intact.effort,
        "effort {} without vasti_r vs {} intact",
        weak.effort,
        intact.effort
    );
    // Without the right vasti the body leans towards the left foot (paper §9.2, Fig. 10b): the
    // centre of mass at its leftmost is further left than in the intact stand-up.
    let leftmost_shift = weak.min_com_z - intact.min_com_z;
    assert!(
        leftmost_shift < -0.003,
        "the leftmost COM moved {leftmost_shift} m, not towards the left foot"
    );
}
