//! `sinew export` to glTF end to end: the kick as `.glb` and `.gltf`, read back with the glTF
//! importer, every body's world pose against the kinematics of the sampled motion.

mod common;
use common::{scratch, sinew_code as sinew};

use std::path::Path;

use glam::DQuat;
use sinew_core::gltf_import::{GltfImportOptions, read_gltf};
use sinew_core::kinematics::{KinematicsData, update_kinematics};
use sinew_optim::motion_io::sample_coordinates;
use sinew_optim::project::Project;

const KICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/motions/kick.sinew.json");

#[test]
fn kick_exports_to_gltf_and_glb_and_reads_back() {
    let dir = scratch("gltf_export_cli");
    let (project, model) = Project::load_with_model(Path::new(KICK)).expect("kick");
    for (name, fps, frames_expected) in [("kick.glb", "60", 61), ("kick.gltf", "30", 31)] {
        let out = dir.join(name);
        let out_s = out.to_str().expect("utf-8 path");
        let (code, err) = sinew(&["export", KICK, "--out", out_s, "--fps", fps]);
        assert_eq!(code, Some(0), "{err}");
        assert!(err.contains(&format!("{frames_expected} frames")), "{err}");
        assert!(err.contains("86 muscles"), "{err}");
        let anim = read_gltf(&out, &GltfImportOptions::default()).expect("import");
        assert_eq!(anim.times.len(), frames_expected);
        let (times, frames) = sample_coordinates(&project, &model, fps.parse().expect("fps")).expect("sample");
        assert_eq!(times.len(), frames_expected);
        let mut data = KinematicsData::new(&model);
        for (r, q) in frames.iter().enumerate() {
            assert!((anim.times[r] - times[r]).abs() < 1e-6);
            update_kinematics(&model, &mut data, q);
            for (b, body) in model.bodies.iter().enumerate() {
                let j = anim.joint_index(&body.name).expect("joint");
                let d = anim.frames[r].rotation[j].conjugate() * DQuat::from_mat3(&data.body_pose[b].rotation);
                let angle = 2.0 * d.xyz().length().atan2(d.w.abs());
                assert!(angle < 1e-6, "{name} frame {r} {}: {angle} rad", body.name);
                let dp = (anim.frames[r].position[j] - data.body_pose[b].translation).length();
                assert!(dp < 1e-6, "{name} frame {r} {}: {dp} m", body.name);
            }
        }
    }
    // Skeleton and animation only.
    let bare = dir.join("bare.glb");
    let (code, err) = sinew(&[
        "export",
        KICK,
        "--out",
        bare.to_str().expect("path"),
        "--no-body",
        "--no-muscles",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("0 muscles"), "{err}");
    let full = std::fs::metadata(dir.join("kick.glb")).expect("glb").len();
    assert!(std::fs::metadata(&bare).expect("bare").len() < full);
}
