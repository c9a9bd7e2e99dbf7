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

#[test]
fn gradients_at_a_coordinates_range_end_are_taken_from_inside_it() {
    // gait2392's hamstrings and gracilis have conditional path points active up to exactly the
    // knee's extension limit (10°): past it their paths jump by ~3 mm, the semimembranosus'
    // passive force by ~200 N. With the right knee at that limit at every sample, a forward
    // difference in the knee sees the jump; ∇Kᵢ must be the derivative from inside the range,
    // here against a second-order backward difference of Kᵢ (previous fibre lengths held).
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
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut scratch = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem
        .evaluate(&motion, &mut ws, &mut scratch, true, &mut eval)
        .unwrap();
    let mut probe = SampleWorkspace::new(&problem.body);
    let mut checked = 0;
    for i in 0..problem.n_samples {
        problem.replay_samples_before(&motion, i, &mut probe).unwrap();
        let previous = probe.limits.clone();
        let mut k_at = |j: usize, delta: f64| {
            let mut mo = motion.clone();
            let mut x = x0.clone();
            x[j] += delta;
            mo.set_from_vector(&x);
            probe.limits = previous.clone();
            problem.sample_k(&mo, i, &mut probe).unwrap().k
        };
        for j in d * m..(d + 1) * m {
            let g = eval.gradients[i][j];
            if g == 0.0 {
                continue;
            }
            let h = 1e-5;
            let backward = (3.0 * k_at(j, 0.0) - 4.0 * k_at(j, -h) + k_at(j, -2.0 * h)) / (2.0 * h);
            assert!(
                (g - backward).abs() <= 0.02 * backward.abs() + 1e-3,
                "sample {i}, knee control point {}: gradient {g} vs backward difference {backward}",
                j - d * m
            );
            checked += 1;
        }
    }
    assert!(checked >= 10, "{checked}");
}
