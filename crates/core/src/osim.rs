//! Import of OpenSim `.osim` models (format 4.x, and the 2.x/3.x layout of `Version="20303"`).
//!
//! Covered: bodies (mass, centre of mass, inertia, meshes with their scale factors); `CustomJoint` with its
//! `SpatialTransform`, `PinJoint`, `SliderJoint`, `WeldJoint`, `GimbalJoint`, `UniversalJoint`;
//! offset frames; coordinates (range, default, clamped, locked); `CoordinateCouplerConstraint`;
//! muscles of classes `Thelen2003Muscle`, `Millard2012EquilibriumMuscle`, `Schutte1993Muscle`
//! (and `_Deprecated`) with their parameters and curves; `GeometryPath` with `PathPoint`,
//! `ConditionalPathPoint` and `MovingPathPoint`; functions `Constant`, `LinearFunction`,
//! `SimmSpline`, `NaturalCubicSpline`, `PiecewiseLinearFunction`, `PolynomialFunction`,
//! `MultiplierFunction`; force-set groups.
//!
//! Anything that would change the mechanics and is not supported (wrap objects, other force
//! elements, other constraints, other joint types) is an error naming the element and its
//! line. Visual elements (geometry, appearance), markers, probes and controllers are skipped.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use glam::DVec3;
use roxmltree::{Document, Node};

use crate::error::{ModelError, ModelResult};
use crate::function::Function;
use crate::model::*;
use crate::spline::CubicSpline;
use crate::transform::Transform;

/// Reads an `.osim` file.
pub fn load_osim(path: &Path) -> ModelResult<Model> {
    let (text, source) = crate::text_file::read_text(path, "an .osim file")?;
    parse_osim(&text, &source)
}

/// Parses the text of an `.osim` file; `source` names it in errors.
pub fn parse_osim(text: &str, source: &str) -> ModelResult<Model> {
    let options = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    let doc = Document::parse_with_options(text, options).map_err(|e| {
        ModelError::at(
            source,
            Some(e.pos().row as usize),
            format!("XML is not well formed: {e}"),
        )
    })?;
    let reader = Reader { doc: &doc, source };
    reader.read_model()
}

/// Names of the function elements the importer understands.
const FUNCTION_TAGS: &[&str] = &[
    "Constant",
    "LinearFunction",
    "SimmSpline",
    "NaturalCubicSpline",
    "PiecewiseLinearFunction",
    "PolynomialFunction",
    "MultiplierFunction",
];

/// Function classes OpenSim has that this importer does not.
const UNSUPPORTED_FUNCTION_TAGS: &[&str] = &[
    "GCVSpline",
    "StepFunction",
    "Sine",
    "PiecewiseConstantFunction",
    "MultivariatePolynomialFunction",
    "LinearFunctionXYZ",
    "FunctionThresholdCondition",
    "ExpressionBasedCoordinateForce",
];

const MUSCLE_TAGS: &[&str] = &[
    "Thelen2003Muscle",
    "Millard2012EquilibriumMuscle",
    "Schutte1993Muscle",
    "Schutte1993Muscle_Deprecated",
];

/// Muscle properties read into dedicated fields (everything else numeric goes to `parameters`).
const MUSCLE_CORE_FIELDS: &[&str] = &[
    "max_isometric_force",
    "optimal_fiber_length",
    "tendon_slack_length",
    "pennation_angle_at_optimal",
    "max_contraction_velocity",
];

struct Reader<'a, 'input> {
    doc: &'a Document<'input>,
    source: &'a str,
}

/// A body's joint as read, before the tree is ordered.
struct RawJoint<'a, 'input> {
    node: Node<'a, 'input>,
    name: String,
    source_type: String,
    parent: String,
    child: String,
    parent_frame: Transform,
    child_frame: Transform,
    coordinates: Vec<Node<'a, 'input>>,
    axes: Vec<RawAxis>,
}

struct RawAxis {
    kind: AxisKind,
    axis: DVec3,
    coordinate: Option<String>,
    function: Function,
    line: usize,
}

struct RawBody {
    name: String,
    mass: f64,
    mass_center: DVec3,
    inertia: [f64; 6],
    meshes: Vec<BodyMesh>,
}

fn last_component(path: &str) -> &str {
    path.trim().rsplit('/').next().unwrap_or("").trim()
}

fn elements<'a, 'input>(node: Node<'a, 'input>) -> impl Iterator<Item = Node<'a, 'input>> {
    node.children().filter(|n| n.is_element())
}

fn child<'a, 'input>(node: Node<'a, 'input>, name: &str) -> Option<Node<'a, 'input>> {
    elements(node).find(|n| n.tag_name().name() == name)
}

/// The `objects` children of a set element such as `<BodySet>`.
fn set_objects<'a, 'input>(set: Option<Node<'a, 'input>>) -> Vec<Node<'a, 'input>> {
    set.and_then(|s| child(s, "objects"))
        .map(|o| elements(o).collect())
        .unwrap_or_default()
}

fn name_of(node: Node) -> String {
    node.attribute("name").unwrap_or("").to_string()
}

impl<'a, 'input> Reader<'a, 'input> {
    fn line(&self, node: Node) -> usize {
        self.doc.text_pos_at(node.range().start).row as usize
    }

    fn err(&self, node: Node, message: impl Into<String>) -> ModelError {
        ModelError::at(self.source, Some(self.line(node)), message)
    }

    fn text(&self, node: Node<'a, 'input>) -> &'a str {
        node.text().unwrap_or("").trim()
    }

    fn numbers(&self, node: Node<'a, 'input>) -> ModelResult<Vec<f64>> {
        let tag = node.tag_name().name();
        self.text(node)
            .split_whitespace()
            .map(|t| {
                let v: f64 = t
                    .parse()
                    .map_err(|_| self.err(node, format!("<{tag}>: '{t}' is not a number")))?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(self.err(node, format!("<{tag}>: value '{t}' is not finite")))
                }
            })
            .collect()
    }

    fn number(&self, node: Node<'a, 'input>) -> ModelResult<f64> {
        let v = self.numbers(node)?;
        match v.as_slice() {
            [x] => Ok(*x),
            _ => Err(self.err(
                node,
                format!("<{}>: expected one number, found {}", node.tag_name().name(), v.len()),
            )),
        }
    }

    fn child_number(&self, node: Node<'a, 'input>, name: &str) -> ModelResult<Option<f64>> {
        child(node, name).map(|c| self.number(c)).transpose()
    }

    fn vec3(&self, node: Node<'a, 'input>) -> ModelResult<DVec3> {
        let v = self.numbers(node)?;
        match v.as_slice() {
            [x, y, z] => Ok(DVec3::new(*x, *y, *z)),
            _ => Err(self.err(
                node,
                format!("<{}>: expected 3 numbers, found {}", node.tag_name().name(), v.len()),
            )),
        }
    }

    fn child_vec3(&self, node: Node<'a, 'input>, name: &str) -> ModelResult<Option<DVec3>> {
        child(node, name).map(|c| self.vec3(c)).transpose()
    }

    fn boolean(&self, node: Node<'a, 'input>) -> ModelResult<bool> {
        match self.text(node).to_ascii_lowercase().as_str() {
            "true" | "1" | "yes" => Ok(true),
            "false" | "0" | "no" => Ok(false),
            other => Err(self.err(
                node,
                format!("<{}>: '{other}' is not true or false", node.tag_name().name()),
            )),
        }
    }

    fn child_bool(&self, node: Node<'a, 'input>, name: &str) -> ModelResult<Option<bool>> {
        child(node, name).map(|c| self.boolean(c)).transpose()
    }

    fn read_model(&self) -> ModelResult<Model> {
        let root = self.doc.root_element();
        let (version, model_node) = if root.tag_name().name() == "OpenSimDocument" {
            let version = root
                .attribute("Version")
                .and_then(|v| v.trim().parse::<u32>().ok())
                .unwrap_or(40000);
            let m = child(root, "Model").ok_or_else(|| self.err(root, "<OpenSimDocument> has no <Model>"))?;
            (version, m)
        } else if root.tag_name().name() == "Model" {
            (40000, root)
        } else {
            return Err(self.err(
                root,
                format!(
                    "root element is <{}>, not <OpenSimDocument> or <Model>: not an OpenSim model",
                    root.tag_name().name()
                ),
            ));
        };
        let name = name_of(model_node);
        let credits = child(model_node, "credits")
            .map(|c| self.text(c).to_string())
            .unwrap_or_default();
        let gravity = self
            .child_vec3(model_node, "gravity")?
            .unwrap_or(DVec3::new(0.0, -9.80665, 0.0));

        // Bodies and their joints.
        let mut raw_bodies = Vec::new();
        let mut raw_joints = Vec::new();
        let mut ground_name = "ground".to_string();
        if let Some(g) = child(model_node, "Ground") {
            ground_name = name_of(g);
            self.reject_wrap_objects(g)?;
        }
        for b in set_objects(child(model_node, "BodySet")) {
            if b.tag_name().name() != "Body" {
                return Err(self.err(
                    b,
                    format!(
                        "<{}> in the BodySet is not supported (only <Body>)",
                        b.tag_name().name()
                    ),
                ));
            }
            self.reject_wrap_objects(b)?;
            let body_name = name_of(b);
            if version < 30000 && body_name == ground_name {
                continue;
            }
            raw_bodies.push(self.read_body(b, version)?);
            if version < 30000
                && let Some(jset) = child(b, "Joint")
            {
                for j in elements(jset) {
                    raw_joints.push(self.read_joint_v3(j, &body_name)?);
                }
            }
        }
        if version >= 30000 {
            for j in set_objects(child(model_node, "JointSet")) {
                raw_joints.push(self.read_joint_v4(j)?);
            }
        }

        let (bodies, joint_of_body) = self.order_tree(&raw_bodies, &raw_joints, &ground_name)?;
        let body_names: Vec<String> = bodies.iter().map(|b| b.name.clone()).collect();
        let body_index: HashMap<&str, usize> = body_names.iter().enumerate().map(|(i, b)| (b.as_str(), i)).collect();

        // Coordinates in the source's order: joints in file order, coordinates within.
        let mut coordinates = Vec::new();
        let mut coordinate_nodes = Vec::new();
        let mut coordinate_index: HashMap<String, usize> = HashMap::new();
        for rj in &raw_joints {
            let child_index = body_index[rj.child.as_str()];
            for c in &rj.coordinates {
                let cname = name_of(*c);
                if coordinate_index.contains_key(&cname) {
                    return Err(self.err(*c, format!("coordinate '{cname}' is defined twice")));
                }
                coordinate_index.insert(cname.clone(), coordinates.len());
                coordinates.push(self.read_coordinate(*c, child_index)?);
                coordinate_nodes.push(*c);
            }
        }

        // Joints in body order.
        let mut joints = Vec::with_capacity(bodies.len());
        for (i, &rj_index) in joint_of_body.iter().enumerate() {
            let rj = &raw_joints[rj_index];
            let parent = if rj.parent == ground_name {
                None
            } else {
                Some(body_index[rj.parent.as_str()])
            };
            let mut axes = Vec::new();
            for a in &rj.axes {
                let coordinate = match &a.coordinate {
                    None => None,
                    Some(cn) => {
                        let ci = *coordinate_index.get(cn).ok_or_else(|| {
                            ModelError::at(
                                self.source,
                                Some(a.line),
                                format!("joint '{}': transform axis uses unknown coordinate '{cn}'", rj.name),
                            )
                        })?;
                        if coordinates[ci].joint != i {
                            return Err(ModelError::at(
                                self.source,
                                Some(a.line),
                                format!("joint '{}': coordinate '{cn}' belongs to another joint", rj.name),
                            ));
                        }
                        Some(ci)
                    }
                };
                axes.push(TransformAxis {
                    kind: a.kind,
                    axis: a.axis,
                    coordinate,
                    function: a.function.clone(),
                });
            }
            joints.push(Joint {
                name: rj.name.clone(),
                source_type: rj.source_type.clone(),
                parent,
                child: i,
                parent_frame: rj.parent_frame,
                child_frame: rj.child_frame,
                axes,
            });
        }
        // Motion types not given by the file follow from how each coordinate is used.
        for (ci, c) in coordinates.iter_mut().enumerate() {
            if child(coordinate_nodes[ci], "motion_type").is_none() {
                c.motion_type = infer_motion_type(&joints[c.joint], ci);
            }
        }
        // Coordinates that no transform axis uses are kept: they still have values in motions.

        let mut model = Model {
            format_version: MODEL_FORMAT_VERSION,
            name,
            credits,
            origin: format!("imported from {}", self.source),
            gravity,
            bodies: bodies
                .into_iter()
                .map(|b| Body {
                    name: b.name,
                    mass: b.mass,
                    mass_center: b.mass_center,
                    inertia: b.inertia,
                    meshes: b.meshes,
                })
                .collect(),
            joints,
            coordinates,
            couplers: Vec::new(),
            muscles: Vec::new(),
            groups: Vec::new(),
            soles: Vec::new(),
        };

        model.couplers = self.read_constraints(model_node, &coordinate_index)?;
        let force_set = child(model_node, "ForceSet");
        for f in set_objects(force_set) {
            if let Some(m) = self.read_force(f, &body_index, &coordinate_index, &ground_name)? {
                if model.muscle_index(&m.name).is_some() {
                    return Err(self.err(f, format!("muscle '{}' is defined twice", m.name)));
                }
                model.muscles.push(m);
            }
        }
        if let Some(groups) = force_set.and_then(|s| child(s, "groups")) {
            for g in elements(groups) {
                let members = child(g, "members").map(|m| self.text(m)).unwrap_or("");
                let muscles: Vec<usize> = members
                    .split_whitespace()
                    .filter_map(|n| model.muscle_index(n))
                    .collect();
                if !muscles.is_empty() {
                    model.groups.push(MuscleGroup {
                        name: name_of(g),
                        muscles,
                    });
                }
            }
        }
        self.reject_unsupported_components(model_node)?;
        model.validate().map_err(|e| e.in_source(self.source))?;
        Ok(model)
    }

    fn reject_wrap_objects(&self, frame: Node<'a, 'input>) -> ModelResult<()> {
        if let Some(first) = set_objects(child(frame, "WrapObjectSet")).first() {
            return Err(self.err(
                *first,
                format!(
                    "wrap object <{} name=\"{}\"> is not supported: muscle wrapping would change the path lengths",
                    first.tag_name().name(),
                    name_of(*first)
                ),
            ));
        }
        Ok(())
    }

    fn reject_unsupported_components(&self, model_node: Node<'a, 'input>) -> ModelResult<()> {
        if let Some(first) = set_objects(child(model_node, "ComponentSet")).first() {
            return Err(self.err(
                *first,
                format!("model component <{}> is not supported", first.tag_name().name()),
            ));
        }
        // ContactGeometrySet is geometry only: without contact forces (rejected in the force
        // set) it changes nothing, so it is skipped.
        Ok(())
    }

    fn read_body(&self, b: Node<'a, 'input>, version: u32) -> ModelResult<RawBody> {
        let name = name_of(b);
        if name.is_empty() {
            return Err(self.err(b, "a <Body> has no name"));
        }
        let mass = self.child_number(b, "mass")?.unwrap_or(0.0);
        if mass < 0.0 {
            return Err(self.err(b, format!("body '{name}': negative mass {mass}")));
        }
        let mass_center = self.child_vec3(b, "mass_center")?.unwrap_or(DVec3::ZERO);
        let inertia = if let Some(node) = child(b, "inertia") {
            let v = self.numbers(node)?;
            match v.len() {
                6 => [v[0], v[1], v[2], v[3], v[4], v[5]],
                3 => [v[0], v[1], v[2], 0.0, 0.0, 0.0],
                n => {
                    return Err(self.err(
                        node,
                        format!("body '{name}': <inertia> needs 6 numbers (xx yy zz xy xz yz), found {n}"),
                    ));
                }
            }
        } else {
            let mut out = [0.0; 6];
            for (k, tag) in [
                "inertia_xx",
                "inertia_yy",
                "inertia_zz",
                "inertia_xy",
                "inertia_xz",
                "inertia_yz",
            ]
            .iter()
            .enumerate()
            {
                out[k] = self.child_number(b, tag)?.unwrap_or(0.0);
            }
            out
        };
        let mut meshes = Vec::new();
        if version >= 30000 {
            if let Some(g) = child(b, "attached_geometry") {
                for m in elements(g) {
                    if let Some(f) = child(m, "mesh_file") {
                        let scale = self.child_vec3(m, "scale_factors")?.unwrap_or(DVec3::ONE);
                        meshes.push(BodyMesh {
                            scale,
                            ..BodyMesh::new(self.text(f))
                        });
                    }
                }
            }
        } else if let Some(vis) = child(b, "VisibleObject")
            && let Some(files) = child(vis, "geometry_files")
        {
            // The 2.x layout: one scale and one transform (X-Y-Z body-fixed rotations in rad,
            // then the translation) for all of the body's files.
            let scale = self.child_vec3(vis, "scale_factors")?.unwrap_or(DVec3::ONE);
            let placement = match child(vis, "transform") {
                Some(t) => match self.numbers(t)?.as_slice() {
                    [rx, ry, rz, tx, ty, tz] => {
                        Transform::from_xyz_body_fixed(DVec3::new(*rx, *ry, *rz), DVec3::new(*tx, *ty, *tz))
                    }
                    v => {
                        return Err(self.err(
                            t,
                            format!(
                                "body '{name}': <transform> needs 6 numbers (rX rY rZ tx ty tz), found {}",
                                v.len()
                            ),
                        ));
                    }
                },
                None => Transform::IDENTITY,
            };
            meshes.extend(self.text(files).split_whitespace().map(|file| BodyMesh {
                file: file.to_string(),
                placement,
                scale,
            }));
        }
        Ok(RawBody {
            name,
            mass,
            mass_center,
            inertia,
            meshes,
        })
    }

    /// Resolves a frame path of a 4.x joint to (body name, offset of the frame in that body).
    fn resolve_frame(&self, joint: Node<'a, 'input>, path: &str, depth: usize) -> ModelResult<(String, Transform)> {
        let leaf = last_component(path);
        if depth > 8 {
            return Err(self.err(joint, format!("offset frame '{leaf}' refers to itself")));
        }
        if let Some(frames) = child(joint, "frames") {
            for f in elements(frames) {
                if name_of(f) == leaf {
                    if f.tag_name().name() != "PhysicalOffsetFrame" {
                        return Err(self.err(f, format!("frame type <{}> is not supported", f.tag_name().name())));
                    }
                    let parent = child(f, "socket_parent").map(|p| self.text(p)).unwrap_or("");
                    let translation = self.child_vec3(f, "translation")?.unwrap_or(DVec3::ZERO);
                    let orientation = self.child_vec3(f, "orientation")?.unwrap_or(DVec3::ZERO);
                    let (body, base) = self.resolve_frame(joint, parent, depth + 1)?;
                    return Ok((
                        body,
                        base.compose(&Transform::from_xyz_body_fixed(orientation, translation)),
                    ));
                }
            }
        }
        Ok((leaf.to_string(), Transform::IDENTITY))
    }

    fn read_joint_v4(&self, j: Node<'a, 'input>) -> ModelResult<RawJoint<'a, 'input>> {
        let name = name_of(j);
        let parent_path = child(j, "socket_parent_frame").map(|n| self.text(n)).unwrap_or("");
        let child_path = child(j, "socket_child_frame").map(|n| self.text(n)).unwrap_or("");
        if parent_path.is_empty() || child_path.is_empty() {
            return Err(self.err(
                j,
                format!("joint '{name}': needs <socket_parent_frame> and <socket_child_frame>"),
            ));
        }
        let (parent, parent_frame) = self.resolve_frame(j, parent_path, 0)?;
        let (child_body, child_frame) = self.resolve_frame(j, child_path, 0)?;
        let coordinates: Vec<Node> = child(j, "coordinates")
            .map(|c| elements(c).filter(|n| n.tag_name().name() == "Coordinate").collect())
            .unwrap_or_default();
        let axes = self.read_joint_axes(j, &name, &coordinates)?;
        Ok(RawJoint {
            node: j,
            name,
            source_type: j.tag_name().name().to_string(),
            parent,
            child: child_body,
            parent_frame,
            child_frame,
            coordinates,
            axes,
        })
    }

    fn read_joint_v3(&self, j: Node<'a, 'input>, body_name: &str) -> ModelResult<RawJoint<'a, 'input>> {
        let name = name_of(j);
        let parent = child(j, "parent_body")
            .map(|n| self.text(n).to_string())
            .unwrap_or_default();
        if parent.is_empty() {
            return Err(self.err(j, format!("joint '{name}': no <parent_body>")));
        }
        let v = |tag: &str| self.child_vec3(j, tag).map(|o| o.unwrap_or(DVec3::ZERO));
        let parent_frame = Transform::from_xyz_body_fixed(v("orientation_in_parent")?, v("location_in_parent")?);
        let child_frame = Transform::from_xyz_body_fixed(v("orientation")?, v("location")?);
        if let Some(r) = child(j, "reverse")
            && self.boolean(r)?
        {
            return Err(self.err(r, format!("joint '{name}': reversed joints are not supported")));
        }
        let coordinates: Vec<Node> = set_objects(child(j, "CoordinateSet"));
        let axes = self.read_joint_axes(j, &name, &coordinates)?;
        Ok(RawJoint {
            node: j,
            name,
            source_type: j.tag_name().name().to_string(),
            parent,
            child: body_name.to_string(),
            parent_frame,
            child_frame,
            coordinates,
            axes,
        })
    }

    /// The transform axes of a joint of any supported type.
    fn read_joint_axes(
        &self,
        j: Node<'a, 'input>,
        name: &str,
        coordinates: &[Node<'a, 'input>],
    ) -> ModelResult<Vec<RawAxis>> {
        let line = self.line(j);
        let names: Vec<String> = coordinates.iter().map(|c| name_of(*c)).collect();
        let expect = |n: usize| -> ModelResult<()> {
            if names.len() == n {
                Ok(())
            } else {
                Err(self.err(
                    j,
                    format!(
                        "joint '{name}' ({}) needs {n} coordinates, has {}",
                        j.tag_name().name(),
                        names.len()
                    ),
                ))
            }
        };
        let simple = |kind: AxisKind, axis: DVec3, c: &str| RawAxis {
            kind,
            axis,
            coordinate: Some(c.to_string()),
            function: Function::identity(),
            line,
        };
        match j.tag_name().name() {
            "CustomJoint" => {
                let st = child(j, "SpatialTransform").ok_or_else(|| self.err(j, format!("joint '{name}': CustomJoint without <SpatialTransform>")))?;
                let mut axes = Vec::new();
                for ta in elements(st).filter(|n| n.tag_name().name() == "TransformAxis") {
                    axes.push(self.read_transform_axis(ta, name)?);
                }
                // Rotations are applied first, in their order, then translations.
                axes.sort_by_key(|a| matches!(a.kind, AxisKind::Translation));
                Ok(axes)
            }
            "PinJoint" => {
                expect(1)?;
                Ok(vec![simple(AxisKind::Rotation, DVec3::Z, &names[0])])
            }
            "SliderJoint" => {
                expect(1)?;
                Ok(vec![simple(AxisKind::Translation, DVec3::X, &names[0])])
            }
            "WeldJoint" => {
                expect(0)?;
                Ok(Vec::new())
            }
            "UniversalJoint" => {
                expect(2)?;
                Ok(vec![simple(AxisKind::Rotation, DVec3::X, &names[0]), simple(AxisKind::Rotation, DVec3::Y, &names[1])])
            }
            "GimbalJoint" => {
                expect(3)?;
                Ok(vec![
                    simple(AxisKind::Rotation, DVec3::X, &names[0]),
                    simple(AxisKind::Rotation, DVec3::Y, &names[1]),
                    simple(AxisKind::Rotation, DVec3::Z, &names[2]),
                ])
            }
            other => Err(self.err(j, format!("joint '{name}': joint type <{other}> is not supported (supported: CustomJoint, PinJoint, SliderJoint, WeldJoint, UniversalJoint, GimbalJoint)"))),
        }
    }

    fn read_transform_axis(&self, ta: Node<'a, 'input>, joint: &str) -> ModelResult<RawAxis> {
        let axis_name = name_of(ta);
        let kind = if axis_name.starts_with("rotation") {
            AxisKind::Rotation
        } else if axis_name.starts_with("translation") {
            AxisKind::Translation
        } else {
            return Err(self.err(
                ta,
                format!("joint '{joint}': transform axis '{axis_name}' is neither rotationN nor translationN"),
            ));
        };
        let coords: Vec<&str> = child(ta, "coordinates")
            .map(|c| self.text(c).split_whitespace().collect())
            .unwrap_or_default();
        if coords.len() > 1 {
            return Err(self.err(
                ta,
                format!("joint '{joint}', axis '{axis_name}': functions of several coordinates are not supported"),
            ));
        }
        let axis_node =
            child(ta, "axis").ok_or_else(|| self.err(ta, format!("joint '{joint}', axis '{axis_name}': no <axis>")))?;
        let axis = self.vec3(axis_node)?;
        let function = match self.find_function(ta)? {
            Some(f) => f,
            None if coords.is_empty() => Function::Constant { value: 0.0 },
            None => Function::identity(),
        };
        let coordinate = coords.first().map(|s| s.to_string());
        let (axis, function) = if axis.length() < 1e-12 {
            if coordinate.is_some() || function.value(0.0) != 0.0 {
                return Err(self.err(
                    axis_node,
                    format!("joint '{joint}', axis '{axis_name}': zero-length axis"),
                ));
            }
            (DVec3::X, function)
        } else {
            (axis.normalize(), function)
        };
        Ok(RawAxis {
            kind,
            axis,
            coordinate,
            function,
            line: self.line(ta),
        })
    }

    /// The function held by `node`: either a direct child function element, or one inside a
    /// `<function>` wrapper (older files).
    fn find_function(&self, node: Node<'a, 'input>) -> ModelResult<Option<Function>> {
        for c in elements(node) {
            let tag = c.tag_name().name();
            if FUNCTION_TAGS.contains(&tag) {
                return self.read_function(c).map(Some);
            }
            if UNSUPPORTED_FUNCTION_TAGS.contains(&tag) {
                return Err(self.err(c, format!("function type <{tag}> is not supported")));
            }
            if tag == "function"
                && let Some(f) = self.find_function(c)?
            {
                return Ok(Some(f));
            }
        }
        Ok(None)
    }

    fn read_function(&self, f: Node<'a, 'input>) -> ModelResult<Function> {
        let tag = f.tag_name().name();
        let at = |e: ModelError| self.err(f, format!("<{tag}>: {}", e.message));
        match tag {
            "Constant" => Ok(Function::Constant {
                value: self.child_number(f, "value")?.unwrap_or(0.0),
            }),
            "LinearFunction" => {
                let c = child(f, "coefficients")
                    .map(|c| self.numbers(c))
                    .transpose()?
                    .unwrap_or_else(|| vec![1.0, 0.0]);
                match c.as_slice() {
                    [slope, intercept] => Ok(Function::Linear {
                        slope: *slope,
                        intercept: *intercept,
                    }),
                    _ => Err(self.err(
                        f,
                        format!(
                            "<LinearFunction>: needs 2 coefficients (slope intercept), found {}",
                            c.len()
                        ),
                    )),
                }
            }
            "SimmSpline" | "NaturalCubicSpline" | "PiecewiseLinearFunction" => {
                let x = child(f, "x").map(|c| self.numbers(c)).transpose()?.unwrap_or_default();
                let y = child(f, "y").map(|c| self.numbers(c)).transpose()?.unwrap_or_default();
                if tag == "PiecewiseLinearFunction" {
                    Function::piecewise_linear(x, y).map_err(at)
                } else {
                    CubicSpline::new(x, y).map(Function::Spline).map_err(at)
                }
            }
            "PolynomialFunction" => {
                let coefficients = child(f, "coefficients")
                    .map(|c| self.numbers(c))
                    .transpose()?
                    .unwrap_or_default();
                if coefficients.is_empty() {
                    return Err(self.err(f, "<PolynomialFunction>: no coefficients"));
                }
                Ok(Function::Polynomial { coefficients })
            }
            "MultiplierFunction" => {
                let scale = self.child_number(f, "scale")?.unwrap_or(1.0);
                let inner = self
                    .find_function(f)?
                    .ok_or_else(|| self.err(f, "<MultiplierFunction>: no function inside"))?;
                Ok(Function::Multiplier {
                    scale,
                    function: Box::new(inner),
                })
            }
            other => Err(self.err(f, format!("function type <{other}> is not supported"))),
        }
    }

    fn read_coordinate(&self, c: Node<'a, 'input>, joint: usize) -> ModelResult<Coordinate> {
        let name = name_of(c);
        if name.is_empty() {
            return Err(self.err(c, "a <Coordinate> has no name"));
        }
        let motion_type = match child(c, "motion_type").map(|m| self.text(m).to_ascii_lowercase()) {
            None => MotionType::Rotational,
            Some(s) if s == "rotational" => MotionType::Rotational,
            Some(s) if s == "translational" => MotionType::Translational,
            Some(s) if s == "coupled" => MotionType::Coupled,
            Some(s) => {
                return Err(self.err(
                    c,
                    format!("coordinate '{name}': motion_type '{s}' is not rotational, translational or coupled"),
                ));
            }
        };
        let default_value = self.child_number(c, "default_value")?.unwrap_or(0.0);
        let default_speed = self.child_number(c, "default_speed_value")?.unwrap_or(0.0);
        let range = match child(c, "range") {
            Some(r) => {
                let v = self.numbers(r)?;
                match v.as_slice() {
                    [lo, hi] if lo <= hi => [*lo, *hi],
                    [lo, hi] => {
                        return Err(self.err(
                            r,
                            format!("coordinate '{name}': range minimum {lo} exceeds maximum {hi}"),
                        ));
                    }
                    _ => {
                        return Err(self.err(
                            r,
                            format!("coordinate '{name}': <range> needs 2 numbers, found {}", v.len()),
                        ));
                    }
                }
            }
            None => [-std::f64::consts::PI, std::f64::consts::PI],
        };
        Ok(Coordinate {
            name,
            joint,
            motion_type,
            default_value,
            default_speed,
            range,
            clamped: self.child_bool(c, "clamped")?.unwrap_or(false),
            locked: self.child_bool(c, "locked")?.unwrap_or(false),
            strength: None,
        })
    }

    /// Orders bodies parents-first and checks the joints form a tree rooted at ground.
    fn order_tree(
        &self,
        bodies: &[RawBody],
        joints: &[RawJoint],
        ground: &str,
    ) -> ModelResult<(Vec<RawBody>, Vec<usize>)> {
        let mut by_name: HashMap<&str, usize> = HashMap::new();
        for (i, b) in bodies.iter().enumerate() {
            if by_name.insert(b.name.as_str(), i).is_some() {
                return Err(ModelError::at(
                    self.source,
                    None,
                    format!("two bodies are named '{}'", b.name),
                ));
            }
        }
        let mut joint_of: Vec<Option<usize>> = vec![None; bodies.len()];
        for (ji, j) in joints.iter().enumerate() {
            if j.child == ground {
                return Err(self.err(
                    j.node,
                    format!(
                        "joint '{}': ground as a child (a reversed joint) is not supported",
                        j.name
                    ),
                ));
            }
            let ci = *by_name.get(j.child.as_str()).ok_or_else(|| {
                self.err(
                    j.node,
                    format!("joint '{}': child frame is on unknown body '{}'", j.name, j.child),
                )
            })?;
            if j.parent != ground && !by_name.contains_key(j.parent.as_str()) {
                return Err(self.err(
                    j.node,
                    format!("joint '{}': parent frame is on unknown body '{}'", j.name, j.parent),
                ));
            }
            if let Some(other) = joint_of[ci] {
                return Err(self.err(
                    j.node,
                    format!("kinematic loop: body '{}' is the child of both joint '{}' and joint '{}' (closed chains are not supported)", j.child, joints[other].name, j.name),
                ));
            }
            joint_of[ci] = Some(ji);
        }
        if let Some(b) = joint_of.iter().position(|j| j.is_none()) {
            return Err(ModelError::at(
                self.source,
                None,
                format!("body '{}' has no joint connecting it to the model", bodies[b].name),
            ));
        }
        // Breadth-first from ground, keeping file order among siblings.
        let mut order: Vec<usize> = Vec::with_capacity(bodies.len());
        let mut placed = vec![false; bodies.len()];
        let mut frontier: Vec<&str> = vec![ground];
        while let Some(parent) = frontier.first().copied() {
            frontier.remove(0);
            for (bi, ji) in joint_of.iter().enumerate() {
                let j = &joints[ji.unwrap_or(0)];
                if !placed[bi] && j.parent == parent {
                    placed[bi] = true;
                    order.push(bi);
                    frontier.push(bodies[bi].name.as_str());
                }
            }
        }
        if let Some(b) = placed.iter().position(|p| !p) {
            return Err(ModelError::at(
                self.source,
                None,
                format!(
                    "kinematic loop: body '{}' is not connected to ground through a chain of joints",
                    bodies[b].name
                ),
            ));
        }
        let ordered: Vec<RawBody> = order
            .iter()
            .map(|&i| RawBody {
                name: bodies[i].name.clone(),
                mass: bodies[i].mass,
                mass_center: bodies[i].mass_center,
                inertia: bodies[i].inertia,
                meshes: bodies[i].meshes.clone(),
            })
            .collect();
        let joint_order = order.iter().map(|&i| joint_of[i].unwrap_or(0)).collect();
        Ok((ordered, joint_order))
    }

    fn read_constraints(
        &self,
        model_node: Node<'a, 'input>,
        coords: &HashMap<String, usize>,
    ) -> ModelResult<Vec<CoordinateCoupler>> {
        let mut out = Vec::new();
        for c in set_objects(child(model_node, "ConstraintSet")) {
            let tag = c.tag_name().name();
            let disabled = self.child_bool(c, "isDisabled")?.unwrap_or(false);
            let enforced = self.child_bool(c, "isEnforced")?.unwrap_or(true);
            if disabled || !enforced {
                continue;
            }
            if tag != "CoordinateCouplerConstraint" {
                return Err(self.err(
                    c,
                    format!(
                        "constraint <{tag} name=\"{}\"> is not supported (only CoordinateCouplerConstraint)",
                        name_of(c)
                    ),
                ));
            }
            let name = name_of(c);
            let lookup = |tag: &str| -> ModelResult<usize> {
                let node = child(c, tag).ok_or_else(|| self.err(c, format!("coupler '{name}': no <{tag}>")))?;
                let names: Vec<&str> = self.text(node).split_whitespace().collect();
                match names.as_slice() {
                    [one] => coords
                        .get(*one)
                        .copied()
                        .ok_or_else(|| self.err(node, format!("coupler '{name}': unknown coordinate '{one}'"))),
                    _ => Err(self.err(
                        node,
                        format!("coupler '{name}': <{tag}> must name exactly one coordinate"),
                    )),
                }
            };
            let independent = lookup("independent_coordinate_names")?;
            let dependent = lookup("dependent_coordinate_name")?;
            let fnode = child(c, "coupled_coordinates_function")
                .ok_or_else(|| self.err(c, format!("coupler '{name}': no <coupled_coordinates_function>")))?;
            let function = self
                .find_function(fnode)?
                .ok_or_else(|| self.err(fnode, format!("coupler '{name}': no function")))?;
            let scale = self.child_number(c, "scale_factor")?.unwrap_or(1.0);
            out.push(CoordinateCoupler {
                name,
                dependent,
                independent,
                function,
                scale,
            });
        }
        Ok(out)
    }

    fn read_force(
        &self,
        f: Node<'a, 'input>,
        bodies: &HashMap<&str, usize>,
        coords: &HashMap<String, usize>,
        ground: &str,
    ) -> ModelResult<Option<Muscle>> {
        let tag = f.tag_name().name();
        let name = name_of(f);
        let enabled = match (self.child_bool(f, "appliesForce")?, self.child_bool(f, "isDisabled")?) {
            (Some(a), _) => a,
            (None, Some(d)) => !d,
            (None, None) => true,
        };
        let class = match tag {
            "Thelen2003Muscle" => MuscleClass::Thelen2003,
            "Millard2012EquilibriumMuscle" => MuscleClass::Millard2012Equilibrium,
            "Schutte1993Muscle" | "Schutte1993Muscle_Deprecated" => MuscleClass::Schutte1993,
            _ if !enabled => return Ok(None),
            _ => {
                return Err(self.err(
                    f,
                    format!(
                        "force element <{tag} name=\"{name}\"> is not supported: it would change the mechanics (supported: {})",
                        MUSCLE_TAGS.join(", ")
                    ),
                ));
            }
        };
        let required = |field: &str| -> ModelResult<f64> {
            let v = self
                .child_number(f, field)?
                .ok_or_else(|| self.err(f, format!("muscle '{name}': no <{field}>")))?;
            if v <= 0.0 {
                let node = child(f, field).unwrap_or(f);
                return Err(self.err(node, format!("muscle '{name}': <{field}> must be positive, is {v}")));
            }
            Ok(v)
        };
        let max_isometric_force = required("max_isometric_force")?;
        let optimal_fiber_length = required("optimal_fiber_length")?;
        let tendon_slack_length = required("tendon_slack_length")?;
        let pennation_angle_at_optimal = self.child_number(f, "pennation_angle_at_optimal")?.unwrap_or(0.0);
        if !(0.0..std::f64::consts::FRAC_PI_2).contains(&pennation_angle_at_optimal) {
            return Err(self.err(
                f,
                format!("muscle '{name}': pennation_angle_at_optimal {pennation_angle_at_optimal} is outside [0, π/2)"),
            ));
        }
        let max_contraction_velocity = self.child_number(f, "max_contraction_velocity")?.unwrap_or(10.0);

        let mut parameters = BTreeMap::new();
        let mut curves = BTreeMap::new();
        for c in elements(f) {
            let ctag = c.tag_name().name();
            if MUSCLE_CORE_FIELDS.contains(&ctag)
                || matches!(ctag, "GeometryPath" | "appliesForce" | "isDisabled" | "name")
            {
                continue;
            }
            if ctag.ends_with("_curve") || ctag.ends_with("Curve") {
                if let Some(func) = self.find_function(c)? {
                    curves.insert(ctag.to_string(), func);
                    continue;
                }
                // A parametric curve object (Millard): its numeric properties.
                for p in elements(c) {
                    if let Ok(v) = self.number(p) {
                        parameters.insert(format!("{ctag}.{}", p.tag_name().name()), v);
                    }
                }
                continue;
            }
            if elements(c).next().is_none() {
                if let Ok(v) = self.number(c) {
                    parameters.insert(ctag.to_string(), v);
                } else if let Ok(b) = self.boolean(c) {
                    parameters.insert(ctag.to_string(), if b { 1.0 } else { 0.0 });
                }
            }
        }

        let gp = child(f, "GeometryPath").ok_or_else(|| self.err(f, format!("muscle '{name}': no <GeometryPath>")))?;
        if let Some(first) = set_objects(child(gp, "PathWrapSet")).first() {
            return Err(self.err(
                *first,
                format!(
                    "muscle '{name}': path wrapping (<{}>) is not supported",
                    first.tag_name().name()
                ),
            ));
        }
        let points = set_objects(child(gp, "PathPointSet"));
        let mut path = Vec::with_capacity(points.len());
        for p in points {
            path.push(self.read_path_point(p, &name, bodies, coords, ground)?);
        }
        if path.len() < 2 {
            return Err(self.err(
                gp,
                format!("muscle '{name}': a path needs at least 2 points, has {}", path.len()),
            ));
        }
        Ok(Some(Muscle {
            name,
            class,
            max_isometric_force,
            optimal_fiber_length,
            tendon_slack_length,
            pennation_angle_at_optimal,
            max_contraction_velocity,
            enabled,
            parameters,
            curves,
            path,
        }))
    }

    fn read_path_point(
        &self,
        p: Node<'a, 'input>,
        muscle: &str,
        bodies: &HashMap<&str, usize>,
        coords: &HashMap<String, usize>,
        ground: &str,
    ) -> ModelResult<PathPoint> {
        let tag = p.tag_name().name();
        let name = name_of(p);
        let body_path = child(p, "socket_parent_frame")
            .or_else(|| child(p, "body"))
            .map(|b| self.text(b))
            .unwrap_or("");
        let body_name = last_component(body_path);
        if body_name == ground {
            return Err(self.err(
                p,
                format!("muscle '{muscle}', point '{name}': points fixed in ground are not supported"),
            ));
        }
        let body = *bodies.get(body_name).ok_or_else(|| {
            self.err(
                p,
                format!("muscle '{muscle}', point '{name}': unknown body '{body_name}'"),
            )
        })?;
        let location = self.child_vec3(p, "location")?.unwrap_or(DVec3::ZERO);
        let coordinate = |node_names: &[&str]| -> ModelResult<Option<usize>> {
            for n in node_names {
                if let Some(c) = child(p, n) {
                    let cname = last_component(self.text(c));
                    if cname.is_empty() {
                        continue;
                    }
                    return coords.get(cname).copied().map(Some).ok_or_else(|| {
                        self.err(
                            c,
                            format!("muscle '{muscle}', point '{name}': unknown coordinate '{cname}'"),
                        )
                    });
                }
            }
            Ok(None)
        };
        let kind = match tag {
            "PathPoint" => PathPointKind::Fixed,
            "ConditionalPathPoint" => {
                let coordinate = coordinate(&["socket_coordinate", "coordinate"])?.ok_or_else(|| {
                    self.err(
                        p,
                        format!("muscle '{muscle}', point '{name}': conditional point without a coordinate"),
                    )
                })?;
                let rnode = child(p, "range")
                    .ok_or_else(|| self.err(p, format!("muscle '{muscle}', point '{name}': no <range>")))?;
                let r = self.numbers(rnode)?;
                let range = match r.as_slice() {
                    [lo, hi] => [*lo, *hi],
                    _ => {
                        return Err(self.err(
                            rnode,
                            format!("muscle '{muscle}', point '{name}': <range> needs 2 numbers"),
                        ));
                    }
                };
                PathPointKind::Conditional { coordinate, range }
            }
            "MovingPathPoint" => {
                let mut components: [Option<(usize, Function)>; 3] = [None, None, None];
                for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                    let fnode = child(p, &format!("{axis}_location"));
                    let Some(fnode) = fnode else { continue };
                    let Some(func) = self.find_function(fnode)? else {
                        continue;
                    };
                    let c = coordinate(&[&format!("socket_{axis}_coordinate"), &format!("{axis}_coordinate")])?;
                    match c {
                        Some(ci) => components[k] = Some((ci, func)),
                        None if func.is_constant() => {}
                        None => {
                            return Err(self.err(
                                fnode,
                                format!("muscle '{muscle}', point '{name}': {axis}_location has no coordinate"),
                            ));
                        }
                    }
                }
                let mut location = location;
                for (k, comp) in components.iter().enumerate() {
                    if comp.is_none()
                        && let Some(fnode) = child(p, &format!("{}_location", ["x", "y", "z"][k]))
                        && let Some(func) = self.find_function(fnode)?
                    {
                        location[k] = func.value(0.0);
                    }
                }
                return Ok(PathPoint {
                    name,
                    body,
                    location,
                    kind: PathPointKind::Moving {
                        components: Box::new(components),
                    },
                });
            }
            other => {
                return Err(self.err(
                    p,
                    format!("muscle '{muscle}': path point type <{other}> is not supported"),
                ));
            }
        };
        Ok(PathPoint {
            name,
            body,
            location,
            kind,
        })
    }
}

/// Rotational if a rotation axis uses the coordinate linearly, translational if only
/// translation axes use it, coupled otherwise.
fn infer_motion_type(joint: &Joint, coordinate: usize) -> MotionType {
    let mut rotation_linear = false;
    let mut rotation_other = false;
    let mut translation = false;
    for a in joint.axes.iter().filter(|a| a.coordinate == Some(coordinate)) {
        match (a.kind, &a.function) {
            (AxisKind::Rotation, Function::Linear { .. }) => rotation_linear = true,
            (AxisKind::Rotation, _) => rotation_other = true,
            (AxisKind::Translation, _) => translation = true,
        }
    }
    if rotation_linear {
        MotionType::Rotational
    } else if rotation_other {
        MotionType::Coupled
    } else if translation {
        MotionType::Translational
    } else {
        MotionType::Rotational
    }
}
