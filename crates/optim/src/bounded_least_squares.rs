//! The feasibility QP of one block (eqs 26–27, [`crate::force_sharing`]) by a primal
//! active-set method. With τ_ext = τ − A x eliminated it is a regularized least-squares
//! problem in the muscles' activations with bounds,
//!
//! `min_x |τ − A x|² + w|x|²  s.t.  lo ≤ x ≤ hi`   (A = R·F0, nd × n; w the effort weight),
//!
//! whose Hessian 2(AᵀA + wI) is positive definite. The method keeps a working set W of muscles
//! held at a bound and minimizes over the others, F: by the push-through identity the minimizer
//! is x_F = A_Fᵀ y with (A_F A_Fᵀ + w I) y = τ − A_W x_W, an nd × nd system (nd ≤ ~10 DOFs where
//! the block has ~45 muscles), refined twice against the system formed without M (whose
//! condition reaches ~10⁹ where the free muscles do not span the DOFs); τ_ext = τ − A x, so the
//! torques balance to rounding. (Where τ_ext is large, the free muscles' activations are set by
//! w alone, through (Aᵀτ_ext)ᵢ = w xᵢ, a difference of terms ~10⁹·w xᵢ: they are uncertain by
//! ~10⁻¹⁶·|A||τ_ext|/w whatever the solver, and Clarabel's and this method's forces differ by a
//! few newtons there; K and the multipliers agree to 10⁻⁹.)
//! A step towards that minimizer stops
//! at the first bound it meets (that muscle joins W); at the minimizer, the muscle of W whose
//! bound multiplier is most negative leaves W; with none negative the point satisfies every
//! optimality condition. An interior-point solver takes ~15 iterations on the same QP, each
//! factoring its whole KKT system (n + nd variables, 2n bounds).

use sinew_core::dense_cholesky;

/// The solution.
#[derive(Clone, Debug, Default)]
pub struct BlockSolution {
    /// Muscle activations x (n).
    pub x: Vec<f64>,
    /// τ_ext = τ − A x (nd).
    pub tau_ext: Vec<f64>,
    /// The torque rows' multipliers, −2 τ_ext (the QP objective changes by −λᵀδτ).
    pub dual_torque: Vec<f64>,
    /// Multipliers of x ≥ lo.
    pub dual_lower: Vec<f64>,
    /// Multipliers of x ≤ hi.
    pub dual_upper: Vec<f64>,
    /// w|x|² + |τ_ext|².
    pub objective: f64,
    /// Working-set changes made.
    pub iterations: usize,
}

/// The QP's data: A as nd × n, row-major (`a[k * n + i]`, DOF k, muscle i), τ, the bounds and w.
pub struct BlockProblem<'a> {
    /// A = R·F0, row-major.
    pub a: &'a [f64],
    /// τ (nd).
    pub tau: &'a [f64],
    /// lo (n).
    pub lower: &'a [f64],
    /// hi (n), ≥ lo.
    pub upper: &'a [f64],
    /// w > 0.
    pub weight: f64,
}

/// Where a muscle is: free, or held at its lower or upper bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Place {
    Free,
    Lower,
    Upper,
}

/// Scratch for [`solve`], sized for a block (nothing is allocated per solve).
#[derive(Clone, Debug)]
pub struct BlockWorkspace {
    place: Vec<Place>,
    x: Vec<f64>,
    target: Vec<f64>,
    residual: Vec<f64>,
    y: Vec<f64>,
    correction: Vec<f64>,
    correction_rhs: Vec<f64>,
    matrix: Vec<f64>,
    /// Whether `place` and `x` hold the last solve's solution (a start for the next).
    solved: bool,
}

impl BlockWorkspace {
    /// Scratch for nd torque rows and n muscles.
    pub fn new(nd: usize, n: usize) -> Self {
        Self {
            place: vec![Place::Free; n],
            x: vec![0.0; n],
            target: vec![0.0; n],
            residual: vec![0.0; nd],
            y: vec![0.0; nd],
            correction: vec![0.0; nd],
            correction_rhs: vec![0.0; nd],
            matrix: vec![0.0; nd * nd],
            solved: false,
        }
    }
}

/// Working-set changes allowed per muscle before the method gives up (rounding can make an
/// active-set method cycle; the caller then solves the QP another way).
const CHANGES_PER_MUSCLE: usize = 6;

/// Refinements of each working set's solve.
const REFINEMENTS: usize = 2;

/// Relative size below which a bound multiplier counts as zero (rounding's scale of the
/// gradient 2w xᵢ − 2(Aᵀτ_ext)ᵢ).
const MULTIPLIER_TOLERANCE: f64 = 1e-13;

/// Solves the QP, starting from every muscle at its lower bound; `None` when the method does
/// not settle or the data are not finite or not an interval.
pub fn solve(problem: &BlockProblem, ws: &mut BlockWorkspace, out: &mut BlockSolution) -> Option<()> {
    solve_from(problem, ws, out, false)
}

/// [`solve`], with `warm` starting from the working set of the workspace's last solve (each
/// muscle held at the same bound, or free at its last activation clamped into the new bounds)
/// where that solve succeeded on a block of this size: a QP close to the last one (the next
/// sample of a motion) then needs a few working-set changes instead of one per muscle that
/// leaves its lower bound. The QP is strictly convex, so the solution is the same up to
/// rounding from any start.
pub fn solve_from(problem: &BlockProblem, ws: &mut BlockWorkspace, out: &mut BlockSolution, warm: bool) -> Option<()> {
    let nd = problem.tau.len();
    let n = problem.lower.len();
    let w = problem.weight;
    if !(w > 0.0 && w.is_finite()) || problem.a.len() != nd * n || problem.upper.len() != n {
        return None;
    }
    if ws.x.len() != n || ws.y.len() != nd {
        *ws = BlockWorkspace::new(nd, n);
    }
    let warm = warm && ws.solved;
    ws.solved = false;
    let BlockWorkspace {
        place,
        x,
        target,
        residual,
        y,
        correction,
        correction_rhs,
        matrix,
        solved,
    } = ws;
    for i in 0..n {
        let (lo, hi) = (problem.lower[i], problem.upper[i]);
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return None;
        }
        if !warm {
            place[i] = Place::Lower;
        }
        x[i] = match place[i] {
            Place::Lower => lo,
            Place::Upper => hi,
            Place::Free => x[i].clamp(lo, hi),
        };
    }
    let limit = CHANGES_PER_MUSCLE * n + 20;
    let mut iterations = 0;
    loop {
        // The minimizer over F with W held: y = (A_F A_Fᵀ + w I)⁻¹ (τ − A_W x_W), x_F = A_Fᵀ y.
        residual.copy_from_slice(problem.tau);
        matrix.fill(0.0);
        for i in 0..n {
            if place[i] == Place::Free {
                for k in 0..nd {
                    let aki = problem.a[k * n + i];
                    if aki != 0.0 {
                        for l in 0..=k {
                            matrix[k * nd + l] += aki * problem.a[l * n + i];
                        }
                    }
                }
            } else {
                for (k, r) in residual.iter_mut().enumerate() {
                    *r -= problem.a[k * n + i] * x[i];
                }
            }
        }
        for k in 0..nd {
            matrix[k * nd + k] += w;
        }
        if !dense_cholesky::factor_in_place(matrix, nd) {
            return None;
        }
        y.copy_from_slice(residual);
        dense_cholesky::solve_in_place(matrix, y, nd);
        // Refined twice against M y = r formed without M (its condition reaches ~10⁹ where the
        // free muscles do not span the DOFs: one refinement gains ~7 digits there).
        for _ in 0..REFINEMENTS {
            for ((c, r), yk) in correction_rhs.iter_mut().zip(residual.iter()).zip(y.iter()) {
                *c = r - w * yk;
            }
            for (i, _) in place.iter().enumerate().filter(|(_, p)| **p == Place::Free) {
                let t: f64 = (0..nd).map(|k| problem.a[k * n + i] * y[k]).sum();
                for (k, c) in correction_rhs.iter_mut().enumerate() {
                    *c -= problem.a[k * n + i] * t;
                }
            }
            correction.copy_from_slice(correction_rhs);
            dense_cholesky::solve_in_place(matrix, correction, nd);
            for (yk, ck) in y.iter_mut().zip(correction.iter()) {
                *yk += ck;
            }
        }
        // Step from x towards the minimizer, stopping at the first bound met.
        let mut alpha = 1.0;
        let mut blocking = None;
        for i in 0..n {
            if place[i] != Place::Free {
                continue;
            }
            let t: f64 = (0..nd).map(|k| problem.a[k * n + i] * y[k]).sum();
            target[i] = t;
            let p = t - x[i];
            if p < 0.0 && problem.lower[i] - x[i] > alpha * p {
                alpha = ((problem.lower[i] - x[i]) / p).max(0.0);
                blocking = Some((i, Place::Lower));
            } else if p > 0.0 && problem.upper[i] - x[i] < alpha * p {
                alpha = ((problem.upper[i] - x[i]) / p).max(0.0);
                blocking = Some((i, Place::Upper));
            }
        }
        for i in 0..n {
            if place[i] == Place::Free {
                x[i] += alpha * (target[i] - x[i]);
            }
        }
        if let Some((i, side)) = blocking {
            iterations += 1;
            if iterations > limit {
                return None;
            }
            place[i] = side;
            x[i] = if side == Place::Lower {
                problem.lower[i]
            } else {
                problem.upper[i]
            };
            continue;
        }
        // At the minimizer over F: the held muscles' multipliers from the gradient
        // gᵢ = 2w xᵢ − 2 (Aᵀτ_ext)ᵢ.
        // (τ_ext = w y here: the multipliers then carry y's rounding, a fraction of the
        // tolerance; τ − A x would carry the free activations', which can make the working
        // set cycle.)
        for k in 0..nd {
            correction[k] = w * y[k];
        }
        let mut release: Option<(usize, f64)> = None;
        for i in 0..n {
            if place[i] == Place::Free || problem.lower[i] == problem.upper[i] {
                continue;
            }
            let mut at = 0.0;
            let mut scale = 0.0;
            for (k, c) in correction.iter().enumerate() {
                let v = problem.a[k * n + i] * c;
                at += v;
                scale += v.abs();
            }
            let g = 2.0 * w * x[i] - 2.0 * at;
            let multiplier = if place[i] == Place::Lower { g } else { -g };
            let tolerance = MULTIPLIER_TOLERANCE * (2.0 * scale + 2.0 * w * x[i].abs());
            if multiplier < -tolerance && release.is_none_or(|(_, m)| multiplier < m) {
                release = Some((i, multiplier));
            }
        }
        match release {
            Some((i, _)) => {
                iterations += 1;
                if iterations > limit {
                    return None;
                }
                place[i] = Place::Free;
            }
            None => break,
        }
    }
    // Polish the free activations on the optimality condition itself: with τ_ext = τ − A x,
    // s = w x_F − A_Fᵀτ_ext and (A_FᵀA_F + wI) δ = −s, by Woodbury through the factor of
    // A_F A_Fᵀ + wI: δ = −(s − A_Fᵀ M⁻¹ A_F s) / w. (M was factored for this working set.)
    for _ in 0..REFINEMENTS {
        tau_ext_of(problem, x, correction);
        for i in 0..n {
            target[i] = if place[i] == Place::Free {
                w * x[i] - (0..nd).map(|k| problem.a[k * n + i] * correction[k]).sum::<f64>()
            } else {
                0.0
            };
        }
        for (k, c) in correction_rhs.iter_mut().enumerate() {
            *c = problem.a[k * n..(k + 1) * n]
                .iter()
                .zip(target.iter())
                .map(|(a, t)| a * t)
                .sum();
        }
        correction.copy_from_slice(correction_rhs);
        dense_cholesky::solve_in_place(matrix, correction, nd);
        for i in 0..n {
            if place[i] == Place::Free {
                let back: f64 = (0..nd).map(|k| problem.a[k * n + i] * correction[k]).sum();
                x[i] = (x[i] - (target[i] - back) / w).clamp(problem.lower[i], problem.upper[i]);
            }
        }
    }
    out.x.clear();
    out.x.extend_from_slice(x);
    tau_ext_of(problem, x, correction);
    out.tau_ext.clear();
    out.tau_ext.extend_from_slice(correction);
    out.dual_torque.clear();
    out.dual_torque.extend(out.tau_ext.iter().map(|t| -2.0 * t));
    out.dual_lower.clear();
    out.dual_upper.clear();
    let mut objective: f64 = out.tau_ext.iter().map(|t| t * t).sum();
    for i in 0..n {
        let at: f64 = (0..nd).map(|k| problem.a[k * n + i] * out.tau_ext[k]).sum();
        let g = 2.0 * w * x[i] - 2.0 * at;
        // (A muscle with lo = hi, a removed one, is held at both bounds: the gradient's sign
        // picks the side.)
        let fixed = problem.lower[i] == problem.upper[i];
        let (lower, upper) = match place[i] {
            Place::Free => (0.0, 0.0),
            _ if fixed => (g.max(0.0), (-g).max(0.0)),
            Place::Lower => (g.max(0.0), 0.0),
            Place::Upper => (0.0, (-g).max(0.0)),
        };
        out.dual_lower.push(lower);
        out.dual_upper.push(upper);
        objective += w * x[i] * x[i];
    }
    out.objective = objective;
    out.iterations = iterations;
    *solved = true;
    Some(())
}

/// τ_ext = τ − A x into `out`.
fn tau_ext_of(problem: &BlockProblem, x: &[f64], out: &mut [f64]) {
    let n = x.len();
    for (k, o) in out.iter_mut().enumerate() {
        *o = problem.tau[k]
            - x.iter()
                .zip(&problem.a[k * n..(k + 1) * n])
                .map(|(a, b)| a * b)
                .sum::<f64>();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::Rng;

    /// Checks every optimality condition of the QP at `sol`; returns how many muscles are free.
    fn assert_optimal(p: &BlockProblem, sol: &BlockSolution) -> usize {
        let (nd, n, w) = (p.tau.len(), p.lower.len(), p.weight);
        for k in 0..nd {
            let ax: f64 = (0..n).map(|i| p.a[k * n + i] * sol.x[i]).sum();
            assert!(
                (ax + sol.tau_ext[k] - p.tau[k]).abs() < 1e-10,
                "torque balance of DOF {k}"
            );
            assert_eq!(sol.dual_torque[k], -2.0 * sol.tau_ext[k]);
        }
        let mut free = 0;
        for i in 0..n {
            assert!(
                sol.x[i] >= p.lower[i] && sol.x[i] <= p.upper[i],
                "muscle {i} within its bounds"
            );
            let at: f64 = (0..nd).map(|k| p.a[k * n + i] * sol.tau_ext[k]).sum();
            let size: f64 = 1.0 + (0..nd).map(|k| (p.a[k * n + i] * sol.tau_ext[k]).abs()).sum::<f64>();
            let g = 2.0 * w * sol.x[i] - 2.0 * at;
            // Stationarity: g − z_lo + z_hi = 0, the multipliers ≥ 0 and complementary.
            assert!(
                (g - sol.dual_lower[i] + sol.dual_upper[i]).abs() < 1e-9 * size,
                "muscle {i}: stationarity"
            );
            assert!(sol.dual_lower[i] >= 0.0 && sol.dual_upper[i] >= 0.0);
            assert!(sol.dual_lower[i] == 0.0 || sol.x[i] == p.lower[i]);
            assert!(sol.dual_upper[i] == 0.0 || sol.x[i] == p.upper[i]);
            if sol.x[i] > p.lower[i] && sol.x[i] < p.upper[i] {
                free += 1;
            }
        }
        free
    }

    #[test]
    fn random_blocks_meet_every_optimality_condition() {
        let mut rng = Rng(0x853c_49e6_748f_ea9b);
        let (mut feasible, mut infeasible, mut some_free) = (0, 0, 0);
        for case in 0..60 {
            let (nd, n) = (2 + case % 5, 6 + (case * 7) % 40);
            // Moment arm × F0 of either sign, about half of them zero (muscles cross few DOFs).
            let a: Vec<f64> = (0..nd * n)
                .map(|_| {
                    if rng.unit() < 0.5 {
                        0.0
                    } else {
                        200.0 * (rng.unit() - 0.5)
                    }
                })
                .collect();
            let lower: Vec<f64> = (0..n).map(|_| 0.05 * rng.unit()).collect();
            let mut upper: Vec<f64> = lower.iter().map(|lo| lo + rng.unit()).collect();
            // A removed muscle: f^min = f^max = 0.
            upper[0] = lower[0];
            // Torques within reach in some cases, far beyond it in others.
            let reach = if case % 3 == 0 { 300.0 } else { 20.0 };
            let tau: Vec<f64> = (0..nd).map(|_| reach * (rng.unit() - 0.5)).collect();
            let problem = BlockProblem {
                a: &a,
                tau: &tau,
                lower: &lower,
                upper: &upper,
                weight: 1e-6,
            };
            let mut ws = BlockWorkspace::new(nd, n);
            let mut sol = BlockSolution::default();
            solve(&problem, &mut ws, &mut sol).expect("the active-set method settles");
            assert_eq!(sol.x[0], lower[0], "the removed muscle stays at zero range");
            if assert_optimal(&problem, &sol) > 0 {
                some_free += 1;
            }
            if sol.tau_ext.iter().any(|t| t.abs() > 1e-3) {
                infeasible += 1;
            } else {
                feasible += 1;
            }
        }
        assert!(
            feasible > 5 && infeasible > 5 && some_free > 30,
            "{feasible} {infeasible} {some_free}"
        );
    }

    #[test]
    fn a_warm_start_reaches_the_cold_starts_solution_in_fewer_changes() {
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        let (mut cold_changes, mut warm_changes) = (0, 0);
        for case in 0..40 {
            let (nd, n) = (3 + case % 6, 20 + (case * 5) % 30);
            let a: Vec<f64> = (0..nd * n)
                .map(|_| {
                    if rng.unit() < 0.4 {
                        0.0
                    } else {
                        150.0 * (rng.unit() - 0.5)
                    }
                })
                .collect();
            let mut lower: Vec<f64> = (0..n).map(|_| 0.05 * rng.unit()).collect();
            let mut upper: Vec<f64> = lower.iter().map(|lo| lo + 0.2 + rng.unit()).collect();
            let reach = if case % 4 == 0 { 400.0 } else { 60.0 };
            let mut tau: Vec<f64> = (0..nd).map(|_| reach * (rng.unit() - 0.5)).collect();
            let mut ws = BlockWorkspace::new(nd, n);
            let mut sol = BlockSolution::default();
            // On a fresh workspace a warm start is a cold one, to the bit.
            let first = BlockProblem {
                a: &a,
                tau: &tau,
                lower: &lower,
                upper: &upper,
                weight: 1e-6,
            };
            solve_from(&first, &mut ws, &mut sol, true).unwrap();
            let mut cold = BlockSolution::default();
            solve(&first, &mut BlockWorkspace::new(nd, n), &mut cold).unwrap();
            assert!(sol.x.iter().zip(&cold.x).all(|(p, q)| p.to_bits() == q.to_bits()));
            // The next sample: torques and bounds moved by up to 15 %.
            for t in tau.iter_mut() {
                *t *= 1.0 + 0.3 * (rng.unit() - 0.5);
            }
            for (lo, hi) in lower.iter_mut().zip(upper.iter_mut()) {
                *lo *= 1.0 + 0.3 * (rng.unit() - 0.5);
                *hi *= 1.0 + 0.3 * (rng.unit() - 0.5);
            }
            let next = BlockProblem {
                a: &a,
                tau: &tau,
                lower: &lower,
                upper: &upper,
                weight: 1e-6,
            };
            solve_from(&next, &mut ws, &mut sol, true).unwrap();
            assert_optimal(&next, &sol);
            solve(&next, &mut BlockWorkspace::new(nd, n), &mut cold).unwrap();
            let scale = 1.0 + cold.x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for i in 0..n {
                assert!((sol.x[i] - cold.x[i]).abs() < 1e-8 * scale, "case {case}, muscle {i}");
            }
            assert!((sol.objective - cold.objective).abs() <= 1e-9 * (1.0 + cold.objective));
            warm_changes += sol.iterations;
            cold_changes += cold.iterations;
        }
        assert!(
            cold_changes > 400 && 4 * warm_changes < cold_changes,
            "warm starts made {warm_changes} working-set changes, cold ones {cold_changes}"
        );
    }

    #[test]
    fn one_muscle_one_dof_in_closed_form() {
        // min (τ − a x)² + w x² on [lo, hi]: x = clamp(aτ / (a² + w), lo, hi).
        for (tau, lo, hi) in [(10.0, 0.0, 1.0), (500.0, 0.0, 1.0), (-10.0, 0.02, 1.0)] {
            let (a, w) = (100.0, 1e-6);
            let problem = BlockProblem {
                a: &[a],
                tau: &[tau],
                lower: &[lo],
                upper: &[hi],
                weight: w,
            };
            let mut sol = BlockSolution::default();
            solve(&problem, &mut BlockWorkspace::new(1, 1), &mut sol).unwrap();
            let x = (a * tau / (a * a + w)).clamp(lo, hi);
            assert!((sol.x[0] - x).abs() < 1e-12, "τ {tau}: x {} vs {x}", sol.x[0]);
            assert!((sol.tau_ext[0] - (tau - a * x)).abs() < 1e-12);
        }
    }
}
