//! A solver job (an optimization or a fatigue run, see [`super::solver_jobs`]) on a worker thread:
//! the sibling of [`super::worker`]'s repair thread for the jobs that are more than one SQP. The
//! job sends every iterate (and, for fatigue, every finished repetition) over a channel and asks
//! egui to repaint; the UI drains the channel each frame without waiting. Cancel sets the
//! solvers' AtomicBool: they stop at their next check and the job returns what it has.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use eframe::egui;
use sinew_optim::fatigue_retarget::{RepetitionReport, Stage};

use super::solver_jobs::JobResult;

/// One iterate of a job's solver.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverIterate {
    /// The repetition (1-based) and how many there are, in a fatigue run.
    pub repetition: Option<(usize, usize)>,
    /// The repair that gives the optimization a feasible start, or the optimization.
    pub stage: Stage,
    /// The solver's iteration number.
    pub iteration: u64,
    /// max K of the iterate (N²·m²), when known (the repair's own; the optimization's
    /// iterates are evaluated by the job; a fatigue run's optimization iterates are not).
    pub max_k: Option<f64>,
    /// J of the iterate (the optimization's).
    pub objective: Option<f64>,
    /// The iterate x (control points, then t_f).
    pub x: Vec<f64>,
}

/// What a job reports.
#[derive(Clone, Debug)]
pub enum SolverEvent {
    /// One iterate.
    Iterate(SolverIterate),
    /// A fatigue repetition starts with this body (f^N per muscle).
    Body {
        /// 1-based repetition.
        repetition: usize,
        /// f^N per muscle, model order.
        factors: Vec<f64>,
    },
    /// A fatigue repetition is done.
    Repetition(RepetitionReport),
    /// The job ended: what it produced, or why it failed.
    Finished(Result<JobResult, String>),
}

/// Where a job sends its events (cloneable, so that the solvers' `'static` callbacks can own
/// one).
#[derive(Clone)]
pub struct EventSink {
    tx: Sender<SolverEvent>,
    ctx: egui::Context,
}

impl EventSink {
    /// Sends `event` and asks egui to repaint. A closed channel means the app let go of the job:
    /// nothing to tell.
    pub fn send(&self, event: SolverEvent) {
        let _ = self.tx.send(event);
        self.ctx.request_repaint();
    }
}

/// A job: runs on the worker thread with the sink and the cancel flag.
pub type Job = Box<dyn FnOnce(&EventSink, Arc<AtomicBool>) -> Result<JobResult, String> + Send + 'static>;

/// A running (or just finished) job.
pub struct SolverWorker {
    events: Receiver<SolverEvent>,
    cancel: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    started: Instant,
    finished: bool,
}

impl SolverWorker {
    /// Starts `job` on a thread named `name`; `ctx` is asked to repaint after every event.
    pub fn start(name: &str, job: Job, ctx: egui::Context) -> Result<Self, String> {
        let cancel = Arc::new(AtomicBool::new(false));
        let (tx, events) = channel();
        let job_cancel = Arc::clone(&cancel);
        let sink = EventSink { tx, ctx };
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job(&sink, job_cancel)))
                    .unwrap_or_else(|_| Err("the solver stopped on an internal error".into()));
                sink.send(SolverEvent::Finished(result));
            })
            .map_err(|e| format!("cannot start the solver thread: {e}"))?;
        Ok(Self {
            events,
            cancel,
            thread: Some(thread),
            started: Instant::now(),
            finished: false,
        })
    }

    /// Asks the solvers to stop (the job returns what it has).
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Time since the start.
    pub fn elapsed(&self) -> Duration {
        self.started.elapsed()
    }

    /// Every event that arrived since the last call, in order (never waits).
    pub fn poll(&mut self) -> Vec<SolverEvent> {
        let mut out = Vec::new();
        if self.finished {
            return out;
        }
        loop {
            match self.events.try_recv() {
                Ok(event) => {
                    let last = matches!(event, SolverEvent::Finished(_));
                    out.push(event);
                    if last {
                        self.finished = true;
                        // The thread has sent its last message and is ending.
                        if let Some(t) = self.thread.take() {
                            let _ = t.join();
                        }
                        return out;
                    }
                }
                Err(TryRecvError::Empty) => return out,
                Err(TryRecvError::Disconnected) => {
                    self.finished = true;
                    out.push(SolverEvent::Finished(Err(
                        "the solver thread ended without a result".into()
                    )));
                    return out;
                }
            }
        }
    }
}

impl Drop for SolverWorker {
    fn drop(&mut self) {
        // Stop the solvers; the thread ends on its own at their next check (not waited for).
        self.cancel();
        drop(self.thread.take());
    }
}
