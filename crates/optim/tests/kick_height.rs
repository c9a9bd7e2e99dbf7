//! The paper's kick (§9.1, Fig. 7 and 8), end to end: the shipped two-keyframe sketch is repaired,
//! then optimized for the greatest height of the right ankle (eq 39) with every Kᵢ ≤ ε, as
//! `sinew optimize --objective height:ankle_r` does. Asserted, as the paper reports: the result
//! is feasible; it is faster than the sketch's 1 s (the paper: 0.78 s); the ankle goes well
//! higher; the ZMP stays inside the left sole at every sample (to the 1.4 mm that ε allows); the
//! kick starts at rest (the project's `at_rest`, kept by both solvers).
//!
//! Not asserted, so printed: the paper's posture at the highest point (less hip flexion and more
//! knee flexion than the sketch's) and the ankle coming down before the end. The optimizer runs
//! its 200 iterations, short of convergence, to a peak of 1.709 m, t_f 0.943 s, hip flexion
//! 85.0° → 107.4° (more, not less as in the paper), knee 0.0° → −0.8° (barely more flexed, as in
//! the paper) and the peak at the last sample: half the paper's posture. (Before each sample's
//! feasibility QP started from the working set of the sample before: 1.679 m, t_f 0.948 s, hip
//! 105.0°, knee +1.0°; before the step QPs' active-set method factored only its active rows:
//! 1.695 m, t_f 0.939 s, hip 108.3°, knee −5.1°. With Clarabel solving the
//! step QPs and the feasibility QPs to its tolerances: 1.601 m, t_f 0.807 s, hip 102.2°, knee
//! +6.9°; before the gradients carried the fibre lengths from sample to sample: 1.580 m, t_f
//! 0.964 s, hip 101.7°, knee +10.0°, the end of its range.)
//! The model has the paper's reason for it (`kick_final_posture.rs`: at the sketch's end the
//! stretched hamstrings leave the hip no flexion torque to hold the leg; a flexed knee restores
//! it), but the leg here is still rising at t_f, braked by the hamstrings, and nothing after t_f
//! asks it to stop.
//! Where it ends depends on the path of the unconverged optimizer: with the planted-foot rows
//! stricter than K (the tolerance alone, so that the repaired start was outside them) it reached
//! 1.386 m with the knee at +8.5°; with the planted-foot rows posed one dense row each
//! (same QP, other rounding) it reached 1.717 m with the knee 4.4° flexed; with the tied
//! variables as equality rows, 1.363 m (125 iterations, knee +5.0°); with the planted foot's
//! slip counted in K whole, 1.014 m (knee +3.8°); before the face cuts, 0.960 m (knee −0.2°).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sinew_core::default_model::default_model;
use sinew_dynamics::forward_kinematics::forward_kinematics_positions;
use sinew_optim::bspline::CubicBasis;
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::motion::SplineMotion;
use sinew_optim::objective::{BodyPoint, Objective};
use sinew_optim::project::Project;
use sinew_optim::repair::repair;
use sinew_optim::sample::SampleWorkspace;
use sinew_optim::spacetime::optimize;

/// At each sample: the ankle's height (m) and the right hip's and knee's angles (rad).
struct Pose {
    ankle_height: f64,
    hip_flexion: f64,
    /// knee_angle_r: negative in flexion.
    knee_angle: f64,
}

fn poses(problem: &FeasibilityProblem, motion: &SplineMotion, ankle: &BodyPoint) -> Vec<Pose> {
    let model = &problem.body.model;
    let dof = |name: &str| {
        let c = model.coordinate_index(name).unwrap();
        problem.dofs.iter().position(|&d| d == c).unwrap()
    };
    let (hip, knee) = (dof("hip_flexion_r"), dof("knee_angle_r"));
    let basis = CubicBasis::new(motion.control_points).unwrap();
    let nd = motion.dofs;
    let (mut mq, mut mqd, mut mqdd) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
    let mut q = model.default_coordinates();
    let mut ws = SampleWorkspace::new(&problem.body);
    (0..problem.n_samples)
        .map(|i| {
            motion.evaluate(&basis, problem.sample_u(i), &mut mq, &mut mqd, &mut mqdd);
            for (d, &c) in problem.dofs.iter().enumerate() {
                q[c] = mq[d];
            }
            forward_kinematics_positions(&problem.body.tree, &mut ws.dynamics, &q);
            Pose {
                ankle_height: ws.dynamics.point(ankle.body, ankle.location).y,
                hip_flexion: mq[hip],
                knee_angle: mq[knee],
            }
        })
        .collect()
}

fn highest(poses: &[Pose]) -> usize {
    (0..poses.len())
        .max_by(|&a, &b| poses[a].ankle_height.total_cmp(&poses[b].ankle_height))
        .unwrap()
}

#[test]
fn the_optimized_kick_is_feasible_faster_higher_and_balanced() {
    let project = Project::kick().unwrap();
    let (problem, sketch) = project.to_problem(default_model()).unwrap();
    let settings = project.repair_settings();
    let cancel = Arc::new(AtomicBool::new(false));
    let repaired = repair(&problem, &sketch, &settings, Arc::clone(&cancel), |_| {}).unwrap();
    assert!(repaired.feasible, "repair: max K {}", repaired.final_max_k);
    assert!(project.at_rest.start, "the shipped kick starts at rest");
    assert!(
        project.at_rest.holds(&repaired.motion, 1e-9),
        "the repair keeps the kick at rest at t = 0"
    );
    let ankle = BodyPoint::parse(&problem.body.model, "ankle_r").unwrap();
    let objective = Objective::Height { point: ankle.clone() };
    let result = optimize(
        &problem,
        &repaired.motion,
        &objective,
        settings.epsilon,
        project.solver.max_iterations,
        cancel,
    )
    .unwrap();
    let before = poses(&problem, &sketch, &ankle);
    let after = poses(&problem, &result.motion, &ankle);
    let (top_before, top_after) = (highest(&before), highest(&after));
    let deg = 180.0 / std::f64::consts::PI;
    eprintln!(
        "kick: ankle peak {:.3} m (sketch) → {:.3} m (optimized) in {} iterations ({:.1} s, {}); \
         t_f {:.3} → {:.3} s; at the peak hip flexion {:.1}° → {:.1}°, knee {:.1}° → {:.1}°; \
         last sample {:.3} m; max K {:.4}",
        before[top_before].ankle_height,
        after[top_after].ankle_height,
        result.iterations,
        result.wall_seconds,
        result.termination,
        sketch.t_f,
        result.motion.t_f,
        before[top_before].hip_flexion * deg,
        after[top_after].hip_flexion * deg,
        before[top_before].knee_angle * deg,
        after[top_after].knee_angle * deg,
        after.last().unwrap().ankle_height,
        result.final_max_k
    );
    assert!(result.feasible, "max K {} > ε", result.final_max_k);
    assert!(
        project.at_rest.holds(&result.motion, 1e-9),
        "the optimization keeps the kick at rest at t = 0"
    );
    let basis = CubicBasis::new(result.motion.control_points).unwrap();
    let nd = result.motion.dofs;
    let (mut q0, mut qd0, mut qdd0) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
    result.motion.evaluate(&basis, 0.0, &mut q0, &mut qd0, &mut qdd0);
    assert!(
        qd0.iter().all(|v| v.abs() < 1e-6),
        "every DOF's velocity at t = 0 is zero: {qd0:?}"
    );
    assert!(
        result.motion.t_f < 1.0,
        "t_f {} s: the optimized kick should be faster than the sketch's 1 s",
        result.motion.t_f
    );
    assert!(
        after[top_after].ankle_height > before[top_before].ankle_height + 0.1,
        "the optimized kick should reach at least 10 cm higher than the sketch"
    );
    // The ZMP inside the left sole (the support polygon) at every sample, to within the distance
    // that K ≤ ε allows: the balance term s is the weight's moment about the sole's edge, so s² ≤ ε
    // lets the ZMP out by at most √ε / W (1.4 mm for this body) where the vertical ground force
    // is the weight. The optimizer poses exactly that bound as a row per sample and meets its
    // rows to its tolerance: 0.1 % of it (1.4 µm) is allowed (the kick's last run: 0.03 %).
    let allowed = 1.001 * settings.epsilon.sqrt() / problem.body.weight;
    let eval = problem.evaluate_once(&result.motion).unwrap();
    for (i, s) in eval.samples.iter().enumerate() {
        assert!(s.zmp.is_some(), "sample {i}: no ZMP");
        assert!(
            s.zmp_distance <= allowed,
            "sample {i}: ZMP {} m outside the sole (allowed: {allowed} m)",
            s.zmp_distance
        );
    }
}
