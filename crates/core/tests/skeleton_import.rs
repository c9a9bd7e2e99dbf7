//! Imported skeletons mapped onto the default model and fitted frame by frame
//! (`sinew_core::skeleton_map`, `sinew_core::pose_fit`): the CMU walk, the 3dsMax clip in inches
//! and in metres, the quadruped Fox refused, the VRM humanoid's rest pose, mapping files, and the
//! default model's own glTF export recovered DOF for DOF. Fixtures: `tests/data/motions/`
//! (origins in `tests/data/motions/README.md`).

use std::path::{Path, PathBuf};

use glam::{DMat3, DQuat, DVec3};
use sinew_core::bvh::{BvhOptions, read_bvh};
use sinew_core::default_model::default_model;
use sinew_core::gltf_export::{GltfContainer, GltfExportOptions, gltf_bytes};
use sinew_core::gltf_import::{GltfImportOptions, parse_gltf, read_gltf, vrm_human_bones};
use sinew_core::model::{Model, MotionType};
use sinew_core::pose_fit::{FitOptions, MotionFit, fit_motion};
use sinew_core::skeleton_animation::SkeletonAnimation;
use sinew_core::skeleton_map::{
    CMU, MappingFile, SINEW, SkeletonMapping, UpAxis, auto_map, map_with_file, map_with_table,
};

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/motions")
        .join(rel)
}

fn bvh(rel: &str) -> SkeletonAnimation {
    let path = fixture(rel);
    let parsed = read_bvh(&path, BvhOptions { drop_tpose: true }).expect("read");
    SkeletonAnimation::from_bvh(&parsed, rel).expect("convert")
}

fn fit(model: &Model, anim: &SkeletonAnimation, mapping: &SkeletonMapping) -> MotionFit {
    fit_motion(model, anim, mapping, &FitOptions::default(), &mut |_, _| {}).expect("fit")
}

fn coordinate(model: &Model, name: &str) -> usize {
    model
        .coordinate_index(name)
        .unwrap_or_else(|| panic!("no coordinate {name}"))
}

/// The range of a coordinate over the fitted frames.
fn range(model: &Model, fit: &MotionFit, name: &str) -> (f64, f64) {
    let c = coordinate(model, name);
    fit.frames
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
            (lo.min(q[c]), hi.max(q[c]))
        })
}

#[test]
fn cmu_walk_maps_by_the_cmu_table_and_fits_every_frame() {
    let model = default_model();
    let anim = bvh("bvh/cmu_12_01_walk.bvh");
    let mapping = auto_map(&anim, &[]).expect("map");
    assert_eq!(mapping.table, "cmu");
    assert!(!mapping.native);
    assert!(mapping.unmapped().is_empty(), "{:?}", mapping.unmapped());
    assert_eq!(anim.joints[mapping.joint("chest").unwrap()].name, "Spine1");
    let fit = fit(&model, &anim, &mapping);
    assert_eq!(fit.frames.len(), 523);
    // Unit, size and axes.
    assert_eq!(fit.up, UpAxis::Y);
    assert!(fit.detected_up && fit.automatic_scale);
    assert!(
        (fit.size.unit.metres - 0.0254 / 0.45).abs() < 1e-15,
        "{:?}",
        fit.size.unit
    );
    let hip_height = fit.size.hip_height * fit.size.unit.metres;
    assert!((0.8..0.95).contains(&hip_height), "{hip_height}");
    // The model's leg length over the subject's, about the CMU unit (the subject is 7% shorter).
    assert!((fit.scale / (0.0254 / 0.45) - 1.05).abs() < 0.03, "{}", fit.scale);
    // Every frame is fitted closely (achieved: 1.3 mm at worst, 0.5 mm on average).
    eprintln!(
        "CMU walk: joint position error RMS mean {:.2} mm, worst {:.2} mm; rest fit {:.2e} m",
        1e3 * fit.mean_rms(),
        1e3 * fit.max_rms(),
        fit.rest_fit.rms
    );
    for (i, f) in fit.fits.iter().enumerate() {
        assert!(f.rms < 0.005, "frame {i}: RMS {} m", f.rms);
    }
    // Knee flexion (gait2392's knee angle is negative in flexion) swings through a walk's range.
    for knee in ["knee_angle_r", "knee_angle_l"] {
        let (lo, hi) = range(&model, &fit, knee);
        let (most, least) = (-lo.to_degrees(), -hi.to_degrees());
        eprintln!("{knee}: flexion {least:.1}° to {most:.1}°");
        assert!((55.0..85.0).contains(&most), "{knee}: most flexion {most}°");
        assert!((-5.0..15.0).contains(&least), "{knee}: least flexion {least}°");
    }
    let (lo, hi) = range(&model, &fit, "hip_flexion_r");
    assert!(
        lo.to_degrees() < -10.0 && hi.to_degrees() > 25.0,
        "hip flexion {lo} {hi}"
    );
    // The walk goes forward (+X) at the model's hip height.
    let (tx, ty, tz) = (
        coordinate(&model, "pelvis_tx"),
        coordinate(&model, "pelvis_ty"),
        coordinate(&model, "pelvis_tz"),
    );
    let (first, last) = (&fit.frames[0], &fit.frames[fit.frames.len() - 1]);
    assert!(last[tx] - first[tx] > 3.0, "{} m forward", last[tx] - first[tx]);
    assert!((last[tz] - first[tz]).abs() < 0.5);
    assert!(fit.frames.iter().all(|q| (0.85..1.0).contains(&q[ty])));
    // Every coordinate within its range.
    for q in &fit.frames {
        for (c, coord) in model.coordinates.iter().enumerate() {
            assert!(q[c] >= coord.range[0] && q[c] <= coord.range[1], "{}", coord.name);
        }
    }
}

#[test]
fn cmu_3dsmax_in_inches_and_in_metres_fit_to_the_same_dofs() {
    let model = default_model();
    let mut fits = Vec::new();
    for rel in ["bvh/cmu_131_01_3dsmax.bvh", "bvh/cmu_131_01_3dsmax_scaled_m.bvh"] {
        let mut anim = bvh(rel);
        // Every other frame of the 994 both files share (the metres copy repeats its last): the
        // test stays quick, and what it checks does not depend on the frame rate.
        anim.frames.truncate(994);
        anim.times.truncate(994);
        let keep: Vec<usize> = (0..994).step_by(2).collect();
        anim.frames = keep.iter().map(|&i| anim.frames[i].clone()).collect();
        anim.times = keep.iter().map(|&i| anim.times[i]).collect();
        let mapping = auto_map(&anim, &[]).expect("map");
        assert_eq!(mapping.table, "cmu-3dsmax", "{rel}");
        assert_eq!(anim.joints[mapping.joint("upper_arm_l").unwrap()].name, "LeftShoulder");
        fits.push(fit(&model, &anim, &mapping));
    }
    let (inches, metres) = (&fits[0], &fits[1]);
    assert_eq!(inches.size.unit.name, "CMU units (1/0.45 inch)");
    assert_eq!(metres.size.unit.name, "metres");
    let (hi, hm) = (
        inches.size.hip_height * inches.size.unit.metres,
        metres.size.hip_height * metres.size.unit.metres,
    );
    assert!((hi / hm - 1.0).abs() < 0.01, "hip heights {hi} m and {hm} m");
    assert!((inches.scale / metres.scale / (0.0254 / 0.45) - 1.0).abs() < 1e-3);
    let mut worst: f64 = 0.0;
    for (a, b) in inches.frames.iter().zip(&metres.frames) {
        for &c in &inches.dofs {
            worst = worst.max((a[c] - b[c]).abs());
        }
    }
    eprintln!(
        "3dsMax inches vs metres: largest DOF difference {worst:.2e} (rad or m); fit RMS worst {:.1} mm (the clip bends \
         the knees past the model's 120°)",
        1e3 * inches.max_rms()
    );
    assert!(worst < 1e-3, "{worst}");
}

#[test]
fn fox_is_refused_as_not_humanoid() {
    let anim = read_gltf(&fixture("gltf/Fox.glb"), &GltfImportOptions::default()).expect("read");
    let e = auto_map(&anim, &[]).unwrap_err();
    let message = e.to_string();
    assert!(message.contains("found no humanoid skeleton"), "{message}");
    assert!(message.contains("24 joints"), "{message}");
    assert!(message.contains("Fox.glb"), "{message}");
    for table in [&CMU, &SINEW] {
        let e = map_with_table(&anim, table, &[]).unwrap_err();
        assert!(e.message.contains("does not fit this skeleton"), "{e}");
    }
    // Unnamed joints: the message says how a mapping file names them.
    let cesium = read_gltf(&fixture("gltf/CesiumMan.glb"), &GltfImportOptions::default()).expect("read");
    let e = auto_map(&cesium, &[]).unwrap_err();
    assert!(e.message.contains("no names") && e.message.contains("joint_"), "{e}");
}

#[test]
fn vrm_maps_through_its_human_bones_and_its_rest_pose_fits_a_t_pose() {
    let path = fixture("gltf/VRMC_materials_mtoon_UV_Animation_Test.vrm");
    let bytes = std::fs::read(&path).expect("read");
    let bones = vrm_human_bones(&bytes, "vrm").expect("humanoid");
    assert_eq!(bones.len(), 53);
    let anim = read_gltf(&path, &GltfImportOptions::default()).expect("read");
    assert!(!anim.has_animation);
    let mapping = auto_map(&anim, &bones).expect("map");
    assert_eq!(mapping.table, "vrm");
    assert_eq!(anim.joints[mapping.joint("femur_l").unwrap()].name, "upper_leg.L");
    assert_eq!(anim.joints[mapping.joint("chest").unwrap()].name, "chest");
    // Without the humanoid no table finds the Blender-style names.
    assert!(auto_map(&anim, &[]).is_err());
    // The one frame (the rest pose): a T-pose, legs straight, facing +X once turned.
    let model = default_model();
    let fit = fit(&model, &anim, &mapping);
    assert_eq!(fit.size.unit.name, "metres");
    assert_eq!(fit.up, UpAxis::Y);
    let q = &fit.frames[0];
    let deg = |name: &str| q[coordinate(&model, name)].to_degrees();
    for arm in ["arm_add_r", "arm_add_l"] {
        assert!((deg(arm) + 90.0).abs() < 10.0, "{arm} {}", deg(arm));
    }
    for joint in [
        "knee_angle_r",
        "knee_angle_l",
        "hip_flexion_r",
        "elbow_flex_r",
        "lumbar_extension",
    ] {
        assert!(deg(joint).abs() < 8.0, "{joint} {}", deg(joint));
    }
    assert!(deg("pelvis_rotation").abs() < 3.0, "{}", deg("pelvis_rotation"));
    assert!(fit.fits[0].rms < 0.01, "{:?}", fit.fits[0]);
}

#[test]
fn pybvh_mixamo_names_and_z_up_are_detected() {
    let anim = bvh("bvh/odd/pybvh_standard_skeleton_1frame.bvh");
    let mapping = auto_map(&anim, &[]).expect("map");
    assert_eq!(mapping.table, "mixamo");
    assert_eq!(anim.joints[mapping.joint("chest").unwrap()].name, "Spine2");
    let model = default_model();
    let fit = fit(&model, &anim, &mapping);
    assert_eq!(fit.up, UpAxis::Z);
    assert!(fit.fits[0].rms < 1e-6, "{:?}", fit.fits[0]);
    // The frame is the rest pose: arms out, legs straight.
    let q = &fit.frames[0];
    assert!((q[coordinate(&model, "arm_add_r")].to_degrees() + 90.0).abs() < 5.0);
    assert!(q[coordinate(&model, "knee_angle_r")].to_degrees().abs() < 2.0);
}

#[test]
fn mapping_files_map_and_their_errors_name_line_and_field() {
    let anim = bvh("bvh/cmu_12_01_walk.bvh");
    let text = "{\n  \"pelvis\": \"Hips\",\n  \"femur_r\": \"RightUpLeg\",\n  \"tibia_r\": \"RightLeg\",\n  \"foot_r\": \
                \"RightFoot\",\n  \"femur_l\": \"LeftUpLeg\",\n  \"tibia_l\": \"LeftLeg\",\n  \"foot_l\": \"LeftFoot\",\n  \
                \"chest\": \"Spine1\",\n  \"head\": null,\n  \"up\": \"y\",\n  \"scale\": 0.05\n}\n";
    let file = MappingFile::parse(text, "walk.map.json").expect("parse");
    let mapping = map_with_file(&anim, &file).expect("map");
    assert_eq!(mapping.table, "file walk.map.json");
    assert_eq!((mapping.scale, mapping.up), (Some(0.05), Some(UpAxis::Y)));
    assert_eq!(mapping.joint("femur_r"), anim.joint_index("RightUpLeg"));
    assert_eq!(mapping.joint("head"), None);
    assert!(mapping.unmapped().contains(&"hand_l"));
    // A joint the skeleton lacks: file, line and field.
    let bad = text.replace("\"RightUpLeg\"", "\"RightUpLegg\"");
    let e = map_with_file(&anim, &MappingFile::parse(&bad, "walk.map.json").unwrap()).unwrap_err();
    assert_eq!((e.line, e.field.as_deref()), (Some(3), Some("femur_r")));
    assert!(e.to_string().starts_with("walk.map.json:3: field `femur_r`:"), "{e}");
    assert!(e.message.contains("no joint \"RightUpLegg\""), "{e}");
    // A joint given twice, a required slot missing.
    let twice = text.replace("\"RightLeg\"", "\"RightUpLeg\"");
    let e = map_with_file(&anim, &MappingFile::parse(&twice, "m.json").unwrap()).unwrap_err();
    assert_eq!(e.line, Some(4));
    assert!(e.message.contains("already mapped to femur_r"), "{e}");
    let missing = text.replace("  \"foot_l\": \"LeftFoot\",\n", "");
    let e = map_with_file(&anim, &MappingFile::parse(&missing, "m.json").unwrap()).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("foot_l"));
    // The file's scale is used: positions × 0.05 rather than the automatic 0.0593.
    let model = default_model();
    let mut short = anim.clone();
    short.frames.truncate(20);
    short.times.truncate(20);
    let fit = fit(&model, &short, &mapping);
    assert_eq!(fit.scale, 0.05);
    assert!(!fit.automatic_scale && !fit.detected_up);
}

/// A motion of every free coordinate: sinusoids over the middle half of each range (pelvis
/// rotations ±25°, translations a few centimetres to a metre), 1 s at 30 fps.
fn sinusoid_motion(model: &Model) -> (Vec<f64>, Vec<Vec<f64>>) {
    let times: Vec<f64> = (0..=30).map(|i| i as f64 / 30.0).collect();
    let defaults = model.default_coordinates();
    let frames = times
        .iter()
        .map(|&t| {
            let mut q = defaults.clone();
            for (c, coord) in model.coordinates.iter().enumerate() {
                if coord.locked || model.is_dependent(c) {
                    continue;
                }
                let [lo, hi] = coord.range;
                let (mid, amp) = match (coord.motion_type, model.joints[coord.joint].parent) {
                    (MotionType::Translational, _) => (coord.default_value, 0.1),
                    (_, None) => (0.0, 0.45),
                    _ => (0.5 * (lo + hi), 0.25 * (hi - lo)),
                };
                let f = 0.5 + 0.25 * (c % 4) as f64;
                q[c] = mid + amp * (std::f64::consts::TAU * f * t + 0.7 * c as f64).sin();
            }
            model.apply_couplers(&mut q);
            q
        })
        .collect();
    (times, frames)
}

#[test]
fn sinew_export_round_trips_every_dof() {
    let model = default_model();
    let (times, frames) = sinusoid_motion(&model);
    let options = GltfExportOptions {
        body_mesh: false,
        muscles: false,
    };
    let (bytes, _) = gltf_bytes(&model, &times, &frames, &options, GltfContainer::Binary).expect("export");
    let anim = parse_gltf(&bytes, "roundtrip.glb", None, &GltfImportOptions::default()).expect("import");
    let mapping = auto_map(&anim, &[]).expect("map");
    assert_eq!(mapping.table, "sinew");
    assert!(mapping.native);
    let fit = fit(&model, &anim, &mapping);
    assert_eq!(fit.scale, 1.0);
    assert_eq!(fit.heading, 0.0);
    let mut worst: f64 = 0.0;
    for (a, b) in fit.frames.iter().zip(&frames) {
        for &c in &fit.dofs {
            worst = worst.max((a[c] - b[c]).abs());
        }
    }
    eprintln!(
        "Sinew glTF round trip: largest DOF error {worst:.2e} (rad or m), joint RMS worst {:.1e} m",
        fit.max_rms()
    );
    assert!(worst < 1e-4, "{worst}");
}

#[test]
fn a_turned_scaled_z_up_copy_of_the_export_gives_the_same_joint_angles() {
    // The export again, but as another tool might write it: Z up, centimetres, facing +Y, and
    // mapped by a file (so the fit detects the up axis and scale, turns and places it).
    let model = default_model();
    let (times, frames) = sinusoid_motion(&model);
    let options = GltfExportOptions {
        body_mesh: false,
        muscles: false,
    };
    let (bytes, _) = gltf_bytes(&model, &times, &frames, &options, GltfContainer::Binary).expect("export");
    let mut anim = parse_gltf(&bytes, "copy.glb", None, &GltfImportOptions::default()).expect("import");
    let turn = DMat3::from_rotation_z(0.6) * DMat3::from_rotation_x(std::f64::consts::FRAC_PI_2);
    let turn_q = DQuat::from_mat3(&turn);
    for frame in std::iter::once(&mut anim.rest).chain(anim.frames.iter_mut()) {
        for p in &mut frame.position {
            *p = 100.0 * (turn * *p) + DVec3::new(30.0, -20.0, 0.0);
        }
        for r in &mut frame.rotation {
            *r = turn_q * *r;
        }
    }
    let names: Vec<String> = sinew_core::skeleton_map::SLOTS
        .iter()
        .map(|s| format!("\"{s}\": \"{s}\""))
        .collect();
    let file = MappingFile::parse(&format!("{{{}}}", names.join(", ")), "sinew.map.json").expect("parse");
    let mapping = map_with_file(&anim, &file).expect("map");
    assert!(!mapping.native);
    let fit = fit(&model, &anim, &mapping);
    assert_eq!(fit.up, UpAxis::Z);
    assert_eq!(fit.size.unit.name, "centimetres");
    assert!((fit.scale / 0.01 - 1.0).abs() < 1e-6, "{}", fit.scale);
    // Every joint angle but the pelvis's (the whole body was turned and moved).
    let mut worst: f64 = 0.0;
    for (a, b) in fit.frames.iter().zip(&frames) {
        for &c in &fit.dofs {
            if model.joints[model.coordinates[c].joint].parent.is_some() {
                worst = worst.max((a[c] - b[c]).abs());
            }
        }
    }
    eprintln!("turned, scaled, Z-up copy: largest joint angle error {worst:.2e} rad");
    assert!(worst < 1e-4, "{worst}");
}

#[test]
fn vrm_human_bones_read_both_versions_and_refuse_bad_nodes() {
    let v1 = br#"{"asset": {"version": "2.0"}, "nodes": [{}, {}],
        "extensions": {"VRMC_vrm": {"humanoid": {"humanBones": {"hips": {"node": 1}, "head": {"node": 0}}}}}}"#;
    let bones = vrm_human_bones(v1, "v1.vrm").expect("1.0");
    assert!(bones.contains(&("hips".to_string(), 1)) && bones.contains(&("head".to_string(), 0)));
    let v0 = br#"{"asset": {"version": "2.0"}, "nodes": [{}, {}],
        "extensions": {"VRM": {"humanoid": {"humanBones": [{"bone": "hips", "node": 0}]}}}}"#;
    assert_eq!(vrm_human_bones(v0, "v0.vrm").expect("0.x"), [("hips".to_string(), 0)]);
    let none = br#"{"asset": {"version": "2.0"}, "nodes": []}"#;
    assert!(vrm_human_bones(none, "plain.glb").expect("none").is_empty());
    let bad = br#"{"asset": {"version": "2.0"}, "nodes": [{}],
        "extensions": {"VRMC_vrm": {"humanoid": {"humanBones": {"hips": {"node": 5}}}}}}"#;
    let e = vrm_human_bones(bad, "bad.vrm").unwrap_err();
    assert!(e.to_string().contains("node 5 does not exist"), "{e}");
    let e = vrm_human_bones(b"not json", "x.vrm").unwrap_err();
    assert!(e.to_string().starts_with("x.vrm: invalid glTF JSON"), "{e}");
}
