//! Every OpenSim model in tests/data loads with the right bodies, coordinates and muscles, and
//! bad input gives an error naming the file and line instead of a panic.

mod common;

use common::data;
use sinew::core::model::{MotionType, MuscleClass, PathPointKind};
use sinew::core::osim::{load_osim, parse_osim};

#[test]
fn every_model_loads_with_its_muscle_count() {
    for (file, bodies, coordinates, muscles) in [
        ("gait2392_thelen2003muscle.osim", 12, 23, 92),
        ("gait2392_millard2012muscle.osim", 12, 23, 92),
        ("gait2354_simbody.osim", 12, 23, 54),
        ("subject01_simbody.osim", 12, 23, 92),
        ("subject01_simbody_adjusted.osim", 12, 23, 92),
        ("BothLegs_delp1990.osim", 13, 25, 93),
    ] {
        let model = load_osim(&data(&format!("opensim/{file}"))).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(model.bodies.len(), bodies, "{file} bodies");
        assert_eq!(model.coordinates.len(), coordinates, "{file} coordinates");
        assert_eq!(model.muscles.len(), muscles, "{file} muscles");
        model.validate().unwrap();
    }
}

#[test]
fn gait2392_facts() {
    let model = load_osim(&data("opensim/gait2392_thelen2003muscle.osim")).unwrap();
    assert!(
        (model.total_mass() - 75.1646).abs() < 1e-3,
        "mass {}",
        model.total_mass()
    );
    assert_eq!(model.bodies[0].name, "pelvis");
    let knee = &model.coordinates[model.coordinate_index("knee_angle_r").unwrap()];
    assert!((knee.range[0] + 2.0943951).abs() < 1e-7 && (knee.range[1] - 0.17453293).abs() < 1e-8);
    assert_eq!(knee.motion_type, MotionType::Rotational);
    let ty = &model.coordinates[model.coordinate_index("pelvis_ty").unwrap()];
    assert_eq!(ty.motion_type, MotionType::Translational);
    assert!((ty.default_value - 0.95).abs() < 1e-12);
    // The knee carries the spline-coupled tibia translations of Yamaguchi & Zajac.
    let j = &model.joints[model.joint_index("knee_r").unwrap()];
    assert_eq!(j.axes.len(), 6);
    let vas_int = &model.muscles[model.muscle_index("vas_int_r").unwrap()];
    assert_eq!(vas_int.class, MuscleClass::Thelen2003);
    assert!((vas_int.max_isometric_force - 1365.0).abs() < 1e-9);
    assert!((vas_int.optimal_fiber_length - 0.087).abs() < 1e-12);
    assert!((vas_int.tendon_slack_length - 0.136).abs() < 1e-12);
    assert_eq!(vas_int.parameter("FmaxTendonStrain"), Some(0.033));
    assert_eq!(vas_int.parameter("Af"), Some(0.3));
    assert_eq!(vas_int.parameter("Flen"), Some(1.8));
    assert!(matches!(vas_int.path[2].kind, PathPointKind::Conditional { .. }));
    assert!(matches!(vas_int.path[3].kind, PathPointKind::Moving { .. }));
    // Counts of conditional and moving points per side (reference data README).
    let count = |f: fn(&PathPointKind) -> bool| {
        model
            .muscles
            .iter()
            .flat_map(|m| &m.path)
            .filter(|p| f(&p.kind))
            .count()
    };
    assert_eq!(count(|k| matches!(k, PathPointKind::Moving { .. })), 8);
    assert_eq!(count(|k| matches!(k, PathPointKind::Conditional { .. })), 26);
}

#[test]
fn bothlegs_old_format_has_couplers_and_spline_curves() {
    let model = load_osim(&data("opensim/BothLegs_delp1990.osim")).unwrap();
    assert_eq!(model.couplers.len(), 8, "tp_* and ltp_* couplers");
    assert_eq!(model.independent_coordinates().len(), 17);
    // Left muscles carry an L prefix (one spelled lVASMED) on a right muscle's name.
    let is_left = |n: &str| {
        n.len() > 1
            && n[..1].eq_ignore_ascii_case("l")
            && model.muscles.iter().any(|m| m.name.eq_ignore_ascii_case(&n[1..]))
    };
    let left = model.muscles.iter().filter(|m| is_left(&m.name)).count();
    assert_eq!((93 - left, left), (47, 46), "right and left muscles");
    assert!(model.muscle_index("HAMSTRINGS").is_some());
    let gmed = &model.muscles[model.muscle_index("GMED1").unwrap()];
    assert_eq!(gmed.class, MuscleClass::Schutte1993);
    assert!((gmed.max_isometric_force - 546.0).abs() < 1e-9);
    for curve in [
        "tendon_force_length_curve",
        "active_force_length_curve",
        "passive_force_length_curve",
    ] {
        assert!(gmed.curves.contains_key(curve), "{curve}");
    }
    // The Delp tendon curve passes through its knots: strain 0.0123 → 0.227 F0.
    let tendon = &gmed.curves["tendon_force_length_curve"];
    assert!((tendon.value(0.0123) - 0.227).abs() < 1e-12);
    let total_f0: f64 = model.muscles.iter().map(|m| m.max_isometric_force).sum();
    assert!((total_f0 - 55985.0).abs() < 1.0, "total F0 {total_f0}");
}

fn error_of(text: &str) -> String {
    match parse_osim(text, "bad.osim") {
        Ok(_) => panic!("should not load"),
        Err(e) => e.to_string(),
    }
}

fn gait2392_text() -> String {
    std::fs::read_to_string(data("opensim/gait2392_thelen2003muscle.osim")).unwrap()
}

/// 1-based line of the first occurrence of `needle` in the gait2392 file.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).expect("needle") + 1
}

#[test]
fn truncated_xml_names_the_line() {
    let text = gait2392_text();
    let cut = &text[..text.len() / 2];
    let e = error_of(cut);
    assert!(e.starts_with("bad.osim:"), "{e}");
    assert!(e.contains("not well formed"), "{e}");
}

#[test]
fn path_point_on_unknown_body_names_body_and_line() {
    let text = gait2392_text();
    let start = text.find("<PathPoint name=\"vas_int_r-P1\">").expect("fixture");
    let at = start + text[start..].find("/bodyset/femur_r<").unwrap();
    let bad = format!(
        "{}/bodyset/femur_x<{}",
        &text[..at],
        &text[at + "/bodyset/femur_r<".len()..]
    );
    let e = error_of(&bad);
    assert!(e.contains("unknown body 'femur_x'"), "{e}");
    assert!(e.contains("vas_int_r"), "{e}");
    let line = line_of(&text, "<PathPoint name=\"vas_int_r-P1\">");
    assert!(
        e.starts_with(&format!("bad.osim:{line}:")),
        "{e} (expected line {line})"
    );
}

#[test]
fn nan_in_a_location_names_the_line() {
    let text = gait2392_text();
    let needle = "<location>0.029000000000000001 -0.19239999999999999 0.031</location>";
    let bad = text.replacen(needle, "<location>0.029 NaN 0.031</location>", 1);
    let e = error_of(&bad);
    let line = line_of(&text, needle);
    assert!(e.starts_with(&format!("bad.osim:{line}:")), "{e}");
    assert!(e.contains("not finite"), "{e}");
}

#[test]
fn a_wrap_object_is_refused_by_name() {
    let text = gait2392_text();
    let needle = "<PathWrapSet>\n\t\t\t\t\t\t\t<objects />";
    assert!(text.contains(needle));
    let bad = text.replacen(
        needle,
        "<PathWrapSet>\n\t\t\t\t\t\t\t<objects><PathWrap name=\"knee_wrap\"/></objects>",
        1,
    );
    let e = error_of(&bad);
    assert!(e.contains("path wrapping") && e.contains("PathWrap"), "{e}");
}

#[test]
fn a_kinematic_loop_is_refused() {
    let text = gait2392_text();
    // Make the right knee's child the right femur's parent chain: tibia_r → femur_r creates two
    // joints with child femur_r.
    let bad = text.replacen(
        "<socket_child_frame>tibia_r_offset</socket_child_frame>",
        "<socket_child_frame>femur_r_offset</socket_child_frame>",
        1,
    );
    let e = error_of(&bad);
    assert!(e.contains("kinematic loop") || e.contains("no joint"), "{e}");
}

#[test]
fn unsupported_elements_are_named() {
    let text = gait2392_text();
    let bad = text
        .replacen("<CustomJoint name=\"knee_r\">", "<BallJoint name=\"knee_r\">", 1)
        .replacen(
            "</CustomJoint>\n\t\t\t\t<CustomJoint name=\"ankle_r\">",
            "</BallJoint>\n\t\t\t\t<CustomJoint name=\"ankle_r\">",
            1,
        );
    let e = error_of(&bad);
    assert!(e.contains("BallJoint") && e.contains("not supported"), "{e}");
    let bad = text
        .replacen(
            "<Thelen2003Muscle name=\"glut_med1_r\">",
            "<PointActuator name=\"glut_med1_r\">",
            1,
        )
        .replacen(
            "</Thelen2003Muscle>\n\t\t\t\t<Thelen2003Muscle name=\"glut_med2_r\">",
            "</PointActuator>\n\t\t\t\t<Thelen2003Muscle name=\"glut_med2_r\">",
            1,
        );
    let e = error_of(&bad);
    assert!(e.contains("PointActuator") && e.contains("change the mechanics"), "{e}");
}

#[test]
fn garbage_and_empty_input_are_errors_not_panics() {
    for text in [
        "",
        "not xml at all",
        "<a><b></a>",
        "<OpenSimDocument Version=\"40000\"></OpenSimDocument>",
        "<Model name=\"x\"><BodySet><objects><Body name=\"b\"><mass>abc</mass></Body></objects></BodySet></Model>",
    ] {
        assert!(parse_osim(text, "x.osim").is_err(), "{text:?}");
    }
    let e = error_of(
        "<Model name=\"x\"><BodySet><objects><Body name=\"b\"><mass>1</mass></Body></objects></BodySet></Model>",
    );
    assert!(e.contains("no joint"), "{e}");
}
