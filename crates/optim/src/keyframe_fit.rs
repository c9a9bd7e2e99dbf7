//! Placing a sketched keyframe: the few coordinates a user would not draw by hand (the pelvis
//! translation, an ankle, a hip angle) solved so that the posture meets geometric conditions —
//! a supporting sole flat on the floor or on the place it was planted, the centre of mass above
//! the feet. A damped Gauss–Newton (Levenberg–Marquardt) least-squares fit of the chosen
//! coordinates with forward-difference Jacobians; used by the example motions when they are
//! generated, never in a solver's hot loop.

use glam::DVec3;
use nalgebra::{DMatrix, DVector};
use sinew_core::Model;
use sinew_core::kinematics::{KinematicsData, update_kinematics};

/// Forward-difference step on a coordinate (rad or m).
const STEP: f64 = 1e-7;
/// Iteration limit of the fit.
const MAX_ITERATIONS: usize = 200;

/// Fits the coordinates `free` of the full coordinate vector `q` (couplers are applied) so that
/// `residual` — called with the model, its kinematics at the trial `q` and a vector to fill —
/// is smallest in the least-squares sense; each free coordinate stays within its range. Returns
/// the root-mean-square residual at the end.
pub fn fit_coordinates<F>(model: &Model, q: &mut [f64], free: &[usize], mut residual: F) -> Result<f64, String>
where
    F: FnMut(&Model, &KinematicsData, &mut Vec<f64>),
{
    if q.len() != model.coordinates.len() {
        return Err(format!(
            "{} coordinate values for a model with {}",
            q.len(),
            model.coordinates.len()
        ));
    }
    if let Some(&c) = free.iter().find(|&&c| c >= q.len() || model.is_dependent(c)) {
        return Err(format!(
            "coordinate {c} cannot be fitted (out of range or set by a coupler)"
        ));
    }
    let mut kin = KinematicsData::new(model);
    let mut r = Vec::new();
    let mut cost_at = |q: &[f64], kin: &mut KinematicsData, r: &mut Vec<f64>| -> f64 {
        update_kinematics(model, kin, q);
        r.clear();
        residual(model, kin, r);
        r.iter().map(|v| v * v).sum::<f64>()
    };
    let mut cost = cost_at(q, &mut kin, &mut r);
    if r.is_empty() {
        return Err("the fit has no residual".into());
    }
    let n = free.len();
    let mut lambda = 1e-6;
    let mut trial = q.to_vec();
    let mut r_step = Vec::new();
    for _ in 0..MAX_ITERATIONS {
        let base = DVector::from_column_slice(&r);
        let mut jac = DMatrix::zeros(r.len(), n);
        for (k, &c) in free.iter().enumerate() {
            trial.copy_from_slice(q);
            trial[c] += STEP;
            cost_at(&trial, &mut kin, &mut r_step);
            if r_step.len() != r.len() {
                return Err("the residual changed length during the fit".into());
            }
            for (i, (a, b)) in r_step.iter().zip(&r).enumerate() {
                jac[(i, k)] = (a - b) / STEP;
            }
        }
        let jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * &base;
        let mut improved = false;
        while lambda < 1e12 {
            let mut damped = jtj.clone();
            for k in 0..n {
                damped[(k, k)] += lambda * (1.0 + jtj[(k, k)]);
            }
            let Some(delta) = damped.cholesky().map(|ch| ch.solve(&(-&jtr))) else {
                lambda *= 10.0;
                continue;
            };
            trial.copy_from_slice(q);
            for (k, &c) in free.iter().enumerate() {
                let range = model.coordinates[c].range;
                trial[c] = (trial[c] + delta[k]).clamp(range[0], range[1]);
            }
            let trial_cost = cost_at(&trial, &mut kin, &mut r_step);
            if trial_cost < cost {
                let small = delta.norm() < 1e-13;
                q.copy_from_slice(&trial);
                std::mem::swap(&mut r, &mut r_step);
                cost = trial_cost;
                lambda = (lambda * 0.1).max(1e-12);
                improved = !small;
                break;
            }
            lambda *= 10.0;
        }
        if !improved || cost < 1e-28 {
            break;
        }
    }
    if !cost.is_finite() {
        return Err("the fit diverged".into());
    }
    model.apply_couplers(q);
    Ok((cost / r.len() as f64).sqrt())
}

/// Ground positions of a sole's vertices in the posture of `kin`.
pub fn sole_points(model: &Model, kin: &KinematicsData, sole: usize) -> Vec<DVec3> {
    let s = &model.soles[sole];
    s.polygon.iter().map(|v| kin.point(s.body, *v)).collect()
}

/// Appends the height of each vertex of `sole` above the floor (y = 0): zero when the sole
/// lies flat on it.
pub fn push_sole_on_floor(model: &Model, kin: &KinematicsData, sole: usize, out: &mut Vec<f64>) {
    let s = &model.soles[sole];
    out.extend(s.polygon.iter().map(|v| kin.point(s.body, *v).y));
}

/// Appends each vertex of `sole` minus its `target` place, x y z (zero when the sole is there).
pub fn push_sole_at(model: &Model, kin: &KinematicsData, sole: usize, target: &[DVec3], out: &mut Vec<f64>) {
    let s = &model.soles[sole];
    for (v, t) in s.polygon.iter().zip(target) {
        out.extend((kin.point(s.body, *v) - *t).to_array());
    }
}

/// The index into `model.soles` of the sole on the body whose name ends in `suffix`
/// (`"_l"` or `"_r"`).
pub fn sole_index(model: &Model, suffix: &str) -> Result<usize, String> {
    model
        .soles
        .iter()
        .position(|s| model.bodies.get(s.body).is_some_and(|b| b.name.ends_with(suffix)))
        .ok_or_else(|| format!("the model has no sole on a body ending in '{suffix}'"))
}

/// The model coordinate index of `name`.
pub fn coordinate(model: &Model, name: &str) -> Result<usize, String> {
    model
        .coordinate_index(name)
        .ok_or_else(|| format!("the model has no coordinate '{name}'"))
}
