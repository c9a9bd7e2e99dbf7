//! The desktop app (issue 8): the kick on the default model in a 3-D viewport of our own
//! wgpu pipeline inside eframe, a timeline, and the feasibility repair running on a worker thread
//! with every iterate streamed to the viewport.
//!
//! One concept per file: [`app`] (the eframe app and its panels), [`camera`] (orbit, pan, zoom),
//! [`scene`] (instances from the model's pose), [`renderer`] (the wgpu pipeline behind egui's paint
//! callback), [`timeline`], [`worker`] (the repair thread), [`forces`] (muscle forces per sample
//! for the colours, on their own thread), [`colormap`] (viridis) and [`frame_log`] (frame times);
//! keyframe editing: [`keyframe_set`] (the edits and the refit), [`history`] (undo/redo) and
//! [`keyframe_editor`] (commands, the editor panel and the shortcuts).
//! Solvers: [`solver_panel`] (Optimize with an objective picker and Fatigue ×N) running
//! [`solver_jobs`] on [`solver_worker`]'s thread, [`muscle_groups`] (strength edits per group,
//! rebuilding the problem) and [`plots`] (K, forces, ZMP path, fatigue, with egui_plot).
//! Files: [`file_session`] (open, save, import, export, autosave, recovery) over
//! [`project_file`], [`file_job`] (file work off the UI thread), [`file_kind`], [`path_entry`]
//! and [`native_dialog`] (the dialogs), [`recent_files`], [`autosave`] and [`app_dirs`].
//! [`thread_priority`]: the solvers' threads yield the cores to the UI.
//! Physics stays in f64; f32 appears only in what is drawn.

pub mod app;
pub mod app_dirs;
pub mod autosave;
pub mod bone_meshes;
pub mod camera;
pub mod colormap;
pub mod embedded_geometry;
pub mod file_job;
pub mod file_kind;
pub mod file_session;
pub mod forces;
pub mod frame_log;
pub mod history;
pub mod keyframe_editor;
pub mod keyframe_set;
pub mod level_of_detail;
pub mod mesh_decimation;
pub mod muscle_groups;
pub mod native_dialog;
pub mod path_entry;
pub mod picking;
pub mod plots;
pub mod pose_drag;
pub mod project_file;
pub mod recent_files;
pub mod renderer;
pub mod scene;
pub mod solver_jobs;
pub mod solver_panel;
pub mod solver_worker;
pub mod thread_priority;
pub mod timeline;
pub mod worker;
pub mod worker_thread;

#[cfg(test)]
mod test_harness;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_edit;
#[cfg(test)]
mod tests_files;
#[cfg(test)]
mod tests_panels;

use std::time::Instant;

/// Initial window size (logical points).
pub const WINDOW_SIZE: [f32; 2] = [1280.0, 800.0];

/// Opens the desktop app on the kick example and runs it until the window closes. `started` is
/// when the process started (for the start-to-first-frame figure of `SINEW_FRAME_LOG=1`).
pub fn run(started: Instant) -> Result<(), String> {
    if let Err(e) = thread_priority::build_solver_pool() {
        eprintln!("note: the solvers run at the UI's priority ({e})");
    }
    let state = app::AppState::kick().map_err(|e| format!("cannot set up the kick example: {e}"))?;
    let options = eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default()
            .with_title("Sinew — the kick")
            .with_inner_size(WINDOW_SIZE)
            .with_min_inner_size([800.0, 500.0]),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    eframe::run_native(
        "Sinew",
        options,
        Box::new(move |cc| {
            let render_state = cc.wgpu_render_state.clone();
            let mut app = app::SinewApp::new(&cc.egui_ctx, state, render_state.as_ref(), started);
            match app_dirs::AppDirs::from_env() {
                Some(dirs) => app
                    .files_mut()
                    .attach(dirs, autosave::AUTOSAVE_INTERVAL, native_dialog::available()),
                None => eprintln!("note: no $HOME or XDG directories: no recent files, no autosave"),
            }
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| format!("cannot open the desktop app's window: {e}"))
}
