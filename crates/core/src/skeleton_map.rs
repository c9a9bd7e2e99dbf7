//! Which joint of an imported skeleton ([`SkeletonAnimation`]) stands for which segment of
//! Sinew's model: built-in name tables, `auto` selection, editable mapping files, and the
//! source's up axis and unit, measured from its rest pose.
//!
//! # Slots
//!
//! A mapping assigns source joints to [`SLOTS`], the default model's segments (the patellae
//! excepted: they follow the knee). A slot's joint is the one at the segment's proximal joint
//! centre whose rotation turns the segment: `femur_r` is the right hip joint (BVH `RightUpLeg`),
//! `tibia_r` the knee, `foot_r` the ankle, `upper_arm_r` the shoulder, `forearm_r` the elbow,
//! `hand_r` the wrist, `pelvis` the root (`Hips`), `chest` the upper trunk and `head` the skull.
//! [`crate::pose_fit`] uses the positions of the limb joints and the rotations of every mapped
//! joint. The [`REQUIRED`] slots (pelvis, both hips, knees and ankles) must be found; the others
//! are optional (an unmapped segment's degrees of freedom stay where the rest pose leaves them).
//!
//! # Built-in tables
//!
//! | table | source | example names |
//! |---|---|---|
//! | `mixamo` | Adobe Mixamo rigs, with or without a `mixamorig:` prefix | `Hips`, `LeftUpLeg`, `LeftLeg`, `LeftFoot`, `Spine2`, `Head`, `LeftArm`, `LeftForeArm`, `LeftHand` |
//! | `vrm` | VRM humanoids: the file's `humanBones` (see [`crate::gltf_import::vrm_human_bones`]) | `hips`, `leftUpperLeg`, `leftLowerLeg`, `leftFoot`, `chest`, `head`, `leftUpperArm`, `leftLowerArm`, `leftHand` |
//! | `cmu` | CMU mocap, cgspeed's MotionBuilder-friendly BVH | `Hips`, `LeftUpLeg`, `LeftLeg`, `LeftFoot`, `Spine1`, `Head`, `LeftArm`, `LeftForeArm`, `LeftHand` |
//! | `cmu-3dsmax` | CMU mocap, cgspeed's 3dsMax-friendly BVH | `Hips`, `LeftHip`, `LeftKnee`, `LeftAnkle`, `Chest2`, `Head`, `LeftShoulder`, `LeftElbow`, `LeftWrist` |
//! | `sinew` | Sinew's own glTF export (`sinew export --out x.glb`) | the body names: `pelvis`, `femur_r`, … |
//!
//! Names are compared without regard to letter case, after dropping a namespace (anything up to
//! the last `:`, such as `mixamorig:`) and a leading `mixamorig_`. A slot may list several names;
//! the first one the skeleton has is taken (Mixamo's chest is `Spine2`, else `Spine1`, else
//! `Spine`). The `sinew` table also says that the file is already in the model's frame and size
//! (Y up, X forward, metres): nothing is turned, moved or scaled.
//!
//! **`auto`** scores every table that finds all the required slots: one point per slot found,
//! plus one per marker name the skeleton has (names only that table's skeletons have, such as
//! CMU's `LowerBack` and `Neck1` or 3dsMax's `lowerneck`), plus five when joint names carry the
//! `mixamorig` prefix; the highest score wins (ties: `vrm`, `sinew`, `mixamo`, `cmu`,
//! `cmu-3dsmax`). When no table finds the required slots the skeleton is refused as not
//! humanoid, with what the best table found (a quadruped such as the glTF sample Fox, whose
//! joints are `b_Hip_01`, `b_LeftLeg01_015`, …, matches none).
//!
//! # Mapping files
//!
//! A JSON object of slot names and joint names, with an optional `scale` (the factor from the
//! file's units to the model's metres, overriding the automatic one) and `up` (`"y"` or `"z"`):
//!
//! ```json
//! { "pelvis": "Hips", "femur_r": "RightUpLeg", "tibia_r": "RightLeg", "foot_r": "RightFoot",
//!   "femur_l": "LeftUpLeg", "tibia_l": "LeftLeg", "foot_l": "LeftFoot", "chest": "Spine1",
//!   "head": "Head", "scale": 0.01, "up": "y" }
//! ```
//!
//! A slot set to `null` is left unmapped. Joint names must be the skeleton's exactly (as
//! [`SkeletonAnimation::joints`] names them: unnamed glTF nodes are `joint_<node index>`, BVH end
//! sites `<joint>_end`). Every problem (bad JSON, an unknown key, a value of the wrong type, a
//! joint the skeleton lacks, a joint given to two slots, a missing required slot) is a
//! [`MapError`] naming the file, the line and the field.
//!
//! # Up axis and unit
//!
//! [`detect_up`]: in the rest pose, the axis along which the head (else the chest) is farthest
//! from the pelvis joint; it must be +Y or +Z (else the caller has to say, `--up`).
//! [`measure_source`]: the hip height is the pelvis joint's height above the lowest joint at or
//! below either ankle (toes, end sites) in the rest pose. An adult's is about 0.9 m, so
//! 0.9 m / hip height is the size of one unit; [`DetectedUnit`] is the nearest common unit
//! within a factor 1.3 (metres, centimetres, millimetres, inches, feet, or CMU's 1/0.45 inch),
//! else that estimate to two significant digits. The leg length (hip to knee to ankle, averaged
//! over both legs; bone lengths do not depend on the pose) sets the automatic scale of the fit.

use std::fmt;

use glam::DVec3;

use crate::skeleton_animation::{SkeletonAnimation, SkeletonFormat};

/// The slots a mapping fills: the default model's segments but the patellae.
pub const SLOTS: [&str; 15] = [
    "pelvis",
    "femur_r",
    "tibia_r",
    "foot_r",
    "femur_l",
    "tibia_l",
    "foot_l",
    "chest",
    "head",
    "upper_arm_r",
    "forearm_r",
    "hand_r",
    "upper_arm_l",
    "forearm_l",
    "hand_l",
];

/// The slots every mapping must fill: the pelvis and both hips, knees and ankles.
pub const REQUIRED: [&str; 7] = ["pelvis", "femur_r", "tibia_r", "foot_r", "femur_l", "tibia_l", "foot_l"];

/// What a required slot is, in words (for messages).
fn slot_words(slot: &str) -> &'static str {
    match slot {
        "pelvis" => "hips (root)",
        "femur_r" => "right hip",
        "tibia_r" => "right knee",
        "foot_r" => "right ankle",
        "femur_l" => "left hip",
        "tibia_l" => "left knee",
        "foot_l" => "left ankle",
        "chest" => "chest",
        "head" => "head",
        "upper_arm_r" => "right shoulder",
        "forearm_r" => "right elbow",
        "hand_r" => "right wrist",
        "upper_arm_l" => "left shoulder",
        "forearm_l" => "left elbow",
        "hand_l" => "left wrist",
        _ => "?",
    }
}

/// A built-in name table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NameTable {
    /// The name `--map` takes (`mixamo`, `vrm`, `cmu`, `cmu-3dsmax`, `sinew`).
    pub name: &'static str,
    /// Where such skeletons come from.
    pub description: &'static str,
    /// Per slot (in [`SLOTS`] order), the candidate joint names, best first.
    pub names: [&'static [&'static str]; 15],
    /// Names only this table's skeletons have (they add to the `auto` score).
    pub markers: &'static [&'static str],
    /// The names are VRM humanBone names, looked up through the file's humanoid.
    pub vrm: bool,
    /// The file is in the model's frame and size already (Sinew's own export).
    pub native: bool,
}

/// Mixamo rigs.
pub const MIXAMO: NameTable = NameTable {
    name: "mixamo",
    description: "Adobe Mixamo rigs (mixamorig:Hips, LeftUpLeg, …)",
    names: [
        &["Hips"],
        &["RightUpLeg"],
        &["RightLeg"],
        &["RightFoot"],
        &["LeftUpLeg"],
        &["LeftLeg"],
        &["LeftFoot"],
        &["Spine2", "Spine1", "Spine"],
        &["Head"],
        &["RightArm"],
        &["RightForeArm"],
        &["RightHand"],
        &["LeftArm"],
        &["LeftForeArm"],
        &["LeftHand"],
    ],
    markers: &["Spine2", "HeadTop_End", "LeftToe_End", "RightToe_End", "LeftHandIndex1"],
    vrm: false,
    native: false,
};

/// VRM humanBones.
pub const VRM: NameTable = NameTable {
    name: "vrm",
    description: "VRM humanoids (the file's VRMC_vrm or VRM humanBones)",
    names: [
        &["hips"],
        &["rightUpperLeg"],
        &["rightLowerLeg"],
        &["rightFoot"],
        &["leftUpperLeg"],
        &["leftLowerLeg"],
        &["leftFoot"],
        &["upperChest", "chest", "spine"],
        &["head"],
        &["rightUpperArm"],
        &["rightLowerArm"],
        &["rightHand"],
        &["leftUpperArm"],
        &["leftLowerArm"],
        &["leftHand"],
    ],
    markers: &[],
    vrm: true,
    native: false,
};

/// CMU mocap in cgspeed's MotionBuilder-friendly BVH release.
pub const CMU: NameTable = NameTable {
    name: "cmu",
    description: "CMU mocap, MotionBuilder-friendly BVH (Hips, LeftUpLeg, LowerBack, Spine1, Neck1, …)",
    names: [
        &["Hips"],
        &["RightUpLeg"],
        &["RightLeg"],
        &["RightFoot"],
        &["LeftUpLeg"],
        &["LeftLeg"],
        &["LeftFoot"],
        &["Spine1", "Spine"],
        &["Head"],
        &["RightArm"],
        &["RightForeArm"],
        &["RightHand"],
        &["LeftArm"],
        &["LeftForeArm"],
        &["LeftHand"],
    ],
    markers: &[
        "LowerBack",
        "Neck1",
        "LHipJoint",
        "RHipJoint",
        "LeftFingerBase",
        "LThumb",
    ],
    vrm: false,
    native: false,
};

/// CMU mocap in cgspeed's 3dsMax-friendly BVH release.
pub const CMU_3DSMAX: NameTable = NameTable {
    name: "cmu-3dsmax",
    description: "CMU mocap, 3dsMax-friendly BVH (LeftHip, LeftKnee, LeftAnkle, lowerback, Chest2, LeftCollar, …)",
    names: [
        &["Hips"],
        &["RightHip"],
        &["RightKnee"],
        &["RightAnkle"],
        &["LeftHip"],
        &["LeftKnee"],
        &["LeftAnkle"],
        &["Chest2", "Chest"],
        &["Head"],
        &["RightShoulder"],
        &["RightElbow"],
        &["RightWrist"],
        &["LeftShoulder"],
        &["LeftElbow"],
        &["LeftWrist"],
    ],
    markers: &["lowerback", "lowerneck", "LeftCollar", "RightCollar", "lhand", "rhand"],
    vrm: false,
    native: false,
};

/// Sinew's own export: the body names.
pub const SINEW: NameTable = NameTable {
    name: "sinew",
    description: "Sinew's glTF export (the body names; already in the model's frame and size)",
    names: [
        &["pelvis"],
        &["femur_r"],
        &["tibia_r"],
        &["foot_r"],
        &["femur_l"],
        &["tibia_l"],
        &["foot_l"],
        &["chest"],
        &["head"],
        &["upper_arm_r"],
        &["forearm_r"],
        &["hand_r"],
        &["upper_arm_l"],
        &["forearm_l"],
        &["hand_l"],
    ],
    markers: &["patella_r", "patella_l"],
    vrm: false,
    native: true,
};

/// Every built-in table, in `auto`'s tie-breaking order.
pub const TABLES: [NameTable; 5] = [VRM, SINEW, MIXAMO, CMU, CMU_3DSMAX];

/// The built-in table named `name`.
pub fn table(name: &str) -> Option<&'static NameTable> {
    TABLES.iter().find(|t| t.name.eq_ignore_ascii_case(name))
}

/// The source's up axis (the model's is +Y).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UpAxis {
    /// +Y up (glTF, most BVH).
    Y,
    /// +Z up.
    Z,
}

impl UpAxis {
    /// Parses `y` or `z` (any case, an optional leading `+`).
    pub fn parse(s: &str) -> Option<UpAxis> {
        match s.trim().trim_start_matches('+').to_ascii_lowercase().as_str() {
            "y" => Some(UpAxis::Y),
            "z" => Some(UpAxis::Z),
            _ => None,
        }
    }

    /// The up direction in source coordinates.
    pub fn vector(self) -> DVec3 {
        match self {
            UpAxis::Y => DVec3::Y,
            UpAxis::Z => DVec3::Z,
        }
    }

    /// `y` or `z`.
    pub fn name(self) -> &'static str {
        match self {
            UpAxis::Y => "y",
            UpAxis::Z => "z",
        }
    }
}

/// A mapping problem: the file it is in (the mapping file, or the motion file for a skeleton
/// that cannot be mapped), the line and the field when known. Displays as
/// `FILE:LINE: field `FIELD`: message`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MapError {
    /// The file the problem is in.
    pub source: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// The mapping file's field, when known.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl MapError {
    fn new(source: &str, message: impl Into<String>) -> Self {
        Self {
            source: source.to_string(),
            line: None,
            field: None,
            message: message.into(),
        }
    }
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.source)?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        f.write_str(": ")?;
        if let Some(field) = &self.field {
            write!(f, "field `{field}`: ")?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for MapError {}

/// A parsed mapping file (see the module doc), not yet checked against a skeleton.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MappingFile {
    /// The file's name, for messages.
    pub source: String,
    /// Slot, joint name (`None`: left unmapped) and the 1-based line of the entry, in file order.
    pub slots: Vec<(String, Option<String>, Option<usize>)>,
    /// The factor from the file's units to the model's metres.
    pub scale: Option<f64>,
    /// The source's up axis.
    pub up: Option<UpAxis>,
}

/// The 1-based line of the first `"key"` followed by `:` in `text`.
fn key_line(text: &str, key: &str) -> Option<usize> {
    let needle = format!("\"{key}\"");
    let mut from = 0;
    while let Some(at) = text.get(from..)?.find(&needle) {
        let end = from + at + needle.len();
        if text[end..].trim_start().starts_with(':') {
            return Some(text[..end].matches('\n').count() + 1);
        }
        from = end;
    }
    None
}

impl MappingFile {
    /// Parses a mapping file's text; `source` names it in errors.
    pub fn parse(text: &str, source: &str) -> Result<MappingFile, MapError> {
        let at = |key: &str, message: String| MapError {
            source: source.to_string(),
            line: key_line(text, key),
            field: Some(key.to_string()),
            message,
        };
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| MapError {
            source: source.to_string(),
            line: Some(e.line()),
            field: None,
            message: format!("not valid JSON: {e}"),
        })?;
        let object = value.as_object().ok_or_else(|| MapError {
            source: source.to_string(),
            line: Some(1),
            field: None,
            message: "a mapping file is a JSON object of slot names and joint names".into(),
        })?;
        let mut out = MappingFile {
            source: source.to_string(),
            ..MappingFile::default()
        };
        for (key, v) in object {
            match key.as_str() {
                "scale" => {
                    let s = v
                        .as_f64()
                        .filter(|s| s.is_finite() && *s > 0.0)
                        .ok_or_else(|| at(key, format!("{v} is not a positive number")))?;
                    out.scale = Some(s);
                }
                "up" => {
                    let up = v
                        .as_str()
                        .and_then(UpAxis::parse)
                        .ok_or_else(|| at(key, format!("{v}: expected \"y\" or \"z\"")))?;
                    out.up = Some(up);
                }
                slot if SLOTS.contains(&slot) => {
                    let joint = match v {
                        serde_json::Value::Null => None,
                        serde_json::Value::String(s) if !s.is_empty() => Some(s.clone()),
                        _ => return Err(at(key, format!("{v}: expected a joint name (a string) or null"))),
                    };
                    out.slots.push((slot.to_string(), joint, key_line(text, key)));
                }
                _ => {
                    return Err(at(
                        key,
                        format!(
                            "unknown key: expected a slot ({}), \"scale\" or \"up\"",
                            SLOTS.join(", ")
                        ),
                    ));
                }
            }
        }
        // serde_json's map is sorted by key; keep the file's order for messages.
        out.slots.sort_by_key(|(_, _, line)| line.unwrap_or(usize::MAX));
        Ok(out)
    }

    /// Reads and parses the mapping file at `path`.
    pub fn read(path: &std::path::Path) -> Result<MappingFile, MapError> {
        let source = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| MapError::new(&source, format!("cannot read: {e}")))?;
        Self::parse(&text, &source)
    }
}

/// How the skeleton is mapped.
#[derive(Clone, Debug, PartialEq)]
pub enum MapChoice {
    /// The best-scoring built-in table (see the module doc).
    Auto,
    /// This built-in table.
    Table(&'static NameTable),
    /// A mapping file.
    File(MappingFile),
}

impl MapChoice {
    /// `auto`, a built-in table's name, or else a mapping file's path (read here).
    pub fn parse(spec: &str) -> Result<MapChoice, MapError> {
        if spec.eq_ignore_ascii_case("auto") {
            return Ok(MapChoice::Auto);
        }
        if let Some(t) = table(spec) {
            return Ok(MapChoice::Table(t));
        }
        let path = std::path::Path::new(spec);
        if !path.is_file() {
            let names: Vec<&str> = TABLES.iter().map(|t| t.name).collect();
            return Err(MapError::new(
                spec,
                format!(
                    "neither a mapping file nor a built-in table (auto, {})",
                    names.join(", ")
                ),
            ));
        }
        MappingFile::read(path).map(MapChoice::File)
    }
}

/// A skeleton's mapping onto the model's slots.
#[derive(Clone, Debug, PartialEq)]
pub struct SkeletonMapping {
    /// What made it: a table's name or `file <path>`.
    pub table: String,
    /// The joint index per slot ([`SLOTS`] order), `None` where unmapped.
    pub joints: [Option<usize>; 15],
    /// The file is in the model's frame and size already (the `sinew` table).
    pub native: bool,
    /// The scale the mapping file gives.
    pub scale: Option<f64>,
    /// The up axis the mapping file gives.
    pub up: Option<UpAxis>,
}

impl SkeletonMapping {
    /// The joint mapped to `slot`.
    pub fn joint(&self, slot: &str) -> Option<usize> {
        SLOTS.iter().position(|s| *s == slot).and_then(|i| self.joints[i])
    }

    /// Slots left unmapped.
    pub fn unmapped(&self) -> Vec<&'static str> {
        SLOTS
            .iter()
            .zip(&self.joints)
            .filter(|(_, j)| j.is_none())
            .map(|(s, _)| *s)
            .collect()
    }

    /// `slot = joint` for every mapped slot, joined by commas.
    pub fn describe(&self, anim: &SkeletonAnimation) -> String {
        SLOTS
            .iter()
            .zip(&self.joints)
            .filter_map(|(s, j)| j.map(|j| format!("{s}={}", anim.joints[j].name)))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A joint name as the tables compare it: lower case, without a namespace or `mixamorig_`.
fn normalized(name: &str) -> String {
    let base = name.rsplit(':').next().unwrap_or(name).to_ascii_lowercase();
    match base.strip_prefix("mixamorig") {
        Some(rest) => {
            let rest = rest.trim_start_matches(|c: char| c.is_ascii_digit());
            rest.strip_prefix('_').unwrap_or(&base).to_string()
        }
        None => base,
    }
}

/// What a table finds in a skeleton.
struct TableMatch {
    joints: [Option<usize>; 15],
    score: usize,
}

impl TableMatch {
    fn required_found(&self) -> usize {
        REQUIRED
            .iter()
            .filter(|r| {
                SLOTS
                    .iter()
                    .position(|s| s == *r)
                    .is_some_and(|i| self.joints[i].is_some())
            })
            .count()
    }
}

/// The joints `table` finds in `anim` (`human_bones`: the file's VRM humanoid, bone name and
/// node index).
fn match_table(anim: &SkeletonAnimation, table: &NameTable, human_bones: &[(String, usize)]) -> TableMatch {
    let names: Vec<String> = anim.joints.iter().map(|j| normalized(&j.name)).collect();
    let find = |candidate: &str| -> Option<usize> {
        if table.vrm {
            let node = human_bones
                .iter()
                .find(|(bone, _)| bone.eq_ignore_ascii_case(candidate))
                .map(|(_, n)| *n)?;
            if anim.format != SkeletonFormat::Gltf {
                return None;
            }
            anim.joints.iter().position(|j| j.source_index == node && !j.end_site)
        } else {
            let want = candidate.to_ascii_lowercase();
            names.iter().position(|n| *n == want)
        }
    };
    let mut joints = [None; 15];
    let mut used = Vec::new();
    for (slot, candidates) in table.names.iter().enumerate() {
        joints[slot] = candidates.iter().filter_map(|c| find(c)).find(|j| !used.contains(j));
        if let Some(j) = joints[slot] {
            used.push(j);
        }
    }
    let mut score = joints.iter().filter(|j| j.is_some()).count();
    score += table
        .markers
        .iter()
        .filter(|m| names.iter().any(|n| *n == m.to_ascii_lowercase()))
        .count();
    if table.name == "mixamo"
        && anim
            .joints
            .iter()
            .any(|j| j.name.to_ascii_lowercase().starts_with("mixamorig"))
    {
        score += 5;
    }
    TableMatch { joints, score }
}

/// The mapping by the built-in `table`; an error when it does not find every required slot.
pub fn map_with_table(
    anim: &SkeletonAnimation,
    table: &NameTable,
    human_bones: &[(String, usize)],
) -> Result<SkeletonMapping, MapError> {
    if table.vrm && human_bones.is_empty() {
        return Err(MapError::new(
            &anim.source,
            "the vrm table needs the file's VRM humanoid (VRMC_vrm or VRM humanBones), and this file has none",
        ));
    }
    let m = match_table(anim, table, human_bones);
    let missing: Vec<String> = REQUIRED
        .iter()
        .filter(|r| {
            SLOTS
                .iter()
                .position(|s| s == *r)
                .is_some_and(|i| m.joints[i].is_none())
        })
        .map(|r| {
            let i = SLOTS.iter().position(|s| s == r).unwrap_or(0);
            format!("{} ({})", slot_words(r), table.names[i].join(" or "))
        })
        .collect();
    if !missing.is_empty() {
        return Err(MapError::new(
            &anim.source,
            format!(
                "the {} table does not fit this skeleton: it finds no {} among its {} joints",
                table.name,
                missing.join(", "),
                anim.joints.len()
            ),
        ));
    }
    Ok(SkeletonMapping {
        table: table.name.to_string(),
        joints: m.joints,
        native: table.native,
        scale: None,
        up: None,
    })
}

/// The best built-in table's mapping (see the module doc), or an error saying that the skeleton
/// is not humanoid.
pub fn auto_map(anim: &SkeletonAnimation, human_bones: &[(String, usize)]) -> Result<SkeletonMapping, MapError> {
    let mut best: Option<(&NameTable, TableMatch)> = None;
    let mut best_partial: Option<(&NameTable, TableMatch)> = None;
    for t in TABLES.iter() {
        if t.vrm && human_bones.is_empty() {
            continue;
        }
        let m = match_table(anim, t, human_bones);
        if m.required_found() == REQUIRED.len() {
            if best.as_ref().is_none_or(|(_, b)| m.score > b.score) {
                best = Some((t, m));
            }
        } else if best_partial
            .as_ref()
            .is_none_or(|(_, b)| m.required_found() > b.required_found())
        {
            best_partial = Some((t, m));
        }
    }
    if let Some((t, m)) = best {
        return Ok(SkeletonMapping {
            table: t.name.to_string(),
            joints: m.joints,
            native: t.native,
            scale: None,
            up: None,
        });
    }
    let tables: Vec<&str> = TABLES.iter().map(|t| t.name).collect();
    let found = match &best_partial {
        Some((t, m)) if m.required_found() > 0 => {
            let which: Vec<String> = REQUIRED
                .iter()
                .filter_map(|r| {
                    let i = SLOTS.iter().position(|s| s == r)?;
                    m.joints[i].map(|j| format!("{} = {}", slot_words(r), anim.joints[j].name))
                })
                .collect();
            format!(
                "the closest, the {} table, finds only {} of the {} ({})",
                t.name,
                m.required_found(),
                REQUIRED.len(),
                which.join(", ")
            )
        }
        _ => "none of them finds any".to_string(),
    };
    let unnamed = !anim.joints.is_empty()
        && anim.joints.iter().all(|j| {
            j.name
                .strip_prefix("joint_")
                .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
        });
    let hint = if unnamed {
        format!(
            " (its joints have no names: a mapping file calls them by node, such as {})",
            anim.joints[0].name
        )
    } else {
        String::new()
    };
    Err(MapError::new(
        &anim.source,
        format!(
            "found no humanoid skeleton: a human needs hips and a left and right hip, knee and ankle, and among the \
             file's {} joints the built-in tables ({}) find too few of them: {found}. If it is a human, map its \
             joints with --map FILE (a JSON object such as {{\"pelvis\": \"Hips\", \"femur_r\": \"RightUpLeg\", …}}){hint}",
            anim.joints.len(),
            tables.join(", ")
        ),
    ))
}

/// The mapping a mapping file gives, checked against the skeleton.
pub fn map_with_file(anim: &SkeletonAnimation, file: &MappingFile) -> Result<SkeletonMapping, MapError> {
    let at = |slot: &str, line: Option<usize>, message: String| MapError {
        source: file.source.clone(),
        line,
        field: Some(slot.to_string()),
        message,
    };
    let mut joints = [None; 15];
    for (slot, joint, line) in &file.slots {
        let Some(i) = SLOTS.iter().position(|s| s == slot) else {
            return Err(at(slot, *line, "not a slot".into()));
        };
        let Some(name) = joint else { continue };
        let Some(j) = anim.joint_index(name) else {
            let mut names: Vec<&str> = anim.joints.iter().map(|j| j.name.as_str()).collect();
            let more = names.len().saturating_sub(12);
            names.truncate(12);
            return Err(at(
                slot,
                *line,
                format!(
                    "{} has no joint \"{name}\" (its joints: {}{})",
                    anim.source,
                    names.join(", "),
                    if more > 0 {
                        format!(", … {more} more")
                    } else {
                        String::new()
                    }
                ),
            ));
        };
        if let Some(k) = joints.iter().position(|o| *o == Some(j)) {
            return Err(at(
                slot,
                *line,
                format!("joint \"{name}\" is already mapped to {}", SLOTS[k]),
            ));
        }
        joints[i] = Some(j);
    }
    let missing: Vec<&str> = REQUIRED
        .iter()
        .filter(|r| SLOTS.iter().position(|s| s == *r).is_some_and(|i| joints[i].is_none()))
        .copied()
        .collect();
    if !missing.is_empty() {
        return Err(MapError {
            source: file.source.clone(),
            line: None,
            field: Some(missing[0].to_string()),
            message: format!(
                "the required slot(s) {} are not mapped (every mapping needs {})",
                missing.join(", "),
                REQUIRED.join(", ")
            ),
        });
    }
    Ok(SkeletonMapping {
        table: format!("file {}", file.source),
        joints,
        native: false,
        scale: file.scale,
        up: file.up,
    })
}

/// Maps `anim` as `choice` says (`human_bones`: the file's VRM humanoid, empty when it has none).
pub fn map_skeleton(
    anim: &SkeletonAnimation,
    choice: &MapChoice,
    human_bones: &[(String, usize)],
) -> Result<SkeletonMapping, MapError> {
    match choice {
        MapChoice::Auto => auto_map(anim, human_bones),
        MapChoice::Table(t) => map_with_table(anim, t, human_bones),
        MapChoice::File(f) => map_with_file(anim, f),
    }
}

/// The source's up axis from its rest pose (see the module doc).
pub fn detect_up(anim: &SkeletonAnimation, mapping: &SkeletonMapping) -> Result<UpAxis, String> {
    let pelvis = mapping.joint("pelvis").ok_or("the mapping has no pelvis")?;
    let top = mapping
        .joint("head")
        .or_else(|| mapping.joint("chest"))
        .ok_or("the mapping has neither a head nor a chest to tell the up axis from: give --up")?;
    let d = anim.rest.position[top] - anim.rest.position[pelvis];
    let a = d.abs();
    let (axis, value) = if a.x >= a.y && a.x >= a.z {
        (None, d.x)
    } else if a.y >= a.z {
        (Some(UpAxis::Y), d.y)
    } else {
        (Some(UpAxis::Z), d.z)
    };
    match axis {
        Some(up) if value > 0.0 && d.length() > 0.0 => Ok(up),
        _ => Err(format!(
            "cannot tell the up axis: in the rest pose the head is {:.3?} from the hips (the largest component is \
             not +Y or +Z): give --up y or --up z",
            d.to_array()
        )),
    }
}

/// A unit guessed from the source's hip height.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectedUnit {
    /// Metres per unit.
    pub metres: f64,
    /// Its name (`metres`, `centimetres`, …, or `about 0.042 m`).
    pub name: String,
}

/// Common units, metres per unit.
const UNITS: [(&str, f64); 6] = [
    ("metres", 1.0),
    ("centimetres", 0.01),
    ("millimetres", 0.001),
    ("inches", 0.0254),
    ("feet", 0.3048),
    ("CMU units (1/0.45 inch)", 0.0254 / 0.45),
];

/// An adult's hip height (m), the yardstick of the unit guess.
pub const ADULT_HIP_HEIGHT: f64 = 0.9;

/// The unit for which a hip height of `hip_height` units is an adult's (see the module doc).
pub fn detect_unit(hip_height: f64) -> DetectedUnit {
    let estimate = ADULT_HIP_HEIGHT / hip_height;
    if !(estimate.is_finite() && estimate > 0.0) {
        return DetectedUnit {
            metres: 1.0,
            name: "metres (the hip height is not measurable)".into(),
        };
    }
    let nearest = UNITS
        .iter()
        .map(|&(n, m)| (n, m, (estimate / m).ln().abs()))
        .min_by(|a, b| a.2.total_cmp(&b.2));
    match nearest {
        Some((name, metres, d)) if d <= 1.3f64.ln() => DetectedUnit {
            metres,
            name: name.to_string(),
        },
        _ => {
            let digits = 1 - estimate.log10().floor() as i32;
            let p = 10f64.powi(digits);
            let rounded = (estimate * p).round() / p;
            DetectedUnit {
                metres: rounded,
                name: format!("about {rounded} m"),
            }
        }
    }
}

/// Sizes of the source skeleton, in its own units, from its rest pose.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceSize {
    /// The pelvis joint's height above the lowest joint at or below either ankle.
    pub hip_height: f64,
    /// Hip to knee to ankle, averaged over both legs.
    pub leg_length: f64,
    /// The unit guessed from the hip height.
    pub unit: DetectedUnit,
}

/// The source's hip height, leg length and unit (see the module doc).
pub fn measure_source(anim: &SkeletonAnimation, mapping: &SkeletonMapping, up: UpAxis) -> Result<SourceSize, String> {
    let rest = &anim.rest.position;
    let joint = |slot: &str| mapping.joint(slot).ok_or_else(|| format!("the mapping has no {slot}"));
    let mut leg = 0.0;
    for side in ["r", "l"] {
        let hip = rest[joint(&format!("femur_{side}"))?];
        let knee = rest[joint(&format!("tibia_{side}"))?];
        let ankle = rest[joint(&format!("foot_{side}"))?];
        leg += 0.5 * ((knee - hip).length() + (ankle - knee).length());
    }
    let u = up.vector();
    let mut lowest = f64::INFINITY;
    for side in ["r", "l"] {
        let ankle = joint(&format!("foot_{side}"))?;
        for (j, _) in anim.joints.iter().enumerate() {
            if is_descendant(anim, ankle, j) {
                lowest = lowest.min(rest[j].dot(u));
            }
        }
    }
    let hip_height = rest[joint("pelvis")?].dot(u) - lowest;
    if !(leg.is_finite() && leg > 0.0) {
        return Err(format!(
            "the legs have no length in the rest pose (hip, knee and ankle joints coincide): {} cannot be scaled",
            anim.source
        ));
    }
    Ok(SourceSize {
        hip_height,
        leg_length: leg,
        unit: detect_unit(hip_height),
    })
}

/// True when joint `j` is `ancestor` or below it.
fn is_descendant(anim: &SkeletonAnimation, ancestor: usize, j: usize) -> bool {
    let mut at = Some(j);
    while let Some(i) = at {
        if i == ancestor {
            return true;
        }
        at = anim.joints.get(i).and_then(|x| x.parent);
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_drop_namespaces_and_case() {
        assert_eq!(normalized("mixamorig:LeftUpLeg"), "leftupleg");
        assert_eq!(normalized("mixamorig_Hips"), "hips");
        assert_eq!(normalized("mixamorig1:Spine2"), "spine2");
        assert_eq!(normalized("Armature:Hips"), "hips");
        assert_eq!(normalized("mixamorigHips"), "mixamorighips");
    }

    #[test]
    fn units_snap_to_common_ones() {
        assert_eq!(detect_unit(0.87).name, "metres");
        assert_eq!(detect_unit(95.0).name, "centimetres");
        assert_eq!(detect_unit(15.0).metres, 0.0254 / 0.45);
        assert_eq!(detect_unit(36.0).name, "inches");
        assert_eq!(detect_unit(3.0).name, "feet");
        let odd = detect_unit(6.0);
        assert_eq!(odd.metres, 0.15);
        assert!(odd.name.starts_with("about"), "{}", odd.name);
        assert_eq!(detect_unit(0.0).metres, 1.0);
    }

    #[test]
    fn mapping_files_report_lines_and_fields() {
        let text = "{\n  \"pelvis\": \"Hips\",\n  \"femur_r\": 3,\n  \"scale\": 0.01\n}\n";
        let e = MappingFile::parse(text, "map.json").unwrap_err();
        assert_eq!(e.line, Some(3));
        assert_eq!(e.field.as_deref(), Some("femur_r"));
        assert!(e.to_string().starts_with("map.json:3: field `femur_r`:"), "{e}");
        let e = MappingFile::parse("{\n \"pelvis\": \"Hips\",\n \"knee\": \"x\"\n}", "m.json").unwrap_err();
        assert_eq!((e.line, e.field.as_deref()), (Some(3), Some("knee")));
        let e = MappingFile::parse("{\"up\": \"x\"}", "m.json").unwrap_err();
        assert!(e.message.contains("\"y\" or \"z\""), "{e}");
        let e = MappingFile::parse("{\"scale\": -1}", "m.json").unwrap_err();
        assert!(e.message.contains("positive"), "{e}");
        let e = MappingFile::parse("[1]", "m.json").unwrap_err();
        assert_eq!(e.line, Some(1));
        let e = MappingFile::parse("{\n\"pelvis\": \"Hips\",,\n}", "m.json").unwrap_err();
        assert_eq!(e.line, Some(2));
        let ok = MappingFile::parse(
            "{\"femur_r\": \"R\", \"pelvis\": \"Hips\", \"hand_l\": null, \"up\": \"Z\", \"scale\": 0.5}",
            "m.json",
        )
        .unwrap();
        assert_eq!(ok.up, Some(UpAxis::Z));
        assert_eq!(ok.scale, Some(0.5));
        assert_eq!(ok.slots.len(), 3);
    }

    #[test]
    fn key_lines_need_a_colon() {
        let text = "{\n \"a\": \"pelvis\",\n \"pelvis\": 1\n}";
        assert_eq!(key_line(text, "pelvis"), Some(3));
        assert_eq!(key_line(text, "zz"), None);
    }
}
