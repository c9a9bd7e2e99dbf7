//! The musculoskeletal model: bodies in a tree of joints, generalized coordinates, coordinate
//! couplers, Hill-type muscles with their paths, named muscle groups and foot soles.
//!
//! A `Model` is immutable once built (algorithms keep their scratch space in separate `Data`
//! workspaces). It serializes with serde: this is the project's own model format.

use std::collections::BTreeMap;

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, ModelResult};
use crate::function::Function;
use crate::transform::Transform;

/// Version of the serialized model format.
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// A rigid body (segment).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Body {
    /// Unique name, e.g. `femur_r`.
    pub name: String,
    /// Mass in kg.
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub mass_center: DVec3,
    /// Inertia about the centre of mass in body axes: `[xx, yy, zz, xy, xz, yz]` (kg·m²).
    pub inertia: [f64; 6],
    /// Meshes the source model shows on this body (visual only), each placed in the body frame.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub meshes: Vec<BodyMesh>,
}

/// A mesh drawn on a body (visual only): a file the source model names, scaled in its own frame
/// and placed in the body's. A vertex `v` of the file lies at
/// `placement.transform_point(scale * v)` in the body frame.
///
/// In the JSON model format it is `{"file": …, "placement": …, "scale": …}` (placement and
/// scale left out when identity and 1); a plain string, as older model files have it, is the
/// file with identity placement and unit scale.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "BodyMeshForm")]
pub struct BodyMesh {
    /// The mesh file's name as the source model gives it, e.g. `femur_r.vtp`.
    pub file: String,
    /// `X_body_mesh`: the pose of the mesh's frame in the body's frame.
    #[serde(skip_serializing_if = "Transform::is_identity")]
    pub placement: Transform,
    /// Scale factors along the mesh frame's axes (OpenSim `scale_factors`).
    #[serde(skip_serializing_if = "is_unit_scale")]
    pub scale: DVec3,
}

impl BodyMesh {
    /// A mesh in the body's own frame at its own size.
    pub fn new(file: impl Into<String>) -> Self {
        Self {
            file: file.into(),
            placement: Transform::IDENTITY,
            scale: DVec3::ONE,
        }
    }

    /// Where the mesh vertex `v` (in the file's frame and units) lies in the body frame.
    pub fn place(&self, v: DVec3) -> DVec3 {
        self.placement.transform_point(self.scale * v)
    }
}

fn is_unit_scale(scale: &DVec3) -> bool {
    *scale == DVec3::ONE
}

fn unit_scale() -> DVec3 {
    DVec3::ONE
}

/// The forms a [`BodyMesh`] is read from.
#[derive(Deserialize)]
#[serde(untagged)]
enum BodyMeshForm {
    /// The file name alone (model files before placements).
    File(String),
    /// The file with its placement and scale.
    Placed {
        file: String,
        #[serde(default)]
        placement: Transform,
        #[serde(default = "unit_scale")]
        scale: DVec3,
    },
}

impl From<BodyMeshForm> for BodyMesh {
    fn from(form: BodyMeshForm) -> Self {
        match form {
            BodyMeshForm::File(file) => BodyMesh::new(file),
            BodyMeshForm::Placed { file, placement, scale } => BodyMesh { file, placement, scale },
        }
    }
}

impl Body {
    /// The inertia tensor about the centre of mass as a symmetric matrix.
    pub fn inertia_matrix(&self) -> DMat3 {
        let [xx, yy, zz, xy, xz, yz] = self.inertia;
        DMat3::from_cols(DVec3::new(xx, xy, xz), DVec3::new(xy, yy, yz), DVec3::new(xz, yz, zz))
    }
}

/// Whether a transform axis rotates about or translates along its axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AxisKind {
    /// Rotation about the axis by `function(q)` radians.
    Rotation,
    /// Translation along the axis by `function(q)` metres.
    Translation,
}

/// One axis of a joint's spatial transform (OpenSim `TransformAxis`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TransformAxis {
    /// Rotation or translation.
    pub kind: AxisKind,
    /// Unit axis, expressed in the joint's parent frame F (for rotations: in the frame reached
    /// after the previous rotations of the same joint).
    pub axis: DVec3,
    /// The coordinate the function takes, or `None` for a constant offset.
    pub coordinate: Option<usize>,
    /// Amount of rotation (rad) or translation (m) as a function of the coordinate.
    pub function: Function,
}

/// A joint: how a child body moves relative to its parent.
///
/// `X_ground_child = X_ground_parent · parent_frame · X_FM(q) · child_frame⁻¹`, where
/// `X_FM(q)` has rotation `R(a₁,θ₁)R(a₂,θ₂)R(a₃,θ₃)` (rotation axes in order, body-fixed) and
/// translation `Σ sᵢ aᵢ` (translation axes, in F). This is OpenSim's `CustomJoint`; pin,
/// slider, weld, gimbal and universal joints are special cases.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// Unique name, e.g. `knee_r`.
    pub name: String,
    /// The OpenSim class it came from (`CustomJoint`, `PinJoint`, `WeldJoint`, …).
    pub source_type: String,
    /// Parent body index, `None` for ground.
    pub parent: Option<usize>,
    /// Child body index.
    pub child: usize,
    /// The joint's parent frame F in the parent body's frame.
    pub parent_frame: Transform,
    /// The joint's child frame M in the child body's frame.
    pub child_frame: Transform,
    /// Rotation axes first (applied in order), then translation axes.
    pub axes: Vec<TransformAxis>,
}

/// How a coordinate moves its joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionType {
    /// An angle (rad); `.mot` files in degrees convert it.
    Rotational,
    /// A length (m).
    Translational,
    /// Neither purely (OpenSim `coupled`); never converted from degrees.
    Coupled,
}

/// A generalized coordinate (degree of freedom).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Coordinate {
    /// Unique name, e.g. `knee_angle_r`.
    pub name: String,
    /// The joint it belongs to.
    pub joint: usize,
    /// Angle, length or coupled.
    pub motion_type: MotionType,
    /// Default value (rad or m).
    pub default_value: f64,
    /// Default speed.
    #[serde(default)]
    pub default_speed: f64,
    /// `[min, max]` of the physiological range.
    pub range: [f64; 2],
    /// Whether values are clamped to the range.
    #[serde(default)]
    pub clamped: bool,
    /// Whether the coordinate is locked at its default value.
    #[serde(default)]
    pub locked: bool,
    /// For a torque-driven degree of freedom (no muscles): the largest generalized force (N·m
    /// or N) its ideal actuator may exert; beyond it the excess counts as τ_ext. `None` when
    /// the source gives no limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strength: Option<f64>,
}

impl Coordinate {
    /// The range's width.
    pub fn span(&self) -> f64 {
        self.range[1] - self.range[0]
    }
}

/// A kinematic coupling: `q[dependent] = scale · function(q[independent])`
/// (OpenSim `CoordinateCouplerConstraint`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoordinateCoupler {
    /// Name of the constraint.
    pub name: String,
    /// The coordinate that follows.
    pub dependent: usize,
    /// The coordinate it follows.
    pub independent: usize,
    /// The coupling function.
    pub function: Function,
    /// Factor applied to the function.
    pub scale: f64,
}

/// Where a path point sits and when it is part of the path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum PathPointKind {
    /// Always on the path, fixed in its body.
    Fixed,
    /// On the path only while `range[0] ≤ q[coordinate] ≤ range[1]` (OpenSim
    /// `ConditionalPathPoint`).
    Conditional {
        /// The coordinate that switches the point.
        coordinate: usize,
        /// Inclusive range in which the point is active.
        range: [f64; 2],
    },
    /// Always on the path; each location component may follow a function of a coordinate
    /// (OpenSim `MovingPathPoint`). A component without a function keeps `location`'s value.
    Moving {
        /// `[x, y, z]` components: coordinate and function, or `None` for a fixed component.
        components: Box<[Option<(usize, Function)>; 3]>,
    },
}

/// One point of a muscle path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathPoint {
    /// Point name from the source model.
    pub name: String,
    /// The body it is fixed in.
    pub body: usize,
    /// Location in the body frame (m); for moving points, the value of fixed components.
    pub location: DVec3,
    /// Fixed, conditional or moving.
    pub kind: PathPointKind,
}

/// The muscle model a muscle came with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum MuscleClass {
    /// OpenSim `Thelen2003Muscle`.
    Thelen2003,
    /// OpenSim `Millard2012EquilibriumMuscle`.
    Millard2012Equilibrium,
    /// OpenSim `Schutte1993Muscle` (also `Schutte1993Muscle_Deprecated`): Delp 1990 SIMM curves.
    Schutte1993,
}

/// A Hill-type musculotendon actuator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Muscle {
    /// Unique name, e.g. `vas_int_r`.
    pub name: String,
    /// The muscle model.
    pub class: MuscleClass,
    /// F0, peak isometric force (N).
    pub max_isometric_force: f64,
    /// l^m_o, optimal fibre length (m).
    pub optimal_fiber_length: f64,
    /// l^t_s, tendon slack length (m).
    pub tendon_slack_length: f64,
    /// α_o, pennation at optimal fibre length (rad).
    pub pennation_angle_at_optimal: f64,
    /// Maximal contraction velocity in optimal fibre lengths per second.
    pub max_contraction_velocity: f64,
    /// Whether the muscle applies force (OpenSim `appliesForce`, or not `isDisabled`).
    pub enabled: bool,
    /// Every other numeric parameter of the source, by name (e.g. `FmaxTendonStrain`,
    /// `ForceVelocityCurve.isometric_slope`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub parameters: BTreeMap<String, f64>,
    /// Curves given as functions in the source, by property name (e.g.
    /// `tendon_force_length_curve`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub curves: BTreeMap<String, Function>,
    /// The path from origin to insertion.
    pub path: Vec<PathPoint>,
}

impl Muscle {
    /// Physiological cross-sectional area (m²) from F0 at 25 N/cm² (Friedrich & Brand 1990,
    /// as the paper uses it, §3).
    pub fn pcsa(&self) -> f64 {
        self.max_isometric_force / 25.0e4
    }

    /// A named numeric parameter.
    pub fn parameter(&self, name: &str) -> Option<f64> {
        self.parameters.get(name).copied()
    }
}

/// A named set of muscles (e.g. `vasti_r`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MuscleGroup {
    /// Group name.
    pub name: String,
    /// Member muscle indices.
    pub muscles: Vec<usize>,
}

/// A foot sole: the convex polygon (in the body frame, on its sole plane) that can bear weight.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sole {
    /// Name, e.g. `foot_r`.
    pub name: String,
    /// The body it belongs to.
    pub body: usize,
    /// Polygon vertices in the body frame, in order around the sole.
    pub polygon: Vec<DVec3>,
}

/// A musculoskeletal model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// Format version of the serialized model.
    pub format_version: u32,
    /// Model name.
    pub name: String,
    /// Authors and licence of the source data.
    #[serde(default)]
    pub credits: String,
    /// Where the model came from.
    #[serde(default)]
    pub origin: String,
    /// Gravity in ground (m/s²).
    pub gravity: DVec3,
    /// Bodies, ordered so that every parent comes before its children.
    pub bodies: Vec<Body>,
    /// `joints[i]` moves `bodies[i]` (its child is `i`).
    pub joints: Vec<Joint>,
    /// Generalized coordinates, in the source's order.
    pub coordinates: Vec<Coordinate>,
    /// Kinematic couplings between coordinates.
    #[serde(default)]
    pub couplers: Vec<CoordinateCoupler>,
    /// Muscles.
    pub muscles: Vec<Muscle>,
    /// Named muscle groups.
    #[serde(default)]
    pub groups: Vec<MuscleGroup>,
    /// Foot soles for balance.
    #[serde(default)]
    pub soles: Vec<Sole>,
}

impl Model {
    /// Index of the body with this name.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// Index of the coordinate with this name.
    pub fn coordinate_index(&self, name: &str) -> Option<usize> {
        self.coordinates.iter().position(|c| c.name == name)
    }

    /// Index of the muscle with this name.
    pub fn muscle_index(&self, name: &str) -> Option<usize> {
        self.muscles.iter().position(|m| m.name == name)
    }

    /// Index of the joint with this name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The group with this name.
    pub fn group(&self, name: &str) -> Option<&MuscleGroup> {
        self.groups.iter().find(|g| g.name == name)
    }

    /// Parent body of body `b` (`None` = ground).
    pub fn parent(&self, b: usize) -> Option<usize> {
        self.joints[b].parent
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }

    /// The default value of every coordinate, with couplers applied.
    pub fn default_coordinates(&self) -> Vec<f64> {
        let mut q: Vec<f64> = self.coordinates.iter().map(|c| c.default_value).collect();
        self.apply_couplers(&mut q);
        q
    }

    /// Sets each dependent coordinate from its independent one.
    pub fn apply_couplers(&self, q: &mut [f64]) {
        for c in &self.couplers {
            q[c.dependent] = c.scale * c.function.value(q[c.independent]);
        }
    }

    /// True when coordinate `i` is set by a coupler.
    pub fn is_dependent(&self, i: usize) -> bool {
        self.couplers.iter().any(|c| c.dependent == i)
    }

    /// Indices of the coordinates that are degrees of freedom (not set by a coupler).
    pub fn independent_coordinates(&self) -> Vec<usize> {
        (0..self.coordinates.len()).filter(|&i| !self.is_dependent(i)).collect()
    }

    /// True when body `descendant` is `ancestor` or lies below it in the tree.
    pub fn is_in_subtree(&self, ancestor: usize, descendant: usize) -> bool {
        let mut b = Some(descendant);
        while let Some(i) = b {
            if i == ancestor {
                return true;
            }
            b = self.joints[i].parent;
        }
        false
    }

    /// Checks the model's internal consistency: indices in range, the body order a tree order,
    /// one joint per coordinate, finite numbers, positive muscle parameters.
    pub fn validate(&self) -> ModelResult<()> {
        let nb = self.bodies.len();
        let nc = self.coordinates.len();
        if self.joints.len() != nb {
            return Err(ModelError::new(format!(
                "model has {} bodies but {} joints; every body needs exactly one joint",
                nb,
                self.joints.len()
            )));
        }
        for (i, b) in self.bodies.iter().enumerate() {
            if !(b.mass.is_finite() && b.mass >= 0.0) {
                return Err(ModelError::new(format!(
                    "body '{}': mass {} is not a non-negative number",
                    b.name, b.mass
                )));
            }
            if !b.mass_center.is_finite() || b.inertia.iter().any(|v| !v.is_finite()) {
                return Err(ModelError::new(format!(
                    "body '{}': mass centre or inertia is not finite",
                    b.name
                )));
            }
            if let Some(m) = b
                .meshes
                .iter()
                .find(|m| !m.placement.is_finite() || !m.scale.is_finite())
            {
                return Err(ModelError::new(format!(
                    "body '{}': mesh '{}' has a placement or scale that is not finite",
                    b.name, m.file
                )));
            }
            if self.bodies[..i].iter().any(|o| o.name == b.name) {
                return Err(ModelError::new(format!("two bodies are named '{}'", b.name)));
            }
        }
        for (i, j) in self.joints.iter().enumerate() {
            if j.child != i {
                return Err(ModelError::new(format!(
                    "joint '{}' is stored at {} but moves body {}",
                    j.name, i, j.child
                )));
            }
            if let Some(p) = j.parent
                && p >= i
            {
                return Err(ModelError::new(format!(
                    "joint '{}': parent body '{}' must come before child '{}'",
                    j.name,
                    self.bodies.get(p).map_or("?", |b| b.name.as_str()),
                    self.bodies[i].name
                )));
            }
            if !j.parent_frame.is_finite() || !j.child_frame.is_finite() {
                return Err(ModelError::new(format!("joint '{}': a frame is not finite", j.name)));
            }
            for a in &j.axes {
                if !a.axis.is_finite() || (a.axis.length() - 1.0).abs() > 1e-9 {
                    return Err(ModelError::new(format!(
                        "joint '{}': axis {:?} is not a unit vector",
                        j.name, a.axis
                    )));
                }
                if let Some(c) = a.coordinate
                    && (c >= nc || self.coordinates[c].joint != i)
                {
                    return Err(ModelError::new(format!(
                        "joint '{}': a transform axis uses a coordinate of another joint",
                        j.name
                    )));
                }
            }
        }
        for c in &self.coordinates {
            if c.joint >= nb {
                return Err(ModelError::new(format!(
                    "coordinate '{}': joint index out of range",
                    c.name
                )));
            }
            if !(c.default_value.is_finite() && c.range[0].is_finite() && c.range[1].is_finite())
                || c.range[0] > c.range[1]
            {
                return Err(ModelError::new(format!(
                    "coordinate '{}': default or range is not valid",
                    c.name
                )));
            }
        }
        for k in &self.couplers {
            if k.dependent >= nc || k.independent >= nc || k.dependent == k.independent {
                return Err(ModelError::new(format!(
                    "coupler '{}': coordinate indices are not valid",
                    k.name
                )));
            }
            if self.is_dependent(k.independent) {
                return Err(ModelError::new(format!(
                    "coupler '{}': its independent coordinate '{}' is itself coupled (chains are not supported)",
                    k.name, self.coordinates[k.independent].name
                )));
            }
        }
        for m in &self.muscles {
            let positive = [
                ("max_isometric_force", m.max_isometric_force),
                ("optimal_fiber_length", m.optimal_fiber_length),
                ("tendon_slack_length", m.tendon_slack_length),
                ("max_contraction_velocity", m.max_contraction_velocity),
            ];
            for (what, v) in positive {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(ModelError::new(format!(
                        "muscle '{}': {what} = {v} is not a non-negative number",
                        m.name
                    )));
                }
            }
            if m.path.len() < 2 {
                return Err(ModelError::new(format!(
                    "muscle '{}': a path needs at least 2 points",
                    m.name
                )));
            }
            for p in &m.path {
                if p.body >= nb || !p.location.is_finite() {
                    return Err(ModelError::new(format!(
                        "muscle '{}': path point '{}' is not valid",
                        m.name, p.name
                    )));
                }
                match &p.kind {
                    PathPointKind::Fixed => {}
                    PathPointKind::Conditional { coordinate, .. } => {
                        if *coordinate >= nc {
                            return Err(ModelError::new(format!(
                                "muscle '{}': point '{}' names no coordinate",
                                m.name, p.name
                            )));
                        }
                    }
                    PathPointKind::Moving { components } => {
                        if components.iter().flatten().any(|(c, _)| *c >= nc) {
                            return Err(ModelError::new(format!(
                                "muscle '{}': point '{}' names no coordinate",
                                m.name, p.name
                            )));
                        }
                    }
                }
            }
        }
        for g in &self.groups {
            if g.muscles.iter().any(|&m| m >= self.muscles.len()) {
                return Err(ModelError::new(format!(
                    "group '{}': muscle index out of range",
                    g.name
                )));
            }
        }
        for s in &self.soles {
            if s.body >= nb || s.polygon.len() < 3 || s.polygon.iter().any(|p| !p.is_finite()) {
                return Err(ModelError::new(format!(
                    "sole '{}': needs a body and at least 3 finite vertices",
                    s.name
                )));
            }
        }
        Ok(())
    }

    /// Reads a model in the project's JSON format.
    pub fn from_json_str(text: &str, source: &str) -> ModelResult<Model> {
        let model: Model = serde_json::from_str(text)
            .map_err(|e| ModelError::at(source, Some(e.line()), format!("not a Sinew model: {e}")))?;
        if model.format_version > MODEL_FORMAT_VERSION {
            return Err(ModelError::at(
                source,
                None,
                format!(
                    "model format version {} is newer than this Sinew understands ({})",
                    model.format_version, MODEL_FORMAT_VERSION
                ),
            ));
        }
        model.validate().map_err(|e| e.in_source(source))?;
        Ok(model)
    }

    /// The model in the project's JSON format.
    pub fn to_json_string(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}
