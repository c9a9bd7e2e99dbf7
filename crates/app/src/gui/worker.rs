//! The feasibility repair on a worker thread ([`super::worker_thread`]): the solver's progress
//! callback sends every iterate (its x and max K); the UI shows the newest. Cancel stops the SQP
//! at its next check and the best motion so far comes back as the result.

use std::sync::Arc;

use eframe::egui;
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::motion::SplineMotion;
use sinew_optim::repair::{RepairProgress, RepairResult, RepairSettings, repair};

use super::worker_thread::{StreamEvent, WorkerThread};

/// What the worker reports.
#[derive(Clone, Debug)]
pub enum WorkerEvent {
    /// One SQP iterate.
    Iterate(RepairProgress),
    /// The repair ended: its result (the best motion found), or why it failed.
    Finished(Result<RepairResult, String>),
}

/// A running (or just finished) repair.
pub type RepairWorker = WorkerThread<WorkerEvent>;

impl StreamEvent for WorkerEvent {
    fn is_final(&self) -> bool {
        matches!(self, WorkerEvent::Finished(_))
    }
    fn failure(reason: String) -> Self {
        WorkerEvent::Finished(Err(reason))
    }
}

/// Starts repairing `motion`; `ctx` is asked to repaint after every event.
pub fn start_repair(
    problem: Arc<FeasibilityProblem>,
    motion: SplineMotion,
    settings: RepairSettings,
    ctx: egui::Context,
) -> Result<RepairWorker, String> {
    WorkerThread::spawn("sinew-repair", "repair", ctx, move |sink, cancel| {
        let progress = sink.clone();
        let on_iterate = move |p: &RepairProgress| progress.send(WorkerEvent::Iterate(p.clone()));
        WorkerEvent::Finished(repair(&problem, &motion, &settings, cancel, on_iterate))
    })
}
