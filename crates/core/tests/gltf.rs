//! glTF export and import: the default model's motion out to `.gltf`/`.glb` and back (every body's
//! world pose against the kinematics), the third-party fixtures in `tests/data/motions/gltf/`
//! (origins in `tests/data/motions/README.md`), and synthetic files with hand-computed values for
//! what no fixture has (STEP, CUBICSPLINE, normalized and sparse outputs, `matrix` ancestors,
//! duplicate names, several skins).

use std::path::{Path, PathBuf};

use base64::Engine as _;
use glam::{DQuat, DVec3};
use sinew_core::default_model::default_model;
use sinew_core::gltf_export::{GltfContainer, GltfExportOptions, gltf_bytes, write_gltf};
use sinew_core::gltf_import::{ClipChoice, GltfImportOptions, parse_gltf, read_gltf};
use sinew_core::kinematics::{KinematicsData, update_kinematics};
use sinew_core::model::Model;
use sinew_core::skeleton_animation::SkeletonAnimation;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/motions/gltf")
        .join(name)
}

/// A fresh empty directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("sinew-gltf-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create temp dir");
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The angle between two rotations (rad).
fn angle(a: DQuat, b: DQuat) -> f64 {
    let d = a.conjugate() * b;
    2.0 * d.xyz().length().atan2(d.w.abs())
}

/// A motion of every free coordinate: sinusoids inside the ranges, each with its own phase and
/// frequency, over 1 s at 30 fps.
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
                let (mid, amp) = (0.5 * (lo + hi), 0.45 * (hi - lo));
                let f = 0.5 + 0.25 * (c % 5) as f64;
                q[c] = mid + amp * (std::f64::consts::TAU * f * t + 0.7 * c as f64).sin();
            }
            model.apply_couplers(&mut q);
            q
        })
        .collect();
    (times, frames)
}

/// Checks every body's imported world pose against the kinematics at every frame.
fn check_against_kinematics(model: &Model, anim: &SkeletonAnimation, times: &[f64], frames: &[Vec<f64>]) {
    assert!(anim.has_animation);
    assert_eq!(anim.clip.as_deref(), Some("motion"));
    assert_eq!(anim.times.len(), times.len());
    assert_eq!(anim.joints.len(), model.bodies.len());
    let joint: Vec<usize> = model
        .bodies
        .iter()
        .map(|b| {
            anim.joint_index(&b.name)
                .unwrap_or_else(|| panic!("no joint {}", b.name))
        })
        .collect();
    for (b, &j) in joint.iter().enumerate() {
        let parent = model.parent(b).map(|p| joint[p]);
        assert_eq!(anim.joints[j].parent, parent, "parent of {}", model.bodies[b].name);
    }
    let mut data = KinematicsData::new(model);
    let (mut worst_angle, mut worst_position) = (0.0f64, 0.0f64);
    for (r, q) in frames.iter().enumerate() {
        assert!((anim.times[r] - times[r]).abs() < 1e-6, "time {r}");
        update_kinematics(model, &mut data, q);
        for (b, &j) in joint.iter().enumerate() {
            let expected = DQuat::from_mat3(&data.body_pose[b].rotation);
            worst_angle = worst_angle.max(angle(anim.frames[r].rotation[j], expected));
            worst_position = worst_position.max((anim.frames[r].position[j] - data.body_pose[b].translation).length());
            assert!((anim.frames[r].scale[j] - DVec3::ONE).abs().max_element() < 1e-6);
        }
    }
    eprintln!(
        "{}: worst rotation error {worst_angle:.2e} rad, position {worst_position:.2e} m",
        anim.source
    );
    assert!(worst_angle < 1e-6, "rotation error {worst_angle} rad");
    assert!(worst_position < 1e-6, "position error {worst_position} m");
}

#[test]
fn default_model_motion_round_trips_through_gltf_and_glb() {
    let model = default_model();
    let (times, frames) = sinusoid_motion(&model);
    let dir = TempDir::new("roundtrip");
    for name in ["kick.gltf", "kick.glb"] {
        let path = dir.0.join(name);
        let summary = write_gltf(&path, &model, &times, &frames, &GltfExportOptions::default()).expect("export");
        assert_eq!(summary.frames, times.len());
        assert_eq!(summary.bodies, model.bodies.len());
        assert_eq!(summary.muscles, model.muscles.len());
        // The pelvis and the knees' moving tibiae (and what follows them) are translated.
        assert!(summary.animated_translations >= 3, "{summary:?}");
        let bytes = std::fs::read(&path).expect("read back");
        assert_eq!(bytes.len(), summary.bytes);
        assert_eq!(bytes.starts_with(b"glTF"), name.ends_with(".glb"));
        let anim = read_gltf(&path, &GltfImportOptions::default()).expect("import");
        check_against_kinematics(&model, &anim, &times, &frames);
        // The rest pose is the default pose.
        let data = KinematicsData::new(&model);
        for (b, body) in model.bodies.iter().enumerate() {
            let j = anim.joint_index(&body.name).expect("joint");
            assert!((anim.rest.position[j] - data.body_pose[b].translation).length() < 1e-6);
        }
    }
}

#[test]
fn exported_quaternions_are_unit_and_hemisphere_continuous() {
    let model = default_model();
    let (times, frames) = sinusoid_motion(&model);
    let (bytes, _) = gltf_bytes(
        &model,
        &times,
        &frames,
        &GltfExportOptions::default(),
        GltfContainer::Embedded,
    )
    .expect("export");
    let root: serde_json::Value = serde_json::from_slice(&bytes).expect("json");
    let uri = root["buffers"][0]["uri"].as_str().expect("data uri");
    let payload = uri.split_once("base64,").expect("base64").1;
    let bin = base64::engine::general_purpose::STANDARD
        .decode(payload)
        .expect("decode");
    let animation = &root["animations"][0];
    assert_eq!(animation["name"], "motion");
    let mut rotations = 0;
    for channel in animation["channels"].as_array().expect("channels") {
        let sampler = &animation["samplers"][channel["sampler"].as_u64().expect("sampler") as usize];
        assert_eq!(sampler["interpolation"], "LINEAR");
        let input = &root["accessors"][sampler["input"].as_u64().expect("input") as usize];
        assert!(
            input["min"].is_array() && input["max"].is_array(),
            "sampler input without bounds"
        );
        if channel["target"]["path"] != "rotation" {
            continue;
        }
        rotations += 1;
        let output = &root["accessors"][sampler["output"].as_u64().expect("output") as usize];
        let view = &root["bufferViews"][output["bufferView"].as_u64().expect("view") as usize];
        let offset = view["byteOffset"].as_u64().unwrap_or(0) as usize;
        let count = output["count"].as_u64().expect("count") as usize;
        let q: Vec<[f32; 4]> = (0..count)
            .map(|i| {
                let at = offset + 16 * i;
                let f = |k: usize| f32::from_le_bytes(bin[at + 4 * k..at + 4 * k + 4].try_into().expect("4 bytes"));
                [f(0), f(1), f(2), f(3)]
            })
            .collect();
        for (i, e) in q.iter().enumerate() {
            let n: f32 = e.iter().map(|v| v * v).sum::<f32>().sqrt();
            assert!((n - 1.0).abs() < 1e-6, "non-unit quaternion {e:?}");
            if i > 0 {
                let dot: f32 = e.iter().zip(&q[i - 1]).map(|(a, b)| a * b).sum();
                assert!(dot >= 0.0, "hemisphere flip at key {i}");
            }
        }
    }
    assert_eq!(rotations, model.bodies.len());
    // Vertex positions carry their bounds.
    for mesh in root["meshes"].as_array().expect("meshes") {
        let a = mesh["primitives"][0]["attributes"]["POSITION"]
            .as_u64()
            .expect("POSITION") as usize;
        assert!(root["accessors"][a]["min"].is_array() && root["accessors"][a]["max"].is_array());
    }
    assert_eq!(
        root["skins"][0]["joints"].as_array().map(Vec::len),
        Some(model.bodies.len())
    );
}

#[test]
fn export_rejects_bad_frames_with_a_message() {
    let model = default_model();
    let q = model.default_coordinates();
    let opts = GltfExportOptions::default();
    let e = |times: &[f64], frames: &[Vec<f64>]| {
        gltf_bytes(&model, times, frames, &opts, GltfContainer::Binary)
            .expect_err("must fail")
            .to_string()
    };
    assert!(e(&[], &[]).contains("at least one frame"));
    assert!(e(&[0.0, 1.0], std::slice::from_ref(&q)).contains("1 frames"));
    assert!(e(&[0.0, 0.0], &[q.clone(), q.clone()]).contains("does not increase"));
    assert!(e(&[-1.0], std::slice::from_ref(&q)).contains("not a non-negative"));
    assert!(e(&[0.0], &[vec![0.0; 3]]).contains("3 values"));
    let mut bad = q.clone();
    bad[0] = f64::NAN;
    assert!(e(&[0.0], &[bad]).contains("not finite"));
    let dir = TempDir::new("badext");
    let err = write_gltf(&dir.0.join("a.txt"), &model, &[0.0], std::slice::from_ref(&q), &opts).expect_err("extension");
    assert!(err.to_string().contains(".gltf or .glb"), "{err}");
    // Frames closer than f32 resolution merge into one.
    let (_, summary) = gltf_bytes(
        &model,
        &[1.0, 1.0 + 1e-9],
        &[q.clone(), q],
        &opts,
        GltfContainer::Binary,
    )
    .expect("export");
    assert_eq!(summary.frames, 1);
}

// ---------------------------------------------------------------------------------------------
// Fixtures

#[test]
fn cesium_man_has_unnamed_joints_under_a_matrix_node() {
    let anim = read_gltf(&fixture("CesiumMan.glb"), &GltfImportOptions::default()).expect("import");
    assert_eq!(anim.joints.len(), 19);
    assert!(
        anim.joints.iter().all(|j| j.name.starts_with("joint_")),
        "{:?}",
        anim.joints[0].name
    );
    assert_eq!(anim.joints.iter().filter(|j| j.parent.is_none()).count(), 1);
    assert!(anim.has_animation);
    assert_eq!(anim.times.len(), 49);
    assert!((anim.duration() - 2.0).abs() < 1e-5, "{}", anim.duration());
    // The Z-up → Y-up matrix above the skeleton counts: the figure stands along +Y.
    let top = anim.rest.position.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
    let bottom = anim.rest.position.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    let spread_z = anim.rest.position.iter().map(|p| p.z.abs()).fold(0.0, f64::max);
    assert!(
        top - bottom > 1.0 && spread_z < top - bottom,
        "height {} vs z {}",
        top - bottom,
        spread_z
    );
}

#[test]
fn rigged_figure_and_rigged_simple_import() {
    let figure = read_gltf(&fixture("RiggedFigure.glb"), &GltfImportOptions::default()).expect("figure");
    assert_eq!(figure.joints.len(), 19);
    assert!((figure.duration() - 1.25).abs() < 1e-5);
    let simple = read_gltf(&fixture("RiggedSimple.glb"), &GltfImportOptions::default()).expect("simple");
    assert_eq!(simple.joints.len(), 2);
    assert_eq!(simple.joints[1].parent, Some(0));
    // The clip starts at 0.042 s: times start at 0.
    assert_eq!(simple.times[0], 0.0);
    assert!(
        (simple.duration() - (2.083 - 0.042)).abs() < 1e-3,
        "{}",
        simple.duration()
    );
    assert!(
        simple.notes.iter().any(|n| n.contains("starts at")),
        "{:?}",
        simple.notes
    );
}

#[test]
fn simple_skin_reads_data_uris() {
    let anim = read_gltf(&fixture("SimpleSkin.gltf"), &GltfImportOptions::default()).expect("import");
    assert_eq!(anim.joints.len(), 2);
    assert_eq!(anim.times.len(), 12);
    assert!((anim.duration() - 5.5).abs() < 1e-6);
    // Joint 1 rotates about Z: its position stays, its rotation changes.
    let moved = anim
        .frames
        .iter()
        .map(|f| angle(f.rotation[1], anim.frames[0].rotation[1]))
        .fold(0.0, f64::max);
    assert!(moved > 0.1, "{moved}");
}

#[test]
fn fox_clips_are_chosen_by_name_or_index() {
    let path = fixture("Fox.glb");
    let first = read_gltf(&path, &GltfImportOptions::default()).expect("default clip");
    assert_eq!(first.joints.len(), 24);
    assert_eq!(first.clips, ["Survey", "Walk", "Run"]);
    assert_eq!(first.clip.as_deref(), Some("Survey"));
    assert!((first.duration() - 3.417).abs() < 1e-3, "{}", first.duration());
    let walk = read_gltf(
        &path,
        &GltfImportOptions {
            clip: Some(ClipChoice::Name("Walk".into())),
            fps: Some(60.0),
        },
    )
    .expect("walk");
    assert!((walk.duration() - 0.708).abs() < 1e-3);
    assert_eq!(walk.times.len(), 44, "{}", walk.times.len()); // 0, 1/60, …, 42/60, and the end.
    let run = read_gltf(
        &path,
        &GltfImportOptions {
            clip: Some(ClipChoice::Index(2)),
            fps: None,
        },
    )
    .expect("run");
    assert_eq!(run.clip.as_deref(), Some("Run"));
    let err = read_gltf(
        &path,
        &GltfImportOptions {
            clip: Some(ClipChoice::Name("Gallop".into())),
            fps: None,
        },
    )
    .expect_err("no such clip");
    let msg = err.to_string();
    assert!(msg.contains("Fox.glb") && msg.contains("\"Gallop\""), "{msg}");
    assert!(msg.contains("\"Survey\", \"Walk\", \"Run\""), "{msg}");
    let err = read_gltf(
        &path,
        &GltfImportOptions {
            clip: Some(ClipChoice::Index(3)),
            fps: None,
        },
    )
    .expect_err("no clip 3");
    assert!(err.to_string().contains("no clip 3"), "{err}");
}

#[test]
fn robot_expressive_merges_four_skins_and_ignores_morph_weights() {
    let path = fixture("RobotExpressive.glb");
    let anim = read_gltf(
        &path,
        &GltfImportOptions {
            clip: Some(ClipChoice::Name("Sitting".into())),
            fps: None,
        },
    )
    .expect("import");
    assert_eq!(anim.joints.len(), 43, "{}", anim.joints.len());
    assert_eq!(anim.clips.len(), 14);
    assert!((anim.duration() - 0.417).abs() < 1e-3);
    assert!(anim.joint_index("Hips").is_some() && anim.joint_index("FootL").is_some());
    assert!(anim.notes.iter().any(|n| n.contains("4 skins")), "{:?}", anim.notes);
    let names: std::collections::BTreeSet<&str> = anim.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names.len(), anim.joints.len(), "names are unique");
    // Every clip imports.
    for i in 0..anim.clips.len() {
        let clip = read_gltf(
            &path,
            &GltfImportOptions {
                clip: Some(ClipChoice::Index(i)),
                fps: Some(30.0),
            },
        )
        .unwrap_or_else(|e| panic!("clip {i}: {e}"));
        assert!(clip.has_animation, "clip {i}");
    }
}

#[test]
fn morph_cube_and_sparse_accessor_have_no_joint_animation() {
    let cube = read_gltf(&fixture("AnimatedMorphCube.glb"), &GltfImportOptions::default()).expect("cube");
    assert!(!cube.has_animation);
    assert_eq!(cube.frames.len(), 1);
    assert!(
        cube.notes.iter().any(|n| n.contains("morph-weight")),
        "{:?}",
        cube.notes
    );
    assert!(
        cube.notes.iter().any(|n| n.contains("animates no node")),
        "{:?}",
        cube.notes
    );
    let sparse = read_gltf(&fixture("SimpleSparseAccessor.gltf"), &GltfImportOptions::default()).expect("sparse");
    assert!(!sparse.has_animation);
    assert_eq!(sparse.clip, None);
    assert!(
        sparse.notes.iter().any(|n| n.contains("no animation")),
        "{:?}",
        sparse.notes
    );
}

#[test]
fn vrm_has_a_skeleton_but_no_animation() {
    let anim = read_gltf(
        &fixture("VRMC_materials_mtoon_UV_Animation_Test.vrm"),
        &GltfImportOptions::default(),
    )
    .expect("import");
    assert!(!anim.has_animation);
    assert_eq!(anim.joints.len(), 58);
    assert!(anim.joint_index("upper_leg.L").is_some());
    assert_eq!(anim.times, [0.0]);
    let height = anim.rest.position.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
    assert!(height > 1.3 && height < 1.7, "{height}");
    assert!(
        anim.notes.iter().any(|n| n.contains("no animation")),
        "{:?}",
        anim.notes
    );
}

// ---------------------------------------------------------------------------------------------
// Synthetic files

/// Little-endian bytes of f32 values.
fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// A glTF JSON document whose one buffer is `bin` as a data URI.
fn with_buffer(mut doc: serde_json::Value, bin: &[u8]) -> Vec<u8> {
    doc["asset"] = serde_json::json!({ "version": "2.0" });
    doc["buffers"] = serde_json::json!([{
        "byteLength": bin.len(),
        "uri": format!("data:application/octet-stream;base64,{}", base64::engine::general_purpose::STANDARD.encode(bin)),
    }]);
    serde_json::to_vec(&doc).expect("json")
}

/// Appends `bytes` (4-aligned) and returns a buffer view for them.
fn push_view(bin: &mut Vec<u8>, views: &mut Vec<serde_json::Value>, bytes: &[u8]) -> usize {
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    views.push(serde_json::json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len() }));
    bin.extend_from_slice(bytes);
    views.len() - 1
}

fn close(a: DVec3, b: DVec3) -> bool {
    (a - b).length() < 1e-6
}

#[test]
fn step_and_cubic_spline_samplers_match_hand_computed_values() {
    let mut bin = Vec::new();
    let mut views = Vec::new();
    let step_in = push_view(&mut bin, &mut views, &f32_bytes(&[1.0, 2.0, 3.0]));
    let step_out = push_view(&mut bin, &mut views, &f32_bytes(&[0., 0., 0., 1., 0., 0., 2., 0., 0.]));
    let cubic_in = push_view(&mut bin, &mut views, &f32_bytes(&[1.0, 3.0]));
    // In-tangent, value, out-tangent per key.
    let cubic_t = push_view(
        &mut bin,
        &mut views,
        &f32_bytes(&[0., 0., 0., 0., 1., 0., 1., 0., 0., 0., 0., 0., 2., 1., 0., 0., 0., 0.]),
    );
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let cubic_r = push_view(
        &mut bin,
        &mut views,
        &f32_bytes(&[
            0., 0., 0., 0., 0., 0., 0., 1., 0., 0., 0., 0., 0., 0., 0., 0., 0., 0., h, h, 0., 0., 0., 0.,
        ]),
    );
    let doc = serde_json::json!({
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [
            { "name": "root", "children": [1] },
            { "name": "child", "translation": [0.0, 1.0, 0.0] }
        ],
        "skins": [{ "joints": [0, 1] }],
        "bufferViews": views,
        "accessors": [
            { "bufferView": step_in, "componentType": 5126, "count": 3, "type": "SCALAR", "min": [1.0], "max": [3.0] },
            { "bufferView": step_out, "componentType": 5126, "count": 3, "type": "VEC3" },
            { "bufferView": cubic_in, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [1.0], "max": [3.0] },
            { "bufferView": cubic_t, "componentType": 5126, "count": 6, "type": "VEC3" },
            { "bufferView": cubic_r, "componentType": 5126, "count": 6, "type": "VEC4" }
        ],
        "animations": [{
            "name": "clip",
            "samplers": [
                { "input": 0, "output": 1, "interpolation": "STEP" },
                { "input": 2, "output": 3, "interpolation": "CUBICSPLINE" },
                { "input": 2, "output": 4, "interpolation": "CUBICSPLINE" }
            ],
            "channels": [
                { "sampler": 0, "target": { "node": 0, "path": "translation" } },
                { "sampler": 1, "target": { "node": 1, "path": "translation" } },
                { "sampler": 2, "target": { "node": 1, "path": "rotation" } }
            ]
        }]
    });
    let bytes = with_buffer(doc, &bin);
    let anim = parse_gltf(&bytes, "synthetic.gltf", None, &GltfImportOptions::default()).expect("parse");
    assert_eq!(anim.clip.as_deref(), Some("clip"));
    // The key times 1, 2, 3 s, shifted to start at 0.
    assert_eq!(anim.times, [0.0, 1.0, 2.0]);
    let child = anim.joint_index("child").expect("child");
    assert_eq!(anim.joints[child].parent, anim.joint_index("root"));
    // t = 1 s (clip time 1): the first keys.
    assert!(close(anim.frames[0].position[child], DVec3::new(0.0, 1.0, 0.0)));
    assert!(angle(anim.frames[0].rotation[child], DQuat::IDENTITY) < 1e-7);
    // Clip time 2 (s = 1/2 of the cubic's 2 s interval): STEP holds key 1, (1, 0, 0). The
    // Hermite translation is h00·v0 + h10·Δt·b0 + h01·v1 + h11·Δt·a1 with h = (1/2, 1/8, 1/2, −1/8):
    // x = 1/8·2·1 + 1/2·2 = 1.25, y = 1/2 + 1/2 = 1; the child's world position adds the root's.
    assert!(
        close(anim.frames[1].position[child], DVec3::new(2.25, 1.0, 0.0)),
        "{:?}",
        anim.frames[1].position
    );
    // Rotation: half of identity plus half of 90° about Z, normalized: 45° about Z.
    let expected = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_4);
    assert!(angle(anim.frames[1].rotation[child], expected) < 1e-6);
    // Clip time 3: the last keys.
    assert!(close(anim.frames[2].position[child], DVec3::new(4.0, 1.0, 0.0)));
    assert!(
        angle(
            anim.frames[2].rotation[child],
            DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2)
        ) < 1e-6
    );

    // At 4 fps: clip time 2.5 (s = 3/4): h = (0.15625, 0.046875, 0.84375, −0.140625), so
    // x = 0.046875·2 + 0.84375·2 = 1.78125; STEP still holds key 1 until 3 s.
    let fine = parse_gltf(
        &bytes,
        "synthetic.gltf",
        None,
        &GltfImportOptions {
            clip: None,
            fps: Some(4.0),
        },
    )
    .expect("parse at 4 fps");
    assert_eq!(fine.times.len(), 9);
    assert!((fine.times[6] - 1.5).abs() < 1e-12);
    assert!(close(fine.frames[6].position[child], DVec3::new(2.78125, 1.0, 0.0)));
    // Clip time 1.75: STEP is still at key 0.
    let root = fine.joint_index("root").expect("root");
    assert!(close(fine.frames[3].position[root], DVec3::ZERO));
    assert!(close(fine.frames[4].position[root], DVec3::new(1.0, 0.0, 0.0)));
}

#[test]
fn normalized_sparse_rotations_under_a_matrix_node_with_shared_skins_and_repeated_names() {
    let mut bin = Vec::new();
    let mut views = Vec::new();
    let input = push_view(&mut bin, &mut views, &f32_bytes(&[0.5, 1.5]));
    // Base: two identity quaternions as normalized i16; the sparse part replaces element 1.
    let base: Vec<u8> = [0i16, 0, 0, 32767, 0, 0, 0, 32767]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let base = push_view(&mut bin, &mut views, &base);
    let sparse_indices = push_view(&mut bin, &mut views, &1u16.to_le_bytes());
    let sparse_values: Vec<u8> = [0i16, 0, 23170, 23170].iter().flat_map(|v| v.to_le_bytes()).collect();
    let sparse_values = push_view(&mut bin, &mut views, &sparse_values);
    // Z-up to Y-up: −90° about X, column-major.
    let matrix = [
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    ];
    let doc = serde_json::json!({
        "nodes": [
            { "name": "armature", "matrix": matrix, "children": [1] },
            { "name": "bone", "translation": [0.0, 0.0, 1.0], "children": [2] },
            { "name": "bone", "translation": [0.0, 0.0, 1.0], "children": [3] },
            { "translation": [1.0, 0.0, 0.0] }
        ],
        "scenes": [{ "nodes": [0] }],
        "skins": [{ "joints": [1, 2] }, { "joints": [2, 3] }],
        "bufferViews": views,
        "accessors": [
            { "bufferView": input, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.5], "max": [1.5] },
            {
                "bufferView": base, "componentType": 5122, "normalized": true, "count": 2, "type": "VEC4",
                "sparse": {
                    "count": 1,
                    "indices": { "bufferView": sparse_indices, "componentType": 5123 },
                    "values": { "bufferView": sparse_values }
                }
            }
        ],
        "animations": [{
            "samplers": [{ "input": 0, "output": 1 }],
            "channels": [{ "sampler": 0, "target": { "node": 2, "path": "rotation" } }]
        }]
    });
    let bytes = with_buffer(doc, &bin);
    let anim = parse_gltf(
        &bytes,
        "synthetic.gltf",
        None,
        &GltfImportOptions {
            clip: Some(ClipChoice::Name("animation_0".into())),
            fps: Some(2.0),
        },
    )
    .expect("parse");
    let names: Vec<&str> = anim.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["bone", "bone#2", "joint_3"]);
    assert_eq!(
        anim.joints.iter().map(|j| j.parent).collect::<Vec<_>>(),
        [None, Some(0), Some(1)]
    );
    assert!(anim.notes.iter().any(|n| n.contains("2 skins")), "{:?}", anim.notes);
    // The matrix ancestor turns the Z-up chain upright.
    assert!(close(anim.rest.position[0], DVec3::new(0.0, 1.0, 0.0)));
    assert!(close(anim.rest.position[1], DVec3::new(0.0, 2.0, 0.0)));
    assert!(close(anim.rest.position[2], DVec3::new(1.0, 2.0, 0.0)));
    // The root joint's rest transform includes the matrix node.
    assert!(
        angle(
            anim.joints[0].rest_rotation,
            DQuat::from_rotation_x(-std::f64::consts::FRAC_PI_2)
        ) < 1e-7
    );
    assert!(close(anim.joints[0].rest_translation, DVec3::new(0.0, 1.0, 0.0)));
    // Clip times 0.5, 1.0, 1.5 → 0, 0.5, 1.
    assert_eq!(anim.times, [0.0, 0.5, 1.0]);
    // Halfway, slerp gives 45° about the bone's Z (Z-up), so the tip at local (1, 0, 0) is at
    // Rx(−90°)·(cos 45°, sin 45°, 0) = (cos 45°, 0, −sin 45°) from the bone.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    assert!(
        close(anim.frames[1].position[2], DVec3::new(h, 2.0, -h)),
        "{:?}",
        anim.frames[1].position[2]
    );
    let expected =
        DQuat::from_rotation_x(-std::f64::consts::FRAC_PI_2) * DQuat::from_rotation_z(std::f64::consts::FRAC_PI_4);
    assert!(angle(anim.frames[1].rotation[1], expected) < 1e-6);
    // The end: 90° (the normalized 23170/32767 components are equal, so exactly 90°).
    assert!(
        close(anim.frames[2].position[2], DVec3::new(0.0, 2.0, -1.0)),
        "{:?}",
        anim.frames[2].position[2]
    );
    // Before the clip's first key, the first value holds: time 0 is the first key itself.
    assert!(close(anim.frames[0].position[2], DVec3::new(1.0, 2.0, 0.0)));
}

/// Parses `bytes` and returns the error message (the parse must fail).
fn parse_error(bytes: &[u8]) -> String {
    match parse_gltf(bytes, "bad.gltf", None, &GltfImportOptions::default()) {
        Ok(_) => panic!("{} parsed", String::from_utf8_lossy(bytes)),
        Err(e) => {
            let m = e.to_string();
            assert!(m.starts_with("bad.gltf: "), "{m}");
            m
        }
    }
}

#[test]
fn malformed_files_are_errors_that_say_what_is_wrong() {
    assert!(parse_error(b"").contains("invalid glTF JSON"));
    assert!(parse_error(b"not json").contains("invalid glTF JSON"));
    assert!(parse_error(b"glTF\x01\0\0\0\x0c\0\0\0").contains("GLB version 1"));
    assert!(parse_error(b"glTF\x02\0\0\0\xff\xff\0\0").contains("truncated"));
    assert!(parse_error(b"glTF\x02\0").contains("truncated"));
    assert!(parse_error(b"glTF\x02\0\0\0\x0c\0\0\0").contains("no JSON chunk"));
    assert!(parse_error(b"glTF\x02\0\0\0\x18\0\0\0\x40\0\0\0JSON{}  ").contains("runs past the end"));
    let doc = |v: serde_json::Value| serde_json::to_vec(&v).expect("json");
    assert!(parse_error(&doc(serde_json::json!({ "asset": { "version": "2.0" } }))).contains("no nodes"));
    let m = parse_error(&doc(serde_json::json!({
        "asset": { "version": "2.0" },
        "nodes": [{ "children": [1] }, { "children": [0] }]
    })));
    assert!(m.contains("cycle"), "{m}");
    let m = parse_error(&doc(serde_json::json!({
        "asset": { "version": "2.0" },
        "nodes": [{ "children": [2] }, { "children": [2] }, {}]
    })));
    assert!(m.contains("two parents"), "{m}");
    let m = parse_error(&doc(serde_json::json!({
        "asset": { "version": "2.0" },
        "nodes": [{ "children": [7] }]
    })));
    assert!(m.contains("invalid glTF"), "{m}");
    // gltf-json 1.4's validation would index this accessor out of bounds (found by mutation).
    let m = parse_error(&doc(serde_json::json!({
        "asset": { "version": "2.0" },
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 5 } }] }]
    })));
    assert!(m.contains("POSITION: accessor 5 does not exist"), "{m}");
    let m = parse_error(&doc(serde_json::json!({
        "asset": { "version": "2.0" },
        "nodes": [{ "rotation": [0.0, 0.0, 0.0, 0.0] }]
    })));
    assert!(m.contains("not a quaternion"), "{m}");
    // Required extensions: compressed buffer views are refused, others noted.
    let m = parse_error(&doc(serde_json::json!({
        "asset": { "version": "2.0" },
        "extensionsUsed": ["EXT_meshopt_compression"],
        "extensionsRequired": ["EXT_meshopt_compression"],
        "nodes": [{}]
    })));
    assert!(m.contains("EXT_meshopt_compression") && m.contains("compressed"), "{m}");
    let ok = parse_gltf(
        &doc(serde_json::json!({
            "asset": { "version": "2.0" },
            "extensionsUsed": ["KHR_draco_mesh_compression"],
            "extensionsRequired": ["KHR_draco_mesh_compression"],
            "nodes": [{ "name": "only" }]
        })),
        "draco.gltf",
        None,
        &GltfImportOptions::default(),
    )
    .expect("a mesh-only extension does not stop the skeleton");
    assert_eq!(ok.joints[0].name, "only");
    assert!(
        ok.notes.iter().any(|n| n.contains("KHR_draco_mesh_compression")),
        "{:?}",
        ok.notes
    );
    // Data outside its buffer, a sidecar buffer without a directory, a missing sidecar file.
    let animated = |buffer: serde_json::Value, view_length: u64| {
        doc(serde_json::json!({
            "asset": { "version": "2.0" },
            "nodes": [{}],
            "buffers": [buffer],
            "bufferViews": [{ "buffer": 0, "byteLength": view_length }],
            "accessors": [
                { "bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [1.0] },
                { "bufferView": 0, "componentType": 5126, "count": 2, "type": "VEC3" }
            ],
            "animations": [{
                "samplers": [{ "input": 0, "output": 1 }],
                "channels": [{ "sampler": 0, "target": { "node": 0, "path": "translation" } }]
            }]
        }))
    };
    let m = parse_error(&animated(
        serde_json::json!({ "byteLength": 8, "uri": "data:application/octet-stream;base64,AAAAAAAAgD8=" }),
        16,
    ));
    assert!(m.contains("lies outside buffer"), "{m}");
    let m = parse_error(&animated(
        serde_json::json!({ "byteLength": 8, "uri": "data:application/octet-stream;base64,AAAAAAAAgD8=" }),
        8,
    ));
    assert!(m.contains("do not fit"), "{m}");
    let m = parse_error(&animated(
        serde_json::json!({ "byteLength": 8, "uri": "data:application/octet-stream;base64,!!" }),
        8,
    ));
    assert!(m.contains("base64"), "{m}");
    let m = parse_error(&animated(
        serde_json::json!({ "byteLength": 8, "uri": "motion.bin" }),
        8,
    ));
    assert!(m.contains("no directory"), "{m}");
    let dir = TempDir::new("sidecar");
    let path = dir.0.join("a.gltf");
    std::fs::write(
        &path,
        animated(serde_json::json!({ "byteLength": 8, "uri": "missing%20file.bin" }), 8),
    )
    .expect("write");
    let m = read_gltf(&path, &GltfImportOptions::default())
        .expect_err("missing")
        .to_string();
    assert!(m.contains("a.gltf") && m.contains("missing file.bin"), "{m}");
    // Times that decrease, and a sidecar that exists.
    std::fs::write(dir.0.join("t.bin"), f32_bytes(&[1.0, 0.0])).expect("bin");
    std::fs::write(
        &path,
        animated(serde_json::json!({ "byteLength": 8, "uri": "t.bin" }), 8),
    )
    .expect("write");
    let m = read_gltf(&path, &GltfImportOptions::default())
        .expect_err("decreasing")
        .to_string();
    assert!(m.contains("decrease"), "{m}");
    assert!(read_gltf(&dir.0.join("none.glb"), &GltfImportOptions::default()).is_err());
}

/// A small deterministic generator (xorshift) for the mutation test.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

#[test]
fn truncated_and_mutated_fixtures_never_panic() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let dir = fixture("");
    for name in [
        "RiggedSimple.glb",
        "SimpleSkin.gltf",
        "AnimatedMorphCube.glb",
        "SimpleSparseAccessor.gltf",
    ] {
        let bytes = std::fs::read(fixture(name)).expect("fixture");
        let step = (bytes.len() / 150).max(1);
        for cut in (0..bytes.len()).step_by(step) {
            let _ = parse_gltf(&bytes[..cut], name, Some(&dir), &GltfImportOptions::default());
        }
        for _ in 0..300 {
            let mut m = bytes.clone();
            for _ in 0..1 + rng.next() % 4 {
                let at = (rng.next() % m.len() as u64) as usize;
                m[at] = rng.next() as u8;
            }
            let _ = parse_gltf(
                &m,
                name,
                Some(&dir),
                &GltfImportOptions {
                    clip: None,
                    fps: Some(30.0),
                },
            );
        }
    }
}
