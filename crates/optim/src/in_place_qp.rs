//! A Clarabel QP set up once and updated in place: the per-sample and per-frame QPs (force
//! sharing, feasibility, static optimization) keep P, q and the cones fixed and change only the
//! values of A (same sparsity) and b from solve to solve, so Clarabel's set-up (its KKT
//! structure and symbolic factorization) is paid once per problem, not once per sample.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};

/// Solves `min ½xᵀPx + qᵀx s.t. Ax + s = b, s ∈ cones` in `solver`: the first call sets it up
/// (with `settings()`), later calls write A's values (`a.nzval`, A's sparsity unchanged) and b
/// into it. Returns the solver, its solution and status to be read; `Err` when Clarabel refuses
/// the data. (`b` is a `Vec` because Clarabel's `update_b` wants a sized argument.)
#[allow(clippy::ptr_arg)]
pub fn solve_in_place<'s>(
    solver: &'s mut Option<DefaultSolver<f64>>,
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &Vec<f64>,
    cones: &[SupportedConeT<f64>],
    settings: impl FnOnce() -> DefaultSettings<f64>,
) -> Result<&'s mut DefaultSolver<f64>, String> {
    let solver = match solver {
        Some(s) => {
            s.update_A(&a.nzval).map_err(|e| e.to_string())?;
            s.update_b(b).map_err(|e| e.to_string())?;
            s
        }
        None => {
            let s = DefaultSolver::new(p, q, a, b, cones, settings()).map_err(|e| e.to_string())?;
            solver.insert(s)
        }
    };
    solver.solve();
    Ok(solver)
}
