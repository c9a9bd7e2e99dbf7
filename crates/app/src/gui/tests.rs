//! Headless tests of the desktop app with egui_kittest: the UI logic (the app opens on the kick,
//! Repair runs on the worker and the displayed motion becomes feasible) without a renderer, and
//! a wgpu snapshot of the window on Mesa's lavapipe (Vulkan on the CPU).

use std::time::{Duration, Instant};

use eframe::egui;
use eframe::egui_wgpu;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;

use super::app::AppState;
use super::test_harness::{Host, harness_with, step_until};

/// Size of the test window (points).
const SIZE: egui::Vec2 = egui::vec2(1100.0, 700.0);

fn harness(render_state: Option<egui_wgpu::RenderState>) -> Harness<'static, Host> {
    harness_with(
        AppState::kick().expect("the built-in kick loads"),
        SIZE,
        render_state,
        |_| {},
    )
}

#[test]
fn opens_on_the_kick_and_repairs_it_live() {
    let mut harness = harness(None);
    harness.step();
    let app = harness.state().app();
    assert_eq!(app.n_dofs(), 34, "the kick moves 34 DOFs");
    assert_eq!(app.keyframes(), &[0.0, 1.0], "its two keyframes are on the timeline");
    assert_eq!(app.motion(), app.original_motion());
    assert!(!app.status().1, "no error at start: {}", app.status().0);
    harness.get_by_label("Repair");
    harness.get_by_label("Play");
    harness.get_by_label_contains("t_f = 1.000 s");
    // The force pass of the project's motion arrives on its own.
    assert!(
        step_until(&mut harness, Duration::from_secs(60), |a| a.forces_version() == Some(0)),
        "no muscle forces for the project's motion"
    );
    harness.get_by_label_contains("of 19: K =");

    let start = Instant::now();
    harness.get_by_label("Repair").click();
    harness.step();
    assert!(harness.state().app().repairing(), "Repair starts the worker");
    assert!(
        harness.query_by_label_contains("starting").is_some() || harness.query_by_label_contains("iteration").is_some(),
        "the progress line shows the repair"
    );
    // Iterates arrive while the repair runs (the UI keeps stepping: it never waits on it).
    let mut saw_iterate_while_running = false;
    let mut longest_step = Duration::ZERO;
    let finished = {
        let deadline = Duration::from_secs(300);
        let mut done = false;
        while start.elapsed() < deadline {
            let t = Instant::now();
            harness.step();
            longest_step = longest_step.max(t.elapsed());
            let app = harness.state().app();
            if app.repairing() && app.progress().is_some() && app.version() > 0 {
                saw_iterate_while_running = true;
            }
            if !app.repairing() && app.outcome().is_some() {
                done = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        done
    };
    assert!(finished, "the repair did not finish within 5 minutes");
    assert!(
        saw_iterate_while_running,
        "no iterate reached the display while the repair ran"
    );
    let app = harness.state().app();
    let outcome = app.outcome().expect("an outcome").clone();
    eprintln!(
        "gui repair: max K {:.4e} → {:.4e} in {} iterations, {:.1} s (wall, test build); longest UI step {:.0} ms",
        outcome.initial_max_k,
        outcome.final_max_k,
        outcome.iterations,
        start.elapsed().as_secs_f64(),
        longest_step.as_secs_f64() * 1e3
    );
    assert!(outcome.feasible, "{outcome:?}");
    assert!(outcome.final_max_k <= app.epsilon(), "{outcome:?}");
    assert!(
        outcome.initial_max_k > 1e3 * app.epsilon(),
        "the kick starts infeasible: {outcome:?}"
    );
    assert_ne!(app.motion(), app.original_motion(), "the displayed motion changed");
    harness.get_by_label_contains("feasible: max K");
    // The display's own force pass of the repaired motion agrees that it is feasible.
    assert!(
        step_until(&mut harness, Duration::from_secs(60), |a| a.forces_version()
            == Some(a.version())),
        "no force pass of the repaired motion"
    );
    harness.get_by_label_contains("Feasible: max K from");
}

#[test]
fn cancel_stops_the_repair_and_keeps_the_best_motion() {
    let mut harness = harness(None);
    harness.step();
    harness.get_by_label("Repair").click();
    harness.step();
    assert!(
        step_until(&mut harness, Duration::from_secs(120), |a| a.progress().is_some()),
        "no iterate"
    );
    harness.get_by_label("Cancel").click();
    assert!(
        step_until(&mut harness, Duration::from_secs(60), |a| !a.repairing()),
        "Cancel did not stop the repair"
    );
    let app = harness.state().app();
    let outcome = app.outcome().expect("a cancelled repair still reports its best motion");
    assert!(outcome.cancelled || outcome.feasible, "{outcome:?}");
    assert!(outcome.final_max_k <= outcome.initial_max_k, "{outcome:?}");
    // Reset brings the project's motion back.
    harness.get_by_label("Reset").click();
    harness.step();
    assert_eq!(harness.state().app().motion(), harness.state().app().original_motion());
}

/// A wgpu render state on a CPU (or any) adapter, preferring Vulkan, or None when the machine
/// has no Vulkan or GL adapter at all.
pub(super) fn wgpu_render_state() -> Option<egui_wgpu::RenderState> {
    let setup = egui_kittest::wgpu::default_wgpu_setup();
    let instance = pollster::block_on(setup.new_instance());
    let backends = eframe::wgpu::Backends::VULKAN | eframe::wgpu::Backends::GL;
    let adapters = pollster::block_on(instance.enumerate_adapters(backends));
    if adapters.is_empty() {
        return None;
    }
    for a in &adapters {
        eprintln!("wgpu adapter: {:?}", a.get_info());
    }
    let config = egui_wgpu::WgpuConfiguration {
        wgpu_setup: setup,
        ..Default::default()
    };
    match pollster::block_on(egui_wgpu::RenderState::create(
        &config,
        &instance,
        None,
        egui_wgpu::RendererOptions::PREDICTABLE,
    )) {
        Ok(rs) => Some(rs),
        Err(e) => {
            eprintln!("no wgpu render state: {e}");
            None
        }
    }
}

#[test]
fn kick_start_snapshot() {
    let Some(render_state) = wgpu_render_state() else {
        eprintln!(
            "SKIPPED kick_start snapshot: no Vulkan or GL adapter on this machine \
             (install Mesa's lavapipe: apt-get install mesa-vulkan-drivers libvulkan1)"
        );
        return;
    };
    let mut harness = harness(Some(render_state));
    harness.step();
    assert!(
        step_until(&mut harness, Duration::from_secs(60), |a| a.forces_version() == Some(0)),
        "no muscle forces for the project's motion"
    );
    // Near the end of the kick: the right leg up, the left foot planted, and the hip flexors
    // short of the torque (the τ_ext arrow at the right hip).
    harness.state_mut().app_mut().set_time(0.95);
    harness.run_steps(3);
    harness.snapshot("kick_start");
}
