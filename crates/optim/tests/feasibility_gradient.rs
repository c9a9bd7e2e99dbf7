//! ∇Kᵢ of the feasibility problem (envelope theorem on the QP, local support of the splines,
//! the history term that carries the fibre lengths from sample to sample) against finite
//! differences of every Kᵢ, the whole sequential pass re-evaluated (QPs included).

use sinew_core::default_model::default_model;
use sinew_muscle::edits::MuscleEdits;
use sinew_optim::feasibility::{Evaluation, FeasibilityProblem};
use sinew_optim::kick::{kick_dofs, kick_motion, kick_schedule};
use sinew_optim::motion::SplineMotion;
use sinew_optim::sample::{BodySetup, SampleWorkspace};

/// Every Kᵢ of `motion` with variable j moved by `delta`, the whole sequential pass (fibre
/// lengths carried from sample to sample, every QP solved) evaluated again.
fn whole_pass_k(problem: &FeasibilityProblem, motion: &SplineMotion, j: usize, delta: f64) -> Vec<f64> {
    let mut moved = motion.clone();
    let mut x = motion.to_vector();
    x[j] += delta;
    moved.set_from_vector(&x);
    let e = problem.evaluate_once(&moved).unwrap();
    e.samples.iter().map(|s| s.k).collect()
}

#[test]
fn sample_gradients_match_finite_differences_of_the_whole_pass() {
    let model = default_model();
    let motion = kick_motion(&model).unwrap();
    let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    let problem = FeasibilityProblem::new(body, kick_dofs(&model), &motion, kick_schedule(), 9, (0.3, 3.0)).unwrap();
    let eval = problem.evaluate_once_with_gradients(&motion).unwrap();
    assert!(eval.max_k() > 0.0, "the sketched kick is infeasible");
    let x0 = motion.to_vector();
    let n = x0.len();
    let ns = problem.n_samples;
    // Central differences of every Kᵢ, the whole sequential pass (fibre lengths carried from
    // sample to sample, every QP solved) re-evaluated for each variable.
    let h = 1e-6;
    let k_at = |j: usize, delta: f64| whole_pass_k(&problem, &motion, j, delta);
    let fd: Vec<Vec<f64>> = (0..n)
        .map(|j| {
            let (plus, minus) = (k_at(j, h), k_at(j, -h));
            plus.iter().zip(&minus).map(|(a, b)| (a - b) / (2.0 * h)).collect()
        })
        .collect();
    let m = problem.control_points;
    let first_sample_touched = |j: usize| {
        // Control point c of a DOF touches u in [(c − 3)/(m − 3), (c + 1)/(m − 3)].
        let cp = (j % m) as f64;
        (0..ns)
            .find(|&i| problem.sample_u(i) * (m - 3) as f64 > cp - 3.0)
            .unwrap_or(ns)
    };
    let mut worst: f64 = 0.0;
    for (i, g) in eval.gradients.iter().enumerate() {
        let scale = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(scale > 0.0, "sample {i}");
        for j in 0..n {
            let f = fd[j][i];
            let err = (g[j] - f).abs() / scale;
            worst = worst.max(err);
            // Causality: a control point that touches only later samples changes nothing here.
            if j < n - 1 && first_sample_touched(j) > i {
                assert_eq!(
                    g[j], 0.0,
                    "sample {i}, variable {j}: a later control point has a gradient"
                );
            }
        }
    }
    // 3.3e-4 measured; holding the previous fibre lengths fixed, as the gradients did before
    // their history term, the worst was 7.3e-3 (sample 8, a control point of the sample before).
    eprintln!("worst error {worst:.2e} of the largest entry");
    assert!(worst < 1e-3, "worst error {worst:.2e} of the largest entry");
}

#[test]
fn gradients_are_bit_identical_whatever_the_thread_count() {
    let model = default_model();
    let motion = kick_motion(&model).unwrap();
    let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    let problem = FeasibilityProblem::new(body, kick_dofs(&model), &motion, kick_schedule(), 7, (0.3, 3.0)).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut ws = SampleWorkspace::new(&problem.body);
            let mut scratch = SampleWorkspace::new(&problem.body);
            let mut eval = Evaluation::default();
            problem
                .evaluate(&motion, &mut ws, &mut scratch, true, &mut eval)
                .unwrap();
            // Twice through the same workspaces: reuse changes nothing either.
            problem
                .evaluate(&motion, &mut ws, &mut scratch, true, &mut eval)
                .unwrap();
            (
                eval.samples.iter().map(|s| s.k.to_bits()).collect::<Vec<_>>(),
                eval.gradients.clone(),
            )
        })
    };
    let (k1, g1) = run(1);
    for threads in [2, 3] {
        let (k, g) = run(threads);
        assert_eq!(k1, k, "K with {threads} threads");
        for (a, b) in g1.iter().zip(&g) {
            assert!(
                a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "gradients with {threads} threads"
            );
        }
    }
}

#[test]
fn gradients_at_a_coordinates_range_end_are_taken_from_inside_it() {
    // gait2392's hamstrings and gracilis have conditional path points active up to exactly the
    // knee's extension limit (10°): past it their paths jump by ~3 mm, the semimembranosus'
    // passive force by ~200 N. With the right knee at that limit at every sample, a forward
    // difference in the knee sees the jump; ∇Kᵢ must be the derivative from inside the range,
    // here against a second-order backward difference of Kᵢ (the whole pass re-evaluated).
    let model = default_model();
    let mut motion = kick_motion(&model).unwrap();
    let dofs = kick_dofs(&model);
    let knee = model.coordinate_index("knee_angle_r").unwrap();
    let d = dofs.iter().position(|&c| c == knee).unwrap();
    let top = model.coordinates[knee].range[1];
    let m = motion.control_points;
    let mut x0 = motion.to_vector();
    x0[d * m..(d + 1) * m].fill(top);
    motion.set_from_vector(&x0);
    let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    let problem = FeasibilityProblem::new(body, dofs, &motion, kick_schedule(), 9, (0.3, 3.0)).unwrap();
    let eval = problem.evaluate_once_with_gradients(&motion).unwrap();
    let whole_pass = |j: usize, delta: f64| whole_pass_k(&problem, &motion, j, delta);
    let h = 1e-5;
    let mut checked = 0;
    for j in d * m..(d + 1) * m {
        let (k0, k1, k2) = (whole_pass(j, 0.0), whole_pass(j, -h), whole_pass(j, -2.0 * h));
        for i in 0..problem.n_samples {
            let g = eval.gradients[i][j];
            let backward = (3.0 * k0[i] - 4.0 * k1[i] + k2[i]) / (2.0 * h);
            if g == 0.0 && backward == 0.0 {
                continue;
            }
            // Relative to the sample's largest entry for the parts only the history carries
            // (the solved forces' own change, left out of it).
            let scale = eval.gradients[i].iter().fold(0.0f64, |a, v| a.max(v.abs()));
            assert!(
                (g - backward).abs() <= 0.02 * backward.abs() + 1e-3 * scale,
                "sample {i}, knee control point {}: gradient {g} vs backward difference {backward}",
                j - d * m
            );
            checked += 1;
        }
    }
    assert!(checked >= 10, "{checked}");
}
