//! Benchmark: f^min and f^max (paper eq 7) of every muscle of the default model (86) at one
//! sample, from the geometry's l^mt — static, and with eq 5 from a previous sample's l^m.

use criterion::{Criterion, criterion_group, criterion_main};
use sinew_core::default_model::default_model;
use sinew_muscle::{ForceLimits, GeometryPlan, HillModel, MuscleEdits, MuscleGeometry};
use std::hint::black_box;

fn bench_limits(c: &mut Criterion) {
    let model = default_model();
    let plan = GeometryPlan::new(&model).expect("plan");
    let mut geo = MuscleGeometry::new(&model, &plan);
    let mut q = model.default_coordinates();
    for (name, v) in [
        ("hip_flexion_r", 0.3349),
        ("knee_angle_r", -0.3465),
        ("ankle_angle_r", 0.0297),
        ("hip_flexion_l", -0.2527),
        ("knee_angle_l", -0.0433),
        ("ankle_angle_l", 0.1586),
    ] {
        if let Some(i) = model.coordinate_index(name) {
            q[i] = v;
        }
    }
    model.apply_couplers(&mut q);
    geo.update(&model, &plan, &q);
    let hill = HillModel::new(&model).expect("hill model");
    let edits = MuscleEdits::for_model(&model);
    let mut limits = ForceLimits::new(&hill);
    let n = model.muscles.len();
    // Cold: every solve starts from scratch (no warm start from an earlier call).
    c.bench_function(&format!("f^min and f^max, {n} muscles, static, cold"), |b| {
        b.iter(|| {
            limits.reset();
            limits
                .compute(&hill, black_box(&geo.lengths), None, &edits)
                .expect("limits");
            black_box(limits.max[0])
        })
    });
    // Warm: alternating between two samples (the knees 0.02 rad apart, as consecutive samples
    // of a motion or SQP iterates are), each started from the other's solution.
    let mut q2 = q.clone();
    for name in ["knee_angle_r", "knee_angle_l", "hip_flexion_r"] {
        if let Some(i) = model.coordinate_index(name) {
            q2[i] += 0.02;
        }
    }
    model.apply_couplers(&mut q2);
    let mut geo2 = MuscleGeometry::new(&model, &plan);
    geo2.update(&model, &plan, &q2);
    let mut flip = false;
    c.bench_function(&format!("f^min and f^max, {n} muscles, static, warm start"), |b| {
        b.iter(|| {
            flip = !flip;
            let l = if flip { &geo2.lengths } else { &geo.lengths };
            limits.compute(&hill, black_box(l), None, &edits).expect("limits");
            black_box(limits.max[0])
        })
    });
    limits.reset();
    // A previous sample 10 ms earlier at slightly different lengths (forward repetition).
    let forces: Vec<f64> = limits.max.iter().map(|f| 0.3 * f).collect();
    let earlier: Vec<f64> = geo.lengths.iter().map(|l| l * 1.001).collect();
    limits.accept_forces(&hill, &earlier, &forces, &edits).expect("accept");
    let prev = limits.previous_fiber_length.clone();
    c.bench_function(&format!("f^min and f^max, {n} muscles, eq 5 (dt = 10 ms), cold"), |b| {
        b.iter(|| {
            limits.previous_fiber_length.copy_from_slice(&prev);
            limits.warm_start = false;
            limits
                .compute(&hill, black_box(&geo.lengths), Some(0.01), &edits)
                .expect("limits");
            black_box(limits.max[0])
        })
    });
}

criterion_group!(benches, bench_limits);
criterion_main!(benches);
