//! glTF 2.0 reader (`.gltf`, `.glb`, VRM): a skin's skeleton and one node animation, sampled into
//! a [`SkeletonAnimation`].
//!
//! The JSON is parsed and checked by the `gltf` crate (`gltf::json`); everything that touches the
//! binary data is this module's own, bounds-checked code, so a malformed file is an error that
//! names the file and what is wrong, never a panic: the GLB container, buffers (the GLB `BIN`
//! chunk, base64 `data:` URIs, files relative to the glTF file), accessors (byte strides, sparse
//! substitution, accessors without a buffer view, normalized integers) and the node tree (a node
//! with two parents or a cycle is an error).
//!
//! **Joints.** The union of every skin's joints, or every node when the file has no skin (VRM
//! files without a skin carry their humanoid skeleton as plain nodes). A joint's parent is its
//! nearest ancestor node that is also a joint; ancestors that are not joints (such as a `matrix`
//! node turning Z-up into Y-up) still count in every world transform. Joints are listed in
//! depth-first order of the node tree, so parents come first. Unnamed nodes are called
//! `joint_<node index>`; repeated names get `#2`, `#3`, … on their second and later joints.
//!
//! **Clips.** One animation is sampled: the one chosen by name or index, else the first. Channels
//! that target morph weights are ignored. Interpolation follows the specification: LINEAR (slerp
//! for rotations), STEP, and CUBICSPLINE as the Hermite spline whose tangents are scaled by the
//! key interval, with rotation results normalized; before the first key the first value holds, after
//! the last the last. Rotation outputs may be floats or normalized `i8`/`u8`/`i16`/`u16`
//! (`max(c / 127, −1)`, `c / 255`, `max(c / 32767, −1)`, `c / 65535`). The samples are, by default,
//! every key time of the clip's node channels; with a frame rate, `t₀, t₀ + 1/fps, …` up to the
//! clip's last key, which is always included. Times are shifted so that 0 is the clip's first key
//! (a clip may start later than 0). A file without an animation (or whose clip animates no node)
//! gives the rest pose at time 0 and says so in [`SkeletonAnimation::notes`].

use std::fmt;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use glam::{DMat3, DMat4, DQuat, DVec3, DVec4};
use gltf::json;
use gltf::json::accessor::{ComponentType, Type};
use gltf::json::animation::{Interpolation, Property};
use gltf::json::validation::{Checked, Validate};

use crate::skeleton_animation::{SkeletonAnimation, SkeletonFormat, SkeletonFrame, SkeletonJoint};

/// The most samples (frames × joints) an import produces.
pub const MAX_SAMPLES: usize = 50_000_000;
/// The most elements one accessor may hold when it has no buffer view to bound it.
const MAX_VIEWLESS_ELEMENTS: u64 = 1 << 20;

/// Required extensions that change what buffer views hold: a file that requires one is refused.
const COMPRESSED_DATA_EXTENSIONS: &[&str] = &["EXT_meshopt_compression", "KHR_meshopt_compression"];

/// A glTF read error: the file (or the name given to [`parse_gltf`]) and what is wrong.
/// Displays as `FILE: message`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GltfError {
    /// The file the problem is in.
    pub source: String,
    /// What is wrong, in words.
    pub message: String,
}

impl GltfError {
    /// An error in `source`.
    pub fn new(source: &str, message: impl Into<String>) -> Self {
        Self {
            source: source.to_string(),
            message: message.into(),
        }
    }
}

impl fmt::Display for GltfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.source, self.message)
    }
}

impl std::error::Error for GltfError {}

/// Which animation to sample.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ClipChoice {
    /// The animation with this name (or, for an unnamed one, `animation_<index>`).
    Name(String),
    /// The animation at this index in the file.
    Index(usize),
}

/// How [`read_gltf`] samples the file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GltfImportOptions {
    /// The clip; the file's first animation when `None`.
    pub clip: Option<ClipChoice>,
    /// Samples per second; `None` samples at the clip's key times.
    pub fps: Option<f64>,
}

/// Reads the glTF, GLB or VRM file at `path` (external buffers relative to its directory).
pub fn read_gltf(path: &Path, options: &GltfImportOptions) -> Result<SkeletonAnimation, GltfError> {
    let source = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| GltfError::new(&source, e.to_string()))?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_gltf(&bytes, &source, Some(&dir), options)
}

/// Parses glTF JSON or GLB bytes; `source` names them in errors and `base_dir` is where relative
/// buffer URIs are looked up (`None`: such buffers are an error).
pub fn parse_gltf(
    bytes: &[u8],
    source: &str,
    base_dir: Option<&Path>,
    options: &GltfImportOptions,
) -> Result<SkeletonAnimation, GltfError> {
    let err = |m: String| GltfError::new(source, m);
    let (json_bytes, bin) = split_container(bytes).map_err(err)?;
    let root: json::Root = json::deserialize::from_slice(json_bytes)
        .map_err(|e| GltfError::new(source, format!("invalid glTF JSON: {e}")))?;
    validate(&root).map_err(err)?;
    let doc = Document {
        root: &root,
        buffers: Buffers::new(&root, bin, base_dir),
        source,
    };
    doc.sample(options).map_err(err)
}

/// The VRM humanoid of a glTF, GLB or VRM file: each human bone's name and its node index, in
/// file order (for [`crate::skeleton_map`], which finds the joint through
/// [`SkeletonJoint::source_index`]). Read from VRM 1.0's `extensions.VRMC_vrm.humanoid.humanBones`
/// (an object `{"hips": {"node": 3}, …}`) or VRM 0.x's `extensions.VRM.humanoid.humanBones` (an
/// array `[{"bone": "hips", "node": 3}, …]`). A file without either has none (an empty list);
/// entries without a non-negative integer node, or naming a node the file does not have, are
/// errors.
pub fn vrm_human_bones(bytes: &[u8], source: &str) -> Result<Vec<(String, usize)>, GltfError> {
    let err = |m: String| GltfError::new(source, m);
    let (json_bytes, _) = split_container(bytes).map_err(err)?;
    let root: serde_json::Value =
        serde_json::from_slice(json_bytes).map_err(|e| err(format!("invalid glTF JSON: {e}")))?;
    let nodes = root.get("nodes").and_then(|n| n.as_array()).map_or(0, Vec::len);
    let ext = root.get("extensions");
    let node_of = |what: &str, v: Option<&serde_json::Value>| -> Result<usize, GltfError> {
        let node = v
            .and_then(|v| v.as_u64())
            .ok_or_else(|| err(format!("{what}: \"node\" is not a node index")))?;
        usize::try_from(node)
            .ok()
            .filter(|&n| n < nodes)
            .ok_or_else(|| err(format!("{what}: node {node} does not exist ({nodes} nodes)")))
    };
    let mut out = Vec::new();
    if let Some(bones) = ext.and_then(|e| e.pointer("/VRMC_vrm/humanoid/humanBones")) {
        let bones = bones
            .as_object()
            .ok_or_else(|| err("VRMC_vrm.humanoid.humanBones is not an object".into()))?;
        for (bone, v) in bones {
            let node = node_of(&format!("VRMC_vrm.humanoid.humanBones.{bone}"), v.get("node"))?;
            out.push((bone.clone(), node));
        }
    } else if let Some(bones) = ext.and_then(|e| e.pointer("/VRM/humanoid/humanBones")) {
        let bones = bones
            .as_array()
            .ok_or_else(|| err("VRM.humanoid.humanBones is not an array".into()))?;
        for (i, v) in bones.iter().enumerate() {
            let what = format!("VRM.humanoid.humanBones[{i}]");
            let bone = v
                .get("bone")
                .and_then(|b| b.as_str())
                .ok_or_else(|| err(format!("{what}: \"bone\" is not a name")))?;
            out.push((bone.to_string(), node_of(&what, v.get("node"))?));
        }
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Container and validation

/// The JSON text and the `BIN` chunk of a GLB file, or the whole input as JSON.
fn split_container(bytes: &[u8]) -> Result<(&[u8], Option<&[u8]>), String> {
    if !bytes.starts_with(b"glTF") {
        let json = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
        return Ok((json, None));
    }
    let word = |at: usize| -> Option<u32> {
        let b = bytes.get(at..at.checked_add(4)?)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let (Some(version), Some(length)) = (word(4), word(8)) else {
        return Err("GLB header is truncated (shorter than 12 bytes)".into());
    };
    if version != 2 {
        return Err(format!("GLB version {version}: only glTF 2.0 (version 2) is read"));
    }
    let length = length as usize;
    if length > bytes.len() {
        return Err(format!(
            "GLB header says {length} bytes but the file has {}: it is truncated",
            bytes.len()
        ));
    }
    let mut at = 12usize;
    let mut json = None;
    let mut bin = None;
    while at < length {
        let (Some(chunk_length), Some(kind)) = (word(at), word(at + 4)) else {
            return Err(format!("GLB chunk header at byte {at} is truncated"));
        };
        let start = at + 8;
        let end = start
            .checked_add(chunk_length as usize)
            .filter(|&e| e <= length)
            .ok_or_else(|| format!("GLB chunk at byte {at} ({chunk_length} bytes) runs past the end of the file"))?;
        let data = &bytes[start..end];
        match &kind.to_le_bytes() {
            b"JSON" if json.is_none() && at == 12 => json = Some(data),
            b"JSON" => return Err(format!("GLB chunk at byte {at}: a second or misplaced JSON chunk")),
            b"BIN\0" if json.is_some() && bin.is_none() => bin = Some(data),
            b"BIN\0" => return Err(format!("GLB chunk at byte {at}: a second or misplaced BIN chunk")),
            _ => {} // Unknown chunks are skipped, as the specification says.
        }
        // Chunks are 4-byte aligned.
        at = end.checked_add(3).map_or(usize::MAX, |e| e & !3);
    }
    let json = json.ok_or("GLB file has no JSON chunk")?;
    Ok((json, bin))
}

/// The `gltf` crate's checks (indices in range, enum values known), except for the list of
/// required extensions, which [`Document::sample`] judges itself.
fn validate(root: &json::Root) -> Result<(), String> {
    // gltf-json 1.4 indexes the POSITION accessor without a bounds check while validating.
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            for (semantic, accessor) in &primitive.attributes {
                if accessor.value() >= root.accessors.len() {
                    let name = match semantic {
                        Checked::Valid(s) => s.to_string(),
                        Checked::Invalid => "?".into(),
                    };
                    return Err(format!(
                        "invalid glTF: meshes[{m}].primitives[{p}].attributes.{name}: accessor {} does not exist",
                        accessor.value()
                    ));
                }
            }
        }
    }
    let mut errors: Vec<String> = Vec::new();
    root.validate(root, json::Path::new, &mut |path, error| {
        let path = path().to_string();
        if !path.starts_with("extensionsRequired") {
            errors.push(format!("{path}: {error}"));
        }
    });
    if errors.is_empty() {
        return Ok(());
    }
    let shown: Vec<&str> = errors.iter().take(5).map(String::as_str).collect();
    let more = errors.len().saturating_sub(shown.len());
    Err(format!(
        "invalid glTF: {}{}",
        shown.join("; "),
        if more > 0 {
            format!(" (and {more} more)")
        } else {
            String::new()
        }
    ))
}

// ---------------------------------------------------------------------------------------------
// Buffers and accessors

/// Buffer contents, loaded when first needed.
struct Buffers<'a> {
    loaded: std::cell::RefCell<Vec<Option<std::rc::Rc<Vec<u8>>>>>,
    root: &'a json::Root,
    bin: Option<&'a [u8]>,
    base_dir: Option<&'a Path>,
}

impl<'a> Buffers<'a> {
    fn new(root: &'a json::Root, bin: Option<&'a [u8]>, base_dir: Option<&'a Path>) -> Self {
        Self {
            loaded: std::cell::RefCell::new(vec![None; root.buffers.len()]),
            root,
            bin,
            base_dir,
        }
    }

    /// Buffer `i`'s bytes (at least its `byteLength`).
    fn get(&self, i: usize) -> Result<std::rc::Rc<Vec<u8>>, String> {
        if let Some(Some(b)) = self.loaded.borrow().get(i) {
            return Ok(b.clone());
        }
        let buffer = self
            .root
            .buffers
            .get(i)
            .ok_or_else(|| format!("buffer {i} does not exist"))?;
        let data: Vec<u8> = match buffer.uri.as_deref() {
            None => match (i, self.bin) {
                (0, Some(bin)) => bin.to_vec(),
                (0, None) => return Err("buffer 0 has no uri and the file has no GLB BIN chunk".into()),
                _ => {
                    return Err(format!(
                        "buffer {i} has no uri (only buffer 0 may use the GLB BIN chunk)"
                    ));
                }
            },
            Some(uri) if uri.starts_with("data:") => decode_data_uri(uri).map_err(|e| format!("buffer {i}: {e}"))?,
            Some(uri) => {
                let Some(dir) = self.base_dir else {
                    return Err(format!(
                        "buffer {i} refers to the file \"{uri}\" but no directory is known"
                    ));
                };
                let path = resolve_uri(dir, uri).map_err(|e| format!("buffer {i}: {e}"))?;
                std::fs::read(&path).map_err(|e| format!("buffer {i} (\"{}\"): {e}", path.display()))?
            }
        };
        let declared = buffer.byte_length.0;
        if (data.len() as u64) < declared {
            return Err(format!(
                "buffer {i} has {} bytes but its byteLength is {declared}",
                data.len()
            ));
        }
        let data = std::rc::Rc::new(data);
        if let Some(slot) = self.loaded.borrow_mut().get_mut(i) {
            *slot = Some(data.clone());
        }
        Ok(data)
    }
}

/// The bytes of a base64 `data:` URI.
fn decode_data_uri(uri: &str) -> Result<Vec<u8>, String> {
    let comma = uri.find(',').ok_or("data URI without a comma")?;
    let (head, payload) = (&uri[..comma], &uri[comma + 1..]);
    if !head.ends_with(";base64") {
        return Err("data URI is not base64-encoded".into());
    }
    base64::engine::general_purpose::STANDARD
        .decode(payload.trim())
        .map_err(|e| format!("invalid base64 in data URI: {e}"))
}

/// A relative URI (percent-encoded) as a path below `dir`.
fn resolve_uri(dir: &Path, uri: &str) -> Result<PathBuf, String> {
    if uri.contains("://") {
        return Err(format!("\"{uri}\" is not a relative file URI"));
    }
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("bad percent-encoding in \"{uri}\""))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    let rel = String::from_utf8(out).map_err(|_| format!("\"{uri}\" is not UTF-8 once decoded"))?;
    Ok(dir.join(rel))
}

/// An accessor's values as f64, `components` per element.
struct AccessorData {
    count: usize,
    components: usize,
    values: Vec<f64>,
}

impl AccessorData {
    fn element(&self, i: usize) -> &[f64] {
        &self.values[i * self.components..(i + 1) * self.components]
    }
}

fn component_size(c: ComponentType) -> usize {
    match c {
        ComponentType::I8 | ComponentType::U8 => 1,
        ComponentType::I16 | ComponentType::U16 => 2,
        ComponentType::U32 | ComponentType::F32 => 4,
    }
}

fn type_components(t: Type) -> usize {
    match t {
        Type::Scalar => 1,
        Type::Vec2 => 2,
        Type::Vec3 => 3,
        Type::Vec4 | Type::Mat2 => 4,
        Type::Mat3 => 9,
        Type::Mat4 => 16,
    }
}

/// One component at `bytes[0..size]`, normalized if asked (glTF 2.0 §3.11).
fn read_component(bytes: &[u8], c: ComponentType, normalized: bool) -> f64 {
    let b = |i: usize| bytes.get(i).copied().unwrap_or(0);
    match c {
        ComponentType::I8 => {
            let v = f64::from(b(0) as i8);
            if normalized { (v / 127.0).max(-1.0) } else { v }
        }
        ComponentType::U8 => {
            let v = f64::from(b(0));
            if normalized { v / 255.0 } else { v }
        }
        ComponentType::I16 => {
            let v = f64::from(i16::from_le_bytes([b(0), b(1)]));
            if normalized { (v / 32767.0).max(-1.0) } else { v }
        }
        ComponentType::U16 => {
            let v = f64::from(u16::from_le_bytes([b(0), b(1)]));
            if normalized { v / 65535.0 } else { v }
        }
        ComponentType::U32 => {
            let v = f64::from(u32::from_le_bytes([b(0), b(1), b(2), b(3)]));
            if normalized { v / 4_294_967_295.0 } else { v }
        }
        ComponentType::F32 => f64::from(f32::from_le_bytes([b(0), b(1), b(2), b(3)])),
    }
}

/// A buffer view: its buffer's bytes and where the view lies in them.
struct ViewSlice {
    data: std::rc::Rc<Vec<u8>>,
    offset: usize,
    length: usize,
    stride: Option<usize>,
}

impl Buffers<'_> {
    /// Buffer view `v`, checked to lie inside its buffer.
    fn view(&self, v: usize) -> Result<ViewSlice, String> {
        let view = self
            .root
            .buffer_views
            .get(v)
            .ok_or_else(|| format!("buffer view {v} does not exist"))?;
        let data = self.get(view.buffer.value())?;
        let offset = view.byte_offset.map_or(0, |o| o.0);
        let length = view.byte_length.0;
        if offset.checked_add(length).is_none_or(|e| e > data.len() as u64) {
            return Err(format!(
                "buffer view {v} (bytes {offset}..+{length}) lies outside buffer {} ({} bytes)",
                view.buffer.value(),
                data.len()
            ));
        }
        Ok(ViewSlice {
            data,
            offset: offset as usize,
            length: length as usize,
            stride: view.byte_stride.map(|s| s.0),
        })
    }

    /// Reads `count` elements of `components` components of type `ct` from buffer view `v`, from
    /// `offset` within it, into `out` (elements `[0, count)`), or at `rows` when given.
    #[allow(clippy::too_many_arguments)]
    fn read_elements(
        &self,
        what: &str,
        v: usize,
        offset: u64,
        count: usize,
        components: usize,
        ct: ComponentType,
        normalized: bool,
        rows: Option<&[usize]>,
        out: &mut [f64],
    ) -> Result<(), String> {
        let ViewSlice {
            data,
            offset: view_offset,
            length: view_length,
            stride,
        } = self.view(v)?;
        let size = component_size(ct);
        let element = components * size;
        let stride = stride.unwrap_or(element);
        if stride < element {
            return Err(format!(
                "{what}: byteStride {stride} of buffer view {v} is smaller than an element ({element} bytes)"
            ));
        }
        if count == 0 {
            return Ok(());
        }
        let last = (count as u64 - 1)
            .checked_mul(stride as u64)
            .and_then(|x| x.checked_add(offset))
            .and_then(|x| x.checked_add(element as u64));
        if last.is_none_or(|l| l > view_length as u64) {
            return Err(format!(
                "{what}: {count} elements of {element} bytes (stride {stride}, offset {offset}) do not fit in buffer view {v} ({view_length} bytes)"
            ));
        }
        let base = view_offset + offset as usize;
        for i in 0..count {
            let at = base + i * stride;
            let row = rows.map_or(i, |r| r[i]);
            for c in 0..components {
                let p = at + c * size;
                out[row * components + c] = read_component(&data[p..p + size], ct, normalized);
            }
        }
        Ok(())
    }

    /// Accessor `a`'s values, checked to be of `expected` type (one of them), finite.
    fn accessor(&self, a: usize, what: &str, expected: &[Type]) -> Result<AccessorData, String> {
        let accessor = self
            .root
            .accessors
            .get(a)
            .ok_or_else(|| format!("{what}: accessor {a} does not exist"))?;
        let what = format!("{what} (accessor {a})");
        let (Checked::Valid(t), Checked::Valid(ct)) = (accessor.type_, accessor.component_type) else {
            return Err(format!("{what}: unknown type or component type"));
        };
        let ct = ct.0;
        if !expected.contains(&t) {
            return Err(format!("{what}: type {t:?}, expected {expected:?}"));
        }
        let components = type_components(t);
        let count64 = accessor.count.0;
        if count64 == 0 {
            return Err(format!("{what}: count is 0"));
        }
        // Bound the allocation by the data that can back it (the exact check comes with the read).
        let element = (components * component_size(ct)) as u64;
        match accessor.buffer_view {
            Some(v) => {
                let length = self
                    .root
                    .buffer_views
                    .get(v.value())
                    .map_or(0, |view| view.byte_length.0);
                if count64 > length / element + 1 {
                    return Err(format!(
                        "{what}: {count64} elements of {element} bytes do not fit in buffer view {} ({length} bytes)",
                        v.value()
                    ));
                }
            }
            None if count64 > MAX_VIEWLESS_ELEMENTS => {
                return Err(format!(
                    "{what}: {count64} elements without a buffer view (at most {MAX_VIEWLESS_ELEMENTS} are read)"
                ));
            }
            None => {}
        }
        let count = count64 as usize;
        let mut values = vec![0.0; count * components];
        if let Some(v) = accessor.buffer_view {
            let offset = accessor.byte_offset.map_or(0, |o| o.0);
            self.read_elements(
                &what,
                v.value(),
                offset,
                count,
                components,
                ct,
                accessor.normalized,
                None,
                &mut values,
            )?;
        }
        if let Some(sparse) = &accessor.sparse {
            let n = sparse.count.0;
            if n == 0 || n > count64 {
                return Err(format!("{what}: sparse count {n} is not within 1..={count}"));
            }
            let n = n as usize;
            let Checked::Valid(it) = sparse.indices.component_type else {
                return Err(format!("{what}: unknown sparse index type"));
            };
            let mut idx = vec![0.0; n];
            self.read_elements(
                &format!("{what} sparse indices"),
                sparse.indices.buffer_view.value(),
                sparse.indices.byte_offset.0,
                n,
                1,
                it.0,
                false,
                None,
                &mut idx,
            )?;
            let mut rows = Vec::with_capacity(n);
            for (k, &i) in idx.iter().enumerate() {
                if i >= count as f64 || rows.last().is_some_and(|&p| i as usize <= p) {
                    return Err(format!(
                        "{what}: sparse index {k} ({i}) is out of range or not increasing"
                    ));
                }
                rows.push(i as usize);
            }
            self.read_elements(
                &format!("{what} sparse values"),
                sparse.values.buffer_view.value(),
                sparse.values.byte_offset.0,
                n,
                components,
                ct,
                accessor.normalized,
                Some(&rows),
                &mut values,
            )?;
        }
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(format!("{what}: element {} is not finite", k / components));
        }
        Ok(AccessorData {
            count,
            components,
            values,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Node transforms

/// A node's local transform.
#[derive(Clone, Copy, Debug)]
struct Trs {
    translation: DVec3,
    rotation: DQuat,
    scale: DVec3,
}

impl Trs {
    fn matrix(&self) -> DMat4 {
        DMat4::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }
}

/// Position, rotation and scale of an affine matrix: the rotation is the orthonormal polar factor
/// of the linear part (with one axis' scale negative when it mirrors); degenerate matrices give
/// the identity rotation.
fn decompose(m: &DMat4) -> Trs {
    let translation = m.w_axis.truncate();
    let a = DMat3::from_mat4(*m);
    let mut scale = DVec3::new(a.x_axis.length(), a.y_axis.length(), a.z_axis.length());
    let det = a.determinant();
    if !(det.is_finite() && det.abs() > 1e-300) || scale.min_element() <= 0.0 {
        return Trs {
            translation,
            rotation: DQuat::IDENTITY,
            scale,
        };
    }
    if det < 0.0 {
        scale.x = -scale.x;
    }
    let mut r = DMat3::from_cols(a.x_axis / scale.x, a.y_axis / scale.y, a.z_axis / scale.z);
    // Polar iteration R ← (R + R⁻ᵀ)/2: exact rotations stay put, shear is averaged out.
    for _ in 0..50 {
        let inv_t = r.inverse().transpose();
        let next = (r + inv_t) * 0.5;
        let change = (next - r).to_cols_array().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        r = next;
        if change < 1e-15 {
            break;
        }
    }
    let rotation = DQuat::from_mat3(&r);
    let rotation = if rotation.is_finite() && rotation.length() > 0.5 {
        rotation.normalize()
    } else {
        DQuat::IDENTITY
    };
    Trs {
        translation,
        rotation,
        scale,
    }
}

/// A node's own transform from `matrix` or its TRS properties.
fn node_trs(node: &json::Node, i: usize) -> Result<Trs, String> {
    if let Some(m) = node.matrix {
        let m = DMat4::from_cols_array(&m.map(f64::from));
        if !m.is_finite() {
            return Err(format!("node {i}: matrix is not finite"));
        }
        return Ok(decompose(&m));
    }
    let t = node
        .translation
        .map_or(DVec3::ZERO, |t| DVec3::from_array(t.map(f64::from)));
    let s = node.scale.map_or(DVec3::ONE, |s| DVec3::from_array(s.map(f64::from)));
    let r = match node.rotation {
        Some(q) => {
            unit_quat(q.0.map(f64::from)).ok_or_else(|| format!("node {i}: rotation {:?} is not a quaternion", q.0))?
        }
        None => DQuat::IDENTITY,
    };
    Ok(Trs {
        translation: t,
        rotation: r,
        scale: s,
    })
}

/// The unit quaternion along `[x, y, z, w]`, `None` for zero length or non-finite values.
fn unit_quat(q: [f64; 4]) -> Option<DQuat> {
    let q = DQuat::from_xyzw(q[0], q[1], q[2], q[3]);
    let n = q.length();
    (n.is_finite() && n > 1e-9).then(|| q / n)
}

// ---------------------------------------------------------------------------------------------
// Animation channels

/// One channel: keys, outputs and how to interpolate.
struct ChannelData {
    node: usize,
    property: Property,
    interpolation: Interpolation,
    times: Vec<f64>,
    /// LINEAR/STEP: one element per key; CUBICSPLINE: in-tangent, value, out-tangent per key.
    outputs: AccessorData,
}

impl ChannelData {
    /// The value (3 or 4 components) at time `t`.
    fn evaluate(&self, t: f64) -> DVec4 {
        let n = self.times.len();
        let cubic = self.interpolation == Interpolation::CubicSpline;
        let value = |k: usize| -> DVec4 {
            let e = self.outputs.element(if cubic { 3 * k + 1 } else { k });
            to_vec4(e)
        };
        // The last key at or before t.
        let hi = self.times.partition_point(|&x| x <= t);
        if hi == 0 {
            return value(0);
        }
        let k = hi - 1;
        if k + 1 >= n || self.interpolation == Interpolation::Step {
            return value(k);
        }
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let dt = t1 - t0;
        if dt <= 0.0 {
            return value(k + 1);
        }
        let s = ((t - t0) / dt).clamp(0.0, 1.0);
        match self.interpolation {
            Interpolation::Linear if self.property == Property::Rotation => {
                let a = quat_of(value(k));
                let b = quat_of(value(k + 1));
                let q = a.slerp(b, s);
                DVec4::new(q.x, q.y, q.z, q.w)
            }
            Interpolation::Linear | Interpolation::Step => value(k).lerp(value(k + 1), s),
            Interpolation::CubicSpline => {
                let out_tangent = to_vec4(self.outputs.element(3 * k + 2));
                let in_tangent = to_vec4(self.outputs.element(3 * (k + 1)));
                let (s2, s3) = (s * s, s * s * s);
                value(k) * (2.0 * s3 - 3.0 * s2 + 1.0)
                    + out_tangent * (dt * (s3 - 2.0 * s2 + s))
                    + value(k + 1) * (-2.0 * s3 + 3.0 * s2)
                    + in_tangent * (dt * (s3 - s2))
            }
        }
    }
}

fn to_vec4(e: &[f64]) -> DVec4 {
    DVec4::new(
        e.first().copied().unwrap_or(0.0),
        e.get(1).copied().unwrap_or(0.0),
        e.get(2).copied().unwrap_or(0.0),
        e.get(3).copied().unwrap_or(0.0),
    )
}

fn quat_of(v: DVec4) -> DQuat {
    unit_quat([v.x, v.y, v.z, v.w]).unwrap_or(DQuat::IDENTITY)
}

// ---------------------------------------------------------------------------------------------
// The document

struct Document<'a> {
    root: &'a json::Root,
    buffers: Buffers<'a>,
    source: &'a str,
}

/// Clip names as [`SkeletonAnimation::clips`] lists them.
fn clip_names(root: &json::Root) -> Vec<String> {
    root.animations
        .iter()
        .enumerate()
        .map(|(i, a)| {
            a.name
                .clone()
                .filter(|n| !n.is_empty())
                .unwrap_or_else(|| format!("animation_{i}"))
        })
        .collect()
}

impl Document<'_> {
    /// Each node's parent, checking that the nodes form a forest.
    fn parents(&self) -> Result<Vec<Option<usize>>, String> {
        let n = self.root.nodes.len();
        let mut parent: Vec<Option<usize>> = vec![None; n];
        for (i, node) in self.root.nodes.iter().enumerate() {
            for c in node.children.iter().flatten() {
                let c = c.value();
                if c >= n {
                    return Err(format!("node {i}: child {c} does not exist"));
                }
                if c == i {
                    return Err(format!("node {i} is its own child"));
                }
                if let Some(p) = parent[c] {
                    return Err(format!("node {c} has two parents, nodes {p} and {i}"));
                }
                parent[c] = Some(i);
            }
        }
        // Every node must reach a root: otherwise it is on a cycle.
        for start in 0..n {
            let mut at = start;
            let mut steps = 0;
            while let Some(p) = parent[at] {
                at = p;
                steps += 1;
                if steps > n {
                    return Err(format!("node {start} is in a cycle of the node hierarchy"));
                }
            }
        }
        Ok(parent)
    }

    /// Nodes in depth-first order: the default scene's trees first, then the other roots.
    fn node_order(&self, parent: &[Option<usize>]) -> Vec<usize> {
        let n = self.root.nodes.len();
        let mut roots: Vec<usize> = Vec::new();
        let scene = self.root.scene.map(|s| s.value()).unwrap_or(0);
        if let Some(scene) = self.root.scenes.get(scene) {
            roots.extend(
                scene
                    .nodes
                    .iter()
                    .map(|i| i.value())
                    .filter(|&i| i < n && parent[i].is_none()),
            );
        }
        roots.extend((0..n).filter(|&i| parent[i].is_none()));
        let mut seen = vec![false; n];
        let mut order = Vec::with_capacity(n);
        for r in roots {
            let mut stack = vec![r];
            while let Some(i) = stack.pop() {
                if std::mem::replace(&mut seen[i], true) {
                    continue;
                }
                order.push(i);
                if let Some(children) = &self.root.nodes[i].children {
                    stack.extend(children.iter().rev().map(|c| c.value()));
                }
            }
        }
        order
    }

    /// The chosen clip's index, or `None` when the file has none and none was asked for.
    fn choose_clip(&self, choice: Option<&ClipChoice>) -> Result<Option<usize>, String> {
        let names = clip_names(self.root);
        let list = || {
            if names.is_empty() {
                "the file has no animations".to_string()
            } else {
                format!(
                    "the clips are: {}",
                    names.iter().map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", ")
                )
            }
        };
        match choice {
            None => Ok((!names.is_empty()).then_some(0)),
            Some(ClipChoice::Index(i)) if *i < names.len() => Ok(Some(*i)),
            Some(ClipChoice::Index(i)) => Err(format!("there is no clip {i}: {}", list())),
            Some(ClipChoice::Name(name)) => names
                .iter()
                .position(|n| n == name)
                .map(Some)
                .ok_or_else(|| format!("no clip is named \"{name}\": {}", list())),
        }
    }

    /// The node channels of animation `a` (morph-weight channels are counted, not read).
    fn channels(&self, a: usize, clip: &str) -> Result<(Vec<ChannelData>, usize), String> {
        let animation = &self.root.animations[a];
        let mut out = Vec::new();
        let mut weights = 0;
        for (c, channel) in animation.channels.iter().enumerate() {
            let what = format!("clip \"{clip}\" channel {c}");
            let Checked::Valid(property) = channel.target.path else {
                return Err(format!("{what}: unknown target path"));
            };
            if property == Property::MorphTargetWeights {
                weights += 1;
                continue;
            }
            let node = channel.target.node.value();
            if node >= self.root.nodes.len() {
                return Err(format!("{what}: node {node} does not exist"));
            }
            let sampler = animation
                .samplers
                .get(channel.sampler.value())
                .ok_or_else(|| format!("{what}: sampler {} does not exist", channel.sampler.value()))?;
            let Checked::Valid(interpolation) = sampler.interpolation else {
                return Err(format!("{what}: unknown interpolation"));
            };
            let input = self
                .buffers
                .accessor(sampler.input.value(), &format!("{what} input"), &[Type::Scalar])?;
            let times = input.values;
            if let Some(k) = times.windows(2).position(|w| w[1] < w[0]) {
                return Err(format!(
                    "{what}: key times decrease at key {} ({} after {})",
                    k + 1,
                    times[k + 1],
                    times[k]
                ));
            }
            let (expected, dims) = match property {
                Property::Rotation => (Type::Vec4, 4),
                _ => (Type::Vec3, 3),
            };
            let outputs = self
                .buffers
                .accessor(sampler.output.value(), &format!("{what} output"), &[expected])?;
            if property == Property::Rotation {
                let accessor = &self.root.accessors[sampler.output.value()];
                if let Checked::Valid(ct) = accessor.component_type
                    && ct.0 != ComponentType::F32
                    && !(accessor.normalized && ct.0 != ComponentType::U32)
                {
                    return Err(format!(
                        "{what}: rotation output of {:?} must be float or a normalized 8- or 16-bit integer",
                        ct.0
                    ));
                }
            }
            let per_key = if interpolation == Interpolation::CubicSpline {
                3
            } else {
                1
            };
            if outputs.count != times.len() * per_key || outputs.components != dims {
                return Err(format!(
                    "{what}: {} output elements for {} keys ({interpolation:?} needs {})",
                    outputs.count,
                    times.len(),
                    times.len() * per_key
                ));
            }
            out.push(ChannelData {
                node,
                property,
                interpolation,
                times,
                outputs,
            });
        }
        Ok((out, weights))
    }

    /// The sample times (absolute, in the clip's time base).
    fn sample_times(&self, channels: &[ChannelData], fps: Option<f64>) -> Result<Vec<f64>, String> {
        let start = channels
            .iter()
            .filter_map(|c| c.times.first())
            .fold(f64::INFINITY, |a, &b| a.min(b));
        let end = channels
            .iter()
            .filter_map(|c| c.times.last())
            .fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        match fps {
            None => {
                let mut times: Vec<f64> = channels.iter().flat_map(|c| c.times.iter().copied()).collect();
                times.sort_by(f64::total_cmp);
                times.dedup();
                Ok(times)
            }
            Some(fps) => {
                if !(fps.is_finite() && fps > 0.0) {
                    return Err(format!(
                        "the sampling rate must be a positive number of frames per second, got {fps}"
                    ));
                }
                let frames = ((end - start) * fps).floor();
                if frames + 2.0 > MAX_SAMPLES as f64 {
                    return Err(format!(
                        "{fps} frames per second over {} s is too many frames",
                        end - start
                    ));
                }
                let mut times: Vec<f64> = (0..=frames as usize)
                    .map(|i| start + i as f64 / fps)
                    .filter(|&t| t < end - 1e-9)
                    .collect();
                times.push(end);
                Ok(times)
            }
        }
    }

    /// World poses of `joints` (node indices) from each node's local matrix.
    fn world_frame(
        &self,
        order: &[usize],
        parent: &[Option<usize>],
        local: &[DMat4],
        joints: &[usize],
        world: &mut [DMat4],
    ) -> SkeletonFrame {
        for &i in order {
            let m = local[i];
            world[i] = match parent[i] {
                Some(p) => world[p] * m,
                None => m,
            };
        }
        let mut frame = SkeletonFrame::identity(joints.len());
        for (j, &node) in joints.iter().enumerate() {
            let trs = decompose(&world[node]);
            frame.rotation[j] = trs.rotation;
            frame.position[j] = trs.translation;
            frame.scale[j] = trs.scale;
        }
        frame
    }

    fn sample(&self, options: &GltfImportOptions) -> Result<SkeletonAnimation, String> {
        let root = self.root;
        let n = root.nodes.len();
        if n == 0 {
            return Err("the file has no nodes".into());
        }
        let mut notes = Vec::new();
        for ext in &root.extensions_required {
            if COMPRESSED_DATA_EXTENSIONS.contains(&ext.as_str()) {
                return Err(format!(
                    "the file requires {ext}: its buffer views are compressed, which this reader does not decode"
                ));
            }
            notes.push(format!(
                "the file requires the extension {ext}, which is not read (skeletons and node animations do not depend on it)"
            ));
        }
        let parent = self.parents()?;
        let order = self.node_order(&parent);
        // Joint nodes, in node order.
        let mut is_joint = vec![false; n];
        for skin in &root.skins {
            for j in &skin.joints {
                if let Some(slot) = is_joint.get_mut(j.value()) {
                    *slot = true;
                }
            }
        }
        if root.skins.is_empty() {
            is_joint = vec![true; n];
            notes.push(format!("the file has no skin: all {n} nodes are taken as joints"));
        } else if root.skins.len() > 1 {
            notes.push(format!("{} skins: their joints are merged", root.skins.len()));
        }
        let joint_nodes: Vec<usize> = order.iter().copied().filter(|&i| is_joint[i]).collect();
        let mut joint_of = vec![None; n];
        for (j, &node) in joint_nodes.iter().enumerate() {
            joint_of[node] = Some(j);
        }
        let rest_local: Vec<Trs> = root
            .nodes
            .iter()
            .enumerate()
            .map(|(i, node)| node_trs(node, i))
            .collect::<Result<_, _>>()?;
        let mut world = vec![DMat4::IDENTITY; n];
        // The local matrices: a `matrix` node's own (exact, shear included), else its TRS.
        let rest_matrix: Vec<DMat4> = root
            .nodes
            .iter()
            .zip(&rest_local)
            .map(|(node, trs)| {
                node.matrix
                    .map_or_else(|| trs.matrix(), |m| DMat4::from_cols_array(&m.map(f64::from)))
            })
            .collect();
        let rest = self.world_frame(&order, &parent, &rest_matrix, &joint_nodes, &mut world);
        if let Some(j) = (0..rest.position.len())
            .find(|&j| !(rest.position[j].is_finite() && rest.rotation[j].is_finite() && rest.scale[j].is_finite()))
        {
            return Err(format!(
                "the rest transform of joint node {} is not finite",
                joint_nodes[j]
            ));
        }
        let rest_world = world.clone();
        // Names, parents and rest transforms relative to the parent joint.
        let mut joints: Vec<SkeletonJoint> = Vec::with_capacity(joint_nodes.len());
        for &node in &joint_nodes {
            let mut parent_joint = None;
            let mut at = parent[node];
            while let Some(p) = at {
                if let Some(j) = joint_of[p] {
                    parent_joint = Some(j);
                    break;
                }
                at = parent[p];
            }
            let relative = match parent_joint {
                Some(pj) => rest_world[joint_nodes[pj]].inverse() * rest_world[node],
                None => rest_world[node],
            };
            let trs = decompose(&relative);
            let base = root.nodes[node]
                .name
                .clone()
                .filter(|s| !s.is_empty())
                .unwrap_or_else(|| format!("joint_{node}"));
            let mut name = base.clone();
            let mut k = 2;
            while joints.iter().any(|j| j.name == name) {
                name = format!("{base}#{k}");
                k += 1;
            }
            joints.push(SkeletonJoint {
                name,
                parent: parent_joint,
                rest_translation: trs.translation,
                rest_rotation: trs.rotation,
                rest_scale: trs.scale,
                source_index: node,
                end_site: false,
            });
        }
        let clips = clip_names(root);
        let chosen = self.choose_clip(options.clip.as_ref())?;
        let mut result = SkeletonAnimation {
            source: self.source.to_string(),
            format: SkeletonFormat::Gltf,
            joints,
            rest: rest.clone(),
            clips: clips.clone(),
            clip: None,
            has_animation: false,
            times: vec![0.0],
            frames: vec![rest],
            notes,
        };
        let Some(a) = chosen else {
            result
                .notes
                .push("the file has no animation: the rest pose only".into());
            return Ok(result);
        };
        let clip = clips[a].clone();
        result.clip = Some(clip.clone());
        let (channels, weights) = self.channels(a, &clip)?;
        if weights > 0 {
            result
                .notes
                .push(format!("clip \"{clip}\": {weights} morph-weight channel(s) ignored"));
        }
        if channels.is_empty() {
            result
                .notes
                .push(format!("clip \"{clip}\" animates no node: the rest pose only"));
            return Ok(result);
        }
        let times = self.sample_times(&channels, options.fps)?;
        if times.len().saturating_mul(result.joints.len().max(1)) > MAX_SAMPLES {
            return Err(format!(
                "{} frames × {} joints is more than {MAX_SAMPLES} samples",
                times.len(),
                result.joints.len()
            ));
        }
        // A matrix node that is animated is replaced by its TRS decomposition (the specification
        // forbids animating such nodes; this is the closest reading).
        if let Some(c) = channels.iter().find(|c| root.nodes[c.node].matrix.is_some()) {
            result.notes.push(format!(
                "node {} has a matrix and is animated: its matrix was split into translation, rotation and scale",
                c.node
            ));
        }
        let start = times[0];
        let mut frames = Vec::with_capacity(times.len());
        let mut animated: Vec<usize> = channels.iter().map(|c| c.node).collect();
        animated.sort_unstable();
        animated.dedup();
        let mut local = rest_local.clone();
        let mut matrices = rest_matrix.clone();
        for &t in &times {
            for &node in &animated {
                local[node] = rest_local[node];
            }
            for c in &channels {
                let v = c.evaluate(t);
                let trs = &mut local[c.node];
                match c.property {
                    Property::Translation => trs.translation = v.truncate(),
                    Property::Scale => trs.scale = v.truncate(),
                    Property::Rotation => trs.rotation = quat_of(v),
                    Property::MorphTargetWeights => {}
                }
            }
            for &node in &animated {
                matrices[node] = local[node].matrix();
            }
            let frame = self.world_frame(&order, &parent, &matrices, &joint_nodes, &mut world);
            if let Some(j) = (0..frame.position.len()).find(|&j| {
                !(frame.position[j].is_finite() && frame.rotation[j].is_finite() && frame.scale[j].is_finite())
            }) {
                return Err(format!(
                    "clip \"{clip}\" at {t} s: the world transform of joint \"{}\" is not finite",
                    result.joints[j].name
                ));
            }
            frames.push(frame);
        }
        result.has_animation = true;
        result.times = times.iter().map(|t| t - start).collect();
        result.frames = frames;
        if start != 0.0 {
            result.notes.push(format!(
                "clip \"{clip}\" starts at {start} s: times are shifted to start at 0"
            ));
        }
        Ok(result)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decompose_recovers_rotation_scale_and_mirroring() {
        let q = DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 2.0);
        let m = DMat4::from_scale_rotation_translation(DVec3::new(2.0, 0.5, 3.0), q, DVec3::new(1.0, 2.0, 3.0));
        let trs = decompose(&m);
        assert!(trs.rotation.dot(q).abs() > 1.0 - 1e-12);
        assert!((trs.scale - DVec3::new(2.0, 0.5, 3.0)).length() < 1e-12);
        assert!((trs.translation - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-12);
        assert!((trs.matrix() - m).abs().to_cols_array().iter().all(|v| *v < 1e-12));
        // A mirror: the x scale comes back negative and the product is the same matrix.
        let mirrored = m * DMat4::from_scale(DVec3::new(-1.0, 1.0, 1.0));
        let trs = decompose(&mirrored);
        assert!(trs.scale.x < 0.0);
        assert!(
            (trs.matrix() - mirrored)
                .abs()
                .to_cols_array()
                .iter()
                .all(|v| *v < 1e-12)
        );
        // Degenerate: no panic, the identity rotation.
        assert_eq!(decompose(&DMat4::ZERO).rotation, DQuat::IDENTITY);
    }

    #[test]
    fn uris_are_percent_decoded_and_data_uris_need_base64() {
        let p = resolve_uri(Path::new("dir"), "my%20motion.bin").expect("uri");
        assert_eq!(p, Path::new("dir").join("my motion.bin"));
        assert!(resolve_uri(Path::new("dir"), "bad%2").is_err());
        assert!(resolve_uri(Path::new("dir"), "https://example.org/a.bin").is_err());
        assert_eq!(
            decode_data_uri("data:application/octet-stream;base64,AAEC").expect("data"),
            [0, 1, 2]
        );
        assert!(decode_data_uri("data:text/plain,abc").is_err());
    }

    #[test]
    fn glb_chunks_unknown_ones_skipped() {
        let mut glb = Vec::new();
        let json = b"{} ";
        let json_len = json.len() + 1; // padded to 4
        let total = 12 + 8 + json_len + 8 + 4 + 8 + 4;
        glb.extend_from_slice(b"glTF");
        glb.extend_from_slice(&2u32.to_le_bytes());
        glb.extend_from_slice(&(total as u32).to_le_bytes());
        glb.extend_from_slice(&(json_len as u32).to_le_bytes());
        glb.extend_from_slice(b"JSON");
        glb.extend_from_slice(json);
        glb.push(b' ');
        glb.extend_from_slice(&4u32.to_le_bytes());
        glb.extend_from_slice(b"BIN\0");
        glb.extend_from_slice(&[1, 2, 3, 4]);
        glb.extend_from_slice(&4u32.to_le_bytes());
        glb.extend_from_slice(b"XTRA");
        glb.extend_from_slice(&[9, 9, 9, 9]);
        let (j, b) = split_container(&glb).expect("split");
        assert_eq!(j, b"{}  ");
        assert_eq!(b, Some(&[1u8, 2, 3, 4][..]));
        assert!(split_container(&glb[..total - 1]).is_err());
    }
}
