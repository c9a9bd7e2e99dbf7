//! Benchmarks of the feasibility repair on the shipped kick (`assets/motions/kick.sinew.json`,
//! 34 DOFs × 6 control points + t_f = 205 variables):
//!
//! - `K/…`: one evaluation of K at every sample at n_s = 50, without and with the gradients;
//! - `sqp_iteration/…`: one iteration of the minimax SQP from the kick's x, at the project's
//!   own sample count and at n_s = 50 — the solver's `next_iter` alone (step QP, line-search
//!   evaluations, the gradient evaluation at the accepted point and the BFGS update); building
//!   the problem and the solver's `init` (one evaluation with gradients) happen outside the
//!   timed part. It is the first iteration (H = I, initial trust region), not an average one:
//!   `whole_repair` prints the average;
//! - `whole_repair/…`: the whole repair at the project's own n_s (20) and ε (1 N²·m²), setup
//!   included.
//!
//! - `feasibility_qp/…`: the eqs 26–27 QP of one kick sample (the last of a 20-sample
//!   evaluation), solved per leg block as Sinew does and as one QP over every muscle.
//!
//! Targets from the issue: one SQP iteration ≤ 33 ms, the whole kick repair ≤ 1 s.

use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use argmin::core::{Problem, Solver, State};
use criterion::{BatchSize, Criterion, SamplingMode, criterion_group, criterion_main};
use sinew_optim::feasibility::{Evaluation, FeasibilityProblem};
use sinew_optim::force_sharing::Feasibility;
use sinew_optim::motion::SplineMotion;
use sinew_optim::project::Project;
use sinew_optim::repair::{RepairProblem, repair};
use sinew_optim::sample::{EFFORT_WEIGHT, SampleWorkspace};
use sinew_optim::sqp::{MinimaxSqp, SqpSettings, SqpState};

fn kick_project() -> (Project, sinew_core::Model) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/motions/kick.sinew.json");
    Project::load_with_model(&path).expect("the shipped kick loads")
}

/// The kick's problem and motion at `n_s` samples (the project's own when `None`).
fn kick_problem(n_s: Option<usize>) -> (Project, FeasibilityProblem, SplineMotion) {
    let (mut project, model) = kick_project();
    if let Some(n) = n_s {
        project.solver.n_samples = n;
    }
    let (problem, motion) = project.to_problem(model).expect("the kick's problem");
    (project, problem, motion)
}

fn bench_k(c: &mut Criterion) {
    let (_, problem, motion) = kick_problem(Some(50));
    let (ns, nv) = (problem.n_samples, problem.n_variables());
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut scratch = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    let mut group = c.benchmark_group("K");
    group.sample_size(20);
    group.bench_function(format!("no_gradients n_s={ns} vars={nv}"), |b| {
        b.iter(|| {
            problem
                .evaluate(black_box(&motion), &mut ws, &mut scratch, false, &mut eval)
                .expect("K evaluates");
            black_box(eval.max_k())
        })
    });
    group.sampling_mode(SamplingMode::Flat).sample_size(10);
    group.bench_function(format!("with_gradients n_s={ns} vars={nv}"), |b| {
        b.iter(|| {
            problem
                .evaluate(black_box(&motion), &mut ws, &mut scratch, true, &mut eval)
                .expect("K and its gradients evaluate");
            black_box(eval.gradients.len())
        })
    });
    group.finish();
}

fn bench_sqp_iteration(c: &mut Criterion) {
    let mut group = c.benchmark_group("sqp_iteration");
    group.sampling_mode(SamplingMode::Flat).sample_size(10);
    for n_s in [None, Some(50)] {
        bench_first_iteration(&mut group, n_s);
    }
    group.finish();
}

fn bench_first_iteration(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    n_s: Option<usize>,
) {
    let (_, problem, motion) = kick_problem(n_s);
    let (ns, nv) = (problem.n_samples, problem.n_variables());
    let x0 = motion.to_vector();
    group.bench_function(format!("first n_s={ns} vars={nv}"), |b| {
        b.iter_batched(
            || {
                let mut op = Problem::new(RepairProblem::new(
                    &problem,
                    &motion,
                    sinew_optim::repair::DEFAULT_EPSILON,
                ));
                let mut solver = MinimaxSqp::new(SqpSettings::default(), Arc::new(AtomicBool::new(false)));
                let (state, _) = solver
                    .init(&mut op, SqpState::new().param(x0.clone()))
                    .expect("the SQP initializes");
                (op, solver, state)
            },
            |(mut op, mut solver, state)| {
                let (state, _) = solver.next_iter(&mut op, state).expect("one SQP iteration");
                black_box(state)
            },
            BatchSize::PerIteration,
        )
    });
}

fn bench_whole_repair(c: &mut Criterion) {
    let (project, problem, motion) = kick_problem(None);
    let (ns, nv) = (problem.n_samples, problem.n_variables());
    let settings = project.repair_settings();
    let eps = settings.epsilon;
    // One run outside criterion, for the iteration count and the average iteration.
    let once = repair(&problem, &motion, &settings, Arc::new(AtomicBool::new(false)), |_| {}).expect("repair runs");
    eprintln!(
        "whole_repair: n_s = {ns}, {nv} variables, ε = {eps}: max K {:.3} → {:.6} ({}), {} iterations in {:.3} s = \
         {:.1} ms per iteration on average",
        once.initial_max_k,
        once.final_max_k,
        if once.feasible { "feasible" } else { "infeasible" },
        once.iterations,
        once.wall_seconds,
        1e3 * once.wall_seconds / once.iterations.max(1) as f64
    );
    let mut group = c.benchmark_group("whole_repair");
    group
        .sampling_mode(SamplingMode::Flat)
        .sample_size(10)
        .warm_up_time(Duration::from_millis(1))
        .measurement_time(Duration::from_secs(1));
    group.bench_function(format!("kick n_s={ns} vars={nv} eps={eps}"), |b| {
        b.iter(|| {
            let r =
                repair(&problem, &motion, &settings, Arc::new(AtomicBool::new(false)), |_| {}).expect("repair runs");
            black_box(r.final_max_k)
        })
    });
    group.finish();
}

fn bench_feasibility_qp(c: &mut Criterion) {
    let (_, problem, motion) = kick_problem(Some(20));
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut scratch = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem
        .evaluate(&motion, &mut ws, &mut scratch, false, &mut eval)
        .expect("K evaluates");
    let pattern = problem.body.pattern.clone();
    let mut group = c.benchmark_group("feasibility_qp");
    for (name, mut qp) in [
        ("per_leg_blocks", Feasibility::new(pattern.clone(), EFFORT_WEIGHT)),
        (
            "single_qp",
            Feasibility::new_single_block(pattern.clone(), EFFORT_WEIGHT),
        ),
    ] {
        group.bench_function(format!("{name} muscles={}", pattern.n_muscles), |b| {
            b.iter(|| {
                let t = &ws.terms;
                black_box(
                    qp.solve(&t.tau_rows, &t.arms, &ws.f0, &ws.limits.min, &ws.limits.max)
                        .expect("QP solves")
                        .objective,
                )
            })
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    bench_k,
    bench_sqp_iteration,
    bench_whole_repair,
    bench_feasibility_qp
);
criterion_main!(benches);
