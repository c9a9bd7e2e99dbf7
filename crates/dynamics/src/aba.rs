//! Articulated-body algorithm: forward dynamics q̈ = M⁻¹(τ − C q̇ + g + Jᵀf_ext) in O(n).

use glam::DVec3;
use nalgebra::{Matrix6, Vector6};

use crate::data::DynamicsData;
use crate::error::{DynamicsResult, err};
use crate::forward_kinematics::kinematics_pass;
use crate::multibody::MultibodyModel;
use crate::rnea::ExternalForce;
use crate::spatial::{Force, Motion};

fn motion6(m: &Motion) -> Vector6<f64> {
    Vector6::new(
        m.angular.x,
        m.angular.y,
        m.angular.z,
        m.linear.x,
        m.linear.y,
        m.linear.z,
    )
}

fn force6(f: &Force) -> Vector6<f64> {
    Vector6::new(f.moment.x, f.moment.y, f.moment.z, f.force.x, f.force.y, f.force.z)
}

fn to_motion(v: &Vector6<f64>) -> Motion {
    Motion::new(DVec3::new(v[0], v[1], v[2]), DVec3::new(v[3], v[4], v[5]))
}

/// Accelerations `data.qdd` produced by generalized forces `tau` at state `(q, v)` with the
/// external forces applied. Fails (naming the joint) if a joint's articulated inertia is
/// singular, e.g. a massless chain with degrees of freedom.
pub fn aba<'d>(
    model: &MultibodyModel,
    data: &'d mut DynamicsData,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
    external: &[ExternalForce],
) -> DynamicsResult<&'d [f64]> {
    let base = Motion::new(DVec3::ZERO, -model.gravity);
    kinematics_pass(model, data, q, v, None, base);
    let nb = model.bodies.len();
    for i in 0..nb {
        let inertia = data.inertia[i];
        data.articulated[i] = inertia.to_matrix();
        let vel = data.velocity[i];
        data.articulated_bias[i] = force6(&vel.cross_force(&inertia.apply(&vel)));
    }
    for e in external {
        if e.body < nb {
            data.articulated_bias[e.body] -= force6(&e.wrench());
        }
    }
    for i in (0..nb).rev() {
        let body = &model.bodies[i];
        let nv = body.joint.nv();
        let ia = data.articulated[i];
        let pa = data.articulated_bias[i];
        let mut d = Matrix6::<f64>::identity();
        for k in 0..nv {
            let col = body.idx_v + k;
            data.aba_u_cols[col] = ia * motion6(&data.subspace[col]);
        }
        for r in 0..nv {
            let s_r = motion6(&data.subspace[body.idx_v + r]);
            for c in 0..nv {
                d[(r, c)] = s_r.dot(&data.aba_u_cols[body.idx_v + c]);
            }
            data.aba_u[body.idx_v + r] = tau[body.idx_v + r] - s_r.dot(&pa);
        }
        let Some(d_inv) = d.try_inverse() else {
            return err(format!(
                "joint '{}' has a singular articulated inertia (no mass beyond it?)",
                body.joint_name
            ));
        };
        data.aba_d_inv[i] = d_inv;
        if let Some(p) = body.parent {
            // Ia = IA − U D⁻¹ Uᵀ; pa = pA + Ia c + U D⁻¹ u.
            let mut ia_reduced = ia;
            let mut pa_reduced = pa;
            let mut dinv_u = [0.0; 6];
            for (r, slot) in dinv_u.iter_mut().enumerate().take(nv) {
                *slot = (0..nv).map(|c| d_inv[(r, c)] * data.aba_u[body.idx_v + c]).sum();
            }
            for r in 0..nv {
                let ur = data.aba_u_cols[body.idx_v + r];
                for c in 0..nv {
                    let uc = data.aba_u_cols[body.idx_v + c];
                    ia_reduced -= ur * uc.transpose() * d_inv[(r, c)];
                }
                pa_reduced += ur * dinv_u[r];
            }
            pa_reduced += ia_reduced * motion6(&data.bias[i]);
            data.articulated[p] += ia_reduced;
            data.articulated_bias[p] += pa_reduced;
        }
    }
    let base6 = motion6(&base);
    for i in 0..nb {
        let body = &model.bodies[i];
        let nv = body.joint.nv();
        let parent_acc = match body.parent {
            Some(p) => motion6(&data.acceleration[p]),
            None => base6,
        };
        let mut a = parent_acc + motion6(&data.bias[i]);
        let d_inv = data.aba_d_inv[i];
        let mut rhs = [0.0; 6];
        for (k, slot) in rhs.iter_mut().enumerate().take(nv) {
            *slot = data.aba_u[body.idx_v + k] - data.aba_u_cols[body.idx_v + k].dot(&a);
        }
        for r in 0..nv {
            let qdd: f64 = (0..nv).map(|c| d_inv[(r, c)] * rhs[c]).sum();
            data.qdd[body.idx_v + r] = qdd;
        }
        for k in 0..nv {
            a += motion6(&data.subspace[body.idx_v + k]) * data.qdd[body.idx_v + k];
        }
        data.acceleration[i] = to_motion(&a);
    }
    Ok(&data.qdd)
}
