//! Pinocchio 4.1.0's humanoid: RNEA, CRBA, centre of mass, nonlinear effects, gravity and ABA
//! reproduce Pinocchio's values to 1e-9 (relative), including its free-flyer conventions.

#[path = "support/humanoid.rs"]
mod humanoid;

use humanoid::{build_humanoid, numbers, read_json};
use sinew_dynamics::aba::aba;
use sinew_dynamics::center_of_mass::center_of_mass;
use sinew_dynamics::crba::crba;
use sinew_dynamics::forward_kinematics::forward_kinematics_positions;
use sinew_dynamics::rnea::nonlinear_effects;
use sinew_dynamics::{DynamicsData, rnea};

fn close(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 1e-9 * scale.max(1.0)
}

fn assert_vec(what: &str, got: &[f64], expected: &[f64]) {
    assert_eq!(got.len(), expected.len(), "{what}");
    let scale = expected.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (k, (g, e)) in got.iter().zip(expected).enumerate() {
        assert!(close(*g, *e, scale), "{what}[{k}]: {g} vs Pinocchio {e}");
    }
}

#[test]
fn rnea_cases_match_pinocchio() {
    let tree = build_humanoid();
    let mut data = DynamicsData::new(&tree);
    let cases = read_json("rnea_cases.json");
    let list = cases["rnea_cases"].as_array().unwrap();
    assert_eq!(list.len(), 10);
    for (i, c) in list.iter().enumerate() {
        let (q, v, a) = (numbers(&c["q"]), numbers(&c["v"]), numbers(&c["a"]));
        let tau = rnea(&tree, &mut data, &q, &v, &a, &[]).to_vec();
        assert_vec(&format!("case {i} ({}) tau", c["kind"]), &tau, &numbers(&c["tau"]));
    }
}

#[test]
fn mass_matrix_com_and_forward_dynamics_match_pinocchio() {
    let tree = build_humanoid();
    let mut data = DynamicsData::new(&tree);
    let cases = read_json("rnea_cases.json");
    for (i, c) in cases["mass_cases"].as_array().unwrap().iter().enumerate() {
        let q = numbers(&c["q"]);
        assert!((tree.total_mass() - c["total_mass"].as_f64().unwrap()).abs() < 1e-12);
        forward_kinematics_positions(&tree, &mut data, &q);
        let com = center_of_mass(&tree, &data);
        assert_vec(&format!("case {i} com"), &com.to_array(), &numbers(&c["com"]));
        let m = crba(&tree, &mut data, &q).clone();
        let expected_m: Vec<f64> = c["M"].as_array().unwrap().iter().flat_map(numbers).collect();
        let got_m: Vec<f64> = (0..tree.nv)
            .flat_map(|r| (0..tree.nv).map(move |col| (r, col)))
            .map(|(r, col)| m[(r, col)])
            .collect();
        assert_vec(&format!("case {i} M"), &got_m, &expected_m);
        let v = numbers(&c["v"]);
        let nle = nonlinear_effects(&tree, &mut data, &q, &v).to_vec();
        assert_vec(&format!("case {i} nle"), &nle, &numbers(&c["nle"]));
        let zero = vec![0.0; tree.nv];
        let g = nonlinear_effects(&tree, &mut data, &q, &zero).to_vec();
        assert_vec(&format!("case {i} gravity"), &g, &numbers(&c["gravity_torque"]));
        let tau_in = numbers(&c["tau_in"]);
        let qdd = aba(&tree, &mut data, &q, &v, &tau_in, &[]).unwrap().to_vec();
        assert_vec(&format!("case {i} aba"), &qdd, &numbers(&c["aba_qdd"]));
    }
}
