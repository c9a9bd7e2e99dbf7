//! The fatigue factor f^N in the feasibility problem (eq 21 through `BodySetup::fatigue`): a
//! factor of 1 changes nothing (bit for bit), factors below 1 lower f^max of exactly those
//! muscles (f^min stays: fatigue acts on f^ce only) and raise K of a demanding pose; the
//! activations of `solved_activations` reproduce the solved forces through the Hill
//! equilibrium of the fatigued body; a repetition advances the fatigue state over exactly t_f.

use sinew_core::default_model::default_model;
use sinew_muscle::edits::MuscleEdits;
use sinew_muscle::fatigue::{FatigueModel, MuscleFatigue, PhFatigue};
use sinew_muscle::musculotendon::Velocity;
use sinew_optim::fatigue_retarget::{SolvedActivations, advance_over_motion, solved_activations};
use sinew_optim::feasibility::{Evaluation, FeasibilityProblem};
use sinew_optim::kick::{kick_dofs, kick_motion, kick_schedule};
use sinew_optim::motion::SplineMotion;
use sinew_optim::sample::{BodySetup, SampleWorkspace, accept_sample};

fn kick_problem(n_s: usize) -> (FeasibilityProblem, SplineMotion) {
    let model = default_model();
    let motion = kick_motion(&model).unwrap();
    let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    (
        FeasibilityProblem::new(body, kick_dofs(&model), &motion, kick_schedule(), n_s, (0.3, 3.0)).unwrap(),
        motion,
    )
}

fn per_sample_k(problem: &FeasibilityProblem, motion: &SplineMotion, ws: &mut SampleWorkspace) -> Vec<f64> {
    let mut scratch = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem.evaluate(motion, ws, &mut scratch, false, &mut eval).unwrap();
    eval.samples.iter().map(|s| s.k).collect()
}

fn hip_flexors(problem: &FeasibilityProblem) -> Vec<usize> {
    problem.body.model.group("R_hip_flex").unwrap().muscles.clone()
}

#[test]
fn a_factor_of_one_changes_nothing() {
    let (mut problem, motion) = kick_problem(8);
    let n = problem.body.hill.len();
    let mut ws = SampleWorkspace::new(&problem.body);
    let fresh = per_sample_k(&problem, &motion, &mut ws);
    // Explicit ones, on the same workspace after a fatigued evaluation: the factors are taken
    // from the body at every sample, nothing of the fatigued pass lingers.
    for &m in &hip_flexors(&problem) {
        problem.body.fatigue[m] = 0.4;
    }
    let tired = per_sample_k(&problem, &motion, &mut ws);
    assert_ne!(tired, fresh, "fatigue had no effect at all");
    problem.body.fatigue = vec![1.0; n];
    let again = per_sample_k(&problem, &motion, &mut ws);
    assert_eq!(
        again.iter().map(|k| k.to_bits()).collect::<Vec<_>>(),
        fresh.iter().map(|k| k.to_bits()).collect::<Vec<_>>()
    );
    // And a second body built from scratch with the ones set by hand.
    let (mut other, _) = kick_problem(8);
    other.body.fatigue = vec![1.0; n];
    let mut ws2 = SampleWorkspace::new(&other.body);
    let separate = per_sample_k(&other, &motion, &mut ws2);
    assert_eq!(
        separate.iter().map(|k| k.to_bits()).collect::<Vec<_>>(),
        fresh.iter().map(|k| k.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn fatigued_hip_flexors_lose_f_max_and_the_raised_leg_becomes_harder() {
    let (mut problem, motion) = kick_problem(8);
    let last = problem.n_samples - 1;
    let flexors = hip_flexors(&problem);
    // The last sample alone (static limits): the right hip flexed 85°, the knee straight.
    let mut ws = SampleWorkspace::new(&problem.body);
    ws.limits.reset();
    let fresh = problem.sample_k(&motion, last, &mut ws).unwrap();
    let (fresh_min, fresh_max) = (ws.limits.min.clone(), ws.limits.max.clone());
    for &m in &flexors {
        problem.body.fatigue[m] = 0.3;
    }
    ws.limits.reset();
    let tired = problem.sample_k(&motion, last, &mut ws).unwrap();
    for m in 0..problem.body.hill.len() {
        assert_eq!(
            ws.limits.min[m].to_bits(),
            fresh_min[m].to_bits(),
            "f^min of {} changed",
            problem.body.model.muscles[m].name
        );
        if flexors.contains(&m) {
            // f^max − f^min is the active part, scaled by f^N = 0.3 up to the fibre's new
            // equilibrium: clearly lower, still above f^min.
            let (lo, hi, t) = (fresh_min[m], fresh_max[m], ws.limits.max[m]);
            assert!(
                t < hi - 0.5 * (hi - lo) && t >= lo,
                "{}: f^max {hi} → {t} (f^min {lo})",
                problem.body.model.muscles[m].name
            );
        } else {
            assert_eq!(ws.limits.max[m].to_bits(), fresh_max[m].to_bits());
        }
    }
    eprintln!(
        "last kick sample: |τ_ext|² {:.3} → {:.3} N²m², K {:.3} → {:.3} with the right hip flexors at f^N = 0.3",
        fresh.tau_ext_squared, tired.tau_ext_squared, fresh.k, tired.k
    );
    // Holding the leg up needs the flexors: what they can no longer give is external torque.
    assert!(
        tired.tau_ext_squared > fresh.tau_ext_squared + 100.0,
        "|τ_ext|² {} → {}",
        fresh.tau_ext_squared,
        tired.tau_ext_squared
    );
    assert!(tired.k > fresh.k + 100.0);
}

#[test]
fn solved_activations_reproduce_the_forces_of_the_fatigued_body() {
    let (mut problem, motion) = kick_problem(8);
    for &m in &hip_flexors(&problem) {
        problem.body.fatigue[m] = 0.7;
    }
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut pass = SolvedActivations::default();
    solved_activations(&problem, &motion, &mut ws, &mut pass).unwrap();
    // The same K as the problem's own pass.
    let k = per_sample_k(&problem, &motion, &mut ws);
    assert_eq!(pass.k, k);
    // Replay the pass and push each activation back through eq 6.
    let dt = motion.t_f / (problem.n_samples - 1) as f64;
    let mut replay = SampleWorkspace::new(&problem.body);
    replay.limits.reset();
    let (mut checked, mut saturated) = (0, 0);
    for i in 0..problem.n_samples {
        problem.sample_k(&motion, i, &mut replay).unwrap();
        for m in 0..problem.body.hill.len() {
            let a = pass.activations[i][m];
            assert!((0.0..=1.0).contains(&a), "sample {i} muscle {m}: a = {a}");
            let velocity = if i > 0 {
                Velocity::FiniteDifference {
                    previous_fiber_length: replay.limits.previous_fiber_length[m],
                    dt,
                }
            } else {
                Velocity::Static
            };
            let mt = &problem.body.hill.muscles[m];
            let state = mt
                .equilibrium(replay.geometry.lengths[m], a, velocity, problem.body.fatigue[m])
                .unwrap();
            let f = replay.forces[m];
            if a > 1e-6 && a < 1.0 - 1e-6 {
                assert!(
                    (state.tendon_force - f).abs() <= 1e-6 * mt.max_isometric_force + 1e-9 * f.abs(),
                    "sample {i} {}: a = {a} gives {} N, solved {f} N",
                    mt.name,
                    state.tendon_force
                );
                checked += 1;
            } else if a >= 1.0 - 1e-6 {
                // At the top the force is f^max (the fatigued one).
                assert!(
                    (f - replay.limits.max[m]).abs() <= 1e-3 * mt.max_isometric_force,
                    "{}",
                    mt.name
                );
                saturated += 1;
            }
        }
        accept_sample(&problem.body, &mut replay).unwrap();
    }
    eprintln!("{checked} interior activations checked, {saturated} at 1");
    assert!(checked > 50, "too few active muscles to check: {checked}");
}

#[test]
fn a_repetition_lasts_t_f() {
    let model = PhFatigue::default();
    let t_f = 0.8;
    let n = 11;
    // Constant activation above the threshold: the pieces add up to one advance over t_f.
    let activations = vec![vec![0.9, 0.2]; n];
    let mut pieces = MuscleFatigue::new(model, 2);
    advance_over_motion(&mut pieces, &activations, t_f);
    let mut whole = MuscleFatigue::new(model, 2);
    whole.advance(&[0.9, 0.2], t_f);
    let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
    pieces.write_factors(&mut a);
    whole.write_factors(&mut b);
    assert!(a[0] < 1.0, "a hard-working muscle tires: {a:?}");
    assert_eq!(a[1], 1.0, "a muscle below the threshold stays rested");
    assert!((a[0] - b[0]).abs() < 1e-12, "{a:?} vs {b:?}");
    assert!((pieces.states[0].ph - whole.states[0].ph).abs() < 1e-12);
    // Twice the time tires more.
    let mut longer = MuscleFatigue::new(model, 2);
    advance_over_motion(&mut longer, &activations, 2.0 * t_f);
    assert!(model.factor(&longer.states[0]) < a[0]);
}
