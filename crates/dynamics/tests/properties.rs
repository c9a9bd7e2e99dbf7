//! Physics properties of the dynamics on the default 17-segment model, subject01's gait2392 and
//! Pinocchio's humanoid: ABA inverts RNEA; CRBA is symmetric positive definite and equals RNEA
//! differences; without gravity or torques a fine-step simulation conserves energy and the
//! floating base conserves momentum; bad models and states are refused with the reason.

#[path = "support/humanoid.rs"]
mod humanoid;
#[path = "support/states.rs"]
mod states;

use sinew_core::default_model::default_model;
use sinew_core::osim::load_osim;
use sinew_dynamics::aba::aba;
use sinew_dynamics::crba::crba;
use sinew_dynamics::forward_kinematics::forward_kinematics;
use sinew_dynamics::spatial::Force;
use sinew_dynamics::state::check_state;
use sinew_dynamics::{DynamicsData, MultibodyModel, rnea};
use states::{Lcg, random_state, trees};

#[test]
fn aba_inverts_rnea() {
    let mut rng = Lcg(7);
    for (name, tree) in trees() {
        let mut data = DynamicsData::new(&tree);
        for _ in 0..20 {
            let (q, v, a) = random_state(&tree, &mut rng);
            let tau = rnea(&tree, &mut data, &q, &v, &a, &[]).to_vec();
            let qdd = aba(&tree, &mut data, &q, &v, &tau, &[]).unwrap().to_vec();
            for k in 0..tree.nv {
                assert!(
                    (qdd[k] - a[k]).abs() < 1e-9 * (1.0 + a[k].abs()),
                    "{name}: q̈[{k}] {} vs {}",
                    qdd[k],
                    a[k]
                );
            }
        }
    }
}

#[test]
fn crba_is_symmetric_positive_definite_and_equals_rnea_differences() {
    let mut rng = Lcg(11);
    for (name, tree) in trees() {
        let mut data = DynamicsData::new(&tree);
        let (q, _, _) = random_state(&tree, &mut rng);
        let m = crba(&tree, &mut data, &q).clone();
        let zero = vec![0.0; tree.nv];
        let bias = rnea(&tree, &mut data, &q, &zero, &zero, &[]).to_vec();
        for k in 0..tree.nv {
            let mut e = zero.clone();
            e[k] = 1.0;
            let col = rnea(&tree, &mut data, &q, &zero, &e, &[]).to_vec();
            for r in 0..tree.nv {
                let expected = col[r] - bias[r];
                assert!(
                    (m[(r, k)] - expected).abs() < 1e-9 * (1.0 + expected.abs()),
                    "{name}: M[{r},{k}]"
                );
                assert_eq!(m[(r, k)], m[(k, r)], "{name}: symmetry at {r},{k}");
            }
        }
        assert!(m.clone().cholesky().is_some(), "{name}: M is not positive definite");
    }
}

/// Kinetic energy ½ Σ V·(I V) and spatial momentum Σ I V (ground frame, about the origin).
fn energy_and_momentum(tree: &MultibodyModel, data: &mut DynamicsData, q: &[f64], v: &[f64]) -> (f64, Force) {
    let zero = vec![0.0; tree.nv];
    forward_kinematics(tree, data, q, v, &zero);
    let mut energy = 0.0;
    let mut momentum = Force::ZERO;
    for i in 0..tree.bodies.len() {
        let h = data.inertia[i].apply(&data.velocity[i]);
        energy += 0.5 * data.velocity[i].dot(&h);
        momentum = momentum.add(&h);
    }
    (energy, momentum)
}

#[test]
fn free_motion_conserves_energy_and_momentum() {
    let model = default_model();
    let mut tree = MultibodyModel::from_model(&model).unwrap();
    tree.gravity = glam::DVec3::ZERO;
    let mut data = DynamicsData::new(&tree);
    let mut rng = Lcg(3);
    let mut q = model.default_coordinates();
    let mut v: Vec<f64> = (0..tree.nv).map(|_| rng.uniform(-1.0, 1.0)).collect();
    let tau = vec![0.0; tree.nv];
    let (e0, p0) = energy_and_momentum(&tree, &mut data, &q, &v);
    // Classical RK4 on (q, v) with q̇ = v (every joint here is function-based).
    let dt = 2e-4;
    let n = tree.nv;
    let accel = |q: &[f64], v: &[f64], data: &mut DynamicsData| aba(&tree, data, q, v, &tau, &[]).unwrap().to_vec();
    for _ in 0..5000 {
        let k1v = accel(&q, &v, &mut data);
        let k1q = v.clone();
        let q2: Vec<f64> = (0..n).map(|i| q[i] + 0.5 * dt * k1q[i]).collect();
        let v2: Vec<f64> = (0..n).map(|i| v[i] + 0.5 * dt * k1v[i]).collect();
        let k2v = accel(&q2, &v2, &mut data);
        let q3: Vec<f64> = (0..n).map(|i| q[i] + 0.5 * dt * v2[i]).collect();
        let v3: Vec<f64> = (0..n).map(|i| v[i] + 0.5 * dt * k2v[i]).collect();
        let k3v = accel(&q3, &v3, &mut data);
        let q4: Vec<f64> = (0..n).map(|i| q[i] + dt * v3[i]).collect();
        let v4: Vec<f64> = (0..n).map(|i| v[i] + dt * k3v[i]).collect();
        let k4v = accel(&q4, &v4, &mut data);
        for i in 0..n {
            q[i] += dt / 6.0 * (k1q[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            v[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
    }
    let (e1, p1) = energy_and_momentum(&tree, &mut data, &q, &v);
    let drift = ((e1 - e0) / e0).abs();
    assert!(drift < 1e-6, "energy {e0} → {e1}, relative drift {drift:e}");
    let scale = p0.force.length().max(p0.moment.length()).max(1.0);
    assert!(
        (p1.force - p0.force).length() < 1e-6 * scale,
        "linear momentum {:?} → {:?}",
        p0.force,
        p1.force
    );
    assert!(
        (p1.moment - p0.moment).length() < 1e-6 * scale,
        "angular momentum {:?} → {:?}",
        p0.moment,
        p1.moment
    );
    // It moved: the test is not trivially satisfied.
    assert!(
        q.iter()
            .zip(model.default_coordinates())
            .any(|(a, b)| (a - b).abs() > 0.05)
    );
}

#[test]
fn bad_models_and_states_are_refused() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/opensim/BothLegs_delp1990.osim");
    let both_legs = load_osim(&path).unwrap();
    // BothLegs has couplers (patella) and no mass at all.
    let e = MultibodyModel::from_model(&both_legs).unwrap_err().to_string();
    assert!(e.contains("coupler"), "{e}");
    let mut massless = both_legs.clone();
    massless.couplers.clear();
    let e = MultibodyModel::from_model(&massless).unwrap_err().to_string();
    assert!(e.contains("no mass") && e.contains("degree"), "{e}");

    let model = default_model();
    let tree = MultibodyModel::from_model(&model).unwrap();
    let names: Vec<String> = model.coordinates.iter().map(|c| c.name.clone()).collect();
    let q = model.default_coordinates();
    let mut v = vec![0.0; tree.nv];
    v[model.coordinate_index("knee_angle_r").unwrap()] = f64::NAN;
    let e = check_state(&tree, Some(&names), &q, &v, None).unwrap_err().to_string();
    assert!(e.contains("knee_angle_r") && e.contains("NaN"), "{e}");
    let e = check_state(&tree, Some(&names), &q[..3], &v, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("q has 3 values"), "{e}");
}
