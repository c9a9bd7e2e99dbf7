//! Joint kinematics: a joint's transform X_FM(q), its motion subspace S(q) (one column per
//! velocity coordinate) and the velocity-product (bias) acceleration `c = Ṡ q̇`, all in the
//! joint's parent frame F about F's origin.
//!
//! For a function-based joint (OpenSim `CustomJoint`) the rotation is
//! `R(a₁,θ₁)R(a₂,θ₂)R(a₃,θ₃)` with `θᵢ = fᵢ(q)` and the translation `p = Σ sᵢ(q) aᵢ`. With
//! `uᵢ = R₁…Rᵢ₋₁ aᵢ` the i-th rotation axis in F, the relative angular velocity is
//! `ω = Σ θ̇ᵢ uᵢ` (θ̇ᵢ = fᵢ′ q̇) and its derivative `Σ θ̈ᵢ uᵢ + θ̇ᵢ (ω₍<ᵢ₎ × uᵢ)`; the
//! translation rate is `ṗ = Σ sᵢ′ q̇ aᵢ`, `p̈ = Σ (sᵢ″ q̇² + sᵢ′ q̈) aᵢ`. Spline-coupled knee
//! translations therefore enter S (through sᵢ′) and the bias (through sᵢ″).

use glam::{DMat3, DQuat, DVec3};
use sinew_core::model::AxisKind;
use sinew_core::transform::rotation_about;

use crate::multibody::{JointKind, MultibodyBody};
use crate::spatial::Motion;

/// A joint's state, in F about F's origin.
#[derive(Clone, Copy, Debug, Default)]
pub struct JointState {
    /// R_FM.
    pub rotation: DMat3,
    /// M's origin in F.
    pub translation: DVec3,
    /// Motion subspace columns (only the first `nv` are used).
    pub subspace: [Motion; 6],
    /// Relative spatial velocity `S q̇`.
    pub velocity: Motion,
    /// Bias acceleration `Ṡ q̇` (the relative spatial acceleration when q̈ = 0).
    pub bias: Motion,
}

/// Evaluates joint `body.joint` at its coordinates `q` (the joint's own slice, `nq` long) and
/// velocities `v` (`nv` long).
pub fn joint_state(body: &MultibodyBody, q: &[f64], v: &[f64], out: &mut JointState) {
    match &body.joint {
        JointKind::Function { axes, n } => {
            let mut rotation = DMat3::IDENTITY;
            let mut translation = DVec3::ZERO;
            let mut omega = DVec3::ZERO; // relative angular velocity so far
            let mut alpha_bias = DVec3::ZERO;
            let mut pdot = DVec3::ZERO;
            let mut pddot_bias = DVec3::ZERO;
            let mut w_cols = [DVec3::ZERO; 6];
            let mut p_cols = [DVec3::ZERO; 6];
            for a in axes {
                let (x, speed) = match a.coordinate {
                    Some(c) => (q[c], v[c]),
                    None => (0.0, 0.0),
                };
                let (value, d1, d2) = a.function.evaluate(x);
                match a.kind {
                    AxisKind::Rotation => {
                        let u = rotation * a.axis;
                        if let Some(c) = a.coordinate {
                            w_cols[c] += d1 * u;
                        }
                        let theta_dot = d1 * speed;
                        alpha_bias += d2 * speed * speed * u + theta_dot * omega.cross(u);
                        omega += theta_dot * u;
                        if value != 0.0 {
                            rotation *= rotation_about(a.axis, value);
                        }
                    }
                    AxisKind::Translation => {
                        if let Some(c) = a.coordinate {
                            p_cols[c] += d1 * a.axis;
                        }
                        translation += value * a.axis;
                        pdot += d1 * speed * a.axis;
                        pddot_bias += d2 * speed * speed * a.axis;
                    }
                }
            }
            out.rotation = rotation;
            out.translation = translation;
            let mut vel = Motion::ZERO;
            for c in 0..*n {
                // Velocity of the child point at F's origin: ṗ_M + ω × (0 − p).
                out.subspace[c] = Motion::new(w_cols[c], p_cols[c] - w_cols[c].cross(translation));
                vel = vel.add(&out.subspace[c].scale(v[c]));
            }
            out.velocity = vel;
            // d/dt (ṗ − ω × p) with q̈ = 0.
            out.bias = Motion::new(
                alpha_bias,
                pddot_bias - alpha_bias.cross(translation) - omega.cross(pdot),
            );
        }
        JointKind::FreeFlyer => {
            let quat = DQuat::from_xyzw(q[3], q[4], q[5], q[6]).normalize();
            let r = DMat3::from_quat(quat);
            let p = DVec3::new(q[0], q[1], q[2]);
            out.rotation = r;
            out.translation = p;
            let mut vel = Motion::ZERO;
            for k in 0..3 {
                let e = r.col(k);
                out.subspace[k] = Motion::new(DVec3::ZERO, e);
                out.subspace[k + 3] = Motion::new(e, p.cross(e));
            }
            for (col, speed) in out.subspace.iter().zip(v) {
                vel = vel.add(&col.scale(*speed));
            }
            out.velocity = vel;
            // Ṡ v = V_rel ×ₘ V_rel = 0: the subspace moves with the child itself.
            out.bias = Motion::ZERO;
        }
    }
}
