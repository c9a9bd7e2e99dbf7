//! The default 17-segment model against the gait2392 model it is built from.

use std::path::Path;

use glam::{DMat3, DVec3};
use serde_json::Value;
use sinew_core::default_model::{DEFAULT_MODEL_JSON, build_paper_body, default_model};
use sinew_core::kinematics::{KinematicsData, center_of_mass, update_kinematics};
use sinew_core::model::{AxisKind, Model, PathPoint, PathPointKind};
use sinew_core::osim::load_osim;

const GAIT2392: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../tests/data/opensim/gait2392_thelen2003muscle.osim"
);

const SEGMENTS: [&str; 17] = [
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

fn gait2392() -> Model {
    load_osim(Path::new(GAIT2392)).expect("gait2392 loads")
}

fn paper() -> (Model, Model) {
    let legs = gait2392();
    let body = build_paper_body(&legs).expect("gait2392 converts");
    (legs, body)
}

/// Kinematics with the named coordinates set (others at their defaults).
fn kinematics_at(model: &Model, values: &[(&str, f64)]) -> KinematicsData {
    let mut q = model.default_coordinates();
    for (name, v) in values {
        let c = model.coordinate_index(name).unwrap_or_else(|| panic!("{name}"));
        q[c] = *v;
    }
    let mut data = KinematicsData::new(model);
    update_kinematics(model, &mut data, &q);
    data
}

/// A path point's location in its body at coordinates `q` (moving points evaluated).
fn local_point(p: &PathPoint, q: &[f64]) -> DVec3 {
    let mut location = p.location;
    if let PathPointKind::Moving { components } = &p.kind {
        for (i, component) in components.iter().enumerate() {
            if let Some((c, f)) = component {
                location[i] = f.value(q[*c]);
            }
        }
    }
    location
}

fn parallel_axis(mass: f64, d: DVec3) -> DMat3 {
    let outer = DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    mass * (DMat3::from_diagonal(DVec3::splat(d.dot(d))) - outer)
}

/// Inertia of bodies `which` about `about`, in ground axes.
fn inertia_in_ground(model: &Model, data: &KinematicsData, which: &[usize], about: DVec3) -> DMat3 {
    which
        .iter()
        .map(|&b| {
            let body = &model.bodies[b];
            let r = data.body_pose[b].rotation;
            let d = data.point(b, body.mass_center) - about;
            r * body.inertia_matrix() * r.transpose() + parallel_axis(body.mass, d)
        })
        .fold(DMat3::ZERO, |a, b| a + b)
}

fn max_abs(m: DMat3) -> f64 {
    m.to_cols_array().iter().fold(0.0, |a: f64, v| a.max(v.abs()))
}

const BENT: [(&str, f64); 6] = [
    ("ankle_angle_r", 0.3),
    ("knee_angle_r", -0.8),
    ("hip_flexion_r", 0.5),
    ("ankle_angle_l", 0.3),
    ("knee_angle_l", -0.8),
    ("hip_flexion_l", 0.5),
];

#[test]
fn has_the_seventeen_segments_parents_first() {
    let (_, body) = paper();
    let names: Vec<&str> = body.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, SEGMENTS);
    let parent = |b: &str| {
        body.parent(body.body_index(b).unwrap())
            .map(|p| body.bodies[p].name.as_str())
    };
    assert_eq!(parent("pelvis"), None);
    assert_eq!(parent("foot_r"), Some("tibia_r"));
    assert_eq!(parent("patella_l"), Some("tibia_l"));
    assert_eq!(parent("chest"), Some("pelvis"));
    assert_eq!(parent("head"), Some("chest"));
    assert_eq!(parent("upper_arm_l"), Some("chest"));
    assert_eq!(parent("forearm_l"), Some("upper_arm_l"));
    assert_eq!(parent("hand_r"), Some("forearm_r"));
    assert_eq!(body.name, "sinew_default_17_segment");
    assert!(body.credits.starts_with("Delp S.L."));
    assert!(body.credits.contains("de Leva"));
    assert!(body.origin.contains("--paper-body"));
    body.validate().unwrap();
}

#[test]
fn total_mass_and_whole_body_com_are_gait2392s() {
    let (legs, body) = paper();
    assert!((legs.total_mass() - 75.1646).abs() < 1e-3, "{}", legs.total_mass());
    assert!((body.total_mass() - legs.total_mass()).abs() < 1e-9);
    for pose in [&[][..], &BENT[..]] {
        let a = center_of_mass(&legs, &kinematics_at(&legs, pose));
        let b = center_of_mass(&body, &kinematics_at(&body, pose));
        assert!((a - b).length() < 1e-9, "{a} vs {b}");
    }
}

#[test]
fn whole_body_inertia_is_gait2392s() {
    // Fused feet and the split torso keep the composite inertia exactly (the chest inertia is
    // the preserved case), so the whole-body inertia about the COM matches in any leg pose.
    let (legs, body) = paper();
    for pose in [&[][..], &BENT[..]] {
        let (dl, db) = (kinematics_at(&legs, pose), kinematics_at(&body, pose));
        let com = center_of_mass(&legs, &dl);
        let all_legs: Vec<usize> = (0..legs.bodies.len()).collect();
        let all_body: Vec<usize> = (0..body.bodies.len()).collect();
        let a = inertia_in_ground(&legs, &dl, &all_legs, com);
        let b = inertia_in_ground(&body, &db, &all_body, com);
        assert!(max_abs(a - b) < 1e-9, "{a} vs {b}");
    }
}

#[test]
fn upper_body_composite_is_the_torso() {
    let (legs, body) = paper();
    let torso = &legs.bodies[legs.body_index("torso").unwrap()];
    let chest = body.body_index("chest").unwrap();
    let upper: Vec<usize> = (chest..body.bodies.len()).collect();
    let data = KinematicsData::new(&body);
    // Default pose: the chest frame is the torso frame (same joint, same coordinates).
    let frame = data.body_pose[chest];
    let mass: f64 = upper.iter().map(|&b| body.bodies[b].mass).sum();
    assert!((mass - torso.mass).abs() < 1e-12);
    let com = upper
        .iter()
        .map(|&b| body.bodies[b].mass * data.point(b, body.bodies[b].mass_center))
        .sum::<DVec3>()
        / mass;
    let com_in_chest = frame.inverse().transform_point(com);
    assert!((com_in_chest - torso.mass_center).length() < 1e-12, "{com_in_chest}");
    // Preserved case: the composite inertia about the torso COM is the torso's.
    let r = frame.rotation;
    let composite = r.transpose() * inertia_in_ground(&body, &data, &upper, com) * r;
    assert!(max_abs(composite - torso.inertia_matrix()) < 1e-12, "{composite}");
    // … and the chest's own inertia is physical.
    let chest_inertia = body.bodies[chest].inertia;
    let [xx, yy, zz, ..] = chest_inertia;
    assert!(xx > 0.0 && yy > 0.0 && zz > 0.0);
    assert!(xx <= yy + zz && yy <= xx + zz && zz <= xx + yy);
    assert!(body.bodies[chest].mass > 20.0 && body.bodies[chest].mass < torso.mass);
}

#[test]
fn upper_body_segments_follow_de_leva() {
    let (legs, body) = paper();
    let m = legs.total_mass();
    let s = 0.966;
    let seg = |n: &str| &body.bodies[body.body_index(n).unwrap()];
    let joint = |n: &str| &body.joints[body.body_index(n).unwrap()];
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(seg("head").mass, 0.0694 * m));
    for side in ["_r", "_l"] {
        assert!(close(seg(&format!("upper_arm{side}")).mass, 0.0271 * m));
        assert!(close(seg(&format!("forearm{side}")).mass, 0.0162 * m));
        assert!(close(seg(&format!("hand{side}")).mass, 0.0061 * m));
        let l = 0.2817 * s;
        let ua = seg(&format!("upper_arm{side}"));
        assert!((ua.mass_center - DVec3::new(0.0, -0.5772 * l, 0.0)).length() < 1e-15);
        assert!(close(ua.inertia[0], ua.mass * (0.285 * l).powi(2)));
        assert!(close(ua.inertia[1], ua.mass * (0.158 * l).powi(2)));
        assert!(close(ua.inertia[2], ua.mass * (0.269 * l).powi(2)));
        let elbow = joint(&format!("forearm{side}")).parent_frame.translation;
        assert!((elbow - DVec3::new(0.0, -l, 0.0)).length() < 1e-15);
        let wrist = joint(&format!("hand{side}")).parent_frame.translation;
        assert!((wrist - DVec3::new(0.0, -0.2689 * s, 0.0)).length() < 1e-15);
    }
    let head_length = 0.2429 * s;
    let neck = joint("head");
    assert_eq!(neck.name, "neck");
    assert!((neck.parent_frame.translation - DVec3::new(-0.03, 0.6506 - head_length, 0.0)).length() < 1e-15);
    let z = |n: &str| joint(n).parent_frame.translation.z;
    assert!(close(z("upper_arm_r"), 0.17) && close(z("upper_arm_l"), -0.17));
    // Arms hang straight down: the hands are below the shoulders at the default pose.
    let data = KinematicsData::new(&body);
    let hand = body.body_index("hand_r").unwrap();
    let arm = body.body_index("upper_arm_r").unwrap();
    let drop = data.point(arm, DVec3::ZERO) - data.point(hand, DVec3::ZERO);
    assert!((drop - DVec3::new(0.0, (0.2817 + 0.2689) * s, 0.0)).length() < 1e-12);
}

#[test]
fn feet_are_fused_and_mtp_subtalar_gone() {
    let (legs, body) = paper();
    for side in ["_r", "_l"] {
        for c in ["subtalar_angle", "mtp_angle"] {
            assert!(body.coordinate_index(&format!("{c}{side}")).is_none());
        }
        let foot = &body.bodies[body.body_index(&format!("foot{side}")).unwrap()];
        let parts = ["talus", "calcn", "toes"]
            .map(|p| &legs.bodies[legs.body_index(&format!("{p}{side}")).unwrap_or_else(|| panic!("{p}"))]);
        let mass: f64 = parts.iter().map(|b| b.mass).sum();
        assert!((foot.mass - mass).abs() < 1e-15);
        let meshes: Vec<&str> = parts
            .iter()
            .flat_map(|b| b.meshes.iter().map(|m| m.file.as_str()))
            .collect();
        let fused: Vec<&str> = foot.meshes.iter().map(|m| m.file.as_str()).collect();
        assert_eq!(fused, meshes);
        assert!(!meshes.is_empty());
        let ankle = &body.joints[body.body_index(&format!("foot{side}")).unwrap()];
        assert_eq!(ankle.name, format!("ankle{side}"));
    }
    let names: Vec<&str> = body.coordinates.iter().map(|c| c.name.as_str()).collect();
    let mut expected: Vec<&str> = legs
        .coordinates
        .iter()
        .map(|c| c.name.as_str())
        .filter(|n| !n.starts_with("subtalar") && !n.starts_with("mtp"))
        .collect();
    assert_eq!(expected.len(), 19);
    expected.extend([
        "neck_extension",
        "neck_bending",
        "neck_rotation",
        "arm_flex_r",
        "arm_add_r",
        "arm_rot_r",
        "elbow_flex_r",
        "wrist_flex_r",
        "wrist_dev_r",
        "arm_flex_l",
        "arm_add_l",
        "arm_rot_l",
        "elbow_flex_l",
        "wrist_flex_l",
        "wrist_dev_l",
    ]);
    assert_eq!(names, expected);
}

#[test]
fn legs_are_unchanged_in_ground() {
    // Every body of gait2392 except the torso sits where it did, in any leg pose.
    let (legs, body) = paper();
    for pose in [&[][..], &BENT[..]] {
        let (dl, db) = (kinematics_at(&legs, pose), kinematics_at(&body, pose));
        for (b, src) in legs.bodies.iter().enumerate() {
            let target = match src.name.as_str() {
                "torso" => "chest".to_string(),
                n if n.starts_with("calcn") || n.starts_with("toes") || n.starts_with("talus") => {
                    format!("foot{}", &n[n.len() - 2..])
                }
                n => n.to_string(),
            };
            let nb = body.body_index(&target).unwrap();
            if target.starts_with("foot") && !src.name.starts_with("talus") {
                continue;
            }
            let (a, c) = (dl.body_pose[b], db.body_pose[nb]);
            assert!((a.translation - c.translation).length() < 1e-12, "{target}");
            assert!(max_abs(a.rotation - c.rotation) < 1e-12, "{target}");
        }
    }
}

#[test]
fn muscles_are_the_86_leg_muscles() {
    let (legs, body) = paper();
    assert_eq!(legs.muscles.len(), 92);
    assert_eq!(body.muscles.len(), 86);
    for side in ["_r", "_l"] {
        assert_eq!(body.muscles.iter().filter(|m| m.name.ends_with(side)).count(), 43);
    }
    for trunk in ["ercspn", "intobl", "extobl"] {
        assert!(body.muscles.iter().all(|m| !m.name.starts_with(trunk)));
    }
    let kept: Vec<&str> = legs
        .muscles
        .iter()
        .map(|m| m.name.as_str())
        .filter(|n| !["ercspn", "intobl", "extobl"].iter().any(|t| n.starts_with(t)))
        .collect();
    let names: Vec<&str> = body.muscles.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, kept);
    // Parameters and curves unchanged.
    for m in &body.muscles {
        let src = &legs.muscles[legs.muscle_index(&m.name).unwrap()];
        assert_eq!(m.max_isometric_force, src.max_isometric_force);
        assert_eq!(m.tendon_slack_length, src.tendon_slack_length);
        assert_eq!(m.parameters, src.parameters);
        assert_eq!(m.curves, src.curves);
        assert_eq!(m.path.len(), src.path.len());
    }
    let on_feet = body
        .muscles
        .iter()
        .flat_map(|m| &m.path)
        .filter(|p| body.bodies[p.body].name.starts_with("foot"))
        .count();
    assert_eq!(on_feet, 2 * (24 + 9), "gait2392's calcn and toes points");
}

#[test]
fn every_path_point_is_where_gait2392_puts_it() {
    let (legs, body) = paper();
    let mut moving = 0;
    let mut conditional = 0;
    for pose in [&[][..], &BENT[..]] {
        let (dl, db) = (kinematics_at(&legs, pose), kinematics_at(&body, pose));
        for m in &body.muscles {
            let src = &legs.muscles[legs.muscle_index(&m.name).unwrap()];
            for (p, s) in m.path.iter().zip(&src.path) {
                assert_eq!(p.name, s.name);
                let a = dl.point(s.body, local_point(s, &dl.q));
                let b = db.point(p.body, local_point(p, &db.q));
                assert!((a - b).length() < 1e-12, "{} {}: {a} vs {b}", m.name, p.name);
                match (&p.kind, &s.kind) {
                    (PathPointKind::Fixed, PathPointKind::Fixed) => {}
                    (
                        PathPointKind::Conditional { coordinate, range },
                        PathPointKind::Conditional {
                            coordinate: c2,
                            range: r2,
                        },
                    ) => {
                        assert_eq!(range, r2);
                        assert_eq!(body.coordinates[*coordinate].name, legs.coordinates[*c2].name);
                        conditional += 1;
                    }
                    (PathPointKind::Moving { components }, PathPointKind::Moving { .. }) => {
                        for (c, _) in components.iter().flatten() {
                            assert_eq!(body.coordinates[*c].name.as_str()[..10], *"knee_angle");
                        }
                        moving += 1;
                    }
                    _ => panic!("{} {}: kind changed", m.name, p.name),
                }
            }
        }
    }
    assert_eq!(moving, 2 * 8);
    assert_eq!(conditional, 2 * 26);
}

#[test]
fn named_and_source_groups() {
    let (legs, body) = paper();
    let members = |g: &str| -> Vec<&str> {
        body.group(g)
            .unwrap_or_else(|| panic!("group {g}"))
            .muscles
            .iter()
            .map(|&m| body.muscles[m].name.as_str())
            .collect()
    };
    assert_eq!(members("vasti_r"), ["vas_med_r", "vas_int_r", "vas_lat_r"]);
    assert_eq!(
        members("quadriceps_l"),
        ["rect_fem_l", "vas_med_l", "vas_int_l", "vas_lat_l"]
    );
    assert_eq!(members("glut_med_r"), ["glut_med1_r", "glut_med2_r", "glut_med3_r"]);
    assert_eq!(members("glut_min_l"), ["glut_min1_l", "glut_min2_l", "glut_min3_l"]);
    assert_eq!(members("glut_max_r"), ["glut_max1_r", "glut_max2_r", "glut_max3_r"]);
    assert_eq!(
        members("hamstrings_r"),
        ["semimem_r", "semiten_r", "bifemlh_r", "bifemsh_r"]
    );
    assert_eq!(
        members("adductors_l"),
        ["add_long_l", "add_brev_l", "add_mag1_l", "add_mag2_l", "add_mag3_l"]
    );
    assert_eq!(members("iliopsoas_r"), ["iliacus_r", "psoas_r"]);
    assert_eq!(members("hip_external_rotators_l"), ["peri_l", "gem_l", "quad_fem_l"]);
    assert_eq!(members("soleus_gastroc_r"), ["soleus_r", "med_gas_r", "lat_gas_r"]);
    assert_eq!(members("dorsiflexors_l"), ["tib_ant_l", "ext_dig_l", "ext_hal_l"]);
    assert_eq!(members("peronei_r"), ["per_brev_r", "per_long_r", "per_tert_r"]);
    assert_eq!(
        members("deep_plantarflexors_l"),
        ["tib_post_l", "flex_dig_l", "flex_hal_l"]
    );
    // gait2392's own groups, by member name; the trunk groups are gone.
    for g in &legs.groups {
        let src: Vec<&str> = g
            .muscles
            .iter()
            .map(|&m| legs.muscles[m].name.as_str())
            .filter(|n| body.muscle_index(n).is_some())
            .collect();
        if src.is_empty() {
            assert!(body.group(&g.name).is_none(), "{}", g.name);
        } else {
            assert_eq!(members(&g.name), src, "{}", g.name);
        }
    }
    assert!(body.group("R_knee_ext").is_some());
    assert!(body.groups.iter().all(|g| !g.name.starts_with("back_")));
    assert_eq!(body.groups.len(), 26 + 24);
    for (i, g) in body.groups.iter().enumerate() {
        assert!(body.groups[..i].iter().all(|o| o.name != g.name));
    }
}

#[test]
fn coordinate_ranges_axes_and_strengths() {
    let (_, body) = paper();
    let c = |n: &str| &body.coordinates[body.coordinate_index(n).unwrap_or_else(|| panic!("{n}"))];
    let deg = f64::to_radians;
    assert_eq!(c("knee_angle_r").range, [-2.0943951, 0.17453293]);
    assert_eq!(c("elbow_flex_r").range, [0.0, deg(150.0)]);
    assert_eq!(c("elbow_flex_l").range, [0.0, deg(150.0)]);
    assert_eq!(c("arm_flex_l").range, [deg(-60.0), deg(180.0)]);
    assert_eq!(c("arm_add_r").range, [deg(-180.0), deg(45.0)]);
    assert_eq!(c("neck_rotation").range, [deg(-80.0), deg(80.0)]);
    assert_eq!(c("wrist_dev_l").range, [deg(-25.0), deg(35.0)]);
    for (n, s) in [
        ("lumbar_extension", 250.0),
        ("lumbar_bending", 200.0),
        ("lumbar_rotation", 100.0),
        ("neck_extension", 30.0),
        ("neck_rotation", 20.0),
        ("arm_flex_r", 90.0),
        ("arm_add_l", 80.0),
        ("arm_rot_r", 50.0),
        ("elbow_flex_l", 70.0),
        ("wrist_flex_r", 15.0),
        ("wrist_dev_l", 15.0),
    ] {
        assert_eq!(c(n).strength, Some(s), "{n}");
    }
    for n in ["pelvis_ty", "hip_flexion_r", "knee_angle_l", "ankle_angle_r"] {
        assert_eq!(c(n).strength, None, "{n}");
    }
    let axes = |joint: &str| -> Vec<DVec3> {
        let j = &body.joints[body.joint_index(joint).unwrap()];
        assert_eq!(j.source_type, "CustomJoint");
        assert!(j.axes.iter().all(|a| a.kind == AxisKind::Rotation));
        j.axes.iter().map(|a| a.axis).collect()
    };
    assert_eq!(axes("neck"), [DVec3::Z, DVec3::X, DVec3::Y]);
    assert_eq!(axes("shoulder_r"), [DVec3::Z, DVec3::X, DVec3::Y]);
    assert_eq!(axes("shoulder_l"), [DVec3::Z, -DVec3::X, -DVec3::Y]);
    assert_eq!(axes("elbow_l"), [DVec3::Z]);
    assert_eq!(axes("wrist_l"), [DVec3::Z, -DVec3::X]);
    assert_eq!(axes("wrist_r"), [DVec3::Z, DVec3::X]);
}

#[test]
fn patella_is_welded_where_the_quadriceps_insert() {
    let (_, body) = paper();
    for (side, z) in [("_r", 1.0), ("_l", -1.0)] {
        let p = body.body_index(&format!("patella{side}")).unwrap();
        let b = &body.bodies[p];
        assert_eq!((b.mass, b.inertia), (0.0, [0.0; 6]));
        let j = &body.joints[p];
        assert_eq!(j.source_type, "WeldJoint");
        assert!(j.axes.is_empty());
        assert_eq!(j.parent, body.body_index(&format!("tibia{side}")));
        assert_eq!(j.parent_frame.translation, DVec3::new(0.055, 0.025, 0.0018 * z));
        // The vastus intermedius' moving insertion at full extension is there (to 1 mm).
        let vi = &body.muscles[body.muscle_index(&format!("vas_int{side}")).unwrap()];
        let insertion = vi.path.last().unwrap();
        assert!(matches!(insertion.kind, PathPointKind::Moving { .. }));
        assert_eq!(Some(insertion.body), j.parent);
        let d = local_point(insertion, &body.default_coordinates()) - j.parent_frame.translation;
        assert!(d.length() < 1e-3, "{d}");
    }
}

fn signed_area_xz(polygon: &[DVec3], i: usize) -> f64 {
    let n = polygon.len();
    let (a, b, c) = (polygon[i], polygon[(i + 1) % n], polygon[(i + 2) % n]);
    let (u, v) = (b - a, c - b);
    // Counter-clockwise seen from above (+y): the y component of u × v is positive.
    u.cross(v).y
}

#[test]
fn soles_are_convex_and_on_the_floor() {
    let (_, body) = paper();
    let data = KinematicsData::new(&body);
    assert_eq!(body.soles.len(), 2);
    for (s, side) in body.soles.iter().zip(["_r", "_l"]) {
        assert_eq!(s.name, format!("foot{side}"));
        assert_eq!(s.body, body.body_index(&s.name).unwrap());
        assert_eq!(s.polygon.len(), 5);
        for (i, v) in s.polygon.iter().enumerate() {
            let g = data.point(s.body, *v);
            assert!(g.y.abs() < 1e-12, "{side} vertex {i}: {g}");
            assert!(signed_area_xz(&s.polygon, i) > 0.0, "{side} not convex at {i}");
        }
        // Heel behind the ankle, toe tip in front.
        let ankle = data.point(s.body, DVec3::ZERO);
        let xs: Vec<f64> = s.polygon.iter().map(|v| data.point(s.body, *v).x).collect();
        assert!(xs.iter().any(|x| *x < ankle.x) && xs.iter().any(|x| *x > ankle.x + 0.1));
    }
    // Mirror images of each other.
    let mirror = |v: DVec3| DVec3::new(v.x, v.y, -v.z);
    let right: Vec<DVec3> = body.soles[0].polygon.iter().map(|&v| mirror(v)).collect();
    for v in &body.soles[1].polygon {
        assert!(right.iter().any(|r| (*r - *v).length() < 1e-12), "{v}");
    }
}

/// Whether serde_json reads floats back exactly: only with its `float_roundtrip` feature; by
/// default a 17-digit number may come back one unit in the last place off.
fn json_floats_are_exact() -> bool {
    let v = 0.0037655182970497717_f64;
    serde_json::from_str::<f64>(&serde_json::to_string(&v).unwrap()).ok() == Some(v)
}

/// Two models equal: exactly when JSON floats read back exactly, else everything but the last
/// unit or two of each float.
fn assert_same_model(a: &Model, b: &Model) {
    if json_floats_are_exact() {
        assert_eq!(a, b);
    } else {
        let (a, b) = (serde_json::to_value(a).unwrap(), serde_json::to_value(b).unwrap());
        assert_json_close(&a, &b, "model");
    }
}

fn assert_json_close(a: &Value, b: &Value, path: &str) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            let tolerance = 4.0 * f64::EPSILON * x.abs().max(y.abs());
            assert!((x - y).abs() <= tolerance, "{path}: {x} vs {y}");
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}");
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                assert_json_close(p, q, &format!("{path}[{i}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert!(x.keys().eq(y.keys()), "{path}: fields differ");
            for (k, p) in x {
                assert_json_close(p, &y[k], &format!("{path}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

#[test]
fn shipped_asset_is_up_to_date() {
    let (_, fresh) = paper();
    // Byte for byte what the converter (and `sinew model convert --paper-body`) writes.
    assert!(
        fresh.to_json_string() == DEFAULT_MODEL_JSON,
        "assets/models/sinew_default.json is stale: run \
         `cargo run --release -p sinew-app -- model convert tests/data/opensim/gait2392_thelen2003muscle.osim \
         --paper-body --out assets/models/sinew_default.json` (the README's command)"
    );
    assert_same_model(&default_model(), &fresh);
}

#[test]
fn default_model_round_trips_through_json() {
    let shipped = default_model();
    let again = Model::from_json_str(&shipped.to_json_string(), "round trip").unwrap();
    assert_same_model(&again, &shipped);
    assert_eq!(again.bodies.len(), 17);
}

#[test]
fn non_gait2392_input_is_an_error() {
    let legs = gait2392();
    let mut missing_body = legs.clone();
    let toes = missing_body.body_index("toes_l").unwrap();
    missing_body.bodies[toes].name = "phalanges_l".to_string();
    let e = build_paper_body(&missing_body).unwrap_err();
    assert!(e.message.contains("toes_l"), "{e}");

    let mut missing_coordinate = legs.clone();
    let c = missing_coordinate.coordinate_index("mtp_angle_r").unwrap();
    missing_coordinate.coordinates[c].name = "mtp_r".to_string();
    let e = build_paper_body(&missing_coordinate).unwrap_err();
    assert!(e.message.contains("mtp_angle_r"), "{e}");

    let mut missing_joint = legs.clone();
    let j = missing_joint.joint_index("back").unwrap();
    missing_joint.joints[j].name = "lumbar".to_string();
    let e = build_paper_body(&missing_joint).unwrap_err();
    assert!(e.message.contains("'back'"), "{e}");

    let mut missing_muscle = legs.clone();
    let m = missing_muscle.muscle_index("vas_int_l").unwrap();
    missing_muscle.muscles[m].name = "vastus_intermedius_l".to_string();
    let e = build_paper_body(&missing_muscle).unwrap_err();
    assert!(e.message.contains("vas_int_l"), "{e}");

    let empty = Model {
        bodies: Vec::new(),
        joints: Vec::new(),
        coordinates: Vec::new(),
        muscles: Vec::new(),
        groups: Vec::new(),
        ..legs
    };
    let e = build_paper_body(&empty).unwrap_err();
    assert!(e.message.contains("pelvis"), "{e}");
}

/// A mesh vertex's place in ground: through the mesh's placement and its body's pose.
fn mesh_vertex_in_ground(model: &Model, data: &KinematicsData, body: &str, file: &str, v: DVec3) -> DVec3 {
    let b = model.body_index(body).unwrap_or_else(|| panic!("{body}"));
    let mesh = model.bodies[b]
        .meshes
        .iter()
        .find(|m| m.file == file)
        .unwrap_or_else(|| panic!("{body} has no mesh {file}"));
    data.point(b, mesh.place(v))
}

/// The bounding-box corners and centre of a shipped mesh: vertices to follow through the frames.
fn shipped_mesh_vertices(file: &str) -> Vec<DVec3> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/geometry")
        .join(file);
    let mesh = sinew_core::vtp::load_vtp(&path).unwrap_or_else(|e| panic!("{e}"));
    let (lo, hi) = mesh.bounds().expect("points");
    vec![lo, hi, 0.5 * (lo + hi), mesh.positions[0]]
}

#[test]
fn meshes_keep_their_place_in_ground() {
    let (legs, body) = paper();
    // The default pose of the paper body is gait2392's with subtalar and MTP at 0 (their
    // defaults); the neck has no gait2392 counterpart and sits at 0.
    let source = kinematics_at(&legs, &[]);
    let paper = kinematics_at(&body, &[]);
    let cases = [
        ("calcn_r", "foot_r", "foot.vtp"),
        ("toes_r", "foot_r", "bofoot.vtp"),
        ("talus_r", "foot_r", "talus.vtp"),
        ("calcn_l", "foot_l", "l_foot.vtp"),
        ("toes_l", "foot_l", "l_bofoot.vtp"),
        ("torso", "head", "hat_skull.vtp"),
        ("torso", "head", "hat_jaw.vtp"),
        ("torso", "chest", "hat_spine.vtp"),
        ("torso", "chest", "hat_ribs.vtp"),
        ("femur_r", "femur_r", "femur_r.vtp"),
        ("pelvis", "pelvis", "sacrum.vtp"),
    ];
    for (from, to, file) in cases {
        for v in shipped_mesh_vertices(file) {
            let want = mesh_vertex_in_ground(&legs, &source, from, file, v);
            let got = mesh_vertex_in_ground(&body, &paper, to, file, v);
            assert!(
                (got - want).length() < 1e-12,
                "{file} on {to}: vertex {v} at {got}, gait2392's {from} puts it at {want}"
            );
        }
    }
    // The calcaneus and toes are placed away from the talus frame (a test of the placement,
    // not of identities), and the skull goes with the head when the neck turns.
    let foot = &body.bodies[body.body_index("foot_r").unwrap()];
    assert!(
        foot.meshes
            .iter()
            .filter(|m| m.file != "talus.vtp")
            .all(|m| m.placement.translation.length() > 0.04)
    );
    let skull = shipped_mesh_vertices("hat_skull.vtp")[1];
    let bent = kinematics_at(&body, &[("neck_extension", 0.5)]);
    let moved = mesh_vertex_in_ground(&body, &bent, "head", "hat_skull.vtp", skull);
    let still = mesh_vertex_in_ground(&body, &paper, "head", "hat_skull.vtp", skull);
    assert!((moved - still).length() > 0.03, "the skull follows the neck");
    // Spine and ribs stay on the chest; skull and jaw are on the head only.
    let files = |b: &str| -> Vec<String> {
        body.bodies[body.body_index(b).unwrap()]
            .meshes
            .iter()
            .map(|m| m.file.clone())
            .collect()
    };
    assert_eq!(files("chest"), ["hat_spine.vtp", "hat_ribs.vtp"]);
    assert_eq!(files("head"), ["hat_jaw.vtp", "hat_skull.vtp"]);
}

#[test]
fn plain_mesh_names_of_older_model_files_still_load() {
    let mut json: Value = serde_json::from_str(DEFAULT_MODEL_JSON).unwrap();
    json["bodies"][1]["meshes"] = serde_json::json!(["femur_r.vtp"]);
    json["bodies"][4]["meshes"][1] = serde_json::json!({
        "file": "foot.vtp",
        "scale": [2.0, 1.0, 1.0]
    });
    let model = Model::from_json_str(&json.to_string(), "old.json").expect("loads");
    let femur = &model.bodies[1].meshes[0];
    assert_eq!(femur.file, "femur_r.vtp");
    assert_eq!(femur.place(DVec3::new(0.1, 0.2, 0.3)), DVec3::new(0.1, 0.2, 0.3));
    let foot = &model.bodies[4].meshes[1];
    assert_eq!(foot.place(DVec3::new(0.1, 0.2, 0.3)), DVec3::new(0.2, 0.2, 0.3));
    // Written back, the identity placement and unit scale are left out.
    let text = model.to_json_string();
    assert!(
        text.contains("\"file\": \"femur_r.vtp\"\n"),
        "identity placement and unit scale omitted"
    );
}
