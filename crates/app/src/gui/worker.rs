//! The feasibility repair on a worker thread. The solver's progress callback sends every
//! iterate (its x and max K) over a channel and asks egui to repaint; the UI drains the channel
//! each frame without waiting and shows the newest iterate. Cancel sets the solver's AtomicBool:
//! the SQP stops at its next check and the best motion so far comes back as the result.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use eframe::egui;
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::motion::SplineMotion;
use sinew_optim::repair::{RepairProgress, RepairResult, RepairSettings, repair};

/// What the worker reports.
#[derive(Clone, Debug)]
pub enum WorkerEvent {
    /// One SQP iterate.
    Iterate(RepairProgress),
    /// The repair ended: its result (the best motion found), or why it failed.
    Finished(Result<RepairResult, String>),
}

/// A running (or just finished) repair.
pub struct RepairWorker {
    events: Receiver<WorkerEvent>,
    cancel: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    started: Instant,
    finished: bool,
}

impl RepairWorker {
    /// Starts repairing `motion`; `ctx` is asked to repaint after every event.
    pub fn start(
        problem: Arc<FeasibilityProblem>,
        motion: SplineMotion,
        settings: RepairSettings,
        ctx: egui::Context,
    ) -> Result<Self, String> {
        let cancel = Arc::new(AtomicBool::new(false));
        let (tx, events) = channel();
        let solver_cancel = Arc::clone(&cancel);
        let thread = std::thread::Builder::new()
            .name("sinew-repair".into())
            .spawn(move || {
                let progress_tx = tx.clone();
                let progress_ctx = ctx.clone();
                let on_iterate = move |p: &RepairProgress| {
                    // A closed channel means the app let go of this repair: nothing to tell.
                    let _ = progress_tx.send(WorkerEvent::Iterate(p.clone()));
                    progress_ctx.request_repaint();
                };
                let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    repair(&problem, &motion, &settings, solver_cancel, on_iterate)
                }))
                .unwrap_or_else(|_| Err("the repair stopped on an internal error".into()));
                let _ = tx.send(WorkerEvent::Finished(result));
                ctx.request_repaint();
            })
            .map_err(|e| format!("cannot start the repair thread: {e}"))?;
        Ok(Self {
            events,
            cancel,
            thread: Some(thread),
            started: Instant::now(),
            finished: false,
        })
    }

    /// Asks the solver to stop (it returns the best motion so far).
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Whether cancel was asked for.
    pub fn cancel_requested(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// Time since the start.
    pub fn elapsed(&self) -> Duration {
        self.started.elapsed()
    }

    /// Every event that arrived since the last call, in order (never waits).
    pub fn poll(&mut self) -> Vec<WorkerEvent> {
        let mut out = Vec::new();
        if self.finished {
            return out;
        }
        loop {
            match self.events.try_recv() {
                Ok(event) => {
                    if matches!(event, WorkerEvent::Finished(_)) {
                        self.finished = true;
                        // The thread has sent its last message and is ending.
                        if let Some(t) = self.thread.take() {
                            let _ = t.join();
                        }
                        out.push(event);
                        return out;
                    }
                    out.push(event);
                }
                Err(TryRecvError::Empty) => return out,
                Err(TryRecvError::Disconnected) => {
                    self.finished = true;
                    out.push(WorkerEvent::Finished(Err(
                        "the repair thread ended without a result".into()
                    )));
                    return out;
                }
            }
        }
    }
}

impl Drop for RepairWorker {
    fn drop(&mut self) {
        // Stop the solver; the thread ends on its own at its next check (not waited for).
        self.cancel();
        drop(self.thread.take());
    }
}
