//! Benchmark: every musculotendon length and moment arm of a model at one pose.

use criterion::{Criterion, criterion_group, criterion_main};
use sinew_core::Model;
use sinew_core::default_model::default_model;
use sinew_core::osim::load_osim;
use sinew_muscle::{GeometryPlan, MuscleGeometry};
use std::hint::black_box;
use std::path::Path;

/// A walking pose (subject01_walk1_ik.mot, t = 0.5 s), so conditional points and splines are
/// exercised away from their defaults.
fn walking_pose(model: &Model) -> Vec<f64> {
    let mut q = model.default_coordinates();
    for (name, v) in [
        ("hip_flexion_r", 0.3349),
        ("knee_angle_r", -0.3465),
        ("ankle_angle_r", 0.0297),
        ("hip_flexion_l", -0.2527),
        ("knee_angle_l", -0.0433),
        ("ankle_angle_l", 0.1586),
        ("lumbar_extension", -0.3498),
    ] {
        if let Some(i) = model.coordinate_index(name) {
            q[i] = v;
        }
    }
    q
}

fn bench_model(c: &mut Criterion, label: &str, model: &Model) {
    let plan = GeometryPlan::new(model).expect("plan");
    let mut geo = MuscleGeometry::new(model, &plan);
    let q = walking_pose(model);
    let name = format!(
        "{label} lengths + {} moment arms ({} muscles)",
        plan.n_moment_arms(),
        model.muscles.len()
    );
    c.bench_function(&name, |b| {
        b.iter(|| {
            geo.update(model, &plan, black_box(&q));
            black_box(geo.lengths[0])
        })
    });
}

fn bench_geometry(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/opensim/gait2392_thelen2003muscle.osim");
    let gait2392 = load_osim(&path).expect("gait2392 loads");
    bench_model(c, "gait2392", &gait2392);
    bench_model(c, "default model", &default_model());
}

criterion_group!(benches, bench_geometry);
criterion_main!(benches);
