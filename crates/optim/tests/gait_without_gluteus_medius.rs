//! The paper's gait with the gluteus medius removed (§9.3, Figs. 12–14): the shipped half
//! cycle (right foot the stance leg) repaired intact, then retargeted to the body with
//! `glut_med_r` (the three gluteus medius parts of the right, stance, leg) at zero strength —
//! the intact result repaired again for the weakened body.
//!
//! What is true with this sketch and the repair as they are: the intact half cycle repairs to
//! max K ≤ ε (1.00 N²·m² in 187 iterations with its 21 samples); retargeted without the stance
//! leg's gluteus medius it repairs too (0.98 in 49 iterations), at a larger effort (eq 35: 6.96
//! against 5.76) — the hip's other abductors make up for it. The paper calls its disabled gait
//! "much more unstable"; Sinew's does not show that robustly: its ZMP stays as close to the sole
//! (0.4 mm outside at the worst sample against 1.1 mm intact) and its centre of mass sits on
//! average 2.7 mm nearer the stance foot. With the step QP of a2ef7fe (the same problem, another
//! solver path) the weakened repair stopped at max K 10.9 after 200 iterations instead (the
//! second alternative, infeasible with a larger best max K), with effort 6.10 against 4.73: the
//! effort's rise holds on both paths. The test asserts the first alternative, feasible with a
//! larger effort, and the intact gait's feasibility.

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
fn without_the_stance_gluteus_medius_the_gait_costs_more_effort() {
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
    // The first of the two alternatives: feasible, at a larger effort.
    assert!(
        weak.result.feasible,
        "without glut_med_r: max K {} → {}",
        weak.result.initial_max_k, weak.result.final_max_k
    );
    // The abduction torque the stance hip needs falls on its remaining abductors.
    assert!(
        weak.effort > 1.1 * intact.effort,
        "effort {} without glut_med_r vs {} intact",
        weak.effort,
        intact.effort
    );
}
