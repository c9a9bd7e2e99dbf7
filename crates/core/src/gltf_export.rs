//! glTF 2.0 writer: a model's skeleton and a motion (`.gltf` with an embedded buffer, or `.glb`),
//! written through `gltf::json` and the `gltf` crate's GLB writer.
//!
//! **Skeleton.** One node per model body, named as the body, in the model's tree (node `i` is
//! body `i`). A node's rest transform (its `translation`/`rotation`) is the body's pose relative
//! to its parent body at the model's default coordinates, taken from [`update_kinematics`]: the
//! node hierarchy reproduces every body's ground pose exactly (to f32 precision). Sinew's ground
//! frame is OpenSim's: Y up, metres, as glTF wants; no axis conversion is made.
//!
//! **Animation.** One animation, `motion`, sampled at the given frames, LINEAR: every body's
//! rotation relative to its parent, and the translation of every root body (the pelvis) and of any
//! other body whose translation relative to its parent changes during the motion (the knee's
//! tibia translations follow the knee angle in gait2392). Quaternions are unit and
//! hemisphere-continuous (each has a non-negative dot product with the one before). Times are the
//! frame times as f32; a frame whose time rounds to the same f32 as the one before replaces it.
//! Every accessor of floats carries `min`/`max` (the specification requires them on sampler
//! inputs and vertex positions).
//!
//! **Meshes.** A skin whose joints are the body nodes (always written, so that readers find the
//! skeleton). Optionally a skinned body: one box per segment, in the body's axes, around its
//! origin, its centre of mass, its children's joint centres and its sole, each vertex bound to its
//! body alone; and optionally the muscles: one `LINES` mesh per muscle, named as the muscle, its
//! path points (fixed, active conditional and moving points) at the first frame, in ground.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

use base64::Engine as _;
use glam::{DMat4, DQuat, DVec3};
use gltf::json;
use gltf::json::accessor::{ComponentType, GenericComponentType, Type};
use gltf::json::animation::{Interpolation, Property};
use gltf::json::buffer::Target;
use gltf::json::mesh::{Mode, Semantic};
use gltf::json::validation::{Checked, USize64};
use gltf::json::{Index, Root};
use serde_json::Value;

use crate::atomic_write::write_atomic;
use crate::gltf_import::GltfError;
use crate::kinematics::{KinematicsData, update_kinematics};
use crate::model::{Model, PathPointKind};
use crate::transform::Transform;

/// The generator string written into `asset.generator`.
pub const GENERATOR: &str = concat!("Sinew ", env!("CARGO_PKG_VERSION"));

/// Half the thickness of a segment's box around its points (m).
const BOX_PADDING: f64 = 0.035;
/// Half the thickness of a massless segment's box (m).
const MASSLESS_BOX_PADDING: f64 = 0.015;

/// What [`gltf_document`] writes besides the skeleton and its animation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GltfExportOptions {
    /// A skinned body of boxes, one per segment.
    pub body_mesh: bool,
    /// The muscles as line meshes at the first frame.
    pub muscles: bool,
}

impl Default for GltfExportOptions {
    fn default() -> Self {
        Self {
            body_mesh: true,
            muscles: true,
        }
    }
}

/// The two containers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GltfContainer {
    /// `.gltf`: JSON with the buffer embedded as a base64 `data:` URI.
    Embedded,
    /// `.glb`: binary glTF.
    Binary,
}

impl GltfContainer {
    /// The container for a file name's extension (`.gltf` or `.glb`, any letter case).
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "gltf" => Some(Self::Embedded),
            "glb" => Some(Self::Binary),
            _ => None,
        }
    }
}

/// What an export wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct GltfExportSummary {
    /// Frames in the animation (after merging frames whose f32 times coincide).
    pub frames: usize,
    /// Skeleton nodes (one per body).
    pub bodies: usize,
    /// Bodies whose translation is animated.
    pub animated_translations: usize,
    /// Muscle line meshes written.
    pub muscles: usize,
    /// Size of the file (bytes).
    pub bytes: usize,
}

/// Writes the motion to `path`, `.gltf` or `.glb` by its extension, atomically.
pub fn write_gltf(
    path: &Path,
    model: &Model,
    times: &[f64],
    frames: &[Vec<f64>],
    options: &GltfExportOptions,
) -> Result<GltfExportSummary, GltfError> {
    let source = path.display().to_string();
    let container = GltfContainer::from_path(path)
        .ok_or_else(|| GltfError::new(&source, "the file name must end in .gltf or .glb"))?;
    let (bytes, mut summary) =
        gltf_bytes(model, times, frames, options, container).map_err(|e| GltfError::new(&source, e.message))?;
    write_atomic(path, &bytes).map_err(|e| GltfError::new(&source, e.to_string()))?;
    summary.bytes = bytes.len();
    Ok(summary)
}

/// The file contents of the motion in `container`.
pub fn gltf_bytes(
    model: &Model,
    times: &[f64],
    frames: &[Vec<f64>],
    options: &GltfExportOptions,
    container: GltfContainer,
) -> Result<(Vec<u8>, GltfExportSummary), GltfError> {
    let (mut root, bin, mut summary) = gltf_document(model, times, frames, options)?;
    let err = |e: String| GltfError::new("glTF export", e);
    let bytes = match container {
        GltfContainer::Embedded => {
            root.buffers[0].uri = Some(format!(
                "data:application/octet-stream;base64,{}",
                base64::engine::general_purpose::STANDARD.encode(&bin)
            ));
            json::serialize::to_vec_pretty(&root).map_err(|e| err(e.to_string()))?
        }
        GltfContainer::Binary => {
            let json = json::serialize::to_vec(&root).map_err(|e| err(e.to_string()))?;
            let glb = gltf::binary::Glb {
                header: gltf::binary::Header {
                    magic: *b"glTF",
                    version: 2,
                    length: 0, // The writer computes it.
                },
                json: Cow::Owned(json),
                bin: Some(Cow::Owned(bin)),
            };
            glb.to_vec().map_err(|e| err(e.to_string()))?
        }
    };
    summary.bytes = bytes.len();
    Ok((bytes, summary))
}

/// The glTF document (its one buffer without a URI) and the buffer's bytes. `times[r]` (s, ≥ 0,
/// increasing) is the time of `frames[r]`, a full coordinate vector in model order (radians and
/// metres; dependent coordinates are recomputed from their couplers).
pub fn gltf_document(
    model: &Model,
    times: &[f64],
    frames: &[Vec<f64>],
    options: &GltfExportOptions,
) -> Result<(Root, Vec<u8>, GltfExportSummary), GltfError> {
    build(model, times, frames, options).map_err(|m| GltfError::new("glTF export", m))
}

/// Each body's pose relative to its parent body (to ground for a root).
fn local_poses(model: &Model, data: &KinematicsData) -> Vec<Transform> {
    (0..model.bodies.len())
        .map(|b| match model.parent(b) {
            Some(p) => data.body_pose[p].inverse().compose(&data.body_pose[b]),
            None => data.body_pose[b],
        })
        .collect()
}

fn quat_of(t: &Transform) -> DQuat {
    DQuat::from_mat3(&t.rotation).normalize()
}

fn f32x3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn f32x4(q: DQuat) -> [f32; 4] {
    [q.x as f32, q.y as f32, q.z as f32, q.w as f32]
}

/// The binary buffer with its views and accessors.
#[derive(Default)]
struct Bin {
    data: Vec<u8>,
    views: Vec<json::buffer::View>,
    accessors: Vec<json::Accessor>,
}

impl Bin {
    fn view(&mut self, bytes: &[u8], target: Option<Target>) -> Index<json::buffer::View> {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
        let offset = self.data.len();
        self.data.extend_from_slice(bytes);
        self.views.push(json::buffer::View {
            buffer: Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: target.map(Checked::Valid),
            extensions: None,
            extras: Default::default(),
        });
        Index::new((self.views.len() - 1) as u32)
    }

    fn accessor(
        &mut self,
        view: Index<json::buffer::View>,
        count: usize,
        component: ComponentType,
        ty: Type,
        bounds: Option<(Value, Value)>,
    ) -> Index<json::Accessor> {
        let (min, max) = match bounds {
            Some((a, b)) => (Some(a), Some(b)),
            None => (None, None),
        };
        self.accessors.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Checked::Valid(GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(ty),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        });
        Index::new((self.accessors.len() - 1) as u32)
    }

    /// Floats, `components` per element, with their per-component min and max.
    fn floats(&mut self, values: &[f32], ty: Type, target: Option<Target>) -> Index<json::accessor::Accessor> {
        let components = match ty {
            Type::Scalar => 1,
            Type::Vec2 => 2,
            Type::Vec3 => 3,
            Type::Vec4 | Type::Mat2 => 4,
            Type::Mat3 => 9,
            Type::Mat4 => 16,
        };
        let count = values.len() / components;
        let mut min = vec![f32::INFINITY; components];
        let mut max = vec![f32::NEG_INFINITY; components];
        for e in values.chunks_exact(components) {
            for (c, &v) in e.iter().enumerate() {
                min[c] = min[c].min(v);
                max[c] = max[c].max(v);
            }
        }
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let bounds = (Value::from(min), Value::from(max));
        self.accessor(view, count, ComponentType::F32, ty, Some(bounds))
    }

    fn u16s(&mut self, values: &[u16], ty: Type, components: usize, target: Target) -> Index<json::Accessor> {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(target));
        self.accessor(view, values.len() / components, ComponentType::U16, ty, None)
    }
}

fn node(name: &str) -> json::Node {
    json::Node {
        name: Some(name.to_string()),
        ..Default::default()
    }
}

fn material(name: &str, color: [f32; 4]) -> json::Material {
    let mut m = json::Material {
        name: Some(name.to_string()),
        ..Default::default()
    };
    m.pbr_metallic_roughness.base_color_factor = json::material::PbrBaseColorFactor(color);
    m.pbr_metallic_roughness.metallic_factor = json::material::StrengthFactor(0.0);
    m.pbr_metallic_roughness.roughness_factor = json::material::StrengthFactor(0.8);
    m
}

fn primitive(
    attributes: Vec<(Semantic, Index<json::Accessor>)>,
    indices: Option<Index<json::Accessor>>,
    material: u32,
    mode: Mode,
) -> json::mesh::Primitive {
    json::mesh::Primitive {
        attributes: attributes
            .into_iter()
            .map(|(s, a)| (Checked::Valid(s), a))
            .collect::<BTreeMap<_, _>>(),
        extensions: None,
        extras: Default::default(),
        indices,
        material: Some(Index::new(material)),
        mode: Checked::Valid(mode),
        targets: None,
    }
}

fn mesh(name: &str, primitive: json::mesh::Primitive) -> json::Mesh {
    json::Mesh {
        extensions: None,
        extras: Default::default(),
        name: Some(name.to_string()),
        primitives: vec![primitive],
        weights: None,
    }
}

/// The frames kept: times checked, and of frames whose f32 times coincide only the last.
fn kept_frames(model: &Model, times: &[f64], frames: &[Vec<f64>]) -> Result<Vec<usize>, String> {
    if times.len() != frames.len() {
        return Err(format!("{} times for {} frames", times.len(), frames.len()));
    }
    if frames.is_empty() {
        return Err("a motion needs at least one frame".into());
    }
    let n = model.coordinates.len();
    let mut kept: Vec<usize> = Vec::with_capacity(frames.len());
    for (r, (&t, q)) in times.iter().zip(frames).enumerate() {
        if !(t.is_finite() && t >= 0.0 && t <= f64::from(f32::MAX)) {
            return Err(format!("frame {r}: time {t} is not a non-negative number of seconds"));
        }
        if q.len() != n {
            return Err(format!("frame {r} has {} values, the model {n} coordinates", q.len()));
        }
        if let Some(c) = q.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "frame {r}: coordinate {} is not finite",
                model.coordinates[c].name
            ));
        }
        if let Some(&last) = kept.last() {
            let prev = times[last];
            if t <= prev {
                return Err(format!("frame {r}: time {t} does not increase after {prev}"));
            }
            if t as f32 == prev as f32 {
                kept.pop();
            }
        }
        kept.push(r);
    }
    Ok(kept)
}

/// Ground positions of a muscle's active path points at the pose in `data`.
fn muscle_points(model: &Model, muscle: usize, data: &KinematicsData) -> Vec<DVec3> {
    let mut points = Vec::new();
    for p in &model.muscles[muscle].path {
        let mut local = p.location;
        match &p.kind {
            PathPointKind::Fixed => {}
            PathPointKind::Conditional { coordinate, range } => {
                let q = data.q.get(*coordinate).copied().unwrap_or(f64::NAN);
                if !(range[0] <= q && q <= range[1]) {
                    continue;
                }
            }
            PathPointKind::Moving { components } => {
                for (k, c) in components.iter().enumerate() {
                    if let Some((coordinate, f)) = c
                        && let Some(&q) = data.q.get(*coordinate)
                    {
                        local[k] = f.value(q);
                    }
                }
            }
        }
        if p.body < data.body_pose.len() {
            points.push(data.point(p.body, local));
        }
    }
    points
}

/// The box of body `b` (in its frame): min and max corners.
fn body_box(model: &Model, rest_local: &[Transform], b: usize) -> (DVec3, DVec3) {
    let body = &model.bodies[b];
    let mut points = vec![DVec3::ZERO];
    if body.mass > 0.0 {
        points.push(body.mass_center);
    }
    for (c, t) in rest_local.iter().enumerate() {
        if model.parent(c) == Some(b) {
            points.push(t.translation);
        }
    }
    for s in model.soles.iter().filter(|s| s.body == b) {
        points.extend(s.polygon.iter().copied());
    }
    let pad = if body.mass > 0.0 {
        BOX_PADDING
    } else {
        MASSLESS_BOX_PADDING
    };
    let lo = points.iter().fold(DVec3::splat(f64::INFINITY), |a, &p| a.min(p)) - DVec3::splat(pad);
    let hi = points.iter().fold(DVec3::splat(f64::NEG_INFINITY), |a, &p| a.max(p)) + DVec3::splat(pad);
    (lo, hi)
}

/// Vertex and index data of the skinned body.
#[derive(Default)]
struct BodyMesh {
    positions: Vec<f32>,
    normals: Vec<f32>,
    joints: Vec<u16>,
    indices: Vec<u16>,
}

impl BodyMesh {
    /// Appends a box's 24 vertices (4 per face, outward normals) and 36 indices, in ground.
    fn push_box(&mut self, lo: DVec3, hi: DVec3, pose: &Transform, joint: u16) {
        let centre = (lo + hi) * 0.5;
        let half = (hi - lo) * 0.5;
        for axis in 0..3 {
            for sign in [1.0, -1.0] {
                let mut n = DVec3::ZERO;
                n[axis] = sign;
                let (u_axis, v_axis) = ((axis + 1) % 3, (axis + 2) % 3);
                let mut corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
                if sign < 0.0 {
                    corners.reverse();
                }
                let first = (self.positions.len() / 3) as u16;
                for (su, sv) in corners {
                    let mut p = centre + n * half[axis];
                    p[u_axis] += su * half[u_axis];
                    p[v_axis] += sv * half[v_axis];
                    self.positions.extend(f32x3(pose.transform_point(p)));
                    self.normals.extend(f32x3(pose.transform_vector(n).normalize()));
                    self.joints.extend([joint, 0, 0, 0]);
                }
                self.indices
                    .extend([first, first + 1, first + 2, first, first + 2, first + 3]);
            }
        }
    }
}

fn build(
    model: &Model,
    times: &[f64],
    frames: &[Vec<f64>],
    options: &GltfExportOptions,
) -> Result<(Root, Vec<u8>, GltfExportSummary), String> {
    let nb = model.bodies.len();
    if nb == 0 {
        return Err("the model has no bodies".into());
    }
    if nb * 24 > usize::from(u16::MAX) {
        return Err(format!(
            "the model has {nb} bodies; at most {} fit one skinned mesh",
            usize::from(u16::MAX) / 24
        ));
    }
    model.validate().map_err(|e| format!("the model is invalid: {e}"))?;
    let kept = kept_frames(model, times, frames)?;
    // Rest pose (default coordinates) and every frame's local poses.
    let mut data = KinematicsData::new(model);
    let rest_world = data.body_pose.clone();
    let rest_local = local_poses(model, &data);
    let mut rotations: Vec<Vec<DQuat>> = vec![Vec::with_capacity(kept.len()); nb];
    let mut translations: Vec<Vec<DVec3>> = vec![Vec::with_capacity(kept.len()); nb];
    let mut first_frame_points: Vec<Vec<DVec3>> = Vec::new();
    for (k, &r) in kept.iter().enumerate() {
        update_kinematics(model, &mut data, &frames[r]);
        if let Some(b) = data.body_pose.iter().position(|p| !p.is_finite()) {
            return Err(format!(
                "frame {r}: the pose of body {} is not finite",
                model.bodies[b].name
            ));
        }
        if k == 0 && options.muscles {
            first_frame_points = (0..model.muscles.len())
                .map(|m| muscle_points(model, m, &data))
                .collect();
        }
        for (b, t) in local_poses(model, &data).iter().enumerate() {
            let mut q = quat_of(t);
            if let Some(prev) = rotations[b].last()
                && prev.dot(q) < 0.0
            {
                q = -q;
            }
            rotations[b].push(q);
            translations[b].push(t.translation);
        }
    }
    let animate_translation: Vec<bool> = (0..nb)
        .map(|b| {
            model.parent(b).is_none()
                || translations[b]
                    .iter()
                    .any(|t| (*t - rest_local[b].translation).abs().max_element() > 1e-12)
        })
        .collect();

    let mut bin = Bin::default();
    let mut nodes: Vec<json::Node> = Vec::new();
    let mut scene_roots: Vec<Index<json::Node>> = Vec::new();
    // Skeleton.
    for (b, body) in model.bodies.iter().enumerate() {
        let mut n = node(&body.name);
        n.translation = Some(f32x3(rest_local[b].translation));
        n.rotation = Some(json::scene::UnitQuaternion(f32x4(quat_of(&rest_local[b]))));
        let children: Vec<Index<json::Node>> = (0..nb)
            .filter(|&c| model.parent(c) == Some(b))
            .map(|c| Index::new(c as u32))
            .collect();
        if !children.is_empty() {
            n.children = Some(children);
        }
        nodes.push(n);
        if model.parent(b).is_none() {
            scene_roots.push(Index::new(b as u32));
        }
    }
    // Skin: joints are the body nodes, bound at the rest pose.
    let ibm: Vec<f32> = rest_world
        .iter()
        .flat_map(|x| {
            let inv = x.inverse();
            let m = DMat4::from_cols(
                inv.rotation.x_axis.extend(0.0),
                inv.rotation.y_axis.extend(0.0),
                inv.rotation.z_axis.extend(0.0),
                inv.translation.extend(1.0),
            );
            m.to_cols_array().map(|v| v as f32)
        })
        .collect();
    let ibm = bin.floats(&ibm, Type::Mat4, None);
    let skeleton_root = (scene_roots.len() == 1).then(|| scene_roots[0]);
    let skin = json::Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(ibm),
        joints: (0..nb).map(|b| Index::new(b as u32)).collect(),
        name: Some(format!("{} skeleton", model.name)),
        skeleton: skeleton_root,
    };
    let mut materials = Vec::new();
    let mut meshes = Vec::new();
    // Skinned body.
    if options.body_mesh {
        let mut body = BodyMesh::default();
        for (b, pose) in rest_world.iter().enumerate() {
            let (lo, hi) = body_box(model, &rest_local, b);
            body.push_box(lo, hi, pose, b as u16);
        }
        let weights: Vec<f32> = (0..body.positions.len() / 3)
            .flat_map(|_| [1.0, 0.0, 0.0, 0.0])
            .collect();
        let pos = bin.floats(&body.positions, Type::Vec3, Some(Target::ArrayBuffer));
        let nor = bin.floats(&body.normals, Type::Vec3, Some(Target::ArrayBuffer));
        let jnt = bin.u16s(&body.joints, Type::Vec4, 4, Target::ArrayBuffer);
        let wgt = bin.floats(&weights, Type::Vec4, Some(Target::ArrayBuffer));
        let idx = bin.u16s(&body.indices, Type::Scalar, 1, Target::ElementArrayBuffer);
        materials.push(material("body", [0.80, 0.78, 0.74, 1.0]));
        let attributes = vec![
            (Semantic::Positions, pos),
            (Semantic::Normals, nor),
            (Semantic::Joints(0), jnt),
            (Semantic::Weights(0), wgt),
        ];
        meshes.push(mesh("body", primitive(attributes, Some(idx), 0, Mode::Triangles)));
        let mut n = node("body");
        n.mesh = Some(Index::new(0));
        n.skin = Some(Index::new(0));
        nodes.push(n);
        scene_roots.push(Index::new((nodes.len() - 1) as u32));
    }
    // Muscles at the first frame.
    let mut muscle_count = 0;
    if options.muscles && !model.muscles.is_empty() {
        let material_index = materials.len() as u32;
        materials.push(material("muscle", [0.75, 0.12, 0.10, 1.0]));
        let mut children = Vec::new();
        for (m, points) in first_frame_points.iter().enumerate() {
            if points.len() < 2 {
                continue;
            }
            let lines: Vec<f32> = points
                .windows(2)
                .flat_map(|w| [f32x3(w[0]), f32x3(w[1])])
                .flatten()
                .collect();
            let pos = bin.floats(&lines, Type::Vec3, Some(Target::ArrayBuffer));
            let name = &model.muscles[m].name;
            meshes.push(mesh(
                name,
                primitive(vec![(Semantic::Positions, pos)], None, material_index, Mode::Lines),
            ));
            let mut n = node(name);
            n.mesh = Some(Index::new((meshes.len() - 1) as u32));
            nodes.push(n);
            children.push(Index::new((nodes.len() - 1) as u32));
            muscle_count += 1;
        }
        if !children.is_empty() {
            let mut group = node("muscles");
            group.children = Some(children);
            nodes.push(group);
            scene_roots.push(Index::new((nodes.len() - 1) as u32));
        }
    }
    // Animation.
    let time_values: Vec<f32> = kept.iter().map(|&r| times[r] as f32).collect();
    let input = bin.floats(&time_values, Type::Scalar, None);
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    let mut push_channel = |bin: &mut Bin, b: usize, property: Property, values: Vec<f32>, ty: Type| {
        let output = bin.floats(&values, ty, None);
        samplers.push(json::animation::Sampler {
            extensions: None,
            extras: Default::default(),
            input,
            interpolation: Checked::Valid(Interpolation::Linear),
            output,
        });
        channels.push(json::animation::Channel {
            sampler: Index::new((samplers.len() - 1) as u32),
            target: json::animation::Target {
                extensions: None,
                extras: Default::default(),
                node: Index::new(b as u32),
                path: Checked::Valid(property),
            },
            extensions: None,
            extras: Default::default(),
        });
    };
    for b in 0..nb {
        if animate_translation[b] {
            let values = translations[b].iter().flat_map(|&t| f32x3(t)).collect();
            push_channel(&mut bin, b, Property::Translation, values, Type::Vec3);
        }
        let values = rotations[b].iter().flat_map(|&q| f32x4(q)).collect();
        push_channel(&mut bin, b, Property::Rotation, values, Type::Vec4);
    }
    let animation = json::Animation {
        extensions: None,
        extras: Default::default(),
        channels,
        name: Some("motion".into()),
        samplers,
    };
    let buffer = json::Buffer {
        byte_length: USize64::from(bin.data.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    };
    let root = Root {
        asset: json::Asset {
            copyright: (!model.credits.is_empty()).then(|| model.credits.clone()),
            extensions: None,
            extras: Default::default(),
            generator: Some(GENERATOR.into()),
            min_version: None,
            version: "2.0".into(),
        },
        accessors: std::mem::take(&mut bin.accessors),
        animations: vec![animation],
        buffers: vec![buffer],
        buffer_views: std::mem::take(&mut bin.views),
        materials,
        meshes,
        nodes,
        scene: Some(Index::new(0)),
        scenes: vec![json::Scene {
            extensions: None,
            extras: Default::default(),
            name: Some(model.name.clone()),
            nodes: scene_roots,
        }],
        skins: vec![skin],
        ..Default::default()
    };
    let summary = GltfExportSummary {
        frames: kept.len(),
        bodies: nb,
        animated_translations: animate_translation.iter().filter(|&&a| a).count(),
        muscles: muscle_count,
        bytes: 0,
    };
    Ok((root, bin.data, summary))
}
