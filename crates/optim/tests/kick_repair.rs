//! The paper's kick (§9.1): the sketched motion is infeasible; feasibility repair drives
//! max K to ε, and the result stays feasible between the samples.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sinew_core::default_model::default_model;
use sinew_muscle::edits::MuscleEdits;
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::kick::{kick_dofs, kick_motion, kick_schedule};
use sinew_optim::repair::{RepairSettings, repair};
use sinew_optim::sample::BodySetup;

#[test]
fn the_kick_repairs_to_epsilon() {
    let model = default_model();
    let motion = kick_motion(&model).unwrap();
    let n_s: usize = std::env::var("SINEW_KICK_SAMPLES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(sinew_optim::project::KICK_SAMPLES);
    let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    let problem = FeasibilityProblem::new(body, kick_dofs(&model), &motion, kick_schedule(), n_s, (0.3, 3.0)).unwrap();
    let settings = RepairSettings::default();
    let t0 = std::time::Instant::now();
    let result = repair(
        &problem,
        &motion,
        &settings,
        Arc::new(AtomicBool::new(false)),
        move |p| {
            eprintln!(
                "iteration {:3}  max K {:12.4}  {:6.2} s",
                p.iteration,
                p.max_k,
                t0.elapsed().as_secs_f64()
            );
        },
    )
    .unwrap();
    eprintln!(
        "kick: max K {:.1} → {:.4} in {} iterations ({:.1} s, {}), t_f {:.3} s",
        result.initial_max_k,
        result.final_max_k,
        result.iterations,
        result.wall_seconds,
        result.termination,
        result.motion.t_f
    );
    assert!(
        result.initial_max_k > 100.0 * settings.epsilon,
        "the sketch must be clearly infeasible"
    );
    assert!(result.feasible, "max K {} > ε {}", result.final_max_k, settings.epsilon);
    assert!(result.per_sample_k.iter().all(|k| *k <= settings.epsilon));
    // Feasible between the samples too: 4× denser sampling stays within 10 ε.
    let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    let dense =
        FeasibilityProblem::new(body, kick_dofs(&model), &motion, kick_schedule(), 4 * n_s, (0.3, 3.0)).unwrap();
    let eval = dense.evaluate_once(&result.motion).unwrap();
    eprintln!("4× denser samples: max K {:.3}", eval.max_k());
    assert!(
        eval.max_k() <= 10.0 * settings.epsilon,
        "between samples max K {}",
        eval.max_k()
    );
}

/// A request no motion can meet: the kick's final posture (right hip greatly flexed, knee
/// straight, on the left foot) held for the whole motion — every moved coordinate kept within
/// ±0.001 of it, so the body can neither lower the leg nor swing or bob so that the samples
/// catch it falling — by muscles at 2 % of their strength. Holding the leg out takes tens of
/// N·m at the hip, far beyond the weakened flexors, so K stays in the hundreds at least; the
/// repair must stop by itself (at a local minimum of max K, stalled or out of line searches,
/// well before its iteration limit), say it is infeasible and keep its best motion.
#[test]
fn a_held_posture_beyond_the_muscles_stops_as_infeasible() {
    let mut model = default_model();
    let sketch = kick_motion(&model).unwrap();
    let dofs = kick_dofs(&model);
    let basis = sinew_optim::bspline::CubicBasis::new(sketch.control_points).unwrap();
    let n = dofs.len();
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    sketch.evaluate(&basis, 1.0, &mut q, &mut qd, &mut qdd);
    for (&c, &v) in dofs.iter().zip(&q) {
        model.coordinates[c].range = [v - 1e-3, v + 1e-3];
    }
    let hip = model.coordinate_index("hip_flexion_r").unwrap();
    assert!(model.coordinates[hip].range[0] > 1.0, "the held leg is up");
    let motion = kick_motion(&model).unwrap();
    let mut edits = MuscleEdits::for_model(&model);
    for m in 0..model.muscles.len() {
        edits.scale(m, 0.02).unwrap();
    }
    let body = BodySetup::new(model.clone(), edits).unwrap();
    let problem = FeasibilityProblem::new(body, dofs, &motion, kick_schedule(), 8, (0.3, 3.0)).unwrap();
    let settings = RepairSettings::default();
    let result = repair(&problem, &motion, &settings, Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
    eprintln!(
        "held leg: max K {:.1} → {:.1} in {} iterations ({})",
        result.initial_max_k, result.final_max_k, result.iterations, result.termination
    );
    assert!(!result.feasible);
    assert!(result.final_max_k > 100.0 * settings.epsilon, "{}", result.final_max_k);
    assert!(result.final_max_k <= result.initial_max_k, "the best motion is kept");
    assert!(
        result.iterations < settings.max_iterations,
        "it must stop by itself, not at the iteration limit: {}",
        result.termination
    );
    assert!(
        ["stalled", "line search", "local minimum"]
            .iter()
            .any(|r| result.termination.contains(r)),
        "{}",
        result.termination
    );
    assert_eq!(result.per_sample_k.len(), 8);
}
