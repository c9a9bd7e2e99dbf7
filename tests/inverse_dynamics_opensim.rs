//! Inverse dynamics of subject01's walk against OpenSim 4.6's InverseDynamicsSolver: every
//! generalized force within 0.01 N·m (or N), given OpenSim's q, u, u̇ and the foot loads.

mod common;

use common::{Csv, data};
use glam::DVec3;
use sinew::core::osim::load_osim;
use sinew::dynamics::{DynamicsData, ExternalForce, MultibodyModel, rnea};

#[test]
fn subject01_generalized_forces_match_opensim() {
    let model = load_osim(&data("opensim/subject01_simbody.osim")).unwrap();
    let tree = MultibodyModel::from_model(&model).unwrap();
    let mut dd = DynamicsData::new(&tree);
    let inputs = Csv::read("reference/inverse_dynamics/subject01_id_inputs.csv");
    let taus = Csv::read("reference/inverse_dynamics/subject01_id_tau.csv");
    assert_eq!(inputs.rows.len(), taus.rows.len());
    let n = model.coordinates.len();
    let mut worst: f64 = 0.0;
    for row in 0..inputs.rows.len() {
        let mut q = vec![0.0; n];
        let mut u = vec![0.0; n];
        let mut udot = vec![0.0; n];
        for (c, coord) in model.coordinates.iter().enumerate() {
            q[c] = inputs.f64(row, inputs.col(&format!("q_{}", coord.name)));
            u[c] = inputs.f64(row, inputs.col(&format!("u_{}", coord.name)));
            udot[c] = inputs.f64(row, inputs.col(&format!("udot_{}", coord.name)));
        }
        let load = |side: &str| {
            let v = |k: &str| inputs.f64(row, inputs.col(&format!("calcn_{side}_{k}")));
            ExternalForce {
                body: model.body_index(&format!("calcn_{side}")).unwrap(),
                force: DVec3::new(v("Fx"), v("Fy"), v("Fz")),
                point: DVec3::new(v("Px"), v("Py"), v("Pz")),
                torque: DVec3::new(v("Tx"), v("Ty"), v("Tz")),
            }
        };
        let loads = [load("r"), load("l")];
        let tau = rnea(&tree, &mut dd, &q, &u, &udot, &loads);
        for (c, coord) in model.coordinates.iter().enumerate() {
            let label = taus
                .header
                .iter()
                .position(|h| h == &format!("{}_moment", coord.name) || h == &format!("{}_force", coord.name))
                .unwrap();
            let expected = taus.f64(row, label);
            let e = (tau[c] - expected).abs();
            worst = worst.max(e);
            assert!(e < 0.01, "frame {row} {}: {} vs OpenSim {expected}", coord.name, tau[c]);
        }
    }
    eprintln!("worst generalized-force difference from OpenSim: {worst:.3e}");
}
