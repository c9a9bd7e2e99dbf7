//! The default model: the paper's 17-segment body (Komura, Shinagawa & Kunii 2000, §3; DESIGN
//! §2), built from OpenSim's gait2392 leg model plus an upper body from de Leva (1996).
//!
//! [`build_paper_body`] converts gait2392 as [`crate::osim::load_osim`] reads it; the result is
//! shipped as `assets/models/sinew_default.json` ([`DEFAULT_MODEL_JSON`], [`default_model`]),
//! which `sinew model convert --paper-body` regenerates byte for byte.
//!
//! # Segments
//!
//! Seventeen, parents first: pelvis; femur_r, tibia_r, patella_r, foot_r; femur_l, tibia_l,
//! patella_l, foot_l; chest; head; upper_arm_r, forearm_r, hand_r; upper_arm_l, forearm_l,
//! hand_l.
//!
//! # Legs
//!
//! Exactly gait2392's: the same joints and frames (the knee's tibia translations stay splines of
//! the knee angle), coordinates, ranges and the 43 muscles per leg in their source order, with
//! one change: the foot is rigid, as in the paper. Talus, calcaneus and toes become one body
//! `foot_r` in the talus frame, still moved by the ankle joint; the subtalar and MTP coordinates
//! (0 by default) are removed. The calcaneus and toes frames are placed in the talus frame from
//! the subtalar and MTP joints at the default pose with those two angles at 0. The fused mass is
//! the sum, the centre of mass the mass-weighted mean, and the inertia the sum of each part's
//! inertia turned into talus axes plus its parallel-axis term, about the fused centre of mass.
//! Path points on the calcaneus and toes are re-expressed in the foot frame, so every muscle
//! point keeps its place in ground. So are the meshes: `talus.vtp` keeps the identity placement,
//! `foot.vtp` (drawn in the calcaneus frame) and `bofoot.vtp` (in the toes frame) get the
//! calcaneus' and the toes' poses in the talus frame as their placements (`l_`-prefixed files on
//! the left), with gait2392's scale factors (all 1).
//!
//! # Patella
//!
//! gait2392 has no patella: Seth removed it, and the quadriceps' moving insertions in the tibia
//! frame (Delp 1990) play its role. The paper lists a patella segment, so `patella_r`/`_l` is a
//! massless body (mass and inertia 0) welded to the tibia (`WeldJoint`, no axes) at the tibia
//! point (0.055, 0.025, ±0.0018) m (right +z, left −z), where the quadriceps insert at full
//! extension (the vastus intermedius' moving insertion at knee angle 0, within 1 mm). It
//! follows the knee and changes no mechanics; it marks where the patella is.
//!
//! # Upper body
//!
//! The paper's upper body carries no muscles (§3): its degrees of freedom are driven by ideal
//! joint torques bounded by per-coordinate strength limits. gait2392's three trunk muscles per
//! side (ercspn, intobl, extobl) are therefore dropped, leaving 86 muscles.
//!
//! gait2392's `torso` (head, arms and trunk in one body, moved by the 3-DOF `back` joint) is
//! split. `chest` keeps the torso's joint, frames, coordinates and its spine and rib meshes
//! (`hat_spine.vtp`, `hat_ribs.vtp`, identity placement); the skull and jaw meshes
//! (`hat_skull.vtp`, `hat_jaw.vtp`, drawn in the torso frame) move to `head`, placed there by the
//! torso's pose in the head frame at the default pose (a translation by minus the neck joint's
//! position in the chest), so that they move with the neck; the head, upper arms, forearms
//! and hands are new segments with de Leva's (1996, male) fractions of the legs model's total
//! mass M: head 0.0694·M, upper arm 0.0271·M, forearm 0.0162·M, hand 0.0061·M. The chest gets
//! the rest of the torso's mass, so the total mass is gait2392's. Segment lengths are de Leva's
//! male lengths scaled by 0.966 (gait2392's vertex height, about 1.682 m, over de Leva's
//! 1.741 m stature). In the chest (torso) frame, origin at the lumbar joint, X forward, Y up,
//! Z right: the neck joint (C7) is one head length below the top of the skull mesh (y 0.6506),
//! at x = −0.03; the shoulder centres are at (−0.01, 0.385, ±0.17). The arms hang straight down
//! at the default pose: each elbow and wrist lies one segment length down the parent's −Y.
//! Centres of mass lie at de Leva's fractions along each segment (the head's 0.033 m in front
//! of the neck joint); inertias about them are `m (r L)²` with de Leva's radii of gyration, the
//! sagittal radius about X, the longitudinal about Y and the transverse about Z.
//!
//! The chest's centre of mass is solved so that chest, head, arms and hands together have, at
//! the default pose, exactly the torso's centre of mass; the whole-body centre of mass is
//! therefore gait2392's. The chest's inertia is the torso's minus the other segments' inertias
//! and parallel-axis terms about the torso's centre of mass, minus the chest's own parallel-axis
//! term, so the composite inertia is the torso's too — when that leaves a physical inertia
//! (positive definite, principal moments satisfying the triangle inequalities). Otherwise it
//! falls back to de Leva's trunk radii (0.328, 0.306, 0.169) over the lumbar-to-C7 distance.
//! gait2392 falls into the first case: the torso's composite inertia is preserved.
//!
//! Upper-body joints are `CustomJoint`s of rotations only (identity functions), with gait2392's
//! hip axis conventions: right side Z, X, Y; left side Z, −X, −Y (mirrored). Ranges are usual
//! clinical ranges of motion: neck extension −50°…60°, bending ±45°, rotation ±80°; shoulder
//! flexion −60°…180°, adduction −180°…45°, rotation ±90°; elbow flexion 0°…150°; wrist flexion
//! −70°…80°, deviation −25°…35°.
//!
//! Coordinate `strength` (the torque-driven DOFs' actuator limits, N·m) are round defaults of
//! the order of adult-male peak isometric joint torques, not values from a specific study:
//! lumbar extension 250, bending 200, rotation 100; neck 30, 30, 20; shoulder flexion 90,
//! adduction 80, rotation 50; elbow 70; wrist 15, 15. Leg and pelvis coordinates have none (the
//! legs are muscle-driven; the pelvis is the free root).
//!
//! Coordinates: gait2392's in source order (less subtalar and MTP), then the neck's, the right
//! shoulder's, elbow's and wrist's, and the left ones'.
//!
//! # Muscle groups
//!
//! Named groups users know, per side (`vasti_r`, `quadriceps_r`, `glut_med_r`, `hamstrings_r`,
//! `soleus_gastroc_r`, …, see [`NAMED_GROUPS`]), then gait2392's own force-set groups re-indexed
//! to the new muscle order (members that no longer exist are dropped, and groups left empty:
//! the `back_*` groups).
//!
//! # Soles
//!
//! One convex polygon per foot, adapted from gait2392's own marker set (OpenSim's
//! `gait2392_Scale_MarkerSet.xml`: R.Heel, R.Toe.Lat, R.Toe.Med, R.Toe.Tip in the calcaneus
//! frame; the `.osim` itself carries no markers): the heel marker widened into medial and
//! lateral heel points, the toe markers taken 5–10 mm in from the skin to the 5th and 1st
//! metatarsal heads, and the toe tip. In the right calcaneus frame, (x, z): heel medial
//! (−0.005, −0.02), heel lateral (−0.005, 0.025), 5th metatarsal head (0.19, 0.055), toe tip
//! (0.26, 0), 1st metatarsal head (0.19, −0.035); the left foot mirrors z. The vertices lie on
//! the calcaneus-frame plane that is the floor (ground y = 0) at the default pose (pelvis_ty
//! 0.95, every other coordinate 0): y_calcn ≈ −0.0161 m, the calcaneus origin being that far
//! above the floor. They are stored in the foot frame, counter-clockwise seen from above.

use glam::{DMat3, DVec3};

use crate::error::{ModelError, ModelResult};
use crate::function::Function;
use crate::kinematics::{KinematicsData, update_kinematics};
use crate::model::{
    AxisKind, Body, BodyMesh, Coordinate, Joint, Model, MotionType, Muscle, MuscleGroup, PathPoint, PathPointKind,
    Sole, TransformAxis,
};
use crate::transform::Transform;

/// The shipped default model, in Sinew's JSON model format.
pub const DEFAULT_MODEL_JSON: &str = include_str!("../../../assets/models/sinew_default.json");

/// The shipped default model (the paper's 17-segment body).
pub fn default_model() -> Model {
    Model::from_json_str(DEFAULT_MODEL_JSON, "assets/models/sinew_default.json")
        .expect("the shipped default model must parse (regenerate assets/models/sinew_default.json)")
}

/// The 17 segments, parents first.
pub const SEGMENTS: [&str; 17] = [
    "pelvis",
    "femur_r",
    "tibia_r",
    "patella_r",
    "foot_r",
    "femur_l",
    "tibia_l",
    "patella_l",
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

/// Named muscle groups: group name and gait2392 muscle base names; each exists with `_r`
/// and `_l`.
pub const NAMED_GROUPS: [(&str, &[&str]); 13] = [
    ("vasti", &["vas_med", "vas_int", "vas_lat"]),
    ("quadriceps", &["rect_fem", "vas_med", "vas_int", "vas_lat"]),
    ("glut_med", &["glut_med1", "glut_med2", "glut_med3"]),
    ("glut_min", &["glut_min1", "glut_min2", "glut_min3"]),
    ("glut_max", &["glut_max1", "glut_max2", "glut_max3"]),
    ("hamstrings", &["semimem", "semiten", "bifemlh", "bifemsh"]),
    (
        "adductors",
        &["add_long", "add_brev", "add_mag1", "add_mag2", "add_mag3"],
    ),
    ("iliopsoas", &["iliacus", "psoas"]),
    ("hip_external_rotators", &["peri", "gem", "quad_fem"]),
    ("soleus_gastroc", &["soleus", "med_gas", "lat_gas"]),
    ("dorsiflexors", &["tib_ant", "ext_dig", "ext_hal"]),
    ("peronei", &["per_brev", "per_long", "per_tert"]),
    ("deep_plantarflexors", &["tib_post", "flex_dig", "flex_hal"]),
];

/// gait2392's trunk muscles (per side), dropped: the paper's upper body has no muscles.
const TRUNK_MUSCLES: [&str; 3] = ["ercspn", "intobl", "extobl"];

/// The source bodies the conversion expects, with their parents (`None` = ground).
const SOURCE_TREE: [(&str, Option<&str>); 12] = [
    ("pelvis", None),
    ("femur_r", Some("pelvis")),
    ("tibia_r", Some("femur_r")),
    ("talus_r", Some("tibia_r")),
    ("calcn_r", Some("talus_r")),
    ("toes_r", Some("calcn_r")),
    ("femur_l", Some("pelvis")),
    ("tibia_l", Some("femur_l")),
    ("talus_l", Some("tibia_l")),
    ("calcn_l", Some("talus_l")),
    ("toes_l", Some("calcn_l")),
    ("torso", Some("pelvis")),
];

/// The source joints the conversion expects, and the body each moves.
const SOURCE_JOINTS: [(&str, &str); 11] = [
    ("hip_r", "femur_r"),
    ("knee_r", "tibia_r"),
    ("ankle_r", "talus_r"),
    ("subtalar_r", "calcn_r"),
    ("mtp_r", "toes_r"),
    ("hip_l", "femur_l"),
    ("knee_l", "tibia_l"),
    ("ankle_l", "talus_l"),
    ("subtalar_l", "calcn_l"),
    ("mtp_l", "toes_l"),
    ("back", "torso"),
];

/// Torso coordinates and their strength limits (N·m).
const LUMBAR_STRENGTH: [(&str, f64); 3] = [
    ("lumbar_extension", 250.0),
    ("lumbar_bending", 200.0),
    ("lumbar_rotation", 100.0),
];

/// Coordinates of the fused foot joints, removed (base names; `_r`/`_l` appended).
const FUSED_COORDINATES: [&str; 2] = ["subtalar_angle", "mtp_angle"];

/// Tibia-frame point where the right patella is welded (left: z negated).
const PATELLA_IN_TIBIA: DVec3 = DVec3::new(0.055, 0.025, 0.0018);

/// de Leva's lengths scaled to gait2392's vertex height (1.682 m / 1.741 m).
const LENGTH_SCALE: f64 = 0.966;
/// The torso's meshes that belong to the head (skull and jaw); the spine and ribs stay on the
/// chest.
const HEAD_MESHES: [&str; 2] = ["hat_skull.vtp", "hat_jaw.vtp"];
/// Top of the skull mesh (`hat_skull.vtp`) in the torso frame (m).
const SKULL_TOP_Y: f64 = 0.6506;
/// The neck joint's (C7's) x in the torso frame (m).
const NECK_X: f64 = -0.03;
/// The head's centre of mass lies this far in front of the neck joint (m).
const HEAD_COM_FORWARD: f64 = 0.033;
/// Right shoulder centre in the torso frame (left: z negated).
const SHOULDER_IN_CHEST: DVec3 = DVec3::new(-0.01, 0.385, 0.17);

/// de Leva (1996) male segment parameters.
struct DeLeva {
    /// Fraction of body mass.
    mass: f64,
    /// Segment length (m, for his 1.741 m stature).
    length: f64,
    /// Centre of mass from the proximal end, as a fraction of the length.
    com: f64,
    /// Radii of gyration (sagittal, transverse, longitudinal) as fractions of the length.
    radii: [f64; 3],
}

const HEAD: DeLeva = DeLeva {
    mass: 0.0694,
    length: 0.2429,
    com: 0.5002,
    radii: [0.303, 0.315, 0.261],
};
const UPPER_ARM: DeLeva = DeLeva {
    mass: 0.0271,
    length: 0.2817,
    com: 0.5772,
    radii: [0.285, 0.269, 0.158],
};
const FOREARM: DeLeva = DeLeva {
    mass: 0.0162,
    length: 0.2689,
    com: 0.4574,
    radii: [0.276, 0.265, 0.121],
};
const HAND: DeLeva = DeLeva {
    mass: 0.0061,
    length: 0.0862,
    com: 0.7900,
    radii: [0.628, 0.513, 0.401],
};
/// de Leva's trunk radii (sagittal, transverse, longitudinal), for the chest fallback.
const TRUNK_RADII: [f64; 3] = [0.328, 0.306, 0.169];

/// A rotational degree of freedom of an upper-body joint.
struct Dof {
    /// Base name; side joints append `_r`/`_l`.
    name: &'static str,
    /// Axis on the right side (and for the neck); the left side mirrors it.
    axis: DVec3,
    /// Range in degrees.
    range_deg: [f64; 2],
    /// Strength limit (N·m).
    strength: f64,
}

const NECK_DOFS: [Dof; 3] = [
    Dof {
        name: "neck_extension",
        axis: DVec3::Z,
        range_deg: [-50.0, 60.0],
        strength: 30.0,
    },
    Dof {
        name: "neck_bending",
        axis: DVec3::X,
        range_deg: [-45.0, 45.0],
        strength: 30.0,
    },
    Dof {
        name: "neck_rotation",
        axis: DVec3::Y,
        range_deg: [-80.0, 80.0],
        strength: 20.0,
    },
];
const SHOULDER_DOFS: [Dof; 3] = [
    Dof {
        name: "arm_flex",
        axis: DVec3::Z,
        range_deg: [-60.0, 180.0],
        strength: 90.0,
    },
    Dof {
        name: "arm_add",
        axis: DVec3::X,
        range_deg: [-180.0, 45.0],
        strength: 80.0,
    },
    Dof {
        name: "arm_rot",
        axis: DVec3::Y,
        range_deg: [-90.0, 90.0],
        strength: 50.0,
    },
];
const ELBOW_DOFS: [Dof; 1] = [Dof {
    name: "elbow_flex",
    axis: DVec3::Z,
    range_deg: [0.0, 150.0],
    strength: 70.0,
}];
const WRIST_DOFS: [Dof; 2] = [
    Dof {
        name: "wrist_flex",
        axis: DVec3::Z,
        range_deg: [-70.0, 80.0],
        strength: 15.0,
    },
    Dof {
        name: "wrist_dev",
        axis: DVec3::X,
        range_deg: [-25.0, 35.0],
        strength: 15.0,
    },
];

/// Right foot sole vertices `(x, z)` in the calcaneus frame (m): heel medial, heel lateral,
/// 5th metatarsal head, toe tip, 1st metatarsal head (counter-clockwise seen from above).
const SOLE_IN_CALCN: [(f64, f64); 5] = [
    (-0.005, -0.02),
    (-0.005, 0.025),
    (0.19, 0.055),
    (0.26, 0.0),
    (0.19, -0.035),
];

/// A body side: the name suffix and the sign of z (right +, left −).
#[derive(Clone, Copy)]
struct Side {
    suffix: &'static str,
    z: f64,
}

const RIGHT: Side = Side { suffix: "_r", z: 1.0 };
const LEFT: Side = Side { suffix: "_l", z: -1.0 };

impl Side {
    fn name(self, base: &str) -> String {
        format!("{base}{}", self.suffix)
    }

    /// A point mirrored to this side (z sign).
    fn point(self, p: DVec3) -> DVec3 {
        DVec3::new(p.x, p.y, self.z * p.z)
    }

    /// A rotation axis mirrored to this side: reflecting z turns an axial vector (x, y, z)
    /// into (−x, −y, z), gait2392's left-hip convention.
    fn axis(self, a: DVec3) -> DVec3 {
        if self.z > 0.0 { a } else { DVec3::new(-a.x, -a.y, a.z) }
    }
}

/// Converts gait2392 (as [`crate::osim::load_osim`] reads it) into the paper's 17-segment body.
/// See the module documentation for every choice. Fails, naming what is missing, when the
/// input is not gait2392-shaped (bodies, joints, coordinates, named-group muscles).
pub fn build_paper_body(legs: &Model) -> ModelResult<Model> {
    check_source(legs)?;
    let reference = reference_pose(legs)?;
    let placement = place_source_bodies(legs, &reference)?;
    let coordinate_map = map_coordinates(legs)?;

    let mut model = Model {
        format_version: crate::model::MODEL_FORMAT_VERSION,
        name: "sinew_default_17_segment".to_string(),
        credits: credits(&legs.credits),
        origin: "built by `sinew model convert --paper-body` from \
                 gait2392_thelen2003muscle.osim (OpenSim models, CC BY 3.0)"
            .to_string(),
        gravity: legs.gravity,
        bodies: Vec::with_capacity(SEGMENTS.len()),
        joints: Vec::with_capacity(SEGMENTS.len()),
        coordinates: leg_and_trunk_coordinates(legs, &placement, &coordinate_map),
        couplers: Vec::new(),
        muscles: Vec::new(),
        groups: Vec::new(),
        soles: Vec::new(),
    };
    add_leg_and_trunk_segments(legs, &placement, &coordinate_map, &mut model)?;
    let torso = legs.bodies[source_body(legs, "torso")?].clone();
    add_upper_body(legs.total_mass(), &mut model)?;
    fit_chest(&mut model, &torso)?;
    move_head_meshes(&mut model)?;
    model.couplers = map_couplers(legs, &coordinate_map)?;
    model.muscles = map_muscles(legs, &placement, &coordinate_map)?;
    model.groups = muscle_groups(legs, &model.muscles)?;
    model.soles = vec![
        sole(legs, &reference, &model, RIGHT)?,
        sole(legs, &reference, &model, LEFT)?,
    ];
    model.validate()?;
    Ok(model)
}

fn credits(source: &str) -> String {
    let de_leva = "Upper body (head, arms, hands) segment parameters from de Leva P. (1996), \
                   Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters, \
                   Journal of Biomechanics 29(9):1223-1230.";
    if source.trim().is_empty() {
        de_leva.to_string()
    } else {
        format!("{} {de_leva}", source.trim())
    }
}

// ---------------------------------------------------------------------------------------------
// The source model

fn source_body(legs: &Model, name: &str) -> ModelResult<usize> {
    legs.body_index(name).ok_or_else(|| {
        ModelError::new(format!(
            "paper-body conversion: the source model has no body '{name}' (expected gait2392)"
        ))
    })
}

fn source_coordinate(legs: &Model, name: &str) -> ModelResult<usize> {
    legs.coordinate_index(name).ok_or_else(|| {
        ModelError::new(format!(
            "paper-body conversion: the source model has no coordinate '{name}' (expected gait2392)"
        ))
    })
}

/// Checks that `legs` has gait2392's bodies, tree, joints and the coordinates the conversion
/// uses.
fn check_source(legs: &Model) -> ModelResult<()> {
    for (name, parent) in SOURCE_TREE {
        let b = source_body(legs, name)?;
        let actual = legs.joints.get(b).and_then(|j| j.parent);
        let expected = parent.map(|p| source_body(legs, p)).transpose()?;
        if actual != expected {
            return Err(ModelError::new(format!(
                "paper-body conversion: body '{name}' should hang from '{}'",
                parent.unwrap_or("ground")
            )));
        }
    }
    if let Some(extra) = legs
        .bodies
        .iter()
        .find(|b| !SOURCE_TREE.iter().any(|(n, _)| *n == b.name))
    {
        return Err(ModelError::new(format!(
            "paper-body conversion: unexpected body '{}' (expected only gait2392's 12 bodies)",
            extra.name
        )));
    }
    for (joint, body) in SOURCE_JOINTS {
        let j = legs.joint_index(joint).ok_or_else(|| {
            ModelError::new(format!(
                "paper-body conversion: the source model has no joint '{joint}' (expected gait2392)"
            ))
        })?;
        if Some(j) != legs.body_index(body) {
            return Err(ModelError::new(format!(
                "paper-body conversion: joint '{joint}' should move body '{body}'"
            )));
        }
    }
    for (name, _) in LUMBAR_STRENGTH {
        source_coordinate(legs, name)?;
    }
    for side in [RIGHT, LEFT] {
        for base in FUSED_COORDINATES {
            source_coordinate(legs, &side.name(base))?;
        }
    }
    Ok(())
}

/// Source kinematics at the default pose with the fused joints' angles at 0.
fn reference_pose(legs: &Model) -> ModelResult<KinematicsData> {
    let mut q = legs.default_coordinates();
    for side in [RIGHT, LEFT] {
        for base in FUSED_COORDINATES {
            q[source_coordinate(legs, &side.name(base))?] = 0.0;
        }
    }
    let mut data = KinematicsData::new(legs);
    update_kinematics(legs, &mut data, &q);
    Ok(data)
}

/// The pose of body `b` in the frame of body `frame` in the given kinematics.
fn relative_pose(data: &KinematicsData, frame: usize, b: usize) -> Transform {
    data.body_pose[frame].inverse().compose(&data.body_pose[b])
}

/// Where each source body goes: `(new body index, X_new_source)`.
fn place_source_bodies(legs: &Model, reference: &KinematicsData) -> ModelResult<Vec<(usize, Transform)>> {
    let mut placement = vec![(0, Transform::IDENTITY); legs.bodies.len()];
    for (b, body) in legs.bodies.iter().enumerate() {
        let target =
            match body.name.as_str() {
                "torso" => "chest",
                n if n.starts_with("talus_") || n.starts_with("calcn_") || n.starts_with("toes_") => {
                    if n.ends_with("_r") { "foot_r" } else { "foot_l" }
                }
                n => n,
            };
        let new_index = segment_index(target)?;
        let frame = match target {
            "foot_r" => source_body(legs, "talus_r")?,
            "foot_l" => source_body(legs, "talus_l")?,
            _ => b,
        };
        let transform = if frame == b {
            Transform::IDENTITY
        } else {
            relative_pose(reference, frame, b)
        };
        placement[b] = (new_index, transform);
    }
    Ok(placement)
}

fn segment_index(name: &str) -> ModelResult<usize> {
    SEGMENTS
        .iter()
        .position(|s| *s == name)
        .ok_or_else(|| ModelError::new(format!("paper-body conversion: no segment '{name}'")))
}

/// New index of each source coordinate; `None` for the removed subtalar and MTP angles.
fn map_coordinates(legs: &Model) -> ModelResult<Vec<Option<usize>>> {
    let mut removed = Vec::new();
    for side in [RIGHT, LEFT] {
        for base in FUSED_COORDINATES {
            removed.push(source_coordinate(legs, &side.name(base))?);
        }
    }
    let mut next = 0;
    Ok((0..legs.coordinates.len())
        .map(|c| {
            if removed.contains(&c) {
                None
            } else {
                next += 1;
                Some(next - 1)
            }
        })
        .collect())
}

fn mapped_coordinate(legs: &Model, map: &[Option<usize>], c: usize, user: &str) -> ModelResult<usize> {
    map.get(c).copied().flatten().ok_or_else(|| {
        ModelError::new(format!(
            "paper-body conversion: {user} depends on coordinate '{}', which the rigid foot removes",
            legs.coordinates.get(c).map_or("?", |c| c.name.as_str())
        ))
    })
}

// ---------------------------------------------------------------------------------------------
// Legs and trunk

/// gait2392's coordinates less the fused ones, moved to the new joint indices, with the lumbar
/// strength limits (none for the legs and pelvis).
fn leg_and_trunk_coordinates(legs: &Model, placement: &[(usize, Transform)], map: &[Option<usize>]) -> Vec<Coordinate> {
    legs.coordinates
        .iter()
        .zip(map)
        .filter(|(_, m)| m.is_some())
        .map(|(c, _)| {
            let strength = LUMBAR_STRENGTH.iter().find(|(n, _)| *n == c.name).map(|(_, s)| *s);
            Coordinate {
                joint: placement[c.joint].0,
                strength,
                ..c.clone()
            }
        })
        .collect()
}

/// A source joint with its parent and coordinates moved to the new indices.
fn mapped_joint(
    legs: &Model,
    placement: &[(usize, Transform)],
    map: &[Option<usize>],
    name: &str,
    child: usize,
) -> ModelResult<Joint> {
    let source = legs
        .joint_index(name)
        .map(|j| &legs.joints[j])
        .ok_or_else(|| ModelError::new(format!("paper-body conversion: the source model has no joint '{name}'")))?;
    let axes = source
        .axes
        .iter()
        .map(|a| {
            let coordinate = a
                .coordinate
                .map(|c| mapped_coordinate(legs, map, c, &format!("joint '{name}'")))
                .transpose()?;
            Ok(TransformAxis {
                coordinate,
                ..a.clone()
            })
        })
        .collect::<ModelResult<Vec<_>>>()?;
    Ok(Joint {
        parent: source.parent.map(|p| placement[p].0),
        child,
        axes,
        ..source.clone()
    })
}

/// Pelvis, legs (with patella and fused foot) and chest, with their joints.
fn add_leg_and_trunk_segments(
    legs: &Model,
    placement: &[(usize, Transform)],
    map: &[Option<usize>],
    model: &mut Model,
) -> ModelResult<()> {
    let pelvis = source_body(legs, "pelvis")?;
    let pelvis_joint = legs.joints[pelvis].name.clone();
    push_source_segment(legs, placement, map, "pelvis", &pelvis_joint, model)?;
    for side in [RIGHT, LEFT] {
        push_source_segment(legs, placement, map, &side.name("femur"), &side.name("hip"), model)?;
        push_source_segment(legs, placement, map, &side.name("tibia"), &side.name("knee"), model)?;
        push_patella(side, model)?;
        let foot = fused_foot(legs, placement, side)?;
        let slot = check_slot(model, &foot.name)?;
        let joint = mapped_joint(legs, placement, map, &side.name("ankle"), slot)?;
        model.bodies.push(foot);
        model.joints.push(joint);
    }
    push_source_segment(legs, placement, map, "torso", "back", model)
}

/// Appends a source body unchanged with its (re-indexed) joint.
fn push_source_segment(
    legs: &Model,
    placement: &[(usize, Transform)],
    map: &[Option<usize>],
    body: &str,
    joint: &str,
    model: &mut Model,
) -> ModelResult<()> {
    let b = source_body(legs, body)?;
    let slot = check_slot(model, SEGMENTS[placement[b].0])?;
    let joint = mapped_joint(legs, placement, map, joint, slot)?;
    model.bodies.push(Body {
        name: SEGMENTS[slot].to_string(),
        ..legs.bodies[b].clone()
    });
    model.joints.push(joint);
    Ok(())
}

/// Appends the massless patella welded to the tibia just appended.
fn push_patella(side: Side, model: &mut Model) -> ModelResult<()> {
    let tibia = segment_index(&side.name("tibia"))?;
    let child = check_slot(model, &side.name("patella"))?;
    model.bodies.push(Body {
        name: side.name("patella"),
        mass: 0.0,
        mass_center: DVec3::ZERO,
        inertia: [0.0; 6],
        meshes: Vec::new(),
    });
    model.joints.push(Joint {
        name: side.name("patella"),
        source_type: "WeldJoint".to_string(),
        parent: Some(tibia),
        child,
        parent_frame: Transform::from_translation(side.point(PATELLA_IN_TIBIA)),
        child_frame: Transform::IDENTITY,
        axes: Vec::new(),
    });
    Ok(())
}

/// Talus, calcaneus and toes as one rigid body in the talus frame.
fn fused_foot(legs: &Model, placement: &[(usize, Transform)], side: Side) -> ModelResult<Body> {
    let mut parts = Vec::with_capacity(3);
    for base in ["talus", "calcn", "toes"] {
        let b = source_body(legs, &side.name(base))?;
        parts.push((&legs.bodies[b], placement[b].1));
    }
    let mut body = combine_bodies(&parts)?;
    body.name = side.name("foot");
    Ok(body)
}

/// The rigid union of bodies given with their poses in the union's frame: mass sum,
/// mass-weighted centre, inertia about that centre in the union's axes.
fn combine_bodies(parts: &[(&Body, Transform)]) -> ModelResult<Body> {
    let mass: f64 = parts.iter().map(|(b, _)| b.mass).sum();
    if mass.is_nan() || mass <= 0.0 {
        return Err(ModelError::new("paper-body conversion: the foot bodies have no mass"));
    }
    let center = parts
        .iter()
        .map(|(b, x)| b.mass * x.transform_point(b.mass_center))
        .sum::<DVec3>()
        / mass;
    let inertia = parts
        .iter()
        .map(|(b, x)| {
            let d = x.transform_point(b.mass_center) - center;
            rotate_inertia(x.rotation, b.inertia_matrix()) + parallel_axis(b.mass, d)
        })
        .fold(DMat3::ZERO, |a, b| a + b);
    Ok(Body {
        name: String::new(),
        mass,
        mass_center: center,
        inertia: inertia_array(inertia),
        meshes: parts
            .iter()
            .flat_map(|(b, x)| b.meshes.iter().map(|m| placed_mesh(m, x)))
            .collect(),
    })
}

/// `mesh`, drawn on a body whose pose in the new frame is `x`, re-expressed in the new frame.
fn placed_mesh(mesh: &BodyMesh, x: &Transform) -> BodyMesh {
    BodyMesh {
        placement: x.compose(&mesh.placement),
        ..mesh.clone()
    }
}

/// Moves the chest's [`HEAD_MESHES`] to the head, re-expressed in the head frame at the default
/// pose (the neck angles 0), so that they keep their place in ground.
fn move_head_meshes(model: &mut Model) -> ModelResult<()> {
    let chest = segment_index("chest")?;
    let head = segment_index("head")?;
    let data = KinematicsData::new(model);
    let x_head_chest = relative_pose(&data, head, chest);
    let (moved, kept): (Vec<BodyMesh>, Vec<BodyMesh>) = std::mem::take(&mut model.bodies[chest].meshes)
        .into_iter()
        .partition(|m| HEAD_MESHES.contains(&m.file.as_str()));
    model.bodies[chest].meshes = kept;
    model.bodies[head]
        .meshes
        .extend(moved.iter().map(|m| placed_mesh(m, &x_head_chest)));
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Upper body

/// One new upper-body segment and its joint.
struct SegmentSpec {
    body: String,
    joint: String,
    parent: String,
    /// The joint centre in the parent frame.
    location: DVec3,
    mass: f64,
    length: f64,
    /// Centre of mass in the segment frame.
    mass_center: DVec3,
    /// de Leva radii of gyration (sagittal, transverse, longitudinal) over `length`.
    radii: [f64; 3],
    dofs: &'static [Dof],
    /// The side whose mirroring the joint axes follow (the neck follows the right side's).
    side: Side,
}

/// Head, arms and hands; `total_mass` is the legs model's mass M that de Leva's fractions
/// apply to.
fn upper_body_segments(total_mass: f64) -> Vec<SegmentSpec> {
    let head_length = HEAD.length * LENGTH_SCALE;
    let mut specs = vec![SegmentSpec {
        body: "head".to_string(),
        joint: "neck".to_string(),
        parent: "chest".to_string(),
        location: DVec3::new(NECK_X, SKULL_TOP_Y - head_length, 0.0),
        mass: HEAD.mass * total_mass,
        length: head_length,
        mass_center: DVec3::new(HEAD_COM_FORWARD, (1.0 - HEAD.com) * head_length, 0.0),
        radii: HEAD.radii,
        dofs: &NECK_DOFS,
        side: RIGHT,
    }];
    for side in [RIGHT, LEFT] {
        let shoulder = side.point(SHOULDER_IN_CHEST);
        let elbow = DVec3::new(0.0, -UPPER_ARM.length * LENGTH_SCALE, 0.0);
        let wrist = DVec3::new(0.0, -FOREARM.length * LENGTH_SCALE, 0.0);
        specs.push(limb_segment(
            side,
            ["upper_arm", "shoulder"],
            "chest".to_string(),
            shoulder,
            (&UPPER_ARM, &SHOULDER_DOFS, total_mass),
        ));
        specs.push(limb_segment(
            side,
            ["forearm", "elbow"],
            side.name("upper_arm"),
            elbow,
            (&FOREARM, &ELBOW_DOFS, total_mass),
        ));
        specs.push(limb_segment(
            side,
            ["hand", "wrist"],
            side.name("forearm"),
            wrist,
            (&HAND, &WRIST_DOFS, total_mass),
        ));
    }
    specs
}

/// An arm segment hanging straight down (−Y) from its joint at `location` in `parent`.
fn limb_segment(
    side: Side,
    [body, joint]: [&str; 2],
    parent: String,
    location: DVec3,
    (d, dofs, total_mass): (&DeLeva, &'static [Dof], f64),
) -> SegmentSpec {
    let length = d.length * LENGTH_SCALE;
    SegmentSpec {
        body: side.name(body),
        joint: side.name(joint),
        parent,
        location,
        mass: d.mass * total_mass,
        length,
        mass_center: DVec3::new(0.0, -d.com * length, 0.0),
        radii: d.radii,
        dofs,
        side,
    }
}

/// Appends head, arms and hands with their joints and coordinates.
fn add_upper_body(total_mass: f64, model: &mut Model) -> ModelResult<()> {
    for spec in upper_body_segments(total_mass) {
        push_upper_segment(&spec, model)?;
    }
    Ok(())
}

/// Diagonal inertia `m (r L)²` with radii (sagittal → x, longitudinal → y, transverse → z).
fn radii_inertia(mass: f64, length: f64, [sagittal, transverse, longitudinal]: [f64; 3]) -> DMat3 {
    let moment = |r: f64| mass * (r * length).powi(2);
    DMat3::from_diagonal(DVec3::new(moment(sagittal), moment(longitudinal), moment(transverse)))
}

fn push_upper_segment(spec: &SegmentSpec, model: &mut Model) -> ModelResult<()> {
    let child = check_slot(model, &spec.body)?;
    let parent = model.body_index(&spec.parent).ok_or_else(|| {
        ModelError::new(format!(
            "paper-body conversion: segment '{}' needs its parent '{}' first",
            spec.body, spec.parent
        ))
    })?;
    let axes = spec
        .dofs
        .iter()
        .map(|dof| {
            let coordinate = model.coordinates.len();
            model.coordinates.push(upper_body_coordinate(spec, dof, child));
            TransformAxis {
                kind: AxisKind::Rotation,
                axis: spec.side.axis(dof.axis),
                coordinate: Some(coordinate),
                function: Function::identity(),
            }
        })
        .collect();
    model.bodies.push(Body {
        name: spec.body.clone(),
        mass: spec.mass,
        mass_center: spec.mass_center,
        inertia: inertia_array(radii_inertia(spec.mass, spec.length, spec.radii)),
        meshes: Vec::new(),
    });
    model.joints.push(Joint {
        name: spec.joint.clone(),
        source_type: "CustomJoint".to_string(),
        parent: Some(parent),
        child,
        parent_frame: Transform::from_translation(spec.location),
        child_frame: Transform::IDENTITY,
        axes,
    });
    Ok(())
}

fn upper_body_coordinate(spec: &SegmentSpec, dof: &Dof, joint: usize) -> Coordinate {
    let name = if spec.joint == "neck" {
        dof.name.to_string()
    } else {
        spec.side.name(dof.name)
    };
    Coordinate {
        name,
        joint,
        motion_type: MotionType::Rotational,
        default_value: 0.0,
        default_speed: 0.0,
        range: dof.range_deg.map(f64::to_radians),
        clamped: false,
        locked: false,
        strength: Some(dof.strength),
    }
}

/// The index the next segment gets, checked against [`SEGMENTS`].
fn check_slot(model: &Model, name: &str) -> ModelResult<usize> {
    let slot = model.bodies.len();
    if segment_index(name)? != slot {
        return Err(ModelError::new(format!(
            "paper-body conversion: segment '{name}' built out of order (slot {slot})"
        )));
    }
    Ok(slot)
}

/// Gives the chest the rest of the torso: its mass, the centre of mass that keeps the
/// composite's at the torso's, and the inertia that keeps the composite's when physical (else
/// de Leva's trunk radii over the lumbar-to-C7 distance).
fn fit_chest(model: &mut Model, torso: &Body) -> ModelResult<()> {
    let chest = segment_index("chest")?;
    let head = segment_index("head")?;
    let data = KinematicsData::new(model);
    let others: Vec<(&Body, Transform)> = (chest + 1..model.bodies.len())
        .filter(|&b| model.is_in_subtree(chest, b))
        .map(|b| (&model.bodies[b], relative_pose(&data, chest, b)))
        .collect();
    let others_mass: f64 = others.iter().map(|(b, _)| b.mass).sum();
    let mass = torso.mass - others_mass;
    if mass.is_nan() || mass <= 0.0 {
        return Err(ModelError::new(format!(
            "paper-body conversion: the torso ({} kg) is lighter than head, arms and hands ({others_mass} kg)",
            torso.mass
        )));
    }
    let others_moment: DVec3 = others
        .iter()
        .map(|(b, x)| b.mass * x.transform_point(b.mass_center))
        .sum();
    let center = (torso.mass * torso.mass_center - others_moment) / mass;
    let mut rest = torso.inertia_matrix() - parallel_axis(mass, center - torso.mass_center);
    for (b, x) in &others {
        let d = x.transform_point(b.mass_center) - torso.mass_center;
        rest -= rotate_inertia(x.rotation, b.inertia_matrix()) + parallel_axis(b.mass, d);
    }
    let inertia = if is_physical_inertia(rest) {
        rest
    } else {
        let lumbar_to_c7 = model.joints[head].parent_frame.translation.length();
        radii_inertia(mass, lumbar_to_c7, TRUNK_RADII)
    };
    let body = &mut model.bodies[chest];
    body.mass = mass;
    body.mass_center = center;
    body.inertia = inertia_array(inertia);
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Couplers, muscles, groups, soles

fn map_couplers(legs: &Model, map: &[Option<usize>]) -> ModelResult<Vec<crate::model::CoordinateCoupler>> {
    legs.couplers
        .iter()
        .map(|k| {
            let user = format!("coupler '{}'", k.name);
            Ok(crate::model::CoordinateCoupler {
                dependent: mapped_coordinate(legs, map, k.dependent, &user)?,
                independent: mapped_coordinate(legs, map, k.independent, &user)?,
                ..k.clone()
            })
        })
        .collect()
}

fn is_trunk_muscle(name: &str) -> bool {
    let base = name
        .strip_suffix("_r")
        .or_else(|| name.strip_suffix("_l"))
        .unwrap_or(name);
    TRUNK_MUSCLES.contains(&base)
}

/// The leg muscles in source order, path points re-expressed in the new bodies.
fn map_muscles(legs: &Model, placement: &[(usize, Transform)], map: &[Option<usize>]) -> ModelResult<Vec<Muscle>> {
    legs.muscles
        .iter()
        .filter(|m| !is_trunk_muscle(&m.name))
        .map(|m| {
            let path = m
                .path
                .iter()
                .map(|p| map_path_point(legs, placement, map, &m.name, p))
                .collect::<ModelResult<Vec<_>>>()?;
            Ok(Muscle { path, ..m.clone() })
        })
        .collect()
}

fn map_path_point(
    legs: &Model,
    placement: &[(usize, Transform)],
    map: &[Option<usize>],
    muscle: &str,
    p: &PathPoint,
) -> ModelResult<PathPoint> {
    let (body, x) = placement[p.body];
    let user = format!("muscle '{muscle}' point '{}'", p.name);
    let kind = match &p.kind {
        PathPointKind::Fixed => PathPointKind::Fixed,
        PathPointKind::Conditional { coordinate, range } => PathPointKind::Conditional {
            coordinate: mapped_coordinate(legs, map, *coordinate, &user)?,
            range: *range,
        },
        PathPointKind::Moving { components } => {
            if components.iter().any(Option::is_some) && x != Transform::IDENTITY {
                return Err(ModelError::new(format!(
                    "paper-body conversion: {user} moves in body '{}', which is fused into '{}': \
                     moving points cannot be re-expressed",
                    legs.bodies[p.body].name, SEGMENTS[body]
                )));
            }
            let mut mapped: [Option<(usize, Function)>; 3] = [None, None, None];
            for (slot, component) in mapped.iter_mut().zip(components.iter()) {
                if let Some((c, f)) = component {
                    *slot = Some((mapped_coordinate(legs, map, *c, &user)?, f.clone()));
                }
            }
            PathPointKind::Moving {
                components: Box::new(mapped),
            }
        }
    };
    Ok(PathPoint {
        name: p.name.clone(),
        body,
        location: x.transform_point(p.location),
        kind,
    })
}

/// The named groups (both sides), then gait2392's own groups re-indexed.
fn muscle_groups(legs: &Model, muscles: &[Muscle]) -> ModelResult<Vec<MuscleGroup>> {
    let index = |name: &str| muscles.iter().position(|m| m.name == name);
    let mut groups = Vec::new();
    for (group, members) in NAMED_GROUPS {
        for side in [RIGHT, LEFT] {
            let name = side.name(group);
            let ids = members
                .iter()
                .map(|base| {
                    let muscle = side.name(base);
                    index(&muscle).ok_or_else(|| {
                        ModelError::new(format!(
                            "paper-body conversion: group '{name}' needs muscle '{muscle}', \
                             which the source model lacks"
                        ))
                    })
                })
                .collect::<ModelResult<Vec<_>>>()?;
            groups.push(MuscleGroup { name, muscles: ids });
        }
    }
    for g in &legs.groups {
        let ids: Vec<usize> = g
            .muscles
            .iter()
            .filter_map(|&m| legs.muscles.get(m))
            .filter_map(|m| index(&m.name))
            .collect();
        if ids.is_empty() {
            continue;
        }
        if groups.iter().any(|other| other.name == g.name) {
            return Err(ModelError::new(format!(
                "paper-body conversion: the source's muscle group '{}' has a reserved name",
                g.name
            )));
        }
        groups.push(MuscleGroup {
            name: g.name.clone(),
            muscles: ids,
        });
    }
    Ok(groups)
}

/// The sole polygon of one foot, in the foot (talus) frame, on the floor at the default pose.
fn sole(legs: &Model, reference: &KinematicsData, model: &Model, side: Side) -> ModelResult<Sole> {
    let talus = source_body(legs, &side.name("talus"))?;
    let calcn = source_body(legs, &side.name("calcn"))?;
    let pose = reference.body_pose[calcn];
    let up = pose.rotation.row(1);
    if up.y.abs() < 0.5 {
        return Err(ModelError::new(format!(
            "paper-body conversion: body '{}' is not upright at the default pose",
            legs.bodies[calcn].name
        )));
    }
    let x_talus_calcn = relative_pose(reference, talus, calcn);
    let order: [usize; 5] = if side.z > 0.0 { [0, 1, 2, 3, 4] } else { [0, 4, 3, 2, 1] };
    let polygon = order
        .iter()
        .map(|&i| {
            let (x, z) = SOLE_IN_CALCN[i];
            let z = side.z * z;
            // The calcaneus-frame height at which ground y is 0.
            let y = -(pose.translation.y + up.x * x + up.z * z) / up.y;
            x_talus_calcn.transform_point(DVec3::new(x, y, z))
        })
        .collect();
    let name = side.name("foot");
    let body = model
        .body_index(&name)
        .ok_or_else(|| ModelError::new(format!("paper-body conversion: no segment '{name}'")))?;
    Ok(Sole { name, body, polygon })
}

// ---------------------------------------------------------------------------------------------
// Inertia arithmetic

/// `m (|d|² E − d dᵀ)`: the inertia of a point mass `m` at `d`.
fn parallel_axis(mass: f64, d: DVec3) -> DMat3 {
    let outer = DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    mass * (DMat3::from_diagonal(DVec3::splat(d.dot(d))) - outer)
}

/// `R I Rᵀ`: an inertia given in B's axes, in A's, for `R = R_AB`.
fn rotate_inertia(rotation: DMat3, inertia: DMat3) -> DMat3 {
    rotation * inertia * rotation.transpose()
}

/// `[xx, yy, zz, xy, xz, yz]` of a (symmetrized) inertia matrix.
fn inertia_array(m: DMat3) -> [f64; 6] {
    [
        m.x_axis.x,
        m.y_axis.y,
        m.z_axis.z,
        0.5 * (m.x_axis.y + m.y_axis.x),
        0.5 * (m.x_axis.z + m.z_axis.x),
        0.5 * (m.y_axis.z + m.z_axis.y),
    ]
}

/// Eigenvalues of a symmetric 3×3 matrix, ascending (closed form).
fn symmetric_eigenvalues(m: DMat3) -> [f64; 3] {
    let [xx, yy, zz, xy, xz, yz] = inertia_array(m);
    let off = xy * xy + xz * xz + yz * yz;
    let mut e = if off == 0.0 {
        [xx, yy, zz]
    } else {
        let q = (xx + yy + zz) / 3.0;
        let p = (((xx - q).powi(2) + (yy - q).powi(2) + (zz - q).powi(2) + 2.0 * off) / 6.0).sqrt();
        let b = (m - DMat3::from_diagonal(DVec3::splat(q))) * (1.0 / p);
        let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        let largest = q + 2.0 * p * phi.cos();
        let smallest = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
        [smallest, 3.0 * q - largest - smallest, largest]
    };
    e.sort_by(f64::total_cmp);
    e
}

/// Positive definite, and each principal moment at most the sum of the other two.
fn is_physical_inertia(m: DMat3) -> bool {
    let [a, b, c] = symmetric_eigenvalues(m);
    a.is_finite() && b.is_finite() && c.is_finite() && a > 0.0 && c <= a + b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvalues_of_a_rotated_diagonal() {
        let r = DMat3::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 0.7);
        let m = rotate_inertia(r, DMat3::from_diagonal(DVec3::new(0.5, 1.2, 0.8)));
        let e = symmetric_eigenvalues(m);
        for (got, want) in e.iter().zip([0.5, 0.8, 1.2]) {
            assert!((got - want).abs() < 1e-12, "{e:?}");
        }
        assert!(is_physical_inertia(m));
        assert!(!is_physical_inertia(DMat3::from_diagonal(DVec3::new(0.1, 0.1, 0.3))));
        assert!(!is_physical_inertia(DMat3::from_diagonal(DVec3::new(-0.1, 0.5, 0.5))));
    }

    #[test]
    fn mirrored_axes_follow_the_left_hip() {
        assert_eq!(LEFT.axis(DVec3::Z), DVec3::Z);
        assert_eq!(LEFT.axis(DVec3::X), -DVec3::X);
        assert_eq!(LEFT.axis(DVec3::Y), -DVec3::Y);
        assert_eq!(RIGHT.axis(DVec3::X), DVec3::X);
    }
}
