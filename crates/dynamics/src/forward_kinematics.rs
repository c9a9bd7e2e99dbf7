//! Forward kinematics: body poses, spatial velocities and accelerations, motion subspaces and
//! bias accelerations, in ground. `forward_kinematics` gives true accelerations; the dynamics
//! algorithms call the same pass with the ground accelerating against gravity.

use glam::DVec3;

use crate::data::DynamicsData;
use crate::joint::joint_state;
use crate::multibody::MultibodyModel;
use crate::spatial::{Motion, SpatialInertia};

/// Poses, velocities and accelerations of every body for state `(q, v, a)`; also the motion
/// subspaces, bias accelerations and ground-frame inertias used by the dynamics.
pub fn forward_kinematics(model: &MultibodyModel, data: &mut DynamicsData, q: &[f64], v: &[f64], a: &[f64]) {
    kinematics_pass(model, data, q, v, Some(a), Motion::ZERO);
}

/// Poses only (plus subspaces and inertias) — what the mass matrix and COM need.
pub fn forward_kinematics_positions(model: &MultibodyModel, data: &mut DynamicsData, q: &[f64]) {
    let v_zero = [0.0f64; 6];
    for (i, body) in model.bodies.iter().enumerate() {
        let (nq, nv) = (body.joint.nq(), body.joint.nv());
        joint_state(body, &q[body.idx_q..body.idx_q + nq], &v_zero[..nv], &mut data.joint);
        place_body(model, data, i);
    }
}

/// Places body `i` from its joint state (already in `data.joint`): pose, subspace columns in
/// ground, inertia in ground.
#[inline]
fn place_body(model: &MultibodyModel, data: &mut DynamicsData, i: usize) {
    let body = &model.bodies[i];
    let (pr, po) = match body.parent {
        Some(p) => (data.body_rotation[p], data.body_origin[p]),
        None => (glam::DMat3::IDENTITY, DVec3::ZERO),
    };
    let fr = pr * body.parent_frame.rotation;
    let fo = pr * body.parent_frame.translation + po;
    data.joint_frame_rotation[i] = fr;
    data.joint_frame_origin[i] = fo;
    let js = &data.joint;
    let mr = fr * js.rotation;
    let mo = fr * js.translation + fo;
    let br = mr * body.body_in_child_frame.rotation;
    let bo = mr * body.body_in_child_frame.translation + mo;
    data.body_rotation[i] = br;
    data.body_origin[i] = bo;
    for k in 0..body.joint.nv() {
        let s = js.subspace[k];
        data.subspace[body.idx_v + k] = Motion::from_frame(fr, fo, s.angular, s.linear);
    }
    let c = br * body.com + bo;
    let i_com = br * body.inertia * br.transpose();
    data.inertia[i] = SpatialInertia::from_com(body.mass, c, i_com);
}

/// The full pass. `a = None` sets q̈ = 0 (bias accelerations only). `base` is the ground's
/// spatial acceleration (`−g` inside the dynamics).
pub(crate) fn kinematics_pass(
    model: &MultibodyModel,
    data: &mut DynamicsData,
    q: &[f64],
    v: &[f64],
    a: Option<&[f64]>,
    base: Motion,
) {
    for (i, body) in model.bodies.iter().enumerate() {
        let nq = body.joint.nq();
        let nv = body.joint.nv();
        let vj = &v[body.idx_v..body.idx_v + nv];
        joint_state(body, &q[body.idx_q..body.idx_q + nq], vj, &mut data.joint);
        place_body(model, data, i);
        let fr = data.joint_frame_rotation[i];
        let fo = data.joint_frame_origin[i];
        let js = &data.joint;
        let v_rel = Motion::from_frame(fr, fo, js.velocity.angular, js.velocity.linear);
        let c_rel = Motion::from_frame(fr, fo, js.bias.angular, js.bias.linear);
        let (vp, ap) = match body.parent {
            Some(p) => (data.velocity[p], data.acceleration[p]),
            None => (Motion::ZERO, base),
        };
        let bias = c_rel.add(&vp.cross_motion(&v_rel));
        data.bias[i] = bias;
        data.velocity[i] = vp.add(&v_rel);
        let mut acc = ap.add(&bias);
        if let Some(a) = a {
            for k in 0..nv {
                acc = acc.add(&data.subspace[body.idx_v + k].scale(a[body.idx_v + k]));
            }
        }
        data.acceleration[i] = acc;
    }
}

/// Classical (not spatial) acceleration of a body point given in body `b`'s frame, after
/// [`forward_kinematics`]: `a_P = A_lin + α × p + ω × v_P`.
pub fn point_acceleration(data: &DynamicsData, b: usize, local: DVec3) -> DVec3 {
    let p = data.point(b, local);
    let v = data.velocity[b];
    let a = data.acceleration[b];
    a.at_point(p) + v.angular.cross(v.at_point(p))
}

/// Velocity of a body point given in body `b`'s frame.
pub fn point_velocity(data: &DynamicsData, b: usize, local: DVec3) -> DVec3 {
    data.velocity[b].at_point(data.point(b, local))
}
