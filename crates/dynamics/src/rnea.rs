//! Recursive Newton–Euler inverse dynamics (Featherstone), with external forces at points of
//! bodies (ground reactions): `τ = M(q) q̈ + C(q, q̇) q̇ − g(q) − Σ Jᵀ f_ext`.

use glam::DVec3;

use crate::data::DynamicsData;
use crate::forward_kinematics::{kinematics_pass, kinematics_pass_incremental};
use crate::multibody::MultibodyModel;
use crate::spatial::{Force, Motion};

/// A force applied to a body: `force` at the ground point `point`, plus a free `torque`, all in
/// ground coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExternalForce {
    /// The body it acts on.
    pub body: usize,
    /// Point of application in ground (m).
    pub point: DVec3,
    /// Force in ground (N).
    pub force: DVec3,
    /// Free moment in ground (N·m).
    pub torque: DVec3,
}

impl ExternalForce {
    /// As a spatial force about the ground origin.
    pub fn wrench(&self) -> Force {
        Force::at_point(self.point, self.force, self.torque)
    }
}

/// Inverse dynamics: the generalized forces `data.tau` that produce accelerations `a` at state
/// `(q, v)` with the external forces applied. Also leaves in `data.joint_force[i]` the spatial
/// force joint i transmits to its subtree (so `joint_force[0]` of a floating base is the
/// wrench the ground would have to supply through it). Returns `&data.tau`. Allocates nothing.
pub fn rnea<'d>(
    model: &MultibodyModel,
    data: &'d mut DynamicsData,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    external: &[ExternalForce],
) -> &'d [f64] {
    let base = Motion::new(DVec3::ZERO, -model.gravity);
    kinematics_pass(model, data, q, v, Some(a), base);
    backward_pass(model, data, external);
    &data.tau
}

/// [`rnea`], reusing what the workspace's last pass computed where `q` and `v` leave it
/// unchanged (poses of the bodies above the changed coordinates, joint velocities of unchanged
/// speeds): the same result bit for bit, several times cheaper when one coordinate, speed or
/// acceleration changed — what finite differences along one DOF need.
pub fn rnea_incremental<'d>(
    model: &MultibodyModel,
    data: &'d mut DynamicsData,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    external: &[ExternalForce],
) -> &'d [f64] {
    let base = Motion::new(DVec3::ZERO, -model.gravity);
    kinematics_pass_incremental(model, data, q, v, Some(a), base);
    backward_pass(model, data, external);
    &data.tau
}

/// The backward pass of [`rnea`] again, with other external forces: after `rnea(model, data,
/// q, v, a, _)` this gives exactly what `rnea(model, data, q, v, a, external)` would, without
/// repeating the kinematics (the poses, velocities and accelerations in `data` are reused).
pub fn rnea_with_external<'d>(
    model: &MultibodyModel,
    data: &'d mut DynamicsData,
    external: &[ExternalForce],
) -> &'d [f64] {
    backward_pass(model, data, external);
    &data.tau
}

/// Nonlinear effects `C(q, v) v − g(q)`: RNEA with zero acceleration and no external force.
pub fn nonlinear_effects<'d>(model: &MultibodyModel, data: &'d mut DynamicsData, q: &[f64], v: &[f64]) -> &'d [f64] {
    let base = Motion::new(DVec3::ZERO, -model.gravity);
    kinematics_pass(model, data, q, v, None, base);
    backward_pass(model, data, &[]);
    &data.tau
}

fn backward_pass(model: &MultibodyModel, data: &mut DynamicsData, external: &[ExternalForce]) {
    for i in 0..model.bodies.len() {
        let inertia = &data.inertia[i];
        let vel = data.velocity[i];
        let momentum = inertia.apply(&vel);
        data.joint_force[i] = inertia.apply(&data.acceleration[i]).add(&vel.cross_force(&momentum));
    }
    for e in external {
        if e.body < data.joint_force.len() {
            data.joint_force[e.body] = data.joint_force[e.body].sub(&e.wrench());
        }
    }
    for i in (0..model.bodies.len()).rev() {
        let body = &model.bodies[i];
        let f = data.joint_force[i];
        for k in 0..body.joint.nv() {
            let col = body.idx_v + k;
            data.tau[col] = data.subspace[col].dot(&f);
        }
        if let Some(p) = body.parent {
            data.joint_force[p] = data.joint_force[p].add(&f);
        }
    }
}
