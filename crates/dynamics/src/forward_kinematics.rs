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
    // The velocities stay as they were: they no longer match these poses.
    data.pass_valid = false;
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
        let (nq, nv) = (body.joint.nq(), body.joint.nv());
        joint_state(
            body,
            &q[body.idx_q..body.idx_q + nq],
            &v[body.idx_v..body.idx_v + nv],
            &mut data.joint,
        );
        place_body(model, data, i);
        store_relative_motion(data, i);
        propagate_rates(model, data, i, a, base);
    }
    remember_pass(data, q, v);
}

/// [`kinematics_pass`] reusing the last pass where `q` and `v` leave it unchanged: a body is
/// placed again only when its joint's coordinates or its parent's pose changed, its joint's
/// velocity and bias are evaluated again only when those or its joint's speeds changed, and the
/// velocity and acceleration recursion (cheap) runs for every body. Every value is computed by
/// the same operations on the same inputs as in the full pass, so the result is bit-identical.
/// Falls back to the full pass when the workspace holds no complete pass.
pub(crate) fn kinematics_pass_incremental(
    model: &MultibodyModel,
    data: &mut DynamicsData,
    q: &[f64],
    v: &[f64],
    a: Option<&[f64]>,
    base: Motion,
) {
    if !data.pass_valid || data.pass_q.len() != q.len() || data.pass_v.len() != v.len() {
        kinematics_pass(model, data, q, v, a, base);
        return;
    }
    for (i, body) in model.bodies.iter().enumerate() {
        let (nq, nv) = (body.joint.nq(), body.joint.nv());
        let (qs, vs) = (body.idx_q..body.idx_q + nq, body.idx_v..body.idx_v + nv);
        let moved = q[qs.clone()] != data.pass_q[qs.clone()] || body.parent.is_some_and(|p| data.replaced[p]);
        let sped = v[vs.clone()] != data.pass_v[vs.clone()];
        if moved || sped {
            joint_state(body, &q[qs], &v[vs], &mut data.joint);
            if moved {
                place_body(model, data, i);
            }
            store_relative_motion(data, i);
        }
        data.replaced[i] = moved;
        propagate_rates(model, data, i, a, base);
    }
    remember_pass(data, q, v);
}

/// The joint's velocity and bias of body `i` (from `data.joint`) in ground.
#[inline]
fn store_relative_motion(data: &mut DynamicsData, i: usize) {
    let fr = data.joint_frame_rotation[i];
    let fo = data.joint_frame_origin[i];
    let js = &data.joint;
    data.relative_velocity[i] = Motion::from_frame(fr, fo, js.velocity.angular, js.velocity.linear);
    data.relative_bias[i] = Motion::from_frame(fr, fo, js.bias.angular, js.bias.linear);
}

/// Body `i`'s velocity, bias and acceleration from its parent's and its joint's.
#[inline]
fn propagate_rates(model: &MultibodyModel, data: &mut DynamicsData, i: usize, a: Option<&[f64]>, base: Motion) {
    let body = &model.bodies[i];
    let (v_rel, c_rel) = (data.relative_velocity[i], data.relative_bias[i]);
    let (vp, ap) = match body.parent {
        Some(p) => (data.velocity[p], data.acceleration[p]),
        None => (Motion::ZERO, base),
    };
    let bias = c_rel.add(&vp.cross_motion(&v_rel));
    data.bias[i] = bias;
    data.velocity[i] = vp.add(&v_rel);
    let mut acc = ap.add(&bias);
    if let Some(a) = a {
        for k in 0..body.joint.nv() {
            acc = acc.add(&data.subspace[body.idx_v + k].scale(a[body.idx_v + k]));
        }
    }
    data.acceleration[i] = acc;
}

fn remember_pass(data: &mut DynamicsData, q: &[f64], v: &[f64]) {
    data.pass_q.clear();
    data.pass_q.extend_from_slice(q);
    data.pass_v.clear();
    data.pass_v.extend_from_slice(v);
    data.pass_valid = true;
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
