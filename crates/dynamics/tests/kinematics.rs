//! Forward kinematics: the dynamics' body poses agree with the core's independent kinematics;
//! velocities, accelerations, point Jacobians and the centre-of-mass velocity agree with finite
//! differences of positions along a trajectory q(t) = q₀ + v t + ½ a t².

use glam::DVec3;
use sinew_core::default_model::default_model;
use sinew_core::kinematics::{KinematicsData, update_kinematics};
use sinew_dynamics::center_of_mass::{center_of_mass, center_of_mass_velocity};
use sinew_dynamics::forward_kinematics::{
    forward_kinematics, forward_kinematics_positions, point_acceleration, point_velocity,
};
use sinew_dynamics::jacobian::point_jacobian;
use sinew_dynamics::{DynamicsData, MultibodyModel};

fn state(n: usize) -> (Vec<f64>, Vec<f64>) {
    let v = (0..n).map(|k| 0.8 * ((k as f64) * 1.7 + 0.3).sin()).collect();
    let a = (0..n).map(|k| 1.5 * ((k as f64) * 0.9 + 0.1).cos()).collect();
    (v, a)
}

#[test]
fn poses_agree_with_core_kinematics() {
    let model = default_model();
    let tree = MultibodyModel::from_model(&model).unwrap();
    let mut data = DynamicsData::new(&tree);
    let mut kin = KinematicsData::new(&model);
    let q: Vec<f64> = model
        .default_coordinates()
        .iter()
        .enumerate()
        .map(|(k, v)| v + 0.4 * ((k as f64) * 2.1).sin())
        .collect();
    forward_kinematics_positions(&tree, &mut data, &q);
    update_kinematics(&model, &mut kin, &q);
    for b in 0..tree.bodies.len() {
        let p = DVec3::new(0.03, -0.11, 0.07);
        assert!(
            (data.point(b, p) - kin.point(b, p)).length() < 1e-14,
            "{}",
            tree.bodies[b].name
        );
    }
}

#[test]
fn velocities_accelerations_and_jacobians_match_finite_differences() {
    let model = default_model();
    let tree = MultibodyModel::from_model(&model).unwrap();
    let mut data = DynamicsData::new(&tree);
    let mut probe = DynamicsData::new(&tree);
    let n = tree.nv;
    let q0: Vec<f64> = model
        .default_coordinates()
        .iter()
        .enumerate()
        .map(|(k, v)| v + 0.3 * ((k as f64) * 1.3).cos())
        .collect();
    let (v, a) = state(n);
    forward_kinematics(&tree, &mut data, &q0, &v, &a);
    let at = |t: f64| -> Vec<f64> { (0..n).map(|k| q0[k] + v[k] * t + 0.5 * a[k] * t * t).collect() };
    let h = 1e-5;
    let local = DVec3::new(0.05, -0.2, 0.02);
    let mut jac = vec![DVec3::ZERO; n];
    for b in 0..tree.bodies.len() {
        let mut pos = |t: f64| {
            forward_kinematics_positions(&tree, &mut probe, &at(t));
            probe.point(b, local)
        };
        let (pm, p0, pp) = (pos(-h), pos(0.0), pos(h));
        let v_fd = (pp - pm) / (2.0 * h);
        let a_fd = (pp - 2.0 * p0 + pm) / (h * h);
        let vel = point_velocity(&data, b, local);
        let acc = point_acceleration(&data, b, local);
        assert!(
            (vel - v_fd).length() < 1e-7,
            "{} velocity {vel} vs {v_fd}",
            tree.bodies[b].name
        );
        assert!(
            (acc - a_fd).length() < 1e-4,
            "{} acceleration {acc} vs {a_fd}",
            tree.bodies[b].name
        );
        point_jacobian(&tree, &data, b, local, &mut jac);
        let jv: DVec3 = jac.iter().zip(&v).map(|(j, s)| *j * *s).sum();
        assert!((jv - vel).length() < 1e-12, "{} J v", tree.bodies[b].name);
    }
    // Centre of mass velocity.
    let mut com = |t: f64| {
        forward_kinematics_positions(&tree, &mut probe, &at(t));
        center_of_mass(&tree, &probe)
    };
    let fd = (com(h) - com(-h)) / (2.0 * h);
    let cv = center_of_mass_velocity(&tree, &data);
    assert!((cv - fd).length() < 1e-8, "COM velocity {cv} vs {fd}");
}
