//! What the GUI tests share: a kittest harness that builds the app in its first pass (with the
//! harness's egui context), and stepping until a condition holds.

use std::time::{Duration, Instant};

use eframe::egui;
use eframe::egui_wgpu;
use egui_kittest::Harness;

use super::app::{AppState, SinewApp};

/// Set-up applied to the app right after it is built.
type Setup = Box<dyn FnOnce(&mut SinewApp)>;

/// The harness's state: the app, built in the first pass from what is pending.
pub(super) struct Host {
    pending: Option<(AppState, Option<egui_wgpu::RenderState>, Setup)>,
    app: Option<SinewApp>,
}

impl Host {
    /// The app.
    pub(super) fn app(&self) -> &SinewApp {
        self.app.as_ref().expect("the app is built in the first pass")
    }

    /// The app, to change it.
    pub(super) fn app_mut(&mut self) -> &mut SinewApp {
        self.app.as_mut().expect("the app is built in the first pass")
    }
}

/// A harness of `size` points on `state`, drawing with `render_state` when given; `setup` runs on
/// the app once it is built (in the first step).
pub(super) fn harness_with(
    state: AppState,
    size: egui::Vec2,
    render_state: Option<egui_wgpu::RenderState>,
    setup: impl FnOnce(&mut SinewApp) + 'static,
) -> Harness<'static, Host> {
    let host = Host {
        pending: Some((state, render_state.clone(), Box::new(setup))),
        app: None,
    };
    let mut builder = Harness::builder().with_size(size);
    if let Some(rs) = render_state {
        builder = builder.renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs));
    }
    builder.build_ui_state(
        |ui, host: &mut Host| {
            if host.app.is_none()
                && let Some((state, rs, setup)) = host.pending.take()
            {
                let mut app = SinewApp::new(ui.ctx(), state, rs.as_ref(), Instant::now());
                setup(&mut app);
                host.app = Some(app);
            }
            if let Some(app) = &mut host.app {
                app.show(ui);
            }
        },
        host,
    )
}

/// Steps the harness until `done` holds or `timeout` passes; returns whether it held.
pub(super) fn step_until(
    harness: &mut Harness<'_, Host>,
    timeout: Duration,
    mut done: impl FnMut(&SinewApp) -> bool,
) -> bool {
    let start = Instant::now();
    while start.elapsed() < timeout {
        harness.step();
        if done(harness.state().app()) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}
