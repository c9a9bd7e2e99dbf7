//! Spacetime objectives' gradients against finite differences, and the paper's kick retargeted
//! to kick higher (eq 39) while staying feasible.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sinew_core::default_model::default_model;
use sinew_muscle::edits::MuscleEdits;
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::kick::{kick_dofs, kick_motion, kick_schedule};
use sinew_optim::objective::{BodyPoint, Objective};
use sinew_optim::repair::{RepairSettings, repair};
use sinew_optim::sample::{BodySetup, SampleWorkspace};
use sinew_optim::spacetime::optimize;

fn kick_problem(n_s: usize) -> (FeasibilityProblem, sinew_optim::motion::SplineMotion) {
    let model = default_model();
    let motion = kick_motion(&model).unwrap();
    let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    (
        FeasibilityProblem::new(body, kick_dofs(&model), &motion, kick_schedule(), n_s, (0.3, 3.0)).unwrap(),
        motion,
    )
}

fn check_gradient(problem: &FeasibilityProblem, motion: &sinew_optim::motion::SplineMotion, objective: &Objective) {
    let mut ws = SampleWorkspace::new(&problem.body);
    let n = problem.n_variables();
    let mut g = vec![0.0; n];
    objective.evaluate(problem, motion, &mut ws, Some(&mut g)).unwrap();
    let scale = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(scale > 0.0);
    let x0 = motion.to_vector();
    for j in (0..n).step_by(5).chain([n - 1]) {
        let h = 1e-6;
        let mut at = |delta: f64| {
            let mut m = motion.clone();
            let mut x = x0.clone();
            x[j] += delta;
            m.set_from_vector(&x);
            objective.evaluate(problem, &m, &mut ws, None).unwrap()
        };
        let fd = (at(h) - at(-h)) / (2.0 * h);
        assert!(
            (g[j] - fd).abs() < 1e-5 * scale + 1e-5 * fd.abs(),
            "variable {j}: {} vs {fd}",
            g[j]
        );
    }
}

#[test]
fn closeness_and_height_gradients_match_finite_differences() {
    let (problem, motion) = kick_problem(12);
    let model = &problem.body.model;
    let mut reference = motion.clone();
    for (k, c) in reference.control.iter_mut().enumerate() {
        *c += 0.05 * (k as f64).sin();
    }
    let closeness = Objective::Closeness {
        reference,
        weights: (0..motion.dofs).map(|d| 1.0 + d as f64 * 0.1).collect(),
    };
    check_gradient(&problem, &motion, &closeness);
    let height = Objective::Height {
        point: BodyPoint::parse(model, "ankle_r").unwrap(),
    };
    check_gradient(&problem, &motion, &height);
    let sum = Objective::Sum(vec![(0.5, closeness), (2.0, height)]);
    check_gradient(&problem, &motion, &sum);
    assert!(BodyPoint::parse(model, "nowhere").is_err());
    assert!(BodyPoint::parse(model, "foot_r:0,0").is_err());
    assert!(BodyPoint::parse(model, "foot_r:0.1,0,0").is_ok());
}

#[test]
fn the_repaired_kick_kicks_higher_and_stays_feasible() {
    let (problem, motion) = kick_problem(10);
    let settings = RepairSettings::default();
    let repaired = repair(&problem, &motion, &settings, Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
    assert!(repaired.feasible, "repair: max K {}", repaired.final_max_k);
    let point = BodyPoint::parse(&problem.body.model, "ankle_r").unwrap();
    let objective = Objective::Height { point };
    let result = optimize(
        &problem,
        &repaired.motion,
        &objective,
        settings.epsilon,
        10,
        Arc::new(AtomicBool::new(false)),
    )
    .unwrap();
    eprintln!(
        "height objective {:.4} → {:.4} (−max ankle height, m) in {} iterations, t_f {:.3} → {:.3} s, max K {:.3}, {:.1} s",
        result.initial_objective,
        result.final_objective,
        result.iterations,
        repaired.motion.t_f,
        result.motion.t_f,
        result.final_max_k,
        result.wall_seconds
    );
    assert!(result.feasible, "max K {} > ε", result.final_max_k);
    assert!(
        result.final_objective < result.initial_objective - 0.005,
        "the ankle should go at least 5 mm higher"
    );
}
