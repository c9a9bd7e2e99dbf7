//! Benchmark of the spacetime optimization (eq 38) on the shipped kick: the kick repaired
//! (outside the timing), then `optimize` for the right ankle's height (eq 39) for a fixed number
//! of SQP iterations — setup, the first evaluation with gradients and the iterations, each with
//! its step QP (the planted-foot rows posed through their low-rank basis), line search and
//! gradient pass. The per-iteration figure is the lever for the kick's 5 s target (200
//! iterations today).

use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use sinew_optim::objective::{BodyPoint, Objective};
use sinew_optim::project::Project;
use sinew_optim::repair::repair;
use sinew_optim::spacetime::optimize;

/// SQP iterations per measurement.
const ITERATIONS: u64 = 10;

fn bench_spacetime(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/motions/kick.sinew.json");
    let (project, model) = Project::load_with_model(&path).expect("the shipped kick loads");
    let ankle = BodyPoint::parse(&model, "ankle_r").expect("the right ankle");
    let (problem, sketch) = project.to_problem(model).expect("the kick's problem");
    let settings = project.repair_settings();
    let repaired =
        repair(&problem, &sketch, &settings, Arc::new(AtomicBool::new(false)), |_| {}).expect("the kick repairs");
    let objective = Objective::Height { point: ankle };
    let (ns, nv) = (problem.n_samples, problem.n_variables());
    let mut group = c.benchmark_group("spacetime");
    group
        .sampling_mode(SamplingMode::Flat)
        .sample_size(10)
        .warm_up_time(Duration::from_millis(1))
        .measurement_time(Duration::from_secs(20));
    group.bench_function(
        format!("kick height:ankle_r {ITERATIONS} iterations n_s={ns} vars={nv}"),
        |b| {
            b.iter(|| {
                let r = optimize(
                    &problem,
                    &repaired.motion,
                    &objective,
                    settings.epsilon,
                    ITERATIONS,
                    Arc::new(AtomicBool::new(false)),
                )
                .expect("the optimization runs");
                black_box(r.final_objective)
            })
        },
    );
    group.finish();
}

criterion_group!(benches, bench_spacetime);
criterion_main!(benches);
