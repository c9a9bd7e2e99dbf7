//! BVH files as a [`SkeletonAnimation`], the representation glTF imports share. Fixtures:
//! `tests/data/motions/bvh/` (origins in `tests/data/motions/README.md`).

use std::path::{Path, PathBuf};

use glam::DVec3;
use sinew_core::bvh::{BvhOptions, read_bvh};
use sinew_core::skeleton_animation::{SkeletonAnimation, SkeletonFormat};

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/motions/bvh")
        .join(rel)
}

#[test]
fn cmu_walk_converts_with_end_sites_and_without_the_t_pose() {
    let path = fixture("cmu_12_01_walk.bvh");
    let bvh = read_bvh(&path, BvhOptions { drop_tpose: true }).expect("read");
    let anim = SkeletonAnimation::from_bvh(&bvh, "cmu_12_01_walk.bvh").expect("convert");
    assert_eq!(anim.format, SkeletonFormat::Bvh);
    assert_eq!(anim.joints.len(), 31 + 7);
    assert_eq!(anim.joints.iter().filter(|j| j.end_site).count(), 7);
    assert_eq!(anim.frames.len(), 523);
    assert_eq!(anim.times.len(), 523);
    assert!((anim.times[1] - 0.0083333).abs() < 1e-12);
    assert!(anim.notes.iter().any(|n| n.contains("T-pose")));
    for (j, joint) in anim.joints.iter().enumerate() {
        assert!(joint.parent.is_none_or(|p| p < j), "{} before its parent", joint.name);
    }
    // The same world poses as the BVH forward kinematics.
    for f in [0, 100, 522] {
        let pose = bvh.pose(f).expect("pose");
        for (j, p) in pose.position.iter().enumerate() {
            assert!((anim.frames[f].position[j] - DVec3::from_array(*p)).length() < 1e-9);
            let r = anim.frames[f].rotation_matrix(j).expect("rotation");
            for (row, m_row) in pose.rotation[j].iter().enumerate() {
                for (col, &m) in m_row.iter().enumerate() {
                    assert!((r.col(col)[row] - m).abs() < 1e-9);
                }
            }
        }
        for (k, end) in pose.end_site.iter().flatten().enumerate() {
            assert!((anim.frames[f].position[31 + k] - DVec3::from_array(*end)).length() < 1e-9);
        }
    }
    // At rest the root sits at its OFFSET, which is 0 in this file.
    let hips = anim.joint_index("Hips").expect("Hips");
    assert!(anim.rest.position[hips].length() < 1e-12);
}

#[test]
fn a_leaf_joint_without_end_site_and_a_one_frame_skeleton_convert() {
    let bvh = read_bvh(&fixture("odd/fairmotion_sinusoidal.bvh"), BvhOptions::default()).expect("read");
    let anim = SkeletonAnimation::from_bvh(&bvh, "sinusoidal").expect("convert");
    assert!(anim.joint_index("child3").is_some());
    assert_eq!(anim.frames.len(), 120);
    let one = read_bvh(
        &fixture("odd/pybvh_standard_skeleton_1frame.bvh"),
        BvhOptions::default(),
    )
    .expect("read");
    let anim = SkeletonAnimation::from_bvh(&one, "standard").expect("convert");
    assert_eq!(anim.frames.len(), 1);
    assert!(anim.has_animation);
    assert_eq!(anim.frames[0], anim.rest);
}
