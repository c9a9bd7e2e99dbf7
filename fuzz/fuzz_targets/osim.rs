//! `.osim` XML → `parse_osim`, then everything a loaded model is put through: the rigid-body
//! tree, the muscle geometry plan and one geometry update at the default pose, the Hill muscles.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sinew_core::osim::parse_osim;
use sinew_dynamics::MultibodyModel;
use sinew_muscle::{GeometryPlan, HillModel, MuscleGeometry};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(model) = parse_osim(text, "fuzz.osim") else {
        return;
    };
    let _ = MultibodyModel::from_model(&model);
    if let Ok(plan) = GeometryPlan::new(&model) {
        let mut geometry = MuscleGeometry::new(&model, &plan);
        let mut q = model.default_coordinates();
        model.apply_couplers(&mut q);
        geometry.update(&model, &plan, &q);
    }
    let _ = HillModel::new(&model);
});
