//! Benchmark: static optimization of one frame on subject01's adjusted gait2392 model (92
//! muscles, the 17 DOFs they cross, 3 independent blocks), at the 5 frames of the OpenSim
//! reference: moment arms from Sinew's geometry at the IK motion's pose, torques from the
//! reference. Cycles over the frames, so every iteration is a fresh update in place.
//!
//! Beside it, the anchor the issue names ("a plain Clarabel solve of this size"): the same
//! frame's QP, `min Σ a² s.t. R F0 a = τ, 0.01 ≤ a ≤ 1` (Sinew's default bounds) over every muscle and crossed DOF at once,
//! set up and solved by a fresh Clarabel solver with its default settings, so that Sinew's
//! figure can be read against it in the same minutes (this machine's speed drifts by up to 2×).

use std::hint::black_box;
use std::path::Path;

use clarabel::solver::SolverStatus;
use criterion::{Criterion, criterion_group, criterion_main};
use sinew_core::coordinate_table::{AngleUnits, coordinates_from_storage};
use sinew_core::osim::load_osim;
use sinew_core::storage::Storage;
use sinew_muscle::{GeometryPlan, MuscleGeometry};
use sinew_optim::static_optimization::{CrossingPattern, SoOptions, StaticOptimization};

fn data(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data").join(rel)
}

/// The reference frames: which muscles cross each coordinate, F0, and per frame the torques and
/// the moment arms (per coordinate, in that coordinate's muscle order).
type Frames = (Vec<Vec<usize>>, Vec<f64>, Vec<(Vec<f64>, Vec<Vec<f64>>)>);

fn subject01_frames() -> Frames {
    let model = load_osim(&data("opensim/subject01_simbody_adjusted.osim")).expect("model loads");
    let plan = GeometryPlan::new(&model).expect("plan");
    let nc = model.coordinates.len();
    let mut muscles_of_dof = vec![Vec::new(); nc];
    for m in 0..model.muscles.len() {
        for c in plan.crossed_coordinates(m) {
            muscles_of_dof[c].push(m);
        }
    }
    // SO_BENCH_ONLY=<substring>: keep only the coordinates whose name contains it (to time one
    // block alone).
    if let Ok(only) = std::env::var("SO_BENCH_ONLY") {
        for (c, ms) in muscles_of_dof.iter_mut().enumerate() {
            if !model.coordinates[c].name.contains(only.as_str()) {
                ms.clear();
            }
        }
    }
    let f0: Vec<f64> = model.muscles.iter().map(|m| m.max_isometric_force).collect();

    // Torques per reference frame.
    let text = std::fs::read_to_string(data("reference/static_optimization/subject01_so_komura_pointwise.csv"))
        .expect("reference");
    let mut frames: Vec<(f64, Vec<f64>)> = Vec::new();
    for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let v: Vec<&str> = line.split(',').collect();
        let t: f64 = v[0].parse().expect("time");
        if frames.last().is_none_or(|(tt, _)| *tt != t) {
            frames.push((t, vec![0.0; nc]));
        }
        if let (Some(ci), Some(last)) = (model.coordinate_index(v[1]), frames.last_mut()) {
            last.1[ci] = v[2].parse().expect("torque");
        }
    }
    // Moment arms at the IK pose of each frame.
    let table = Storage::read(&data("opensim/subject01_walk1_ik.mot")).expect("motion");
    let motion = coordinates_from_storage(&model, &table, AngleUnits::FromHeader).expect("coordinates");
    let mut geometry = MuscleGeometry::new(&model, &plan);
    let inputs: Vec<(Vec<f64>, Vec<Vec<f64>>)> = frames
        .iter()
        .map(|(t, tau)| {
            let row = (0..motion.time.len())
                .min_by(|&a, &b| (motion.time[a] - t).abs().total_cmp(&(motion.time[b] - t).abs()))
                .expect("frames");
            geometry.update(&model, &plan, &motion.frames[row]);
            let arms = muscles_of_dof
                .iter()
                .enumerate()
                .map(|(c, ms)| ms.iter().map(|&m| geometry.moment_arm(&plan, m, c)).collect())
                .collect();
            (tau.clone(), arms)
        })
        .collect();
    (muscles_of_dof, f0, inputs)
}

fn bench_so(c: &mut Criterion) {
    let (muscles_of_dof, f0, inputs) = subject01_frames();
    let n_muscles = f0.len();
    let pattern = CrossingPattern {
        n_muscles,
        muscles_of_dof,
    };
    let mut so = StaticOptimization::new(pattern, &f0, SoOptions::default()).expect("set up");
    let blocks: Vec<String> = so.blocks().map(|(m, d)| format!("{}×{}", m.len(), d.len())).collect();
    let n_dofs: usize = so.blocks().map(|(_, d)| d.len()).sum();
    for (tau, arms) in &inputs {
        let s = so.solve(tau, arms).expect("solves");
        assert!(s.is_solved(), "{:?}", s.status);
        eprintln!(
            "Clarabel iterations per block: {:?} (blocks solved again with refinement: {})",
            so.iterations(),
            so.refined_blocks()
        );
    }
    let name = format!(
        "static optimization per frame ({n_muscles} muscles, {n_dofs} DOFs, blocks muscles×DOFs {})",
        blocks.join(" ")
    );
    let mut k = 0;
    c.bench_function(&name, |b| {
        b.iter(|| {
            let (tau, arms) = &inputs[k % inputs.len()];
            k += 1;
            let s = so.solve(black_box(tau), black_box(arms)).expect("solves");
            black_box(s.objective)
        })
    });
}

#[path = "../tests/common/plain_so.rs"]
mod plain_so;

/// The anchor: one frame's SO as a single Clarabel QP in the activations, built from scratch.
fn plain_clarabel_so(muscles_of_dof: &[Vec<usize>], f0: &[f64], tau: &[f64], arms: &[Vec<f64>]) -> f64 {
    let solver = plain_so::plain_so(muscles_of_dof, f0, tau, arms, SoOptions::default());
    assert!(
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ),
        "{:?}",
        solver.solution.status
    );
    solver.solution.obj_val
}

fn bench_plain_clarabel(c: &mut Criterion) {
    let (muscles_of_dof, f0, inputs) = subject01_frames();
    // The anchor solves Sinew's problem: the same optimum at every frame.
    let pattern = CrossingPattern {
        n_muscles: f0.len(),
        muscles_of_dof: muscles_of_dof.clone(),
    };
    let mut so = StaticOptimization::new(pattern, &f0, SoOptions::default()).expect("set up");
    for (tau, arms) in &inputs {
        let sinew = so.solve(tau, arms).expect("solves").objective;
        let plain = plain_clarabel_so(&muscles_of_dof, &f0, tau, arms);
        assert!(
            (sinew - plain).abs() <= 1e-6 * plain.abs(),
            "the anchor's optimum {plain} is not Sinew's {sinew}"
        );
    }
    let mut k = 0;
    let name = format!(
        "anchor: plain Clarabel SO per frame ({} muscles, one QP, set up each frame)",
        f0.len()
    );
    c.bench_function(&name, |b| {
        b.iter(|| {
            let (tau, arms) = &inputs[k % inputs.len()];
            k += 1;
            black_box(plain_clarabel_so(&muscles_of_dof, &f0, black_box(tau), black_box(arms)))
        })
    });
}

criterion_group!(benches, bench_so, bench_plain_clarabel);
criterion_main!(benches);
