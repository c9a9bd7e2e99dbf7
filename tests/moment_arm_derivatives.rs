//! Analytic moment arms equal −∂l^mt/∂q by central differences, at random poses over the full
//! coordinate ranges, for every model shipped in tests/data (including BothLegs, whose patella
//! follows the knee through coordinate couplers). Also: lengthening speed = −Σ r q̇.

mod common;

use common::{Lcg, data};
use sinew::core::Model;
use sinew::core::osim::load_osim;
use sinew::muscle::{GeometryPlan, MuscleGeometry};

/// Random pose: every independent coordinate uniform in its range (translations near the
/// default so the pelvis stays somewhere reasonable; they do not change muscle lengths).
fn random_pose(model: &Model, rng: &mut Lcg) -> Vec<f64> {
    let mut q = model.default_coordinates();
    for c in model.independent_coordinates() {
        let co = &model.coordinates[c];
        let (lo, hi) = (co.range[0].max(-4.0), co.range[1].min(4.0));
        q[c] = rng.range(lo, hi);
    }
    model.apply_couplers(&mut q);
    q
}

fn check_model(file: &str, poses: usize, seed: u64) {
    let model = load_osim(&data(file)).unwrap_or_else(|e| panic!("{e}"));
    let plan = GeometryPlan::new(&model).unwrap();
    let mut geo = MuscleGeometry::new(&model, &plan);
    let mut plus = MuscleGeometry::new(&model, &plan);
    let mut minus = MuscleGeometry::new(&model, &plan);
    let mut rng = Lcg(seed);
    let h = 1e-6;
    let mut checked = 0usize;
    let mut worst: f64 = 0.0;
    for _ in 0..poses {
        let q = random_pose(&model, &mut rng);
        geo.update(&model, &plan, &q);
        for c in model.independent_coordinates() {
            let mut qp = q.clone();
            qp[c] += h;
            let mut qm = q.clone();
            qm[c] -= h;
            plus.update(&model, &plan, &qp);
            minus.update(&model, &plan, &qm);
            for m in 0..model.muscles.len() {
                let fd = -(plus.lengths[m] - minus.lengths[m]) / (2.0 * h);
                // A conditional point switching inside ±h makes the length kink: skip that pair.
                let kink = ((plus.lengths[m] - geo.lengths[m]) - (geo.lengths[m] - minus.lengths[m])).abs() > 1e-9;
                if kink {
                    continue;
                }
                let arm = geo.moment_arm(&plan, m, c);
                let err = (arm - fd).abs();
                worst = worst.max(err);
                assert!(
                    err < 1e-7,
                    "{file}: {} about {}: analytic {arm} vs central difference {fd}",
                    model.muscles[m].name,
                    model.coordinates[c].name
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 1000, "{file}: only {checked} pairs checked");
    eprintln!("{file}: {checked} muscle-coordinate pairs, worst |analytic − FD| = {worst:.2e} m");
}

#[test]
fn gait2392_moment_arms_are_length_derivatives() {
    check_model("opensim/gait2392_thelen2003muscle.osim", 12, 1);
}

#[test]
fn subject01_scaled_moment_arms_are_length_derivatives() {
    check_model("opensim/subject01_simbody.osim", 6, 2);
}

#[test]
fn gait2354_moment_arms_are_length_derivatives() {
    check_model("opensim/gait2354_simbody.osim", 6, 3);
}

#[test]
fn bothlegs_moment_arms_include_the_coupled_patella() {
    check_model("opensim/BothLegs_delp1990.osim", 8, 4);
    // The quadriceps of BothLegs insert on the patella, which moves only through couplers of
    // the knee angle: without the chain rule their knee moment arm would be zero.
    let model = load_osim(&data("opensim/BothLegs_delp1990.osim")).unwrap();
    let plan = GeometryPlan::new(&model).unwrap();
    let mut geo = MuscleGeometry::new(&model, &plan);
    let mut q = model.default_coordinates();
    let knee = model
        .coordinate_index("r_knee_angle")
        .expect("BothLegs knee coordinate");
    q[knee] = -0.5;
    geo.update(&model, &plan, &q);
    let vaslat = model.muscle_index("VASLAT").unwrap();
    let arm = geo.moment_arm(&plan, vaslat, knee);
    assert!(arm.abs() > 0.02, "VASLAT knee moment arm {arm} m should be several cm");
}

#[test]
fn lengthening_speed_is_minus_moment_arms_times_speeds() {
    let model = load_osim(&data("opensim/gait2392_thelen2003muscle.osim")).unwrap();
    let plan = GeometryPlan::new(&model).unwrap();
    let mut geo = MuscleGeometry::new(&model, &plan);
    let mut later = MuscleGeometry::new(&model, &plan);
    let mut rng = Lcg(9);
    let q = random_pose(&model, &mut rng);
    let qdot: Vec<f64> = (0..q.len()).map(|_| rng.range(-3.0, 3.0)).collect();
    let dt = 1e-7;
    let q2: Vec<f64> = q.iter().zip(&qdot).map(|(a, b)| a + b * dt).collect();
    let q0: Vec<f64> = q.iter().zip(&qdot).map(|(a, b)| a - b * dt).collect();
    geo.update(&model, &plan, &q0);
    let l0 = geo.lengths.clone();
    later.update(&model, &plan, &q2);
    geo.update(&model, &plan, &q);
    for (m, before) in l0.iter().enumerate() {
        let fd = (later.lengths[m] - before) / (2.0 * dt);
        let v = geo.lengthening_speed(&plan, m, &qdot);
        assert!((v - fd).abs() < 1e-6, "{}: speed {v} vs {fd}", model.muscles[m].name);
    }
}
