//! Headless tests (egui_kittest, no renderer) of the solver panels and the plots: Optimize
//! (effort) after a repair runs on the worker, lowers J and stays within ε; Cancel stops a
//! Fatigue run; removing a muscle group rebuilds the problem and K per sample becomes the
//! library's K of the edited problem; the plotted series are the library's K and forces. The
//! kick is solved at 10 samples here (the project's 19 in the app) to keep the tests short.

use std::time::{Duration, Instant};

use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use sinew_optim::feasibility::Evaluation;
use sinew_optim::objective::Objective;
use sinew_optim::project::{MuscleEditSpec, Project};
use sinew_optim::sample::SampleWorkspace;

use super::app::{AppState, KICK_PROJECT, KICK_SOURCE};
use super::picking::Pick;
use super::plots::{K_FLOOR, fatigue_series, force_share_series, k_log_series, k_series, zmp_series};
use super::solver_jobs::{JobResult, ObjectiveChoice};
use super::test_harness::{Host, harness_with, step_until};

/// Samples of the tests' kick.
const SAMPLES: usize = 10;

/// The kick at [`SAMPLES`] samples.
fn kick_state() -> AppState {
    let mut project = Project::from_json_str(KICK_PROJECT, KICK_SOURCE).expect("the built-in kick loads");
    project.solver.n_samples = SAMPLES;
    let model = project
        .resolve_model(std::path::Path::new("."))
        .expect("the default model");
    AppState::new(project, model, KICK_SOURCE.into()).expect("the kick's problem")
}

fn harness() -> Harness<'static, Host> {
    harness_with(kick_state(), egui::vec2(1200.0, 900.0), None, |_| {})
}

/// Clicks the solver button `label` until its job runs. The accessibility click on Fatigue ×N
/// is sometimes lost when this binary's GUI tests run side by side (4 of 22 full runs on the
/// 2-core machine: the job never started and the status stayed at the open, also after 10 s;
/// a stable id for the buttons did not help; root cause not found, noted on the GUI issue), so
/// a lost click is sent again, at most twice more.
fn click_until_running(harness: &mut Harness<'_, Host>, label: &str) {
    for _ in 0..3 {
        harness.get_by_label(label).click_accesskit();
        if step_until(harness, Duration::from_secs(2), |a| a.solver_panel().running()) {
            return;
        }
    }
    panic!(
        "{label} does not start the worker: {:?}",
        harness.state().app().status()
    );
}

/// Waits for the force pass of the displayed motion.
fn wait_for_forces(harness: &mut Harness<'_, Host>) {
    assert!(
        step_until(harness, Duration::from_secs(60), |a| a.forces_version()
            == Some(a.version())),
        "no force pass of the displayed motion"
    );
}

/// The library's evaluation of `motion` on `state`'s problem (snapshots kept for the forces).
fn library_evaluation(state: &AppState, motion: &sinew_optim::motion::SplineMotion) -> Evaluation {
    let mut ws = SampleWorkspace::new(&state.problem.body);
    let mut eval = Evaluation::default();
    state
        .problem
        .evaluate_samples(motion, &mut ws, true, &mut eval)
        .expect("the library evaluates the motion");
    eval
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn optimize_effort_after_a_repair_lowers_the_objective_within_epsilon() {
    let mut harness = harness();
    harness.step();
    harness.get_by_label("Repair").click();
    assert!(
        step_until(&mut harness, Duration::from_secs(300), |a| !a.repairing()
            && a.outcome().is_some()),
        "the repair did not finish"
    );
    let outcome = harness.state().app().outcome().cloned().expect("a repair outcome");
    assert!(outcome.feasible, "the kick repairs at {SAMPLES} samples: {outcome:?}");
    let repaired = harness.state().app().motion().clone();

    {
        let panel = harness.state_mut().app_mut().solver_panel_mut();
        panel.objective = ObjectiveChoice::Effort;
        panel.max_iterations = 2;
    }
    harness.step();
    let start = Instant::now();
    harness.get_by_label("Optimize").click_accesskit();
    harness.step();
    assert!(
        harness.state().app().solver_panel().running(),
        "Optimize starts the worker"
    );
    let version_at_start = harness.state().app().version();
    let mut saw_iterate_while_running = false;
    let mut longest_step = Duration::ZERO;
    let finished = step_until(&mut harness, Duration::from_secs(300), |a| {
        let panel = a.solver_panel();
        if panel.running() && panel.last_iterate().is_some() && a.version() > version_at_start {
            saw_iterate_while_running = true;
        }
        !panel.running()
    });
    // The UI steps stay short while the solver runs (it never waits on the worker).
    for _ in 0..3 {
        let t = Instant::now();
        harness.step();
        longest_step = longest_step.max(t.elapsed());
    }
    assert!(finished, "the optimization did not finish within 5 minutes");
    assert!(saw_iterate_while_running, "no iterate reached the display while it ran");
    let app = harness.state().app();
    let Some(JobResult::Optimized(o)) = app.solver_panel().outcome().cloned() else {
        panic!("no optimization outcome: {:?}", app.status());
    };
    let (j0, j1) = (o.initial_objective.unwrap(), o.final_objective.unwrap());
    eprintln!(
        "gui optimize (effort, {SAMPLES} samples, ≤ 2 iterations): J {j0:.6} → {j1:.6}, max K {:.4e}, {} iterations, \
         {:.1} s (wall, test build); {}",
        o.final_max_k,
        o.iterations,
        start.elapsed().as_secs_f64(),
        o.termination
    );
    assert_eq!(o.repair_iterations, None, "a feasible start is not repaired: {o:?}");
    assert!(!o.cancelled);
    assert!(o.feasible && o.final_max_k <= app.epsilon(), "{o:?}");
    assert!(j1 < j0, "effort should go down: J {j0} → {j1}");
    assert!((1..=2).contains(&o.iterations), "{o:?}");
    // The displayed motion is the result, and the library agrees on its K and its J.
    assert_eq!(app.motion(), &o.motion);
    assert_ne!(app.motion(), &repaired, "the displayed motion changed");
    let state = app.state();
    let k = state.problem.evaluate_once(app.motion()).unwrap().max_k();
    assert!(
        k <= app.epsilon() && close(k, o.final_max_k, 1e-9),
        "{k} vs {}",
        o.final_max_k
    );
    let mut ws = SampleWorkspace::new(&state.problem.body);
    let j = Objective::Effort
        .evaluate(&state.problem, app.motion(), &mut ws, None)
        .unwrap();
    // J agrees to the force QPs' tolerance (the interior-point solves start from other points).
    assert!(close(j, j1, 1e-6), "{j} vs {j1}");
    harness.get_by_label_contains("effort: max K");
    eprintln!(
        "longest UI step after the run {:.0} ms",
        longest_step.as_secs_f64() * 1e3
    );
}

#[test]
fn cancel_stops_a_fatigue_run() {
    let mut harness = harness();
    harness.step();
    {
        let panel = harness.state_mut().app_mut().solver_panel_mut();
        panel.objective = ObjectiveChoice::Height;
        panel.point = "ankle_r".into();
        panel.repetitions = 20;
        // Long enough to be cancelled midway: with a few iterations a repetition ends in well
        // under a second and a still-feasible optimum is kept for the next ones, so the whole
        // run could end before Cancel.
        panel.max_iterations = 200;
    }
    harness.step();
    click_until_running(&mut harness, "Fatigue ×20");
    assert!(
        step_until(&mut harness, Duration::from_secs(120), |a| a
            .solver_panel()
            .last_iterate()
            .is_some()),
        "no iterate"
    );
    let it = harness.state().app().solver_panel().last_iterate().cloned().unwrap();
    assert_eq!(it.repetition.map(|r| r.1), Some(20));
    harness.get_by_label_contains("repetition 1/20");
    let cancelled_at = Instant::now();
    harness.get_by_label("Cancel solver").click_accesskit();
    assert!(
        step_until(&mut harness, Duration::from_secs(120), |a| !a.solver_panel().running()),
        "Cancel did not stop the fatigue run"
    );
    eprintln!(
        "gui fatigue: stopped {:.2} s after Cancel",
        cancelled_at.elapsed().as_secs_f64()
    );
    let app = harness.state().app();
    let Some(JobResult::Fatigue(f)) = app.solver_panel().outcome().cloned() else {
        panic!("no fatigue outcome: {:?}", app.status());
    };
    assert!(f.run.cancelled, "{:?}", f.run.repetitions);
    assert!(f.run.repetitions.len() < 20, "{} repetitions", f.run.repetitions.len());
    assert_eq!(f.requested, 20);
    // The panel streamed the same repetitions; the fatigue plot draws them.
    assert_eq!(app.solver_panel().repetitions_done(), &f.run.repetitions[..]);
    let series = fatigue_series(&f.run.repetitions);
    if let Some(last) = f.run.repetitions.last() {
        let lowest = &series.last().unwrap().1;
        assert_eq!(lowest.len(), f.run.repetitions.len() + 1);
        assert_eq!(lowest.last().unwrap(), &[last.repetition as f64, last.lowest_fatigue]);
        assert!(last.lowest_fatigue < 1.0, "the body tired: {last:?}");
        assert_eq!(app.motion(), &f.run.last_motion, "the last repetition is shown");
    }
    harness.get_by_label_contains("cancelled after");
}

#[test]
fn removing_a_muscle_group_changes_k_per_sample_as_the_library_says() {
    let mut harness = harness();
    harness.step();
    wait_for_forces(&mut harness);
    let before: Vec<f64> = k_series(harness.state().app().forces().unwrap())
        .iter()
        .map(|p| p[1])
        .collect();
    let group = "quadriceps_r";
    assert!(
        harness
            .state_mut()
            .app_mut()
            .muscle_groups_mut()
            .set_removed(group, true),
        "the default model has {group}"
    );
    // And the left plantarflexors trained by half (the slider).
    let scaled = "soleus_gastroc_l";
    assert!(harness.state_mut().app_mut().muscle_groups_mut().set_scale(scaled, 1.5));
    harness.get_by_label("Muscle groups").click_accesskit();
    harness.step();
    let version = harness.state().app().version();
    // By accessibility action: the button may lie below the side panel's visible part.
    harness.get_by_label("Apply edits").click_accesskit();
    harness.step();
    assert!(harness.state().app().version() > version, "Apply rebuilds the session");
    wait_for_forces(&mut harness);
    let app = harness.state().app();
    let edits = vec![
        MuscleEditSpec {
            target: group.into(),
            scale: 0.0,
        },
        MuscleEditSpec {
            target: scaled.into(),
            scale: 1.5,
        },
    ];
    let mut applied = app.state().project.muscle_edits.clone();
    applied.sort_by(|a, b| a.target.cmp(&b.target));
    assert_eq!(applied, edits);
    // The library's evaluation of the displayed motion on the edited project.
    let mut project = Project::from_json_str(KICK_PROJECT, KICK_SOURCE).unwrap();
    project.solver.n_samples = SAMPLES;
    project.muscle_edits = edits;
    let model = project.resolve_model(std::path::Path::new(".")).unwrap();
    let edited = AppState::new(project, model, KICK_SOURCE.into()).unwrap();
    let eval = library_evaluation(&edited, app.motion());
    let after: Vec<f64> = k_series(app.forces().unwrap()).iter().map(|p| p[1]).collect();
    assert_eq!(after.len(), SAMPLES);
    for (i, (a, s)) in after.iter().zip(&eval.samples).enumerate() {
        assert!(close(*a, s.k, 1e-9), "sample {i}: K {a} shown, {} by the library", s.k);
    }
    let changed = before
        .iter()
        .zip(&after)
        .filter(|(b, a)| (**a - **b).abs() > 1e-3 * b.abs().max(1.0))
        .count();
    eprintln!(
        "without {group}, {scaled} ×1.5: max K {:.4e} → {:.4e}, {changed} of {SAMPLES} samples changed",
        before.iter().copied().fold(0.0, f64::max),
        after.iter().copied().fold(0.0, f64::max)
    );
    assert!(
        changed > 0,
        "removing {group} changed no sample's K: {before:?} vs {after:?}"
    );
    // The removed muscles carry no force and have no line in the force plot.
    let members = &app.state().problem.body.model.group(group).unwrap().muscles;
    for &m in members {
        assert!(force_share_series(app.forces().unwrap(), m).is_empty(), "muscle {m}");
    }
}

#[test]
fn the_plots_draw_the_library_k_and_forces() {
    let mut harness = harness();
    harness.step();
    wait_for_forces(&mut harness);
    let app = harness.state().app();
    let state = app.state();
    let forces = app.forces().unwrap();
    let eval = library_evaluation(state, app.motion());
    let t_f = app.motion().t_f;
    let (k, log_k, zmp) = (k_series(forces), k_log_series(forces), zmp_series(forces));
    assert_eq!(k.len(), SAMPLES);
    for (i, s) in eval.samples.iter().enumerate() {
        let t = state.problem.sample_u(i) * t_f;
        assert!(close(k[i][0], t, 1e-12), "sample {i} time");
        assert!(close(k[i][1], s.k, 1e-9), "sample {i}: K {} vs {}", k[i][1], s.k);
        assert!(
            close(10f64.powf(log_k[i][1]), s.k.max(K_FLOOR), 1e-9),
            "sample {i} log K"
        );
    }
    let library_zmp: Vec<[f64; 2]> = eval.samples.iter().filter_map(|s| s.zmp).map(|p| [p.z, p.x]).collect();
    assert_eq!(zmp.len(), library_zmp.len());
    for (a, b) in zmp.iter().zip(&library_zmp) {
        assert!(close(a[0], b[0], 1e-9) && close(a[1], b[1], 1e-9), "{a:?} vs {b:?}");
    }
    let n_muscles = state.problem.body.model.muscles.len();
    let mut lines = 0;
    for m in 0..n_muscles {
        let series = force_share_series(forces, m);
        let expected: Vec<[f64; 2]> = eval
            .bases
            .iter()
            .enumerate()
            .filter(|(_, b)| b.max_forces()[m] > 0.0)
            .map(|(i, b)| [state.problem.sample_u(i) * t_f, b.forces()[m] / b.max_forces()[m]])
            .collect();
        assert_eq!(series.len(), expected.len(), "muscle {m}");
        for (a, b) in series.iter().zip(&expected) {
            assert!(
                close(a[0], b[0], 1e-12) && close(a[1], b[1], 1e-9),
                "muscle {m}: {a:?} vs {b:?}"
            );
        }
        lines += usize::from(!series.is_empty());
    }
    assert!(
        lines > n_muscles / 2,
        "most muscles have a force line: {lines} of {n_muscles}"
    );
    // Every tab draws (headless: the plot widgets lay out without panicking), the K tab first.
    harness.get_by_label("K per sample");
    for tab in ["Forces", "ZMP path", "Fatigue", "K per sample"] {
        harness.get_by_label(tab).click();
        harness.run_steps(2);
    }
    harness.get_by_label("Forces").click();
    harness.run_steps(2);
    assert!(
        harness.query_all_by_label("muscles").next().is_some(),
        "the muscle picker is shown"
    );
}

#[test]
fn pointing_at_the_head_names_it_and_a_click_selects_it() {
    let mut harness = harness();
    harness.step();
    wait_for_forces(&mut harness);
    harness.run_steps(2);
    let model = &harness.state().app().model().clone();
    let head = model.bodies.iter().position(|b| b.name == "head").expect("a head");
    // The head's capsule: nothing is in front of it from the default camera.
    let scene = harness.state().app().scene();
    let i = scene
        .labels
        .iter()
        .position(|l| *l == Pick::Segment(head))
        .expect("the head is drawn");
    let c = scene.instances[i];
    let mid = 0.5 * (glam::Vec3::new(c.a[0], c.a[1], c.a[2]) + glam::Vec3::new(c.b[0], c.b[1], c.b[2]));
    let pos = harness.state().app().screen_position(mid).expect("the head is in view");
    harness.hover_at(pos);
    harness.run_steps(3);
    assert!(
        harness.query_by_label_contains("segment head").is_some(),
        "a tooltip names the head"
    );
    harness.drag_at(pos);
    harness.drop_at(pos);
    harness.run_steps(2);
    assert_eq!(harness.state().app().selected(), Some(Pick::Segment(head)));
    assert!(harness.query_by_label_contains("Selected:").is_some());
    // A click on the empty sky (the viewport's top left corner) clears it.
    let rect = harness.state().app().viewport_rect().expect("a viewport");
    let sky = rect.left_top() + egui::vec2(12.0, 40.0);
    harness.drag_at(sky);
    harness.drop_at(sky);
    harness.run_steps(2);
    assert_eq!(harness.state().app().selected(), None);
}

#[test]
fn closeness_weights_are_edited_per_dof_in_the_panel() {
    let mut harness = harness();
    harness.step();
    // The force pass's results change the side panel's contents when they arrive: let them
    // arrive first.
    wait_for_forces(&mut harness);
    harness.state_mut().app_mut().solver_panel_mut().objective = ObjectiveChoice::Closeness;
    harness.run_steps(2);
    harness.get_by_label("closeness weights (all 1)").click();
    // Let the section finish opening (its animation) before setting a value in it: on a loaded
    // 2-core CI run the value set two frames after the click was once not taken; the cause was
    // not pinned down, so the test also waited for the force pass above.
    step_until(&mut harness, Duration::from_millis(300), |_| false);
    let dofs = harness.state().app().project().dofs.clone();
    let hip = dofs.iter().position(|d| d == "hip_flexion_r").expect("hip_flexion_r");
    harness.get_by_label("hip_flexion_r weight").set_value_accesskit(2.5);
    harness.run_steps(2);
    let weights = harness.state().app().solver_panel().closeness_weights.clone();
    assert_eq!(weights[hip], 2.5);
    assert_eq!(weights.iter().filter(|w| **w != 1.0).count(), 1);
    assert!(harness.query_by_label("closeness weights (1 changed)").is_some());
    harness.get_by_label("all 1").click();
    harness.run_steps(2);
    assert!(
        harness
            .state()
            .app()
            .solver_panel()
            .closeness_weights
            .iter()
            .all(|w| *w == 1.0)
    );
}

#[test]
fn after_a_fatigue_run_the_colours_are_those_of_the_tired_body_until_an_edit() {
    let mut harness = harness();
    harness.step();
    {
        let panel = harness.state_mut().app_mut().solver_panel_mut();
        panel.objective = ObjectiveChoice::Effort;
        panel.repetitions = 2;
        panel.max_iterations = 1;
    }
    harness.step();
    click_until_running(&mut harness, "Fatigue ×2");
    assert!(
        step_until(&mut harness, Duration::from_secs(600), |a| !a.solver_panel().running()),
        "the fatigue run did not end"
    );
    let app = harness.state().app();
    let Some(JobResult::Fatigue(f)) = app.solver_panel().outcome().cloned() else {
        panic!("no fatigue outcome: {:?}", app.status());
    };
    assert_eq!(f.run.repetitions.len(), 2, "{:?}", app.status());
    // Repetition 2 was performed by the body tired by repetition 1 (and its rest).
    let tired = f.run.factors[0].clone();
    let lowest = tired.iter().copied().fold(1.0, f64::min);
    assert!(lowest < 1.0, "repetition 1 tired some muscle");
    let (r, shown_lowest) = app.colour_body().expect("the colours follow the run's body");
    assert_eq!(r, 2);
    assert_eq!(shown_lowest, lowest);
    assert!(
        harness
            .query_by_label_contains("colours and K: the body of fatigue repetition 2")
            .is_some()
    );
    wait_for_forces(&mut harness);

    // The colours' f^max are the tired body's, sample by sample: the library's evaluation of the
    // shown motion with those factors.
    let app = harness.state().app();
    let mut problem = (*app_state_problem(app)).clone();
    problem.body.fatigue.copy_from_slice(&tired);
    let eval = library_evaluation_of(&problem, app.motion());
    let forces = app.forces().expect("a force pass");
    let tired_muscle = tired.iter().position(|f| *f == lowest).expect("the most tired muscle");
    for (s, base) in forces.samples.iter().zip(&eval.bases) {
        for (m, (a, b)) in s.max.iter().zip(base.max_forces()).enumerate() {
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "sample at {} s, muscle {m}: {a} vs {b}",
                s.t
            );
        }
    }
    let fresh = library_evaluation_of(&app_state_problem(app), app.motion());
    let (t0, f0) = (
        forces.samples[0].max[tired_muscle],
        fresh.bases[0].max_forces()[tired_muscle],
    );
    assert!(
        t0 < f0,
        "the tired muscle's f^max is below the fresh one's: {t0} vs {f0}"
    );

    // An edit goes back to the fresh body.
    let ctx = harness.ctx.clone();
    harness
        .state_mut()
        .app_mut()
        .command(&ctx, super::keyframe_editor::EditCommand::Add { u: 0.5 });
    harness.run_steps(2);
    assert_eq!(harness.state().app().colour_body(), None);
    wait_for_forces(&mut harness);
    let app = harness.state().app();
    let fresh = library_evaluation_of(&app_state_problem(app), app.motion());
    let forces = app.forces().expect("a force pass");
    assert!((forces.samples[0].max[tired_muscle] - fresh.bases[0].max_forces()[tired_muscle]).abs() < 1e-9);
}

/// The app's problem.
fn app_state_problem(app: &super::app::SinewApp) -> std::sync::Arc<sinew_optim::feasibility::FeasibilityProblem> {
    std::sync::Arc::clone(&app.state().problem)
}

/// The library's evaluation of `motion` on `problem` (snapshots kept).
fn library_evaluation_of(
    problem: &sinew_optim::feasibility::FeasibilityProblem,
    motion: &sinew_optim::motion::SplineMotion,
) -> Evaluation {
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem
        .evaluate_samples(motion, &mut ws, true, &mut eval)
        .expect("the library evaluates the motion");
    eval
}
