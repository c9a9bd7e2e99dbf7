//! `sinew import` of skeleton motions end to end: the CMU walk (BVH) as a project with keyframes,
//! a least-squares spline and a dense reference trajectory; the kick exported to `.glb` and
//! imported back DOF for DOF; the quadruped Fox and the animation-less VRM refused with their
//! reasons; unknown clips, mapping files and misplaced options as one-line errors. Fixtures:
//! `tests/data/motions/` (origins in `tests/data/motions/README.md`).

mod common;
use common::{s, scratch, sinew};

use std::path::Path;

use sinew_optim::motion_io::sample_coordinates;
use sinew_optim::project::Project;

const KICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/motions/kick.sinew.json");

fn fixture(rel: &str) -> String {
    format!("{}/../../tests/data/motions/{rel}", env!("CARGO_MANIFEST_DIR"))
}

/// Asserts a failure whose last stderr line is the `error:` line containing every `want`; notes
/// may come before it.
fn assert_error(args: &[&str], want: &[&str]) {
    let (code, _, err) = sinew(args);
    assert_eq!(code, Some(1), "{args:?}: {err}");
    let last = err.lines().last().unwrap_or("");
    assert!(last.starts_with("error: "), "{err}");
    assert_eq!(err.matches("error:").count(), 1, "{err}");
    for w in want {
        assert!(last.contains(w), "{args:?}: want {w:?} in {last}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn help_lists_the_skeleton_options() {
    let (code, out, _) = sinew(&["import", "--help"]);
    assert_eq!(code, Some(0));
    for opt in [
        "--clip",
        "--map",
        "--scale",
        "--up",
        ".bvh",
        "mixamo",
        "cmu-3dsmax",
        "sinew",
        "--at-rest",
    ] {
        assert!(out.contains(opt), "{opt}: {out}");
    }
}

#[test]
fn a_capture_imported_at_rest_is_fitted_at_rest_and_says_so() {
    let dir = scratch("skeleton_import_at_rest");
    let (rested, free) = (dir.join("rested.sinew.json"), dir.join("free.sinew.json"));
    let walk = fixture("bvh/cmu_12_01_walk.bvh");
    for (out, rest) in [(&rested, "both"), (&free, "none")] {
        let (code, _, err) = sinew(&[
            "import",
            &walk,
            "--control-points",
            "20",
            "--at-rest",
            rest,
            "--out",
            s(out),
        ]);
        assert_eq!(code, Some(0), "{err}");
    }
    let rested = Project::load(&rested).unwrap();
    let free = Project::load(&free).unwrap();
    assert!(rested.at_rest.start && rested.at_rest.end);
    assert!(free.at_rest.is_free());
    let (r, f) = (rested.motion().unwrap(), free.motion().unwrap());
    assert!(rested.at_rest.holds(&r, 0.0), "both ends at rest exactly");
    assert!(
        !rested.at_rest.holds(&f, 1e-6),
        "the free fit moves at the ends (the walk does)"
    );
    // The capture itself (the closeness objective's θ_u) is kept as it is: only the spline
    // fitted to it is at rest.
    assert_eq!(rested.reference, free.reference);
    assert_eq!(rested.keyframes, free.keyframes);
}

#[test]
fn cmu_walk_imports_with_keyframes_a_spline_and_a_reference() {
    let dir = scratch("skeleton_import_walk");
    let out = dir.join("walk.sinew.json");
    let (code, _, err) = sinew(&[
        "import",
        &fixture("bvh/cmu_12_01_walk.bvh"),
        "--keyframes",
        "4",
        "--control-points",
        "40",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, Some(0), "{err}");
    for want in ["by the cmu table", "CMU units", "fitted 523 frames", "T-pose"] {
        assert!(err.contains(want), "{want}: {err}");
    }
    let (project, model) = Project::load_with_model(&out).expect("load");
    assert_eq!(project.dofs.len(), model.independent_coordinates().len());
    assert_eq!(project.keyframes.len(), 4);
    assert_eq!(project.spline.control_points, 40);
    assert!(
        (project.spline.t_f - 522.0 * 0.0083333).abs() < 1e-9,
        "{}",
        project.spline.t_f
    );
    let reference = project.reference.as_ref().expect("reference");
    assert_eq!(reference.times.len(), 523);
    assert_eq!(reference.values.0.len(), project.dofs.len());
    let knee = reference.values.get("knee_angle_r").expect("knee");
    let most = -knee.iter().copied().fold(f64::INFINITY, f64::min).to_degrees();
    assert!((55.0..85.0).contains(&most), "knee flexion up to {most}°");
    // The keyframes are the fitted frames at u = 0, 1/3, 2/3, 1 (the ends exactly).
    let first = project.keyframes[0].values.get("knee_angle_r").unwrap();
    let last = project.keyframes[3].values.get("knee_angle_r").unwrap();
    assert_eq!(*first, knee[0]);
    assert_eq!(*last, knee[522]);
    // The spline follows the capture: 40 control points over 4.35 s keep the knee, which swings
    // at up to 400°/s, within 10° of every frame (8.2° measured).
    let (times, frames) = sample_coordinates(&project, &model, 120.0).expect("sample");
    let c = model.coordinate_index("knee_angle_r").unwrap();
    let mut worst: f64 = 0.0;
    for (t, q) in times.iter().zip(&frames) {
        let i = ((t / 0.0083333).round() as usize).min(522);
        worst = worst.max((q[c] - knee[i]).abs());
    }
    assert!(
        worst.to_degrees() < 10.0,
        "spline vs frames at the knee: {}°",
        worst.to_degrees()
    );
}

#[test]
fn the_kick_exported_to_glb_imports_back_dof_for_dof() {
    let dir = scratch("skeleton_import_roundtrip");
    let glb = dir.join("kick.glb");
    let (code, _, err) = sinew(&["export", KICK, "--out", s(&glb), "--fps", "60"]);
    assert_eq!(code, Some(0), "{err}");
    let kick = Project::load(Path::new(KICK)).expect("kick");
    let model = sinew_core::default_model::default_model();
    let (times, frames) = sample_coordinates(&kick, &model, 60.0).expect("sample");
    for map in ["auto", "sinew"] {
        let out = dir.join(format!("back_{map}.sinew.json"));
        let (code, _, err) = sinew(&["import", s(&glb), "--map", map, "--out", s(&out)]);
        assert_eq!(code, Some(0), "{err}");
        assert!(err.contains("by the sinew table"), "{err}");
        let back = Project::load(&out).expect("load");
        let reference = back.reference.as_ref().expect("reference");
        assert_eq!(reference.times.len(), times.len());
        let mut worst: f64 = 0.0;
        for (d, name) in back.dofs.iter().enumerate() {
            let c = model.coordinate_index(name).unwrap();
            let values = &reference.values.0[d].1;
            for (r, q) in frames.iter().enumerate() {
                worst = worst.max((values[r] - q[c]).abs());
            }
        }
        eprintln!("kick → glb → import ({map}): largest DOF error {worst:.2e} (rad or m)");
        assert!(worst < 1e-4, "{worst}");
        assert!((back.spline.t_f - kick.spline.t_f).abs() < 1e-6);
    }
}

#[test]
fn non_humanoid_and_animation_less_files_are_refused_with_their_reason() {
    let dir = scratch("skeleton_import_refused");
    let out = dir.join("x.sinew.json");
    assert_error(
        &["import", &fixture("gltf/Fox.glb"), "--out", s(&out)],
        &["Fox.glb", "found no humanoid skeleton"],
    );
    assert_error(
        &[
            "import",
            &fixture("gltf/VRMC_materials_mtoon_UV_Animation_Test.vrm"),
            "--out",
            s(&out),
        ],
        &["vrm table", "upper_leg.L", "no animation"],
    );
    assert_error(
        &[
            "import",
            &fixture("bvh/odd/pybvh_standard_skeleton_1frame.bvh"),
            "--out",
            s(&out),
        ],
        &["1 frame", "at least 2"],
    );
    assert!(!out.exists());
}

#[test]
fn bad_clips_maps_and_options_are_one_line_errors() {
    let dir = scratch("skeleton_import_bad");
    let out = dir.join("x.sinew.json");
    let walk = fixture("bvh/cmu_12_01_walk.bvh");
    assert_error(
        &[
            "import",
            &fixture("gltf/RobotExpressive.glb"),
            "--clip",
            "Nope",
            "--out",
            s(&out),
        ],
        &["no clip is named \"Nope\"", "\"Walking\"", "\"Sitting\""],
    );
    assert_error(
        &["import", &walk, "--clip", "Nope", "--out", s(&out)],
        &["one clip, \"motion\""],
    );
    assert_error(
        &["import", &walk, "--map", "nope", "--out", s(&out)],
        &["--map", "neither a mapping file nor a built-in table"],
    );
    assert_error(
        &["import", &walk, "--map", "cmu-3dsmax", "--out", s(&out)],
        &["cmu-3dsmax table does not fit", "RightHip"],
    );
    assert_error(&["import", &walk, "--scale", "0", "--out", s(&out)], &["--scale 0"]);
    let map = dir.join("walk.map.json");
    std::fs::write(
        &map,
        "{\n  \"pelvis\": \"Hips\",\n  \"femur_r\": \"RightUpLegg\",\n  \"tibia_r\": \"RightLeg\"\n}\n",
    )
    .unwrap();
    assert_error(
        &["import", &walk, "--map", s(&map), "--out", s(&out)],
        &["walk.map.json:3: field `femur_r`", "no joint \"RightUpLegg\""],
    );
    let mot = dir.join("a.mot");
    std::fs::write(&mot, "a\nendheader\ntime\tknee_angle_r\n0\t0\n1\t0.1\n").unwrap();
    assert_error(
        &["import", s(&mot), "--map", "cmu", "--out", s(&out)],
        &["are for skeleton files"],
    );
    assert!(!out.exists());
}

#[test]
fn a_mapping_file_with_its_own_scale_and_up_axis_is_used() {
    let dir = scratch("skeleton_import_mapfile");
    let map = dir.join("cmu.map.json");
    std::fs::write(
        &map,
        r#"{"pelvis": "Hips", "femur_r": "RightUpLeg", "tibia_r": "RightLeg", "foot_r": "RightFoot",
            "femur_l": "LeftUpLeg", "tibia_l": "LeftLeg", "foot_l": "LeftFoot", "chest": "Spine1",
            "head": "Head", "scale": 0.056444, "up": "y"}"#,
    )
    .unwrap();
    let out = dir.join("walk.sinew.json");
    let (code, _, err) = sinew(&[
        "import",
        &fixture("bvh/cmu_12_01_walk.bvh"),
        "--map",
        s(&map),
        "--out",
        s(&out),
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("scale 0.056444;"), "{err}");
    assert!(err.contains("not mapped: upper_arm_r"), "{err}");
    let project = Project::load(&out).expect("load");
    assert!(project.description.contains("cmu.map.json"), "{}", project.description);
}

#[test]
fn stance_auto_reads_the_walk_s_steps_and_plants_flat_footprints() {
    let dir = scratch("skeleton_import_stance");
    let out = dir.join("stride.sinew.json");
    let (code, _, err) = sinew(&[
        "import",
        &fixture("bvh/cmu_12_01_walk.bvh"),
        "--stance",
        "auto",
        "--from",
        "0.95",
        "--to",
        "2.2",
        "--control-points",
        "16",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("frames from 0.9583 s to 2.2000 s kept: 150"), "{err}");
    let (project, model) = Project::load_with_model(&out).expect("load");
    assert!(
        (project.spline.t_f - 149.0 * 0.0083333).abs() < 1e-9,
        "{}",
        project.spline.t_f
    );
    // Left stance, double support, right stance: one step.
    let stances: Vec<String> = project
        .contact
        .phases
        .iter()
        .map(|p| format!("{:?}", p.stance))
        .collect();
    assert_eq!(stances, ["Left", "Both", "Right"], "{:?}", project.contact);
    let double = &project.contact.phases[1];
    let seconds = (double.end - double.start) * project.spline.t_f;
    assert!((0.05..0.2).contains(&seconds), "double support {seconds} s");
    // One flat footprint per phase and foot; the left foot's is the same in both its phases.
    let planted = project.planted.as_ref().expect("planted");
    assert_eq!(planted.len(), 3);
    assert_eq!(planted[0].left, planted[1].left);
    assert_eq!(planted[1].right, planted[2].right);
    assert!(
        planted
            .iter()
            .flat_map(|p| p.left.iter().chain(&p.right))
            .all(|v| v[1] == 0.0)
    );
    let sole = model
        .soles
        .iter()
        .find(|s| model.bodies[s.body].name == "foot_l")
        .unwrap();
    assert_eq!(planted[0].left.len(), sole.polygon.len());
    // Coordinate tables have no frames to read stances off, and a range must be one.
    let mot = dir.join("a.mot");
    std::fs::write(&mot, "a\nendheader\ntime\tknee_angle_r\n0\t0\n1\t0.1\n").unwrap();
    assert_error(
        &["import", s(&mot), "--stance", "auto", "--out", s(&out)],
        &["--stance auto is for skeleton files"],
    );
    assert_error(
        &[
            "import",
            &fixture("bvh/cmu_12_01_walk.bvh"),
            "--from",
            "2",
            "--to",
            "1",
            "--out",
            s(&dir.join("x.json")),
        ],
        &["not a time range"],
    );
}
