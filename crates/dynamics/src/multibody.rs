//! The rigid-body tree the dynamics algorithms run on (Pinocchio's `Model`): bodies with their
//! inertia, each moved by one joint with `nq` position and `nv` velocity coordinates. Built from
//! a Sinew/OpenSim [`sinew_core::Model`] or joint by joint (e.g. Pinocchio's humanoid).

use glam::{DMat3, DVec3};
use sinew_core::Model;
use sinew_core::function::Function;
use sinew_core::model::AxisKind;
use sinew_core::transform::Transform;

use crate::error::{DynamicsResult, err};

/// One axis of a function-based joint.
#[derive(Clone, Debug, PartialEq)]
pub struct JointAxis {
    /// Rotation about or translation along the axis.
    pub kind: AxisKind,
    /// Unit axis in the joint's parent frame (rotations: in the frame after the previous ones).
    pub axis: DVec3,
    /// Index of the joint's own coordinate the function takes (0-based within the joint), or
    /// `None` for a constant offset.
    pub coordinate: Option<usize>,
    /// Angle or distance as a function of that coordinate.
    pub function: Function,
}

/// How a joint moves its child.
#[derive(Clone, Debug, PartialEq)]
pub enum JointKind {
    /// OpenSim's `CustomJoint` (Simbody's function-based mobilizer): rotations about their axes in
    /// order (body-fixed), then translations along axes fixed in the parent frame, each a
    /// function of one coordinate. Pin, slider, universal, gimbal, weld and Pinocchio's revolute
    /// chains are special cases. `nq = nv` = its number of coordinates.
    Function {
        /// The axes, rotations first.
        axes: Vec<JointAxis>,
        /// Number of coordinates.
        n: usize,
    },
    /// Pinocchio's free flyer: `q = [x, y, z, qx, qy, qz, qw]` (child origin in the parent frame,
    /// unit quaternion child → parent, scalar last), `v = [v, ω]` in the child frame (`v` the
    /// velocity of the child origin), `τ = [f, n]` in the child frame, `n` about its origin.
    FreeFlyer,
}

impl JointKind {
    /// Position coordinates.
    pub fn nq(&self) -> usize {
        match self {
            JointKind::Function { n, .. } => *n,
            JointKind::FreeFlyer => 7,
        }
    }

    /// Velocity coordinates.
    pub fn nv(&self) -> usize {
        match self {
            JointKind::Function { n, .. } => *n,
            JointKind::FreeFlyer => 6,
        }
    }
}

/// A body and the joint that moves it.
#[derive(Clone, Debug, PartialEq)]
pub struct MultibodyBody {
    /// Name.
    pub name: String,
    /// Parent body, `None` for ground.
    pub parent: Option<usize>,
    /// Joint type.
    pub joint: JointKind,
    /// Joint name.
    pub joint_name: String,
    /// First position coordinate of the joint in `q`.
    pub idx_q: usize,
    /// First velocity coordinate of the joint in `v`.
    pub idx_v: usize,
    /// The joint's parent frame F in the parent body frame.
    pub parent_frame: Transform,
    /// Body frame B in the joint's child frame M (`child_frame⁻¹`).
    pub body_in_child_frame: Transform,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame.
    pub com: DVec3,
    /// Rotational inertia about the centre of mass, body axes.
    pub inertia: DMat3,
}

/// The tree.
#[derive(Clone, Debug, PartialEq)]
pub struct MultibodyModel {
    /// Bodies, parents first.
    pub bodies: Vec<MultibodyBody>,
    /// Size of `q`.
    pub nq: usize,
    /// Size of `v`, `a` and `τ`.
    pub nv: usize,
    /// Gravity in ground.
    pub gravity: DVec3,
    /// For each velocity index, the body whose joint owns it.
    pub body_of_v: Vec<usize>,
}

impl MultibodyModel {
    /// An empty tree with this gravity.
    pub fn new(gravity: DVec3) -> Self {
        Self {
            bodies: Vec::new(),
            nq: 0,
            nv: 0,
            gravity,
            body_of_v: Vec::new(),
        }
    }

    /// Appends a body moved by `joint` from `parent` (whose index must be smaller), with the
    /// joint's parent frame `parent_frame` (in the parent body) and the body frame placed at the
    /// joint's child frame. Its coordinates are appended to `q` and `v`. Returns its index.
    #[allow(clippy::too_many_arguments)]
    pub fn add_body(
        &mut self,
        name: &str,
        parent: Option<usize>,
        joint_name: &str,
        joint: JointKind,
        parent_frame: Transform,
        mass: f64,
        com: DVec3,
        inertia: DMat3,
    ) -> DynamicsResult<usize> {
        let (nq, nv) = (joint.nq(), joint.nv());
        let (idx_q, idx_v) = (self.nq, self.nv);
        self.insert_body(
            name,
            parent,
            joint_name,
            joint,
            parent_frame,
            Transform::IDENTITY,
            idx_q,
            idx_v,
            mass,
            com,
            inertia,
        )?;
        self.nq += nq;
        self.nv += nv;
        Ok(self.bodies.len() - 1)
    }

    #[allow(clippy::too_many_arguments)]
    fn insert_body(
        &mut self,
        name: &str,
        parent: Option<usize>,
        joint_name: &str,
        joint: JointKind,
        parent_frame: Transform,
        body_in_child_frame: Transform,
        idx_q: usize,
        idx_v: usize,
        mass: f64,
        com: DVec3,
        inertia: DMat3,
    ) -> DynamicsResult<()> {
        let index = self.bodies.len();
        if let Some(p) = parent
            && p >= index
        {
            return err(format!("body '{name}': its parent (index {p}) must be added before it"));
        }
        if !(mass.is_finite() && mass >= 0.0 && com.is_finite() && inertia.is_finite()) {
            return err(format!(
                "body '{name}': mass, centre of mass and inertia must be finite, mass non-negative"
            ));
        }
        if let JointKind::Function { axes, n } = &joint {
            if *n > 6 {
                return err(format!("joint '{joint_name}': {n} coordinates; at most 6"));
            }
            if axes.iter().any(|a| a.coordinate.is_some_and(|c| c >= *n)) {
                return err(format!(
                    "joint '{joint_name}': an axis names a coordinate the joint does not have"
                ));
            }
        }
        for k in 0..joint.nv() {
            let v = idx_v + k;
            if self.body_of_v.len() <= v {
                self.body_of_v.resize(v + 1, usize::MAX);
            }
            self.body_of_v[v] = index;
        }
        self.bodies.push(MultibodyBody {
            name: name.to_string(),
            parent,
            joint,
            joint_name: joint_name.to_string(),
            idx_q,
            idx_v,
            parent_frame,
            body_in_child_frame,
            mass,
            com,
            inertia,
        });
        Ok(())
    }

    /// The tree of a Sinew/OpenSim model: `q` and `v` are the model's coordinates, in the model's
    /// order. Each joint's coordinates must be contiguous (as `.osim` files list them). Models
    /// with coordinate couplers, and leaf bodies without mass that have degrees of freedom
    /// (their accelerations would be undetermined), are refused with the reason.
    pub fn from_model(model: &Model) -> DynamicsResult<Self> {
        if let Some(c) = model.couplers.first() {
            return err(format!(
                "coordinate coupler '{}' ({} follows {}): kinematic constraints are not supported by the dynamics",
                c.name, model.coordinates[c.dependent].name, model.coordinates[c.independent].name
            ));
        }
        let mut tree = MultibodyModel::new(model.gravity);
        let n = model.coordinates.len();
        for (i, joint) in model.joints.iter().enumerate() {
            let own: Vec<usize> = (0..n).filter(|&c| model.coordinates[c].joint == i).collect();
            let first = own.first().copied().unwrap_or(0);
            if own.iter().enumerate().any(|(k, &c)| c != first + k) {
                return err(format!(
                    "joint '{}': its coordinates are not contiguous in the model's order",
                    joint.name
                ));
            }
            let axes = joint
                .axes
                .iter()
                .map(|a| JointAxis {
                    kind: a.kind,
                    axis: a.axis,
                    coordinate: a.coordinate.map(|c| c - first),
                    function: a.function.clone(),
                })
                .collect();
            let body = &model.bodies[i];
            tree.insert_body(
                &body.name,
                joint.parent,
                &joint.name,
                JointKind::Function { axes, n: own.len() },
                joint.parent_frame,
                joint.child_frame.inverse(),
                first,
                first,
                body.mass,
                body.mass_center,
                body.inertia_matrix(),
            )?;
        }
        tree.nq = n;
        tree.nv = n;
        tree.body_of_v.resize(n, usize::MAX);
        if let Some(c) = tree.body_of_v.iter().position(|&b| b == usize::MAX) {
            return err(format!(
                "coordinate '{}' belongs to no joint",
                model.coordinates[c].name
            ));
        }
        tree.check_massless_leaves()?;
        Ok(tree)
    }

    /// A body with degrees of freedom whose whole subtree has no mass makes the mass matrix
    /// singular: refuse it, naming it.
    fn check_massless_leaves(&self) -> DynamicsResult<()> {
        let mut subtree_mass: Vec<f64> = self.bodies.iter().map(|b| b.mass).collect();
        for i in (0..self.bodies.len()).rev() {
            if let Some(p) = self.bodies[i].parent {
                subtree_mass[p] += subtree_mass[i];
            }
        }
        for (i, b) in self.bodies.iter().enumerate() {
            if b.joint.nv() > 0 && subtree_mass[i] <= 0.0 {
                return err(format!(
                    "body '{}' has no mass (nor does anything below it) but its joint '{}' has {} degree(s) of freedom: its motion would be undetermined",
                    b.name,
                    b.joint_name,
                    b.joint.nv()
                ));
            }
        }
        Ok(())
    }

    /// Total mass.
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }

    /// Index of the body with this name.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }
}
