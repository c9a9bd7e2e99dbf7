//! Builds Pinocchio's 17-segment, 36-DOF anchor humanoid (tests/data/reference/pinocchio/
//! humanoid_model.json) as a `MultibodyModel`: a free flyer pelvis and revolute chains, each
//! chain one function-based joint whose rotations are the listed axes in order.

#![allow(dead_code)] // each test or bench that includes this uses part of it

use glam::{DMat3, DVec3};
use serde_json::Value;
use sinew_core::function::Function;
use sinew_core::model::AxisKind;
use sinew_core::transform::Transform;
use sinew_dynamics::multibody::{JointAxis, JointKind, MultibodyModel};

pub fn reference_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/reference/pinocchio")
}

pub fn read_json(name: &str) -> Value {
    let text = std::fs::read_to_string(reference_dir().join(name)).expect("reference file");
    serde_json::from_str(&text).expect("json")
}

fn vec3(v: &Value) -> DVec3 {
    DVec3::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap(), v[2].as_f64().unwrap())
}

fn mat3(v: &Value) -> DMat3 {
    // Rows in the file; glam is column-major.
    DMat3::from_cols(
        DVec3::new(
            v[0][0].as_f64().unwrap(),
            v[1][0].as_f64().unwrap(),
            v[2][0].as_f64().unwrap(),
        ),
        DVec3::new(
            v[0][1].as_f64().unwrap(),
            v[1][1].as_f64().unwrap(),
            v[2][1].as_f64().unwrap(),
        ),
        DVec3::new(
            v[0][2].as_f64().unwrap(),
            v[1][2].as_f64().unwrap(),
            v[2][2].as_f64().unwrap(),
        ),
    )
}

pub fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// The humanoid tree.
pub fn build_humanoid() -> MultibodyModel {
    let model = read_json("humanoid_model.json");
    let gravity = vec3(&model["conventions"]["gravity"]);
    let mut tree = MultibodyModel::new(gravity);
    for seg in model["segments"].as_array().unwrap() {
        let joint = &seg["joint"];
        let kind = match joint["type"].as_str().unwrap() {
            "free_flyer" => JointKind::FreeFlyer,
            "revolute_chain" => {
                let axes: Vec<JointAxis> = joint["axes"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .enumerate()
                    .map(|(k, a)| JointAxis {
                        kind: AxisKind::Rotation,
                        axis: match a.as_str().unwrap() {
                            "x" => DVec3::X,
                            "y" => DVec3::Y,
                            "z" => DVec3::Z,
                            other => panic!("axis {other}"),
                        },
                        coordinate: Some(k),
                        function: Function::identity(),
                    })
                    .collect();
                let n = axes.len();
                JointKind::Function { axes, n }
            }
            other => panic!("joint type {other}"),
        };
        let parent = seg["parent_index"].as_u64().map(|p| p as usize);
        let placement = Transform::new(mat3(&seg["offset_rotation"]), vec3(&seg["offset"]));
        let index = tree
            .add_body(
                seg["name"].as_str().unwrap(),
                parent,
                joint["name"].as_str().unwrap(),
                kind,
                placement,
                seg["mass"].as_f64().unwrap(),
                vec3(&seg["com"]),
                mat3(&seg["inertia_com"]),
            )
            .unwrap();
        let b = &tree.bodies[index];
        assert_eq!(b.idx_q as u64, joint["idx_q"].as_u64().unwrap(), "{}", b.name);
        assert_eq!(b.idx_v as u64, joint["idx_v"].as_u64().unwrap(), "{}", b.name);
    }
    assert_eq!(tree.nq, 37);
    assert_eq!(tree.nv, 36);
    tree
}
