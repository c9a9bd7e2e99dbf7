//! Least-squares spline fits of sampled trajectories: how a captured motion (a project's dense
//! `reference`, or an import's fitted frames) becomes a [`SplineMotion`] with a given number of
//! control points.
//!
//! Per DOF, the control points `c` minimize `Σᵢ (Σⱼ cⱼ Bⱼ(uᵢ) − yᵢ)² + ρ Σⱼ (cⱼ₋₁ − 2cⱼ + cⱼ₊₁)²`
//! over the samples `(uᵢ, yᵢ)`, with a tiny ρ (1e-9 per sample per control point) that only
//! decides where the samples leave a control point undetermined (more control points than the
//! samples support). The normal equations are solved by Cholesky. Rest conditions
//! ([`AtRest`]) are imposed by eliminating each follower control point (it is its anchor), so
//! the fit is the best among the motions at rest there.

use crate::at_rest::AtRest;
use crate::bspline::CubicBasis;
use crate::motion::SplineMotion;
use sinew_core::dense_cholesky;

/// The motion with `control_points` per DOF that best fits `values[d][i]` at normalized times
/// `u[i]` (in [0, 1]) in least squares (see the module doc), ending at `t_f` seconds.
pub fn fit_samples(u: &[f64], values: &[Vec<f64>], control_points: usize, t_f: f64) -> Result<SplineMotion, String> {
    fit_samples_at_rest(u, values, control_points, t_f, AtRest::default())
}

/// [`fit_samples`] among the motions at rest where `rest` asks (c₁ = c₀ and/or c_{m−2} =
/// c_{m−1} per DOF, exactly).
pub fn fit_samples_at_rest(
    u: &[f64],
    values: &[Vec<f64>],
    control_points: usize,
    t_f: f64,
    rest: AtRest,
) -> Result<SplineMotion, String> {
    let basis = CubicBasis::new(control_points)?;
    let m = control_points;
    if u.is_empty() {
        return Err("no samples to fit".into());
    }
    if !(t_f.is_finite() && t_f > 0.0) {
        return Err(format!("t_f must be a positive number of seconds, got {t_f}"));
    }
    if let Some(d) = values.iter().position(|v| v.len() != u.len()) {
        return Err(format!("DOF {d} has {} samples for {} times", values[d].len(), u.len()));
    }
    if u.iter().any(|x| !x.is_finite()) || values.iter().flatten().any(|x| !x.is_finite()) {
        return Err("a sample is not a finite number".into());
    }
    // Normal matrix, shared by every DOF.
    let mut normal = vec![0.0; m * m];
    let rows: Vec<_> = u.iter().map(|&x| basis.evaluate(x)).collect();
    for at in &rows {
        for a in 0..4 {
            for b in 0..4 {
                normal[(at.first + a) * m + at.first + b] += at.value[a] * at.value[b];
            }
        }
    }
    let rho = 1e-9 * (u.len() as f64 / m as f64).max(1.0);
    for j in 1..m - 1 {
        let idx = [j - 1, j, j + 1];
        let w = [1.0, -2.0, 1.0];
        for (a, &ia) in idx.iter().enumerate() {
            for (b, &ib) in idx.iter().enumerate() {
                normal[ia * m + ib] += rho * w[a] * w[b];
            }
        }
    }
    // c = T z: each control point is a free variable, or its anchor's (a follower). The reduced
    // normal matrix is Tᵀ N T and the reduced right-hand side Tᵀ r.
    let mut of = vec![usize::MAX; m];
    for &(anchor, follower) in &rest.pairs(m) {
        of[follower] = anchor;
    }
    let free: Vec<usize> = (0..m).filter(|&j| of[j] == usize::MAX).collect();
    let mut index = vec![0; m];
    for (k, &j) in free.iter().enumerate() {
        index[j] = k;
    }
    for j in 0..m {
        if of[j] != usize::MAX {
            index[j] = index[of[j]];
        }
    }
    let n = free.len();
    let mut reduced = vec![0.0; n * n];
    for i in 0..m {
        for j in 0..m {
            reduced[index[i] * n + index[j]] += normal[i * m + j];
        }
    }
    let factor = cholesky(&reduced, n).ok_or("the spline fit is singular")?;
    let mut control = Vec::with_capacity(values.len() * m);
    for v in values {
        let mut rhs = vec![0.0; n];
        for (at, &y) in rows.iter().zip(v) {
            for a in 0..4 {
                rhs[index[at.first + a]] += at.value[a] * y;
            }
        }
        solve(&factor, &mut rhs, n);
        control.extend((0..m).map(|j| rhs[index[j]]));
    }
    Ok(SplineMotion {
        control_points: m,
        dofs: values.len(),
        control,
        t_f,
    })
}

/// The lower Cholesky factor of a symmetric positive definite `a` (n × n, row-major).
fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = a.to_vec();
    dense_cholesky::factor_in_place(&mut l, n).then_some(l)
}

/// Solves `L Lᵀ x = b` in place.
fn solve(l: &[f64], b: &mut [f64], n: usize) {
    dense_cholesky::solve_in_place(l, b, n);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spline_is_fitted_exactly_and_sparse_samples_stay_well_posed() {
        // Samples of a spline come back as that spline.
        let truth = SplineMotion {
            control_points: 7,
            dofs: 1,
            control: vec![0.0, 1.0, -0.5, 2.0, 0.3, -1.0, 0.5],
            t_f: 2.0,
        };
        let basis = truth.basis();
        let u: Vec<f64> = (0..=50).map(|i| i as f64 / 50.0).collect();
        let y: Vec<f64> = u
            .iter()
            .map(|&x| {
                let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
                truth.evaluate(&basis, x, &mut q, &mut qd, &mut qdd);
                q[0]
            })
            .collect();
        let fit = fit_samples(&u, &[y], 7, 2.0).unwrap();
        for (a, b) in fit.control.iter().zip(&truth.control) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
        // Two samples, ten control points: a straight line.
        let fit = fit_samples(&[0.0, 1.0], &[vec![1.0, 3.0]], 10, 1.0).unwrap();
        assert!((fit.control[0] - 1.0).abs() < 1e-6 && (fit.control[9] - 3.0).abs() < 1e-6);
        assert!(fit_samples(&[0.0], &[vec![f64::NAN]], 6, 1.0).is_err());
        assert!(fit_samples(&[0.0, 1.0], &[vec![1.0]], 6, 1.0).is_err());
        assert!(fit_samples(&[0.0, 1.0], &[vec![1.0, 2.0]], 3, 1.0).is_err());
    }

    #[test]
    fn a_fit_at_rest_is_the_best_among_motions_at_rest() {
        // Samples of a motion at rest at both ends come back as that motion, at rest exactly.
        let truth = SplineMotion {
            control_points: 7,
            dofs: 1,
            control: vec![0.2, 0.2, -0.5, 2.0, 0.3, 1.0, 1.0],
            t_f: 2.0,
        };
        let u: Vec<f64> = (0..=40).map(|i| i as f64 / 40.0).collect();
        let sample = |m: &SplineMotion, x: f64| {
            let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
            m.evaluate(&m.basis(), x, &mut q, &mut qd, &mut qdd);
            q[0]
        };
        let y: Vec<f64> = u.iter().map(|&x| sample(&truth, x)).collect();
        let both = AtRest { start: true, end: true };
        let fit = fit_samples_at_rest(&u, &[y], 7, 2.0, both).unwrap();
        assert!(both.holds(&fit, 0.0));
        for (a, b) in fit.control.iter().zip(&truth.control) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
        // A ramp (moving at both ends): at rest at the start, the fit starts flat and misses
        // the first samples a little; free, it follows the ramp exactly.
        let ramp: Vec<f64> = u.clone();
        let start = AtRest {
            start: true,
            end: false,
        };
        let rested = fit_samples_at_rest(&u, std::slice::from_ref(&ramp), 7, 1.0, start).unwrap();
        let free = fit_samples(&u, std::slice::from_ref(&ramp), 7, 1.0).unwrap();
        assert!(start.holds(&rested, 0.0) && !start.holds(&free, 1e-6));
        let sse = |m: &SplineMotion| {
            u.iter()
                .zip(&ramp)
                .map(|(&x, y)| (sample(m, x) - y).powi(2))
                .sum::<f64>()
        };
        assert!(
            sse(&free) < 1e-12 && sse(&rested) > 1e-6,
            "{} {}",
            sse(&free),
            sse(&rested)
        );
        // Still the best at rest: moving the start pair together makes it worse.
        for delta in [-1e-3, 1e-3] {
            let mut moved = rested.clone();
            moved.control[0] += delta;
            moved.control[1] += delta;
            assert!(sse(&moved) > sse(&rested));
        }
    }
}
