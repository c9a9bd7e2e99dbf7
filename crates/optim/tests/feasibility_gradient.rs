//! ∇Kᵢ of the feasibility problem (envelope theorem on the QP, local support of the splines)
//! against central finite differences of Kᵢ re-evaluated in full (QP included), holding the
//! previous fibre lengths fixed as the gradient does.

use sinew_core::default_model::default_model;
use sinew_muscle::edits::MuscleEdits;
use sinew_optim::feasibility::{Evaluation, FeasibilityProblem};
use sinew_optim::kick::{kick_dofs, kick_motion, kick_schedule};
use sinew_optim::sample::{BodySetup, SampleWorkspace};

#[test]
fn sample_gradients_match_finite_differences() {
    let model = default_model();
    let motion = kick_motion(&model).unwrap();
    let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    let problem = FeasibilityProblem::new(body, kick_dofs(&model), &motion, kick_schedule(), 9, (0.3, 3.0)).unwrap();
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut scratch = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem
        .evaluate(&motion, &mut ws, &mut scratch, true, &mut eval)
        .unwrap();
    assert!(eval.max_k() > 0.0, "the sketched kick is infeasible");
    let x0 = motion.to_vector();
    let n = x0.len();
    let mut probe = SampleWorkspace::new(&problem.body);
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for i in [0usize, 3, 6, 8] {
        // The probe holds the previous fibre lengths sample i sees.
        problem.replay_samples_before(&motion, i, &mut probe).unwrap();
        let previous = probe.limits.clone();
        let g = &eval.gradients[i];
        let scale = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(scale > 0.0);
        for j in (0..n).filter(|j| g[*j] != 0.0 || *j == n - 1).step_by(7) {
            let h = 1e-6;
            let mut k_at = |delta: f64| {
                let mut m = motion.clone();
                let mut x = x0.clone();
                x[j] += delta;
                m.set_from_vector(&x);
                probe.limits = previous.clone();
                problem.sample_k(&m, i, &mut probe).unwrap().k
            };
            let fd = (k_at(h) - k_at(-h)) / (2.0 * h);
            assert!(
                (g[j] - fd).abs() <= 1e-4 * scale + 1e-4 * fd.abs(),
                "sample {i}, variable {j}: gradient {} vs central difference {fd} (largest entry {scale})",
                g[j]
            );
            worst = worst.max((g[j] - fd).abs() / scale);
            checked += 1;
        }
        // Local support: control points that do not touch sample i have zero gradient.
        let m = problem.control_points;
        let u = problem.sample_u(i);
        let touching = |j: usize| {
            let cp = j % m;
            let span_first = ((u * (m - 3) as f64).floor() as usize).min(m - 4);
            j == n - 1 || (span_first..span_first + 4).contains(&cp)
        };
        assert!(
            (0..n).all(|j| touching(j) || g[j] == 0.0),
            "sample {i}: a far control point has a gradient"
        );
    }
    assert!(checked > 20, "{checked}");
    eprintln!("{checked} gradient entries checked; worst error {worst:.2e} of the largest entry");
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
