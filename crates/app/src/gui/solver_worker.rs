//! A solver job (an optimization or a fatigue run, see [`super::solver_jobs`]) on a worker thread
//! ([`super::worker_thread`], as the repair): the job sends every iterate (and, for fatigue, the
//! body of each repetition and every finished repetition); cancel makes it return what it has.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use eframe::egui;
use sinew_optim::fatigue_retarget::{RepetitionReport, Stage};

use super::solver_jobs::JobResult;
use super::worker_thread::{Sink, StreamEvent, WorkerThread};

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

/// Where a job sends its events.
pub type EventSink = Sink<SolverEvent>;

/// A job: runs on the worker thread with the sink and the cancel flag.
pub type Job = Box<dyn FnOnce(&EventSink, Arc<AtomicBool>) -> Result<JobResult, String> + Send + 'static>;

/// A running (or just finished) job.
pub type SolverWorker = WorkerThread<SolverEvent>;

impl StreamEvent for SolverEvent {
    fn is_final(&self) -> bool {
        matches!(self, SolverEvent::Finished(_))
    }
    fn failure(reason: String) -> Self {
        SolverEvent::Finished(Err(reason))
    }
}

/// Starts `job` on a thread named `name`; `ctx` is asked to repaint after every event.
pub fn start_job(name: &str, job: Job, ctx: egui::Context) -> Result<SolverWorker, String> {
    WorkerThread::spawn(name, "solver", ctx, move |sink, cancel| {
        SolverEvent::Finished(job(sink, cancel))
    })
}
