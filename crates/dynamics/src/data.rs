//! The reusable workspace of the dynamics algorithms (Pinocchio's `Data`): sized once from a
//! [`MultibodyModel`], filled in place by every call.

use glam::{DMat3, DVec3};
use nalgebra::{DMatrix, DVector, Matrix6, Vector6};

use crate::joint::JointState;
use crate::multibody::MultibodyModel;
use crate::spatial::{Force, Motion, SpatialInertia};

/// Workspace and results.
#[derive(Clone, Debug)]
pub struct DynamicsData {
    /// Body frame rotation in ground.
    pub body_rotation: Vec<DMat3>,
    /// Body frame origin in ground.
    pub body_origin: Vec<DVec3>,
    /// Joint parent frame F of each body's joint, in ground (rotation, origin).
    pub joint_frame_rotation: Vec<DMat3>,
    /// Origin of F in ground.
    pub joint_frame_origin: Vec<DVec3>,
    /// Body spatial velocities (ground frame, about the ground origin).
    pub velocity: Vec<Motion>,
    /// Body spatial accelerations (true accelerations after `forward_kinematics`; shifted by
    /// gravity inside RNEA and ABA).
    pub acceleration: Vec<Motion>,
    /// Motion-subspace column of every velocity coordinate, in ground.
    pub subspace: Vec<Motion>,
    /// Each body's bias acceleration `Ṡq̇ + V_parent ×ₘ V_rel` in ground.
    pub bias: Vec<Motion>,
    /// Each body's spatial inertia in ground.
    pub inertia: Vec<SpatialInertia>,
    /// RNEA: the spatial force each joint transmits to its subtree (ground frame).
    pub joint_force: Vec<Force>,
    /// Generalized forces (RNEA output).
    pub tau: Vec<f64>,
    /// Joint-space inertia matrix (CRBA output).
    pub mass_matrix: DMatrix<f64>,
    /// Accelerations (ABA output).
    pub qdd: Vec<f64>,
    /// Composite inertias (CRBA scratch).
    pub(crate) composite: Vec<SpatialInertia>,
    /// Joint evaluation scratch.
    pub(crate) joint: JointState,
    /// The last full kinematics pass's per-body joint velocity `S q̇` and bias `Ṡ q̇` (ground),
    /// with the q and v it was made at: what [`crate::rnea::rnea_incremental`] reuses.
    pub(crate) relative_velocity: Vec<Motion>,
    pub(crate) relative_bias: Vec<Motion>,
    pub(crate) pass_q: Vec<f64>,
    pub(crate) pass_v: Vec<f64>,
    /// Whether the poses and the two vectors above belong to `pass_q`, `pass_v`.
    pub(crate) pass_valid: bool,
    /// Incremental pass scratch: whether each body was placed again.
    pub(crate) replaced: Vec<bool>,
    /// ABA scratch: articulated inertias and bias forces.
    pub(crate) articulated: Vec<Matrix6<f64>>,
    pub(crate) articulated_bias: Vec<Vector6<f64>>,
    /// ABA scratch: U = I^A S per velocity coordinate, u per velocity coordinate.
    pub(crate) aba_u_cols: Vec<Vector6<f64>>,
    pub(crate) aba_u: DVector<f64>,
    /// ABA scratch: D⁻¹ per body (up to 6×6, stored full size).
    pub(crate) aba_d_inv: Vec<Matrix6<f64>>,
}

impl DynamicsData {
    /// A workspace for `model`.
    pub fn new(model: &MultibodyModel) -> Self {
        let nb = model.bodies.len();
        let nv = model.nv;
        Self {
            body_rotation: vec![DMat3::IDENTITY; nb],
            body_origin: vec![DVec3::ZERO; nb],
            joint_frame_rotation: vec![DMat3::IDENTITY; nb],
            joint_frame_origin: vec![DVec3::ZERO; nb],
            velocity: vec![Motion::ZERO; nb],
            acceleration: vec![Motion::ZERO; nb],
            subspace: vec![Motion::ZERO; nv],
            bias: vec![Motion::ZERO; nb],
            inertia: vec![SpatialInertia::ZERO; nb],
            joint_force: vec![Force::ZERO; nb],
            tau: vec![0.0; nv],
            mass_matrix: DMatrix::zeros(nv, nv),
            qdd: vec![0.0; nv],
            composite: vec![SpatialInertia::ZERO; nb],
            joint: JointState::default(),
            relative_velocity: vec![Motion::ZERO; nb],
            relative_bias: vec![Motion::ZERO; nb],
            pass_q: vec![0.0; model.nq],
            pass_v: vec![0.0; nv],
            pass_valid: false,
            replaced: vec![false; nb],
            articulated: vec![Matrix6::zeros(); nb],
            articulated_bias: vec![Vector6::zeros(); nb],
            aba_u_cols: vec![Vector6::zeros(); nv],
            aba_u: DVector::zeros(nv),
            aba_d_inv: vec![Matrix6::zeros(); nb],
        }
    }

    /// Ground position of a point given in body `b`'s frame.
    #[inline]
    pub fn point(&self, b: usize, local: DVec3) -> DVec3 {
        self.body_rotation[b] * local + self.body_origin[b]
    }
}
