//! Position kinematics of the model tree: body poses in ground from the coordinates, and the
//! instantaneous motion each coordinate gives to the bodies it moves (its twist), which is what
//! point Jacobians and muscle moment arms are made of.
//!
//! The joint transform follows OpenSim's `CustomJoint` (Simbody's function-based mobilizer):
//! `R_FM = R(a₁,θ₁(q))·R(a₂,θ₂(q))·R(a₃,θ₃(q))` with each rotation about its axis in the frame
//! reached by the previous ones, and `p_FM = Σ sᵢ(q)·aᵢ` along translation axes fixed in F.

use glam::{DMat3, DVec3};

use crate::model::{AxisKind, Model};
use crate::transform::{Transform, rotation_about};

/// Reusable workspace for [`update_kinematics`]; sized once from the model.
#[derive(Clone, Debug)]
pub struct KinematicsData {
    /// Every coordinate's value, couplers applied.
    pub q: Vec<f64>,
    /// `X_ground_body` for every body.
    pub body_pose: Vec<Transform>,
    /// For each coordinate, its twist in ground about the ground origin, `(ω, v₀)`: a point
    /// `p` (in ground) fixed on any body the coordinate moves has `∂p/∂q = v₀ + ω × p`.
    /// Coordinates that no transform axis uses have a zero twist.
    pub coordinate_twist: Vec<(DVec3, DVec3)>,
    /// Coordinates used by each joint's axes (computed once).
    joint_coordinates: Vec<Vec<usize>>,
    /// `child_frame⁻¹` of each joint (computed once).
    child_frame_inverse: Vec<Transform>,
}

impl KinematicsData {
    /// A workspace for `model`, at its default pose.
    pub fn new(model: &Model) -> Self {
        let joint_coordinates = model
            .joints
            .iter()
            .map(|j| {
                let mut cs: Vec<usize> = j.axes.iter().filter_map(|a| a.coordinate).collect();
                cs.sort_unstable();
                cs.dedup();
                cs
            })
            .collect();
        let mut data = Self {
            q: model.default_coordinates(),
            body_pose: vec![Transform::IDENTITY; model.bodies.len()],
            coordinate_twist: vec![(DVec3::ZERO, DVec3::ZERO); model.coordinates.len()],
            joint_coordinates,
            child_frame_inverse: model.joints.iter().map(|j| j.child_frame.inverse()).collect(),
        };
        let q = data.q.clone();
        update_kinematics(model, &mut data, &q);
        data
    }

    /// Ground position of a point given in a body's frame.
    #[inline]
    pub fn point(&self, body: usize, local: DVec3) -> DVec3 {
        self.body_pose[body].transform_point(local)
    }
}

/// Computes body poses and coordinate twists for coordinates `q` (one value per model
/// coordinate; dependent coordinates are overwritten from their couplers). Allocates nothing.
pub fn update_kinematics(model: &Model, data: &mut KinematicsData, q: &[f64]) {
    data.q.copy_from_slice(q);
    model.apply_couplers(&mut data.q);
    for (i, joint) in model.joints.iter().enumerate() {
        let parent_pose = match joint.parent {
            Some(p) => data.body_pose[p],
            None => Transform::IDENTITY,
        };
        let frame_f = parent_pose.compose(&joint.parent_frame);
        for &c in &data.joint_coordinates[i] {
            data.coordinate_twist[c] = (DVec3::ZERO, DVec3::ZERO);
        }
        // X_FM and, per coordinate, its angular velocity and M-origin velocity in F.
        let mut rotation = DMat3::IDENTITY;
        let mut translation = DVec3::ZERO;
        for axis in &joint.axes {
            let x = axis.coordinate.map_or(0.0, |c| data.q[c]);
            let (value, slope, _) = axis.function.evaluate(x);
            match axis.kind {
                AxisKind::Rotation => {
                    if let Some(c) = axis.coordinate {
                        data.coordinate_twist[c].0 += slope * (rotation * axis.axis);
                    }
                    if value != 0.0 {
                        rotation *= rotation_about(axis.axis, value);
                    }
                }
                AxisKind::Translation => {
                    if let Some(c) = axis.coordinate {
                        data.coordinate_twist[c].1 += slope * axis.axis;
                    }
                    translation += value * axis.axis;
                }
            }
        }
        let m_origin = frame_f.transform_point(translation);
        for &c in &data.joint_coordinates[i] {
            let (w_f, v_f) = data.coordinate_twist[c];
            let w = frame_f.rotation * w_f;
            let v = frame_f.rotation * v_f - w.cross(m_origin);
            data.coordinate_twist[c] = (w, v);
        }
        let frame_m = frame_f.compose(&Transform::new(rotation, translation));
        data.body_pose[i] = frame_m.compose(&data.child_frame_inverse[i]);
    }
}

/// Whole-body centre of mass in ground, from poses already computed.
pub fn center_of_mass(model: &Model, data: &KinematicsData) -> DVec3 {
    let mut sum = DVec3::ZERO;
    let mut mass = 0.0;
    for (b, body) in model.bodies.iter().enumerate() {
        sum += body.mass * data.point(b, body.mass_center);
        mass += body.mass;
    }
    if mass > 0.0 { sum / mass } else { DVec3::ZERO }
}
