//! One file operation (opening a project, importing, exporting, choosing a path in a native
//! dialog) on its own thread, so that the UI never waits on the disk or on a fit: the result
//! comes back over a channel, polled each frame, and egui is asked to repaint when it is there.

use std::sync::mpsc::{Receiver, TryRecvError, channel};
use std::time::{Duration, Instant};

use eframe::egui;

/// A running job whose result is a `T` or an error in words.
pub struct FileJob<T> {
    what: String,
    started: Instant,
    result: Receiver<Result<T, String>>,
}

impl<T: Send + 'static> FileJob<T> {
    /// Runs `work` on a new thread named after `what` (shown in the UI while it runs).
    pub fn spawn(
        what: impl Into<String>,
        ctx: &egui::Context,
        work: impl FnOnce() -> Result<T, String> + Send + 'static,
    ) -> Self {
        let what = what.into();
        let (tx, result) = channel();
        let ctx = ctx.clone();
        let thread_tx = tx.clone();
        let spawned = std::thread::Builder::new().name("sinew-file".into()).spawn(move || {
            let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(work))
                .unwrap_or_else(|_| Err("stopped on an internal error".to_string()));
            let _ = thread_tx.send(out);
            ctx.request_repaint();
        });
        if let Err(e) = spawned {
            let _ = tx.send(Err(format!("cannot start a thread: {e}")));
        }
        Self {
            what,
            started: Instant::now(),
            result,
        }
    }

    /// What the job does, in words.
    pub fn what(&self) -> &str {
        &self.what
    }

    /// Time since the start.
    pub fn elapsed(&self) -> Duration {
        self.started.elapsed()
    }

    /// The result once it is there (never waits).
    pub fn poll(&self) -> Option<Result<T, String>> {
        match self.result.try_recv() {
            Ok(r) => Some(r),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => Some(Err("the file thread ended without a result".to_string())),
        }
    }
}
