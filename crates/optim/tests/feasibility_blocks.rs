//! The feasibility QP solved per connected component of the crossing graph (right leg, left
//! leg), each by the active-set method of `sinew_optim::bounded_least_squares`, against the same
//! QP solved as one Clarabel problem, on the default model's real pattern and the real torques,
//! moment arms and force limits of the sketched kick's samples.

use sinew_core::default_model::default_model;
use sinew_muscle::GeometryPlan;
use sinew_muscle::edits::MuscleEdits;
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::force_sharing::{CrossingPattern, Feasibility, FeasibilitySolution};
use sinew_optim::kick::{kick_dofs, kick_motion, kick_schedule};
use sinew_optim::sample::{BodySetup, EFFORT_WEIGHT, SampleWorkspace, accept_sample};

/// The QP rows as `BodySetup::new` builds them: the model coordinates crossed by muscles, less
/// the root joint's and the dependent ones.
fn default_pattern() -> CrossingPattern {
    let model = default_model();
    let plan = GeometryPlan::new(&model).unwrap();
    let n = model.coordinates.len();
    let root = |c: usize| model.joints[model.coordinates[c].joint].parent.is_none();
    let mut crossed = vec![Vec::new(); n];
    for m in 0..model.muscles.len() {
        for c in plan.crossed_coordinates(m) {
            crossed[c].push(m);
        }
    }
    CrossingPattern {
        n_muscles: model.muscles.len(),
        muscles_of_dof: (0..n)
            .filter(|&c| !root(c) && !model.is_dependent(c) && !crossed[c].is_empty())
            .map(|c| crossed[c].clone())
            .collect(),
    }
}

/// One sample's QP inputs: τ, moment arms, F0, f^min, f^max.
type Inputs = (Vec<f64>, Vec<Vec<f64>>, Vec<f64>, Vec<f64>, Vec<f64>);

/// The QP inputs of every sample of the sketched kick (forward-repeated fibre lengths).
fn kick_inputs(n_samples: usize) -> (CrossingPattern, Vec<Inputs>) {
    let model = default_model();
    let motion = kick_motion(&model).unwrap();
    let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    let problem =
        FeasibilityProblem::new(body, kick_dofs(&model), &motion, kick_schedule(), n_samples, (0.3, 3.0)).unwrap();
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut inputs = Vec::new();
    for i in 0..n_samples {
        problem.sample_k(&motion, i, &mut ws).unwrap();
        inputs.push((
            ws.terms.tau_rows.clone(),
            ws.terms.arms.clone(),
            ws.f0.clone(),
            ws.limits.min.clone(),
            ws.limits.max.clone(),
        ));
        accept_sample(&problem.body, &mut ws).unwrap();
    }
    (problem.body.pattern.clone(), inputs)
}

/// Largest |u − v| over the largest |v| (0 when both vanish).
fn scaled_difference(u: &[f64], v: &[f64]) -> f64 {
    let scale = v.iter().fold(0.0f64, |m, y| m.max(y.abs()));
    let diff = u.iter().zip(v).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    if diff == 0.0 { 0.0 } else { diff / scale }
}

/// KKT residuals of a solution in x units: (stationarity relative to the size of its terms,
/// torque balance in N·m, duality gap Σ z·slack, most negative multiplier).
fn kkt_residuals(pattern: &CrossingPattern, (tau, arms, f0, lo, hi): &Inputs, s: &FeasibilitySolution) -> [f64; 4] {
    let n = pattern.n_muscles;
    let mut grad: Vec<f64> = (0..n)
        .map(|m| 2.0 * EFFORT_WEIGHT * s.x[m] - s.dual_lower[m] + s.dual_upper[m])
        .collect();
    let mut size: Vec<f64> = (0..n)
        .map(|m| 1.0 + 2.0 * EFFORT_WEIGHT * s.x[m].abs() + s.dual_lower[m] + s.dual_upper[m])
        .collect();
    let mut stationarity: f64 = 0.0;
    let mut primal: f64 = 0.0;
    for (d, ms) in pattern.muscles_of_dof.iter().enumerate() {
        let mut t = s.tau_ext[d] - tau[d];
        for (k, &m) in ms.iter().enumerate() {
            let b = arms[d][k] * f0[m];
            grad[m] += b * s.dual_torque[d];
            size[m] += (b * s.dual_torque[d]).abs();
            t += b * s.x[m];
        }
        primal = primal.max(t.abs());
        stationarity = stationarity.max((2.0 * s.tau_ext[d] + s.dual_torque[d]).abs() / (1.0 + s.tau_ext[d].abs()));
    }
    for m in 0..n {
        grad[m] /= size[m];
    }
    let gap: f64 = (0..n)
        .map(|m| s.dual_lower[m] * (s.x[m] - lo[m] / f0[m]) + s.dual_upper[m] * (hi[m] / f0[m] - s.x[m]))
        .sum();
    let negative = s.dual_lower.iter().chain(&s.dual_upper).fold(0.0f64, |m, z| m.min(*z));
    [
        grad.iter().fold(stationarity, |m, g| m.max(g.abs())),
        primal,
        gap,
        negative,
    ]
}

fn solve(qp: &mut Feasibility, (tau, arms, f0, lo, hi): &Inputs) -> FeasibilitySolution {
    qp.solve(tau, arms, f0, lo, hi).unwrap().clone()
}

#[test]
fn the_real_pattern_splits_into_the_two_legs() {
    let pattern = default_pattern();
    let body = BodySetup::new(default_model(), MuscleEdits::for_model(&default_model())).unwrap();
    assert_eq!(pattern, body.pattern, "built as BodySetup::new builds it");
    assert_eq!(pattern.muscles_of_dof.len(), 10);
    let qp = Feasibility::new(pattern.clone(), EFFORT_WEIGHT);
    let blocks: Vec<_> = qp.blocks().collect();
    assert_eq!(blocks.len(), 2, "right leg, left leg");
    assert_eq!(blocks.iter().map(|(_, d)| d.len()).sum::<usize>(), 10);
    assert_eq!(blocks.iter().map(|(m, _)| m.len()).sum::<usize>(), pattern.n_muscles);
}

/// The reference stops at Clarabel's tolerances (absolute gap 1e-10, relative 1e-10), so the
/// two agree to those, not to round-off: the objective to 1e-9 relative plus the 1e-10 absolute gap;
/// τ_ext and the torque multipliers (−2 τ_ext where τ_ext ≠ 0) to 1e-6 of their scale. The
/// forces are pinned only by the effort term w Σ x² (w = 1e-6): a duality gap g leaves them
/// free by up to F0·√(g/w), i.e. tenths of a newton where the sample is feasible and tens of
/// newtons where τ_ext² ~ 10³ sets the gap. So the forces are checked against the reference
/// only where the sample is feasible (to 1 N), and the blocked solution is certified an optimum
/// in its own right by its KKT residuals.
#[test]
fn blocks_match_the_single_qp_on_the_kick() {
    let (pattern, inputs) = kick_inputs(9);
    assert_eq!(pattern, default_pattern());
    let mut blocked = Feasibility::new(pattern.clone(), EFFORT_WEIGHT);
    let mut single = Feasibility::new_single_block(pattern.clone(), EFFORT_WEIGHT);
    let mut infeasible = 0;
    for (i, input) in inputs.iter().enumerate() {
        let a = solve(&mut blocked, input);
        let b = solve(&mut single, input);
        let df = a
            .forces
            .iter()
            .zip(&b.forces)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        let [stat, primal, gap, negative] = kkt_residuals(&pattern, input, &a);
        eprintln!(
            "sample {i}: objective {:.6e} (Δ {:.1e}), τ_ext² {:.3e}, forces Δ {df:.1e} N, duals Δ/scale torque {:.1e} \
             lower {:.1e} upper {:.1e}; blocked KKT stationarity {stat:.1e} balance {primal:.1e} gap {gap:.1e}",
            b.objective,
            (a.objective - b.objective).abs(),
            b.tau_ext_squared,
            scaled_difference(&a.dual_torque, &b.dual_torque),
            scaled_difference(&a.dual_lower, &b.dual_lower),
            scaled_difference(&a.dual_upper, &b.dual_upper),
        );
        assert!(
            (a.objective - b.objective).abs() <= 1e-9 * b.objective.abs() + 2e-10,
            "sample {i}: objective {} vs {}",
            a.objective,
            b.objective
        );
        assert!((a.tau_ext_squared - b.tau_ext_squared).abs() <= 1e-9 * b.tau_ext_squared + 2e-10);
        for (d, (x, y)) in a.tau_ext.iter().zip(&b.tau_ext).enumerate() {
            assert!((x - y).abs() <= 1e-6, "sample {i}, DOF {d}: τ_ext {x} vs {y}");
        }
        let tau_ext_scale = b.tau_ext.iter().fold(0.0f64, |m, t| m.max(t.abs()));
        if tau_ext_scale > 1e-3 {
            infeasible += 1;
            assert!(scaled_difference(&a.dual_torque, &b.dual_torque) <= 1e-6, "sample {i}");
            assert!(scaled_difference(&a.dual_lower, &b.dual_lower) <= 1e-6, "sample {i}");
            assert!(scaled_difference(&a.dual_upper, &b.dual_upper) <= 1e-6, "sample {i}");
        } else {
            assert!(df <= 1.0, "sample {i}: forces differ by {df} N");
        }
        assert!(a.forces.iter().zip(&a.x).zip(&input.2).all(|((f, x), f0)| *f == x * f0));
        // The blocked solution is an optimum in its own right: residuals at rounding's scale
        // (the stationarity relative to 1 + the size of its terms, which reach 10⁴ where τ_ext is
        // large; a wrong moment arm or sign leaves residuals of order 1).
        assert!(stat <= 1e-9 && primal <= 1e-9, "sample {i}: KKT {stat} {primal}");
        assert!(negative >= -1e-12, "sample {i}: multiplier {negative}");
        assert!(gap <= 1e-9 * b.objective.abs() + 1e-9, "sample {i}: gap {gap}");
    }
    assert!(
        infeasible >= 1 && infeasible < inputs.len(),
        "the kick has feasible and infeasible samples"
    );
}

/// The feasibility QP always has a solution (τ_ext is free), however far the torques are beyond
/// the muscles: as at a line-search trial point a long step away, where the kick's optimization
/// met torques of 4·10⁴ N·m with a muscle stretched to 2.5 F0 of passive force. Clarabel's
/// default infeasibility tolerances (1e-8) took such a QP for primal infeasible; the sketched
/// kick's samples with their torques scaled up reproduce that. Each must solve, balance the
/// torques and keep the forces within their bounds, with K = |τ_ext|² close to the distance² to
/// the torques the muscles can make, bounded by the all-at-f^min point's.
#[test]
fn torques_far_beyond_the_muscles_still_solve() {
    let (pattern, inputs) = kick_inputs(9);
    let mut qp = Feasibility::new(pattern.clone(), EFFORT_WEIGHT);
    let mut solved = 0;
    for (i, (tau, arms, f0, lo, hi)) in inputs.iter().enumerate() {
        for scale in [30.0, 100.0, 300.0, 1000.0] {
            let big: Vec<f64> = tau.iter().map(|t| t * scale + 1e3 * scale).collect();
            let s = qp
                .solve(&big, arms, f0, lo, hi)
                .unwrap_or_else(|e| panic!("sample {i}, torques ×{scale}: {e}"))
                .clone();
            let mut at_min = 0.0;
            for (d, ms) in pattern.muscles_of_dof.iter().enumerate() {
                let made: f64 = ms.iter().enumerate().map(|(k, &m)| arms[d][k] * s.forces[m]).sum();
                assert!(
                    (made + s.tau_ext[d] - big[d]).abs() <= 1e-6 * big[d].abs().max(1.0),
                    "sample {i} ×{scale}, DOF {d}: R f + τ_ext = {} ≠ τ = {}",
                    made + s.tau_ext[d],
                    big[d]
                );
                let idle: f64 = ms.iter().enumerate().map(|(k, &m)| arms[d][k] * lo[m]).sum();
                at_min += (big[d] - idle).powi(2);
            }
            for m in 0..pattern.n_muscles {
                assert!(s.forces[m] >= lo[m] - 1e-6 * f0[m] && s.forces[m] <= hi[m] + 1e-6 * f0[m]);
            }
            assert!(
                s.tau_ext_squared <= at_min * (1.0 + 1e-9),
                "sample {i} ×{scale}: not optimal"
            );
            solved += 1;
        }
    }
    assert_eq!(solved, 36);
}
