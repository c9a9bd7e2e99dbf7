//! What the property tests share: a small deterministic random generator, the three trees they
//! run on (the default model, subject01's gait2392, Pinocchio's humanoid) and random states.

use sinew_core::default_model::default_model;
use sinew_core::osim::load_osim;
use sinew_dynamics::MultibodyModel;

use super::humanoid;

/// A linear congruential generator (Knuth's MMIX constants).
pub struct Lcg(pub u64);
impl Lcg {
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn osim(name: &str) -> MultibodyModel {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/opensim")
        .join(name);
    MultibodyModel::from_model(&load_osim(&path).unwrap()).unwrap()
}

/// The trees the tests run on, named.
pub fn trees() -> Vec<(&'static str, MultibodyModel)> {
    vec![
        ("default model", MultibodyModel::from_model(&default_model()).unwrap()),
        ("subject01", osim("subject01_simbody.osim")),
        ("humanoid", humanoid::build_humanoid()),
    ]
}

/// A random state; the free flyer gets a unit quaternion.
pub fn random_state(tree: &MultibodyModel, rng: &mut Lcg) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut q: Vec<f64> = (0..tree.nq).map(|_| rng.uniform(-1.2, 1.2)).collect();
    for b in &tree.bodies {
        if let sinew_dynamics::JointKind::FreeFlyer = b.joint {
            let n: f64 = (3..7).map(|k| q[b.idx_q + k] * q[b.idx_q + k]).sum::<f64>().sqrt();
            for k in 3..7 {
                q[b.idx_q + k] /= n;
            }
        }
    }
    let v = (0..tree.nv).map(|_| rng.uniform(-2.0, 2.0)).collect();
    let a = (0..tree.nv).map(|_| rng.uniform(-5.0, 5.0)).collect();
    (q, v, a)
}
