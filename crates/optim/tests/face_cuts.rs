//! Face cuts (`sinew_optim::face_cuts`): each is a lower bound on the sample's |τ_ext| for every
//! normal, equal to it along τ_ext's own direction, and its gradient (from the same pass as
//! ∇Kᵢ) matches central differences of the cut re-evaluated at moved motions.

use sinew_core::default_model::default_model;
use sinew_muscle::edits::MuscleEdits;
use sinew_optim::face_cuts::{FaceCuts, cut_value};
use sinew_optim::feasibility::{Evaluation, FeasibilityProblem};
use sinew_optim::kick::{kick_dofs, kick_motion, kick_schedule};
use sinew_optim::sample::{BodySetup, SampleWorkspace};

fn problem() -> (FeasibilityProblem, sinew_optim::motion::SplineMotion) {
    let model = default_model();
    let motion = kick_motion(&model).unwrap();
    let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    let problem = FeasibilityProblem::new(body, kick_dofs(&model), &motion, kick_schedule(), 9, (0.3, 3.0)).unwrap();
    (problem, motion)
}

/// A deterministic unit vector of length n.
fn unit(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    let v: Vec<f64> = (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        })
        .collect();
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.iter().map(|x| x / norm).collect()
}

#[test]
fn a_cut_bounds_the_torque_excess_and_meets_it_along_its_direction() {
    let (problem, motion) = problem();
    let eval = problem.evaluate_once_with_gradients(&motion).unwrap();
    let pattern = &problem.body.pattern.muscles_of_dof;
    let mut a = Vec::new();
    let mut met = 0;
    for base in &eval.bases {
        let t = base.tau_ext_rows();
        let norm = t.iter().map(|v| v * v).sum::<f64>().sqrt();
        for seed in 1..20 {
            let n = unit(t.len(), seed);
            let c = base.cut(pattern, &n, &mut a);
            assert!(c <= norm + 1e-6 * (1.0 + norm), "cut {c} above |τ_ext| {norm}");
        }
        if norm > 1.0 {
            let n: Vec<f64> = t.iter().map(|v| v / norm).collect();
            let c = base.cut(pattern, &n, &mut a);
            // The QP's tiny effort term keeps its forces a hair off the nearest point of C.
            assert!(
                (c - norm).abs() <= 1e-3 * norm,
                "along τ_ext: cut {c} vs |τ_ext| {norm}"
            );
            met += 1;
        }
    }
    assert!(met >= 2, "only {met} samples of the sketched kick exceed 1 N·m");
}

#[test]
fn cut_gradients_match_finite_differences() {
    let (problem, motion) = problem();
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut scratch = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem.evaluate_samples(&motion, &mut ws, true, &mut eval).unwrap();
    // The faces of the samples over the bound, and a second, arbitrary normal at each sample.
    let mut cuts = FaceCuts::new(problem.n_samples);
    assert!(cuts.note(&eval.bases, 1.0) >= 2);
    cuts.activate();
    let rows = problem.body.pattern.muscles_of_dof.len();
    let mut normals = cuts.normals.clone();
    for (i, list) in normals.iter_mut().enumerate() {
        list.push(unit(rows, 100 + i as u64));
    }
    problem
        .gradients_with_cuts(motion.t_f, &mut scratch, &normals, &mut eval)
        .unwrap();
    let pattern = &problem.body.pattern.muscles_of_dof;
    let x0 = motion.to_vector();
    let n = x0.len();
    let mut probe = SampleWorkspace::new(&problem.body);
    let mut a = Vec::new();
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for i in [1usize, 4, 6, 8] {
        problem.replay_samples_before(&motion, i, &mut probe).unwrap();
        let previous = probe.limits.clone();
        for (r, normal) in normals[i].iter().enumerate() {
            let g = &eval.cut_gradients[i][r];
            let scale = g.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
            assert!(scale > 0.0, "sample {i}: a zero cut gradient");
            for j in (0..n).filter(|j| g[*j] != 0.0 || *j == n - 1).step_by(5) {
                let h = 1e-6;
                let mut cut_at = |delta: f64| {
                    let mut m = motion.clone();
                    let mut x = x0.clone();
                    x[j] += delta;
                    m.set_from_vector(&x);
                    probe.limits = previous.clone();
                    problem.sample_k(&m, i, &mut probe).unwrap();
                    let t = &probe.terms;
                    cut_value(
                        pattern,
                        normal,
                        &t.tau_rows,
                        &t.arms,
                        &probe.limits.min,
                        &probe.limits.max,
                        &mut a,
                    )
                };
                let fd = (cut_at(h) - cut_at(-h)) / (2.0 * h);
                // 3e-3 of the largest entry: the cut reads every muscle's f^max, each an
                // iterative Hill equilibrium solved to its tolerance, which a 1e-6 forward step
                // inside the gradient amplifies (∇Kᵢ reads only the limits of the muscles at a
                // bound). A missing term (the limits' or the arms' motion, a sign) is off by far
                // more than that.
                worst = worst.max((g[j] - fd).abs() / scale);
                assert!(
                    (g[j] - fd).abs() <= 3e-3 * scale + 1e-4 * fd.abs(),
                    "sample {i}, cut {r}, variable {j}: gradient {} vs central difference {fd} (largest {scale})",
                    g[j]
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 40, "{checked}");
    eprintln!("{checked} cut gradient entries checked; worst error {worst:.2e} of the largest entry");
}
