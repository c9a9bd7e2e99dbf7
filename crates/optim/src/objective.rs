//! Spacetime objectives (paper §8): least effort (eq 35), closeness to the user's motion
//! (eqs 36–37, a weight per DOF), the greatest height of a body point (eq 39), and weighted
//! sums. Integrals over time are trapezoid sums over the n_s samples.
//!
//! Choices, stated: closeness compares the motions at equal normalized time u (t_f may change,
//! the user's t_f stays the reference's); the greatest height is a soft maximum
//! `(1/β) ln Σ exp(β yᵢ)` over the samples (β = 200 m⁻¹, within 4 mm of the true maximum for
//! 20 samples and differentiable); effort's gradient is a forward difference of the whole
//! motion (the forces are a QP's argmin, whose sensitivity the envelope theorem does not give).

use glam::DVec3;
use serde::{Deserialize, Serialize};
use sinew_core::Model;
use sinew_dynamics::forward_kinematics::forward_kinematics_positions;
use sinew_dynamics::jacobian::point_jacobian;

use crate::bspline::CubicBasis;
use crate::feasibility::FeasibilityProblem;
use crate::motion::SplineMotion;
use crate::sample::SampleWorkspace;

/// Sharpness of the soft maximum of the height objective (1/m).
pub const HEIGHT_SOFTMAX_BETA: f64 = 200.0;

/// A point fixed on a body.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BodyPoint {
    /// Body index.
    pub body: usize,
    /// Location in the body frame (m).
    pub location: DVec3,
}

impl BodyPoint {
    /// Parses `joint_name` (the joint's centre, e.g. `ankle_r`) or `segment:x,y,z`.
    pub fn parse(model: &Model, spec: &str) -> Result<Self, String> {
        if let Some((segment, coords)) = spec.split_once(':') {
            let body = model
                .body_index(segment)
                .ok_or_else(|| format!("no segment named '{segment}'"))?;
            let v: Vec<f64> = coords
                .split(',')
                .map(|t| {
                    t.trim()
                        .parse::<f64>()
                        .map_err(|_| format!("'{t}' in '{spec}' is not a number"))
                })
                .collect::<Result<_, _>>()?;
            return match v.as_slice() {
                [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Self {
                    body,
                    location: DVec3::new(*x, *y, *z),
                }),
                _ => Err(format!("'{spec}': a point is segment:x,y,z with three finite numbers")),
            };
        }
        let j = model
            .joint_index(spec)
            .ok_or_else(|| format!("'{spec}' is neither a joint name nor segment:x,y,z"))?;
        let joint = &model.joints[j];
        Ok(Self {
            body: joint.child,
            location: joint.child_frame.translation,
        })
    }
}

/// What spacetime optimization minimizes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Objective {
    /// ∫ Σ (f/f^max)² dt (eq 35).
    Effort,
    /// ∫ Δθᵀ M Δθ dt against `reference` (eqs 36–37), M = diag(weights), one per DOF.
    Closeness {
        /// The user's motion.
        reference: SplineMotion,
        /// Weight per DOF.
        weights: Vec<f64>,
    },
    /// −max_t height of the point (eq 39): the point goes as high as it can.
    Height {
        /// The point.
        point: BodyPoint,
    },
    /// Σ wₖ Jₖ.
    Sum(Vec<(f64, Objective)>),
}

fn trapezoid(i: usize, n: usize) -> f64 {
    if i == 0 || i + 1 == n { 0.5 } else { 1.0 }
}

impl Objective {
    /// J and (into `grad`, when given) ∇J for `motion`. `eval` must be the problem's evaluation of
    /// `motion` (its samples' forces are read for effort), `ws`/`scratch` workspaces for the body.
    pub fn evaluate(
        &self,
        problem: &FeasibilityProblem,
        motion: &SplineMotion,
        ws: &mut SampleWorkspace,
        grad: Option<&mut [f64]>,
    ) -> Result<f64, String> {
        let n = problem.n_samples;
        let basis = CubicBasis::new(motion.control_points)?;
        let m = motion.control_points;
        let dt = motion.t_f / (n - 1) as f64;
        match self {
            Objective::Effort => {
                let j = effort(problem, motion, ws)?;
                if let Some(g) = grad {
                    let x0 = motion.to_vector();
                    let mut probe = motion.clone();
                    for (k, gk) in g.iter_mut().enumerate() {
                        // Inward at the upper bound (a joint's range end): the muscle paths
                        // are not continuous past it (see `feasibility::inward_step`).
                        let step = 1e-6 * (1.0 + x0[k].abs());
                        let h = if x0[k] + step > problem.upper[k] { -step } else { step };
                        let mut x = x0.clone();
                        x[k] += h;
                        probe.set_from_vector(&x);
                        *gk = (effort(problem, &probe, ws)? - j) / h;
                    }
                }
                Ok(j)
            }
            Objective::Closeness { reference, weights } => {
                if reference.dofs != motion.dofs || weights.len() != motion.dofs {
                    return Err("closeness: the reference and weights must match the motion's DOFs".into());
                }
                let mut g = grad;
                if let Some(g) = g.as_deref_mut() {
                    g.fill(0.0);
                }
                let nd = motion.dofs;
                let (mut q, mut qd, mut qdd) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
                let (mut r, mut rd, mut rdd) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
                let mut j = 0.0;
                for i in 0..n {
                    let u = problem.sample_u(i);
                    let w = trapezoid(i, n) * dt;
                    motion.evaluate(&basis, u, &mut q, &mut qd, &mut qdd);
                    reference.evaluate(&basis, u, &mut r, &mut rd, &mut rdd);
                    let at = basis.evaluate(u);
                    for d in 0..nd {
                        let delta = q[d] - r[d];
                        j += w * weights[d] * delta * delta;
                        if let Some(g) = g.as_deref_mut() {
                            for a in 0..4 {
                                g[d * m + at.first + a] += 2.0 * w * weights[d] * delta * at.value[a];
                            }
                        }
                    }
                }
                if let Some(g) = g {
                    let last = g.len() - 1;
                    g[last] = j / motion.t_f;
                }
                Ok(j)
            }
            Objective::Height { point } => height(problem, motion, ws, point, &basis, grad),
            Objective::Sum(parts) => {
                let mut total = 0.0;
                let mut g = grad;
                let mut part_grad = vec![0.0; problem.n_variables()];
                if let Some(g) = g.as_deref_mut() {
                    g.fill(0.0);
                }
                for (w, o) in parts {
                    let want = g.is_some();
                    total += w * o.evaluate(problem, motion, ws, want.then_some(&mut part_grad[..]))?;
                    if let Some(g) = g.as_deref_mut() {
                        for (a, b) in g.iter_mut().zip(&part_grad) {
                            *a += w * b;
                        }
                    }
                }
                Ok(total)
            }
        }
    }
}

fn effort(problem: &FeasibilityProblem, motion: &SplineMotion, ws: &mut SampleWorkspace) -> Result<f64, String> {
    let n = problem.n_samples;
    let dt = motion.t_f / (n - 1) as f64;
    ws.limits.reset();
    let mut j = 0.0;
    for i in 0..n {
        problem.sample_k(motion, i, ws)?;
        let mut sum = 0.0;
        for (f, fmax) in ws.forces.iter().zip(&ws.limits.max) {
            if *fmax > 0.0 {
                sum += (f / fmax).powi(2);
            }
        }
        j += trapezoid(i, n) * dt * sum;
        crate::sample::accept_sample(&problem.body, ws)?;
    }
    Ok(j)
}

fn height(
    problem: &FeasibilityProblem,
    motion: &SplineMotion,
    ws: &mut SampleWorkspace,
    point: &BodyPoint,
    basis: &CubicBasis,
    grad: Option<&mut [f64]>,
) -> Result<f64, String> {
    let n = problem.n_samples;
    let model = &problem.body.model;
    let tree = &problem.body.tree;
    let nd = motion.dofs;
    let (mut mq, mut mqd, mut mqdd) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
    let mut q = model.default_coordinates();
    let mut heights = Vec::with_capacity(n);
    let mut jac = vec![DVec3::ZERO; tree.nv];
    let mut dy_dq: Vec<Vec<f64>> = Vec::with_capacity(n);
    for i in 0..n {
        let u = problem.sample_u(i);
        motion.evaluate(basis, u, &mut mq, &mut mqd, &mut mqdd);
        for (d, &c) in problem.dofs.iter().enumerate() {
            q[c] = mq[d];
        }
        forward_kinematics_positions(tree, &mut ws.dynamics, &q);
        heights.push(ws.dynamics.point(point.body, point.location).y);
        point_jacobian(tree, &ws.dynamics, point.body, point.location, &mut jac);
        dy_dq.push(problem.dofs.iter().map(|&c| jac[c].y).collect());
    }
    let top = heights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let weights: Vec<f64> = heights
        .iter()
        .map(|y| (HEIGHT_SOFTMAX_BETA * (y - top)).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    let soft_max = top + total.ln() / HEIGHT_SOFTMAX_BETA;
    if let Some(g) = grad {
        g.fill(0.0);
        let m = motion.control_points;
        for i in 0..n {
            let w = weights[i] / total;
            let at = basis.evaluate(problem.sample_u(i));
            for d in 0..nd {
                for a in 0..4 {
                    g[d * m + at.first + a] -= w * dy_dq[i][d] * at.value[a];
                }
            }
        }
    }
    Ok(-soft_max)
}
