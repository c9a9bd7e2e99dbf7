//! Benchmarks of RNEA, CRBA and ABA on Pinocchio's anchor humanoid (compare with Pinocchio 4.1.0
//! on the same machine: rnea 3.7 µs, crba 2.2 µs, aba 8.8 µs) and on Sinew's default model.

#[path = "../tests/support/humanoid.rs"]
mod humanoid;

use criterion::{Criterion, criterion_group, criterion_main};
use sinew_core::default_model::default_model;
use sinew_dynamics::aba::aba;
use sinew_dynamics::crba::crba;
use sinew_dynamics::{DynamicsData, MultibodyModel, rnea};
use std::hint::black_box;

fn state(tree: &MultibodyModel, q: Vec<f64>) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let v = (0..tree.nv).map(|k| 0.3 * ((k as f64) * 0.7).sin()).collect();
    let a = (0..tree.nv).map(|k| 1.1 * ((k as f64) * 1.3).cos()).collect();
    (q, v, a)
}

fn bench_tree(c: &mut Criterion, label: &str, tree: &MultibodyModel, q: Vec<f64>) {
    let mut data = DynamicsData::new(tree);
    let (q, v, a) = state(tree, q);
    let tau = rnea(tree, &mut data, &q, &v, &a, &[]).to_vec();
    c.bench_function(&format!("{label} rnea"), |b| {
        b.iter(|| black_box(rnea(tree, &mut data, black_box(&q), black_box(&v), black_box(&a), &[])[0]))
    });
    c.bench_function(&format!("{label} crba"), |b| {
        b.iter(|| black_box(crba(tree, &mut data, black_box(&q))[(0, 0)]))
    });
    c.bench_function(&format!("{label} aba"), |b| {
        b.iter(|| black_box(aba(tree, &mut data, black_box(&q), black_box(&v), black_box(&tau), &[]).map(|x| x[0])))
    });
}

fn benches(c: &mut Criterion) {
    let humanoid = humanoid::build_humanoid();
    let cases = humanoid::read_json("rnea_cases.json");
    let q = humanoid::numbers(&cases["rnea_cases"][5]["q"]);
    bench_tree(c, "humanoid (Pinocchio anchor, 36 dof)", &humanoid, q);
    let model = default_model();
    let tree = MultibodyModel::from_model(&model).unwrap();
    let q = model
        .default_coordinates()
        .iter()
        .enumerate()
        .map(|(k, v)| v + 0.2 * (k as f64).sin())
        .collect();
    bench_tree(c, "default model (17 segments, 34 dof)", &tree, q);
}

criterion_group!(dynamics, benches);
criterion_main!(dynamics);
