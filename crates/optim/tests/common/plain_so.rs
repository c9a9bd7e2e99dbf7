//! Static optimization of one frame as a single plain Clarabel QP, set up from scratch with
//! Clarabel's default settings: `min Σ a² s.t. R F0 a = τ, a_min ≤ a ≤ a_max` over every muscle
//! and every DOF some muscle crosses. The reference Sinew's blocked, in-place solver is checked
//! against (`tests/static_optimization.rs`) and the anchor it is timed beside
//! (`benches/static_optimization.rs`).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};
use sinew_optim::static_optimization::SoOptions;

/// Solves the frame: `muscles_of_dof[d]` the muscles crossing DOF d, `arms[d][k]` the moment
/// arm of the k-th of them, `tau[d]` its torque. Returns the solved solver (status, x, obj_val).
pub fn plain_so(
    muscles_of_dof: &[Vec<usize>],
    f0: &[f64],
    tau: &[f64],
    arms: &[Vec<f64>],
    options: SoOptions,
) -> DefaultSolver<f64> {
    let n = f0.len();
    let rows: Vec<usize> = (0..muscles_of_dof.len())
        .filter(|&c| !muscles_of_dof[c].is_empty())
        .collect();
    let nd = rows.len();
    // A = [R F0 (DOF rows); −I (a ≥ a_min); +I (a ≤ a_max)], column by column.
    let mut entries: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for (r, &c) in rows.iter().enumerate() {
        for (&m, &arm) in muscles_of_dof[c].iter().zip(&arms[c]) {
            entries[m].push((r, arm * f0[m]));
        }
    }
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for (m, col) in entries.iter_mut().enumerate() {
        col.sort_by_key(|e| e.0);
        for &(r, v) in col.iter() {
            rowval.push(r);
            nzval.push(v);
        }
        rowval.extend([nd + m, nd + n + m]);
        nzval.extend([-1.0, 1.0]);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(nd + 2 * n, n, colptr, rowval, nzval);
    let p = CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), vec![2.0; n]);
    let mut b: Vec<f64> = rows.iter().map(|&c| tau[c]).collect();
    b.extend(std::iter::repeat_n(-options.activation_min, n));
    b.extend(std::iter::repeat_n(options.activation_max, n));
    let cones = [SupportedConeT::ZeroConeT(nd), SupportedConeT::NonnegativeConeT(2 * n)];
    let settings = DefaultSettings {
        verbose: false,
        ..Default::default()
    };
    let mut solver = DefaultSolver::new(&p, &vec![0.0; n], &a, &b, &cones, settings).expect("a valid QP");
    solver.solve();
    solver
}
