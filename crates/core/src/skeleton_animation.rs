//! One representation of an imported skeleton's motion, whatever the file format: named joints in
//! a tree, their rest transforms, and per frame every joint's pose in the file's world frame.
//!
//! glTF ([`crate::gltf_import`]) and BVH ([`SkeletonAnimation::from_bvh`]) both produce a
//! [`SkeletonAnimation`], so that mapping a captured skeleton onto the model is written once. It
//! is plain data and independent of the [`crate::Model`]: joints keep the file's names, units
//! (glTF says metres, but Fox is in centimetres; BVH has no unit) and up axis (glTF is Y-up; BVH
//! files are often Y-up, some Z-up).
//!
//! Conventions: quaternions are glam's `DQuat` (unit, `x, y, z, w`), rotations act on column
//! vectors, and a joint's world transform maps joint-local points to world points:
//! `p_world = position + rotation · (scale ⊙ p_local)`. Joints are ordered so that every parent
//! comes before its children.

use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::bvh::{Bvh, Mat3};

/// The kind of file a skeleton came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkeletonFormat {
    /// glTF 2.0 (`.gltf`, `.glb`, and VRM, which is a GLB).
    Gltf,
    /// Biovision Hierarchy (`.bvh`).
    Bvh,
}

/// One joint of the skeleton.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkeletonJoint {
    /// Unique name: the file's name, `joint_<node index>` for an unnamed glTF node, with `#2`,
    /// `#3`, … appended to the second and later joints of a name that occurs more than once.
    pub name: String,
    /// Index of the parent joint (always an earlier joint); `None` for a root.
    pub parent: Option<usize>,
    /// Rest translation relative to the parent joint (to the world for a root).
    pub rest_translation: DVec3,
    /// Rest rotation relative to the parent joint (to the world for a root).
    pub rest_rotation: DQuat,
    /// Rest scale relative to the parent joint (1 for BVH). Where a non-uniform scale sits above
    /// a rotated joint, the relative transform has shear, and these three are its nearest
    /// translation-rotation-scale; [`SkeletonAnimation::rest`] has the exact world poses.
    pub rest_scale: DVec3,
    /// Where the joint is in the file: the glTF node index or the BVH joint index.
    pub source_index: usize,
    /// True for a BVH `End Site` (named `<joint>_end`), which has no channels: its pose is its
    /// parent's rotation at the end-site offset.
    pub end_site: bool,
}

/// Every joint's world pose at one instant, indexed like [`SkeletonAnimation::joints`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SkeletonFrame {
    /// World rotation of each joint.
    pub rotation: Vec<DQuat>,
    /// World position of each joint's origin.
    pub position: Vec<DVec3>,
    /// World scale of each joint (1 for BVH; negative on one axis for a mirroring transform).
    pub scale: Vec<DVec3>,
}

impl SkeletonFrame {
    /// A frame for `joints` joints, every pose the identity.
    pub fn identity(joints: usize) -> Self {
        Self {
            rotation: vec![DQuat::IDENTITY; joints],
            position: vec![DVec3::ZERO; joints],
            scale: vec![DVec3::ONE; joints],
        }
    }

    /// The world rotation of joint `j` as a matrix.
    pub fn rotation_matrix(&self, j: usize) -> Option<DMat3> {
        self.rotation.get(j).map(|&q| DMat3::from_quat(q))
    }
}

/// A skeleton and its motion, sampled at [`SkeletonAnimation::times`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkeletonAnimation {
    /// The file (or the name given to the parser) it came from.
    pub source: String,
    /// The file's format.
    pub format: SkeletonFormat,
    /// The joints, parents before children.
    pub joints: Vec<SkeletonJoint>,
    /// World poses at rest: glTF nodes with their own transforms and no animation; BVH joints at
    /// their offsets with every channel zero.
    pub rest: SkeletonFrame,
    /// Names of every clip in the file, in file order (glTF animations without a name are
    /// called `animation_<index>`; a BVH file has one clip, `motion`).
    pub clips: Vec<String>,
    /// The clip that was sampled, `None` when the file has no animation.
    pub clip: Option<String>,
    /// False when the file has no animation of its joints: then there is one frame, the rest pose,
    /// at time 0.
    pub has_animation: bool,
    /// Sample times in seconds, increasing; 0 is the clip's first key.
    pub times: Vec<f64>,
    /// One frame per time.
    pub frames: Vec<SkeletonFrame>,
    /// What the reader noticed and the user should know (ignored channels, no animation, …).
    pub notes: Vec<String>,
}

impl SkeletonAnimation {
    /// Index of the joint named `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Time from the first to the last frame (s).
    pub fn duration(&self) -> f64 {
        match (self.times.first(), self.times.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// The skeleton and motion of a parsed BVH file: one joint per `ROOT`/`JOINT` (same order and
    /// indices), then one `<joint>_end` joint per `End Site`; a frame per motion line, frame `i`
    /// at `i · frame_time`. A file with no frames gives the rest pose at time 0 with
    /// `has_animation` false. `source` names the file in the result. Fails only when a frame is
    /// shorter than the skeleton's channels (never for a file [`crate::bvh::parse_bvh`] accepted).
    pub fn from_bvh(bvh: &Bvh, source: &str) -> Result<SkeletonAnimation, String> {
        let skeleton = &bvh.skeleton;
        let n = skeleton.joints.len();
        let mut joints: Vec<SkeletonJoint> = skeleton
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| SkeletonJoint {
                name: j.name.clone(),
                parent: j.parent,
                rest_translation: DVec3::from_array(j.offset),
                rest_rotation: DQuat::IDENTITY,
                rest_scale: DVec3::ONE,
                source_index: i,
                end_site: false,
            })
            .collect();
        if let Some(bad) = joints
            .iter()
            .enumerate()
            .find(|(i, j)| j.parent.is_some_and(|p| p >= *i))
        {
            return Err(format!("{source}: joint \"{}\" comes before its parent", bad.1.name));
        }
        // End sites, named after their joint (made unique against every other name).
        let mut end_sites = Vec::new();
        for (i, j) in skeleton.joints.iter().enumerate() {
            if let Some(offset) = j.end_site {
                let mut name = format!("{}_end", j.name);
                let mut k = 2;
                while joints.iter().any(|o| o.name == name) {
                    name = format!("{}_end#{k}", j.name);
                    k += 1;
                }
                end_sites.push((i, DVec3::from_array(offset)));
                joints.push(SkeletonJoint {
                    name,
                    parent: Some(i),
                    rest_translation: DVec3::from_array(offset),
                    rest_rotation: DQuat::IDENTITY,
                    rest_scale: DVec3::ONE,
                    source_index: i,
                    end_site: true,
                });
            }
        }
        let pose_frame = |values: &[f64]| -> Result<SkeletonFrame, String> {
            let pose = skeleton
                .forward_kinematics(values)
                .ok_or_else(|| format!("{source}: a frame has fewer values than the skeleton's channels"))?;
            let mut frame = SkeletonFrame::identity(joints.len());
            for i in 0..n {
                frame.rotation[i] = quat_from_bvh(&pose.rotation[i]);
                frame.position[i] = DVec3::from_array(pose.position[i]);
            }
            for (k, &(j, offset)) in end_sites.iter().enumerate() {
                frame.rotation[n + k] = frame.rotation[j];
                frame.position[n + k] = frame.position[j] + frame.rotation[j] * offset;
            }
            Ok(frame)
        };
        let rest = pose_frame(&vec![0.0; skeleton.channel_count()])?;
        let frames = bvh
            .motion
            .frames()
            .map(pose_frame)
            .collect::<Result<Vec<_>, String>>()?;
        let mut notes = Vec::new();
        if bvh.dropped_tpose {
            notes.push("the synthetic T-pose first frame of the cgspeed CMU release was dropped".to_string());
        }
        let has_animation = !frames.is_empty();
        let (times, frames) = if has_animation {
            let times = (0..frames.len()).map(|i| i as f64 * bvh.motion.frame_time).collect();
            (times, frames)
        } else {
            notes.push("the file has no frames: the rest pose only".to_string());
            (vec![0.0], vec![rest.clone()])
        };
        Ok(SkeletonAnimation {
            source: source.to_string(),
            format: SkeletonFormat::Bvh,
            joints,
            rest,
            clips: vec!["motion".to_string()],
            clip: has_animation.then(|| "motion".to_string()),
            has_animation,
            times,
            frames,
            notes,
        })
    }
}

/// The quaternion of a BVH rotation matrix (row-major, acting on column vectors).
fn quat_from_bvh(m: &Mat3) -> DQuat {
    let r = DMat3::from_cols(
        DVec3::new(m[0][0], m[1][0], m[2][0]),
        DVec3::new(m[0][1], m[1][1], m[2][1]),
        DVec3::new(m[0][2], m[1][2], m[2][2]),
    );
    DQuat::from_mat3(&r).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::{BvhOptions, parse_bvh};

    const SIMPLE: &str = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Knee\n {\n  OFFSET 0 -2 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 -3 0\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n1 2 3 0 0 0 0 0 0\n0 0 0 90 0 0 0 0 90\n";

    #[test]
    fn bvh_converts_to_world_poses_with_end_sites() {
        let bvh = parse_bvh(SIMPLE.as_bytes(), "simple.bvh", BvhOptions::default()).expect("parse");
        let anim = SkeletonAnimation::from_bvh(&bvh, "simple.bvh").expect("convert");
        assert_eq!(anim.format, SkeletonFormat::Bvh);
        let names: Vec<&str> = anim.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["Hips", "Knee", "Knee_end"]);
        assert_eq!(anim.joints[2].parent, Some(1));
        assert!(anim.joints[2].end_site);
        assert_eq!(anim.times, [0.0, 0.5]);
        assert!(anim.has_animation);
        // Frame 0: translated root, no rotation.
        let f0 = &anim.frames[0];
        assert!((f0.position[1] - DVec3::new(1.0, 0.0, 3.0)).length() < 1e-12);
        assert!((f0.position[2] - DVec3::new(1.0, -3.0, 3.0)).length() < 1e-12);
        // Frame 1: the root turned 90° about Z, so the knee's −Y offset points to +X.
        let f1 = &anim.frames[1];
        assert!((f1.position[1] - DVec3::new(2.0, 0.0, 0.0)).length() < 1e-12);
        // The knee turns a further 90° about its own Y (the bone axis): the end site stays on +X.
        assert!((f1.position[2] - DVec3::new(5.0, 0.0, 0.0)).length() < 1e-12);
        let expected =
            DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2) * DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
        assert!(f1.rotation[1].dot(expected).abs() > 1.0 - 1e-12);
        assert_eq!(f1.rotation[2], f1.rotation[1]);
        // Rest: offsets only.
        assert!((anim.rest.position[2] - DVec3::new(0.0, -5.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn bvh_without_frames_is_the_rest_pose() {
        let text = SIMPLE.replace("Frames: 2", "Frames: 0");
        let text = text.split("Frame Time: 0.5\n").next().expect("head").to_string() + "Frame Time: 0.5\n";
        let bvh = parse_bvh(text.as_bytes(), "empty.bvh", BvhOptions::default()).expect("parse");
        let anim = SkeletonAnimation::from_bvh(&bvh, "empty.bvh").expect("convert");
        assert!(!anim.has_animation);
        assert_eq!(anim.clip, None);
        assert_eq!(anim.times, [0.0]);
        assert_eq!(anim.frames[0], anim.rest);
        assert!(anim.notes.iter().any(|n| n.contains("rest pose")));
    }
}
