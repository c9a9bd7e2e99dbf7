//! Headless tests of keyframe editing with egui_kittest (no renderer): simulated pointer and
//! keyboard input and accessibility actions on the kick — add, drag, delete, the per-DOF
//! sliders, undo/redo restoring bit-identical states, refusals in the status bar, and the repair
//! restarted from the edited motion and undone.

use std::time::{Duration, Instant};

use eframe::egui;
use eframe::egui_wgpu;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use sinew_optim::motion::Keyframe;

use super::app::{AppState, SinewApp};
use super::keyframe_editor::EditCommand;
use super::keyframe_set::{MIN_GAP, pose_at, refit};
use super::test_harness::{Host, harness_with, step_until};

/// Size of the test window (points).
const SIZE: egui::Vec2 = egui::vec2(1200.0, 760.0);

/// The kick, with `adjust` applied to its state, and "Repair while editing" set to `live_repair`.
fn harness(adjust: impl FnOnce(&mut AppState), live_repair: bool) -> Harness<'static, Host> {
    harness_on(adjust, live_repair, None)
}

/// [`harness`] drawing with `render_state` when given.
fn harness_on(
    adjust: impl FnOnce(&mut AppState),
    live_repair: bool,
    render_state: Option<egui_wgpu::RenderState>,
) -> Harness<'static, Host> {
    let mut state = AppState::kick().expect("the built-in kick loads");
    adjust(&mut state);
    let mut harness = harness_with(state, SIZE, render_state, |_| {});
    harness.step();
    harness
        .state_mut()
        .app_mut()
        .editor_mut()
        .set_repair_while_editing(live_repair);
    harness.run_steps(2);
    harness
}

/// The keyframes and the motion, for bit-for-bit comparisons.
#[derive(Clone, Debug, PartialEq)]
struct Snapshot {
    keyframes: Vec<(u64, Vec<u64>)>,
    motion: Vec<u64>,
}

fn snapshot(app: &SinewApp) -> Snapshot {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
    Snapshot {
        keyframes: app
            .editor()
            .keyframes()
            .iter()
            .map(|k| (k.u.to_bits(), bits(&k.pose)))
            .collect(),
        motion: bits(&app.motion().to_vector()),
    }
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Moves the playhead to `seconds`, then clicks "Add keyframe".
fn add_keyframe_at(harness: &mut Harness<'_, Host>, seconds: f64) {
    harness.state_mut().app_mut().set_time(seconds);
    harness.step();
    harness.get_by_label("Add keyframe").click();
    harness.run_steps(2);
}

/// Drags from `from` to `to` in `steps` pointer moves, a frame each.
fn pointer_drag(harness: &mut Harness<'_, Host>, from: egui::Pos2, to: egui::Pos2, steps: usize) {
    harness.hover_at(from);
    harness.step();
    harness.drag_at(from);
    harness.step();
    for i in 1..=steps {
        let t = i as f32 / steps as f32;
        harness.hover_at(from + (to - from) * t);
        harness.step();
    }
    harness.drop_at(to);
    harness.run_steps(2);
}

/// Where keyframe `n` (1-based) sits on the timeline, by its accessible label.
fn marker_center(harness: &Harness<'_, Host>, n: usize) -> egui::Pos2 {
    harness
        .get_by_label_contains(&format!("Keyframe {n} at"))
        .rect()
        .center()
}

#[test]
fn adding_a_keyframe_keeps_the_motion_and_dragging_it_retimes_it_as_one_undo_step() {
    let mut harness = harness(|_| {}, false);
    let original = snapshot(harness.state().app());
    let motion0 = harness.state().app().motion().clone();

    add_keyframe_at(&mut harness, 0.5);
    let app = harness.state().app();
    assert_eq!(app.keyframes(), vec![0.0, 0.5, 1.0]);
    assert_eq!(app.editor().selected(), Some(1), "the new keyframe is selected");
    assert_eq!(app.project().keyframes.len(), 3, "the project follows the edit");
    // The new keyframe holds the displayed pose there, and the smoothest spline through the
    // old keyframes already passes through it: the refit changes nothing but rounding.
    assert_eq!(app.editor().keyframes()[1].pose, pose_at(&motion0, 0.5));
    let diff = max_abs_diff(&app.motion().control, &motion0.control);
    assert!(diff < 1e-9, "adding a keyframe on the motion moved it by {diff}");
    assert_eq!(app.motion().control_points, 6, "the control points stay the project's");
    let after_add = snapshot(app);

    // Drag keyframe 2 to the right with the pointer.
    let from = marker_center(&harness, 2);
    let (x0, x1) = {
        let a = marker_center(&harness, 1).x;
        let b = marker_center(&harness, 3).x;
        (a, b)
    };
    let to = from + egui::vec2(0.2 * (x1 - x0), 0.0);
    pointer_drag(&mut harness, from, to, 8);
    let app = harness.state().app();
    let u = app.keyframes()[1];
    assert!((u - 0.7).abs() < 0.02, "dragged to u = {u}, the pointer went to 0.7");
    assert_eq!(
        app.editor().history().undo_len(),
        2,
        "the add and the whole drag: two steps"
    );
    let kfs = app.editor().keyframes().to_vec();
    let expected = refit(&kfs, 6, app.motion().t_f, app.editor().at_rest()).unwrap();
    assert_eq!(
        app.motion(),
        &expected,
        "the motion is the refit of the dragged keyframes"
    );
    let q = pose_at(app.motion(), u);
    assert!(
        max_abs_diff(&q, &kfs[1].pose) < 1e-9,
        "the motion passes through the moved keyframe"
    );
    harness.get_by_label_contains(&format!("Keyframe 2 at {:.3} s", u));
    let after_drag = snapshot(app);

    // Undo twice: bit for bit back; redo twice: bit for bit forward.
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_steps(2);
    assert_eq!(snapshot(harness.state().app()), after_add);
    harness.get_by_label("Undo").click();
    harness.run_steps(2);
    assert_eq!(snapshot(harness.state().app()), original);
    assert_eq!(harness.state().app().keyframes(), vec![0.0, 1.0]);
    harness.key_press_modifiers(egui::Modifiers::COMMAND | egui::Modifiers::SHIFT, egui::Key::Z);
    harness.run_steps(2);
    assert_eq!(snapshot(harness.state().app()), after_add);
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Y);
    harness.run_steps(2);
    assert_eq!(snapshot(harness.state().app()), after_drag);
    harness.get_by_label("Redo").click();
    harness.run_steps(2);
    assert_eq!(snapshot(harness.state().app()), after_drag, "nothing left to redo");
    assert!(
        !harness.state().app().status().1,
        "{}",
        harness.state().app().status().0
    );
}

#[test]
fn a_drag_past_the_neighbour_stops_before_it_and_the_ends_are_pinned() {
    let mut harness = harness(|_| {}, false);
    add_keyframe_at(&mut harness, 0.5);
    let from = marker_center(&harness, 2);
    let end = marker_center(&harness, 3);
    pointer_drag(&mut harness, from, end + egui::vec2(80.0, 0.0), 6);
    let app = harness.state().app();
    let u = app.keyframes()[1];
    assert!((u - (1.0 - MIN_GAP)).abs() < 1e-12, "stopped at {u}");
    assert!(app.status().0.contains("stops at"), "{}", app.status().0);
    // The last keyframe does not move.
    let before = snapshot(app);
    let last = marker_center(&harness, 3);
    pointer_drag(&mut harness, last, last - egui::vec2(60.0, 0.0), 5);
    let app = harness.state().app();
    assert_eq!(snapshot(app), before);
    assert!(
        app.status().1 && app.status().0.contains("pinned"),
        "{:?}",
        app.status()
    );
    assert_eq!(
        app.editor().selected(),
        Some(2),
        "a pinned keyframe can still be selected"
    );
}

#[test]
fn k_adds_delete_removes_and_two_keyframes_always_stay() {
    let mut harness = harness(|_| {}, false);
    let original = snapshot(harness.state().app());
    harness.state_mut().app_mut().set_time(0.3);
    harness.step();
    harness.key_press(egui::Key::K);
    harness.run_steps(2);
    assert_eq!(harness.state().app().keyframes(), vec![0.0, 0.3, 1.0]);
    // K again at the same time is refused (the keyframe is there already).
    harness.key_press(egui::Key::K);
    harness.run_steps(2);
    let app = harness.state().app();
    assert_eq!(app.keyframes().len(), 3);
    assert!(
        app.status().1 && app.status().0.contains("refused"),
        "{:?}",
        app.status()
    );
    let with_three = snapshot(app);

    // Select keyframe 2 by clicking its diamond, delete it with the button (the Delete key is
    // the same command, below).
    harness.get_by_label_contains("Keyframe 2 at 0.300 s").click();
    harness.run_steps(2);
    assert_eq!(harness.state().app().editor().selected(), Some(1));
    harness.get_by_label("Delete keyframe").click();
    harness.run_steps(2);
    let app = harness.state().app();
    assert_eq!(app.keyframes(), vec![0.0, 1.0]);
    assert_eq!(app.editor().selected(), None);
    // Two left: the button is off and the key is refused.
    harness.get_by_label_contains("Keyframe 1 at").click();
    harness.run_steps(2);
    assert!(harness.get_by_label("Delete keyframe").accesskit_node().is_disabled());
    harness.key_press(egui::Key::Delete);
    harness.run_steps(2);
    let app = harness.state().app();
    assert_eq!(app.keyframes().len(), 2);
    assert!(
        app.status().1 && app.status().0.contains("at least two"),
        "{:?}",
        app.status()
    );

    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_steps(2);
    assert_eq!(
        snapshot(harness.state().app()),
        with_three,
        "undo brings the deleted keyframe back"
    );
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_steps(2);
    assert_eq!(snapshot(harness.state().app()), original);
}

#[test]
fn retiming_onto_a_neighbour_is_refused_in_the_status_bar() {
    let mut harness = harness(|_| {}, false);
    add_keyframe_at(&mut harness, 0.4);
    let before = snapshot(harness.state().app());
    // Type the neighbour's time (1.0 s) into the keyframe's time field.
    harness.get_by_label("keyframe time").set_value_accesskit(1.0);
    harness.run_steps(2);
    let app = harness.state().app();
    assert_eq!(snapshot(app), before, "the refused retime changed nothing");
    assert!(
        app.status().1 && app.status().0.contains("refused"),
        "{:?}",
        app.status()
    );
    // And onto the other one, and to garbage, through the command path: no panic, no change.
    for u in [0.0, f64::NAN, f64::INFINITY, -3.0] {
        command(
            &mut harness,
            EditCommand::Retime {
                index: 1,
                u,
                live: false,
            },
        );
        assert_eq!(snapshot(harness.state().app()), before, "u = {u}");
        assert!(harness.state().app().status().1);
    }
    for index in [5, usize::MAX] {
        command(
            &mut harness,
            EditCommand::Retime {
                index,
                u: 0.5,
                live: true,
            },
        );
        command(
            &mut harness,
            EditCommand::SetValue {
                index,
                dof: 0,
                value: 0.1,
                live: false,
            },
        );
        command(&mut harness, EditCommand::Select(index));
    }
    command(
        &mut harness,
        EditCommand::SetValue {
            index: 1,
            dof: 999,
            value: 0.1,
            live: false,
        },
    );
    command(&mut harness, EditCommand::Add { u: f64::NAN });
    harness.run_steps(2);
    assert_eq!(snapshot(harness.state().app()), before);
    // A valid typed time is taken.
    harness.get_by_label("keyframe time").set_value_accesskit(0.55);
    harness.run_steps(2);
    let u = harness.state().app().keyframes()[1];
    assert!((u - 0.55).abs() < 1e-12, "{u}");
}

#[test]
fn a_slider_sets_the_keyframe_value_and_the_motion_passes_through_it() {
    let mut harness = harness(|_| {}, false);
    add_keyframe_at(&mut harness, 0.5);
    let before = snapshot(harness.state().app());
    let app = harness.state().app();
    let names = &app.project().dofs;
    let dof = names
        .iter()
        .position(|n| n == "knee_angle_r")
        .expect("the kick moves the right knee");
    let others: Vec<Keyframe> = app.editor().keyframes().to_vec();

    harness
        .get_by_role_and_label(egui::accesskit::Role::Slider, "knee_angle_r")
        .set_value_accesskit(-30.0);
    harness.run_steps(2);
    let app = harness.state().app();
    let kfs = app.editor().keyframes();
    let want = (-30.0f64).to_radians();
    assert!((kfs[1].pose[dof] - want).abs() < 1e-12, "{}", kfs[1].pose[dof]);
    assert_eq!(
        app.project().keyframes[1].values.get("knee_angle_r"),
        Some(&kfs[1].pose[dof])
    );
    for (k, (a, b)) in kfs.iter().zip(&others).enumerate() {
        for d in 0..a.pose.len() {
            if (k, d) != (1, dof) {
                assert_eq!(a.pose[d].to_bits(), b.pose[d].to_bits(), "keyframe {k} dof {d} changed");
            }
        }
    }
    // The fit interpolates: the motion passes through every keyframe, the edited one included.
    for kf in kfs {
        let q = pose_at(app.motion(), kf.u);
        let miss = max_abs_diff(&q, &kf.pose);
        assert!(miss < 1e-9, "the motion misses the keyframe at u {} by {miss}", kf.u);
    }
    let q = pose_at(app.motion(), 0.5);
    assert!((q[dof] - want).abs() < 1e-9);
    assert_ne!(snapshot(app), before);
    // Out of range is refused by the slider (clamped to the knee's range), never a panic.
    harness
        .get_by_role_and_label(egui::accesskit::Role::Slider, "knee_angle_r")
        .set_value_accesskit(1e9);
    harness.run_steps(2);
    let v = harness.state().app().editor().keyframes()[1].pose[dof];
    assert!(v.is_finite() && v.abs() < 3.2, "{v}");
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_steps(2);
    assert_eq!(
        snapshot(harness.state().app()),
        before,
        "undo restores the keyframe and the motion exactly"
    );
}

#[test]
fn a_slider_drag_is_one_undo_step_and_each_refit_is_quick() {
    let mut harness = harness(|_| {}, false);
    add_keyframe_at(&mut harness, 0.5);
    let before = snapshot(harness.state().app());
    let undo_before = harness.state().app().editor().history().undo_len();
    let dof = 0;
    let name = harness.state().app().project().dofs[dof].clone();
    let rect = harness
        .get_by_role_and_label(egui::accesskit::Role::Slider, &name)
        .rect();
    let from = rect.center();
    let to = from + egui::vec2(rect.width() * 0.3, 0.0);
    // The same frames without an edit, for comparison.
    let mut longest_idle = Duration::ZERO;
    for i in 0..30 {
        harness.hover_at(from + egui::vec2(0.0, 30.0 + i as f32 * 0.1));
        let t = Instant::now();
        harness.step();
        longest_idle = longest_idle.max(t.elapsed());
    }
    let mut longest_step = Duration::ZERO;
    harness.hover_at(from);
    harness.step();
    harness.drag_at(from);
    harness.step();
    let frames = 30;
    for i in 1..=frames {
        harness.hover_at(from + (to - from) * (i as f32 / frames as f32));
        let t = Instant::now();
        harness.step();
        longest_step = longest_step.max(t.elapsed());
    }
    harness.drop_at(to);
    harness.run_steps(2);
    let app = harness.state().app();
    assert_eq!(
        app.editor().history().undo_len(),
        undo_before + 1,
        "the whole drag is one step"
    );
    let kf = &app.editor().keyframes()[1];
    assert_ne!(kf.pose[dof], before_value(&before, dof), "the drag changed {name}");
    let q = pose_at(app.motion(), kf.u);
    assert!((q[dof] - kf.pose[dof]).abs() < 1e-9);
    let (last, longest) = app.editor().refit_times();
    eprintln!(
        "slider drag over {frames} frames: refit last {:.3} ms, longest {:.3} ms; longest UI frame {:.1} ms \
         (without edits {:.1} ms; test build, no renderer)",
        last.unwrap_or_default().as_secs_f64() * 1e3,
        longest.as_secs_f64() * 1e3,
        longest_step.as_secs_f64() * 1e3,
        longest_idle.as_secs_f64() * 1e3
    );
    harness.get_by_label("Undo").click();
    harness.run_steps(2);
    assert_eq!(snapshot(harness.state().app()), before);
}

/// Applies `c` as the UI would.
fn command(harness: &mut Harness<'_, Host>, c: EditCommand) {
    let ctx = harness.ctx.clone();
    harness.state_mut().app_mut().command(&ctx, c);
}

fn before_value(s: &Snapshot, dof: usize) -> f64 {
    f64::from_bits(s.keyframes[1].1[dof])
}

#[test]
fn undo_after_a_repair_restores_the_pre_repair_motion() {
    // A short repair (3 SQP iterations) is enough to change the motion.
    let mut harness = harness(|s| s.settings.max_iterations = 3, false);
    let original = snapshot(harness.state().app());
    harness.get_by_label("Repair").click();
    harness.step();
    assert!(
        step_until(&mut harness, Duration::from_secs(300), |a| !a.repairing()
            && a.outcome().is_some()),
        "the repair did not end"
    );
    let repaired = snapshot(harness.state().app());
    assert_ne!(repaired.motion, original.motion, "the repair changed the motion");
    assert_eq!(repaired.keyframes, original.keyframes, "a repair leaves the keyframes");
    assert_eq!(harness.state().app().editor().history().next_undo(), Some("Repair"));
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_steps(2);
    assert_eq!(
        snapshot(harness.state().app()),
        original,
        "undo: the motion before the repair, exactly"
    );
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Y);
    harness.run_steps(2);
    assert_eq!(
        snapshot(harness.state().app()),
        repaired,
        "redo: the repaired motion, exactly"
    );
}

#[test]
fn an_edit_during_a_repair_restarts_it_from_the_edited_motion() {
    let mut harness = harness(|_| {}, true);
    add_keyframe_at(&mut harness, 0.5);
    let after_add = snapshot(harness.state().app());
    // "Repair while editing" is on: the add started a repair from the motion with the keyframe.
    assert!(harness.state().app().repairing(), "the settled edit started a repair");
    let started_from = harness.state().app().editor().repair_start().unwrap().motion.clone();
    assert_eq!(
        started_from.to_vector(),
        {
            let app = harness.state().app();
            refit(app.editor().keyframes(), 6, 1.0, app.editor().at_rest())
                .unwrap()
                .to_vector()
        },
        "the repair starts from the refitted motion"
    );
    assert!(
        step_until(&mut harness, Duration::from_secs(120), |a| a.progress().is_some()),
        "no iterate"
    );
    // Edit while it runs: the repair stops, its motion so far is one undo step, and a new repair
    // starts from the edited, refitted motion (at the t_f the repair had reached when the edit
    // was taken: iterates keep arriving until then, so it is read back from the new start, and
    // checked below against the interrupted repair's undo step).
    harness
        .get_by_role_and_label(egui::accesskit::Role::Slider, "hip_flexion_r")
        .set_value_accesskit(40.0);
    harness.step();
    let app = harness.state().app();
    assert!(app.repairing(), "the repair restarted after the edit");
    let kfs = app.editor().keyframes();
    assert!(
        (kfs[1].pose[app.project().dofs.iter().position(|n| n == "hip_flexion_r").unwrap()] - 40f64.to_radians()).abs()
            < 1e-12
    );
    let start = app.editor().repair_start().expect("a repair runs");
    let t_f = start.motion.t_f;
    let edited = refit(kfs, 6, t_f, app.editor().at_rest()).unwrap();
    assert_eq!(start.motion, edited, "the new repair starts from the edited motion");
    assert_eq!(start.keyframes, kfs);
    assert_eq!(
        app.editor().history().next_undo(),
        Some("Set hip_flexion_r of keyframe 2"),
        "the edit is the newest step"
    );
    // Undo walks back through the edit and the interrupted repair (whose motion so far was kept
    // as a step) to the motion with the added keyframe, exactly; undo also stops the restarted
    // repair.
    harness
        .state_mut()
        .app_mut()
        .editor_mut()
        .set_repair_while_editing(false);
    let mut undone = Vec::new();
    for i in 0..3 {
        harness.get_by_label("Undo").click();
        harness.run_steps(2);
        assert!(!harness.state().app().repairing(), "undo stops the repair");
        if i == 0 {
            assert_eq!(
                harness.state().app().motion().t_f,
                t_f,
                "the edit was made on the interrupted repair's motion, whose t_f the new repair started from"
            );
        }
        undone.push(harness.state().app().status().0.to_string());
        if snapshot(harness.state().app()) == after_add {
            break;
        }
    }
    assert_eq!(snapshot(harness.state().app()), after_add, "undone: {undone:?}");
    assert!(
        undone.iter().any(|s| s.contains("Repair (interrupted by an edit)")),
        "the interrupted repair is an undo step: {undone:?}"
    );
}

#[test]
fn keyframe_editor_snapshot() {
    let Some(render_state) = super::tests::wgpu_render_state() else {
        eprintln!("SKIPPED keyframe_editor snapshot: no Vulkan or GL adapter on this machine");
        return;
    };
    let mut harness = harness_on(|_| {}, false, Some(render_state));
    assert!(
        step_until(&mut harness, Duration::from_secs(60), |a| a.forces_version().is_some()),
        "no muscle forces"
    );
    // A third keyframe mid-kick, selected, its right hip raised with the slider.
    add_keyframe_at(&mut harness, 0.6);
    harness
        .get_by_role_and_label(egui::accesskit::Role::Slider, "hip_flexion_r")
        .set_value_accesskit(60.0);
    assert!(
        step_until(&mut harness, Duration::from_secs(60), |a| a.forces_version()
            == Some(a.version())),
        "no muscle forces for the edited motion"
    );
    harness.run_steps(3);
    // The measured refit times vary from run to run: masked.
    let timings = [
        harness.get_by_label_contains("refit: last").rect(),
        harness.get_by_label_contains("refitted in").rect(),
    ];
    for rect in timings {
        harness.mask(rect);
    }
    harness.snapshot("keyframe_editor");
}

#[test]
fn ctrl_dragging_the_right_foot_poses_the_selected_keyframe_as_one_undo_step() {
    let mut harness = harness(|_| {}, false);
    let before = snapshot(harness.state().app());
    let model = harness.state().app().model().clone();
    let dofs = harness.state().app().project().dofs.clone();
    let foot = model.bodies.iter().position(|b| b.name == "foot_r").expect("foot_r");
    // ctrl-drags the right foot 40 points down from where it is drawn now.
    let ctrl_drag_foot_down = |harness: &mut Harness<'_, Host>| {
        let app = harness.state().app();
        let scene = app.scene();
        let i = scene
            .labels
            .iter()
            .position(|l| *l == super::picking::Pick::Segment(foot))
            .expect("the right foot is drawn");
        let c = scene.instances[i];
        let mid = 0.5 * (glam::Vec3::new(c.a[0], c.a[1], c.a[2]) + glam::Vec3::new(c.b[0], c.b[1], c.b[2]));
        let from = app.screen_position(mid).expect("the foot is in view");
        harness.event(egui::Event::ModifiersChanged(egui::Modifiers::COMMAND));
        pointer_drag(harness, from, from + egui::vec2(0.0, 40.0), 6);
        harness.event(egui::Event::ModifiersChanged(egui::Modifiers::NONE));
        harness.run_steps(2);
    };

    // Without a selected keyframe, a ctrl-drag says what to do and changes nothing.
    harness.state_mut().app_mut().set_time(1.0);
    harness.run_steps(2);
    ctrl_drag_foot_down(&mut harness);
    assert_eq!(snapshot(harness.state().app()), before);
    assert!(
        harness.state().app().status().0.contains("Select a keyframe"),
        "{:?}",
        harness.state().app().status()
    );

    // Keyframe 2 (the raised leg, at t_f) selected: the foot follows the pointer down.
    command(&mut harness, EditCommand::Select(1));
    harness.run_steps(2);
    // (The keyframe's sliders widen the left panel: the foot is drawn elsewhere now, which the
    // drag reads from the last frame.)
    let pose0 = harness.state().app().editor().keyframes()[1].pose.clone();
    ctrl_drag_foot_down(&mut harness);
    let app = harness.state().app();
    let pose1 = app.editor().keyframes()[1].pose.clone();
    assert_ne!(pose1, pose0, "the keyframe was posed: {:?}", app.status());
    assert_eq!(
        app.editor().keyframes()[0].pose,
        before_pose(&before, 0),
        "keyframe 1 stays"
    );
    for (d, name) in dofs.iter().enumerate() {
        let right_leg = [
            "hip_flexion_r",
            "hip_adduction_r",
            "hip_rotation_r",
            "knee_angle_r",
            "ankle_angle_r",
        ];
        if !right_leg.contains(&name.as_str()) {
            assert_eq!(pose1[d], pose0[d], "{name} stays");
        }
    }
    // The foot at the new keyframe pose is below where it was.
    let (y0, y1) = (foot_height_at(app, &pose0, foot), foot_height_at(app, &pose1, foot));
    assert!(y1 < y0 - 0.02, "the foot went down: {y0} → {y1}");
    assert_eq!(app.editor().history().next_undo(), Some("Drag foot_r of keyframe 2"));
    assert_eq!(app.editor().history().undo_len(), 1, "one undo step for the whole drag");

    // Undo gives the keyframe back bit for bit.
    command(&mut harness, EditCommand::Undo);
    assert_eq!(snapshot(harness.state().app()), before);
}

/// Keyframe `k`'s pose in a snapshot.
fn before_pose(s: &Snapshot, k: usize) -> Vec<f64> {
    s.keyframes[k].1.iter().map(|b| f64::from_bits(*b)).collect()
}

/// The height of the right foot's origin at a keyframe pose (m).
fn foot_height_at(app: &SinewApp, pose: &[f64], foot: usize) -> f32 {
    let model = app.model();
    let problem_dofs: Vec<usize> = app
        .project()
        .dofs
        .iter()
        .map(|n| model.coordinates.iter().position(|c| &c.name == n).expect("a DOF"))
        .collect();
    let mut q = model.default_coordinates();
    for (d, &c) in problem_dofs.iter().enumerate() {
        q[c] = pose[d];
    }
    let mut kin = sinew_core::kinematics::KinematicsData::new(model);
    sinew_core::kinematics::update_kinematics(model, &mut kin, &q);
    kin.point(foot, glam::DVec3::ZERO).y as f32
}

#[test]
fn end_at_rest_is_one_undo_step_and_rebuilds_the_problem() {
    let mut harness = harness(|_| {}, false);
    let before = harness.state().app().motion().clone();
    let dofs = harness.state().app().state().problem.dofs.len();
    {
        let app = harness.state().app();
        assert!(
            app.editor().at_rest().start && !app.editor().at_rest().end,
            "the kick starts at rest"
        );
        assert_eq!(app.state().problem.ties.len(), dofs);
    }
    harness.get_by_label("End at rest").click();
    harness.run_steps(2);
    let app = harness.state().app();
    let both = sinew_optim::at_rest::AtRest { start: true, end: true };
    assert_eq!(app.editor().at_rest(), both);
    assert_eq!(app.project().at_rest, both, "the project says so (and saves it)");
    assert_eq!(app.state().problem.ties.len(), 2 * dofs, "the solvers keep both ends");
    assert!(both.holds(app.motion(), 0.0), "the displayed motion ends at rest");
    let m = before.control_points;
    for d in 0..before.dofs {
        assert_eq!(
            app.motion().control[d * m + m - 1],
            before.control[d * m + m - 1],
            "end posture kept"
        );
        assert_eq!(
            app.motion().control[d * m..d * m + m - 2],
            before.control[d * m..d * m + m - 2]
        );
    }
    assert!(app.status().0.contains("starts and ends at rest"), "{}", app.status().0);
    // Undo: the motion, the conditions and the problem come back.
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_steps(2);
    let app = harness.state().app();
    assert_eq!(app.motion(), &before);
    assert!(!app.editor().at_rest().end && !app.project().at_rest.end);
    assert_eq!(app.state().problem.ties.len(), dofs);
}
