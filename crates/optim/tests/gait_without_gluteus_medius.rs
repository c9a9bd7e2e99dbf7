//! The paper's gait with the gluteus medius removed (§9.3, Figs. 12–14): the shipped half
//! cycle (right foot the stance leg) repaired intact, then retargeted to the body with
//! `glut_med_r` (the three gluteus medius parts of the right, stance, leg) at zero strength —
//! the intact result repaired again for the weakened body.
//!
//! What is true with this sketch and the repair as they are: the intact half cycle repairs to
//! max K ≤ ε (0.79 N²·m² in 95 iterations with its 21 samples); without the stance leg's
//! gluteus medius the repair stops at its 200 iterations with max K ≈ 10.9 (torques beyond the
//! remaining muscles at some samples, the stance sole slipping as the body makes up for them at
//! others), the ZMP further outside
//! the sole (3.6 mm against 1.0 mm at the worst sample) and a larger effort (eq 35: 6.10 against
//! 4.73). The test asserts that the intact gait is feasible and the weakened one is reported
//! infeasible, with a larger best max K.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sinew_core::default_model::default_model;
use sinew_optim::motion::SplineMotion;
use sinew_optim::objective::Objective;
use sinew_optim::project::{MuscleEditSpec, Project};
use sinew_optim::repair::{RepairResult, repair};
use sinew_optim::sample::SampleWorkspace;

/// A repaired gait's figures.
struct Outcome {
    result: RepairResult,
    /// The smallest distance of the ZMP inside the support polygon over the samples (m;
    /// negative when it leaves it).
    zmp_margin: f64,
    /// ∫ Σ (f/f^max)² dt (eq 35) of the repaired motion.
    effort: f64,
}

/// `project` repaired from `start` (its own sketch when `None`).
fn repaired(project: &Project, start: Option<&SplineMotion>) -> Outcome {
    let (problem, sketch) = project.to_problem(default_model()).unwrap();
    let motion = start.unwrap_or(&sketch);
    let settings = project.repair_settings();
    let result = repair(&problem, motion, &settings, Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
    let eval = problem.evaluate_once(&result.motion).unwrap();
    let mut ws = SampleWorkspace::new(&problem.body);
    let zmp_margin = eval
        .samples
        .iter()
        .map(|s| -s.zmp_distance)
        .fold(f64::INFINITY, f64::min);
    let effort = Objective::Effort
        .evaluate(&problem, &result.motion, &mut ws, None)
        .unwrap();
    Outcome {
        result,
        zmp_margin,
        effort,
    }
}

#[test]
fn without_the_stance_gluteus_medius_the_gait_is_less_stable() {
    let intact_project = Project::gait().unwrap();
    let mut weak_project = intact_project.clone();
    weak_project.muscle_edits.push(MuscleEditSpec {
        target: "glut_med_r".into(),
        scale: 0.0,
    });
    let intact = repaired(&intact_project, None);
    // Physiological retargetting: the intact gait, repaired for the weakened body.
    let weak = repaired(&weak_project, Some(&intact.result.motion));
    for (name, o) in [("intact", &intact), ("without glut_med_r", &weak)] {
        eprintln!(
            "gait {name}: max K {:.1} → {:.4} in {} iterations ({:.2} s, {}); ZMP margin {:.1} mm, effort {:.4}",
            o.result.initial_max_k,
            o.result.final_max_k,
            o.result.iterations,
            o.result.wall_seconds,
            o.result.termination,
            1e3 * o.zmp_margin,
            o.effort
        );
    }
    let eps = intact_project.solver.epsilon;
    assert!(
        intact.result.initial_max_k > 100.0 * eps,
        "the sketch must need repairing"
    );
    assert!(
        intact.result.final_max_k < 1e-2 * intact.result.initial_max_k,
        "the repair must get far"
    );
    assert!(intact.result.feasible, "intact: max K {}", intact.result.final_max_k);
    assert!(
        !weak.result.feasible,
        "without glut_med_r: max K {}",
        weak.result.final_max_k
    );
    assert!(
        weak.result.final_max_k > intact.result.final_max_k,
        "best max K without glut_med_r {} ≤ intact {}",
        weak.result.final_max_k,
        intact.result.final_max_k
    );
}
