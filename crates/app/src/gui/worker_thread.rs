//! A solver on a background thread that streams its events to the UI: what the repair
//! ([`super::worker`]) and the optimization and fatigue jobs ([`super::solver_worker`]) share.
//! The thread sends every event over a channel and asks egui to repaint; the UI drains the
//! channel each frame without waiting. Cancel sets the solvers' AtomicBool: they stop at their
//! next check and the thread's last event carries what they have. A panic on the thread, or a
//! thread that ends without its last event, still ends the stream with a failure event.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use eframe::egui;

/// An event stream's events: which one is the last, and the last one for a failure.
pub trait StreamEvent: Send + 'static {
    /// Whether this is the stream's last event (the result).
    fn is_final(&self) -> bool;
    /// The last event of a stream that failed for `reason`.
    fn failure(reason: String) -> Self;
}

/// Where the thread sends its events (cloneable, so that the solvers' `'static` callbacks can
/// own one).
pub struct Sink<E> {
    tx: Sender<E>,
    ctx: egui::Context,
}

impl<E> Clone for Sink<E> {
    fn clone(&self) -> Self {
        Self {
            tx: self.tx.clone(),
            ctx: self.ctx.clone(),
        }
    }
}

impl<E> Sink<E> {
    /// Sends `event` and asks egui to repaint. A closed channel means the app let go of the
    /// thread: nothing to tell.
    pub fn send(&self, event: E) {
        let _ = self.tx.send(event);
        self.ctx.request_repaint();
    }
}

/// A running (or just finished) solver thread.
pub struct WorkerThread<E> {
    events: Receiver<E>,
    cancel: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    started: Instant,
    finished: bool,
    what: &'static str,
}

impl<E: StreamEvent> WorkerThread<E> {
    /// Starts `run` on a thread named `name` (`what` names it in failures: "repair",
    /// "solver"); `run` gets the sink and the cancel flag and returns the last event.
    pub fn spawn(
        name: &str,
        what: &'static str,
        ctx: egui::Context,
        run: impl FnOnce(&Sink<E>, Arc<AtomicBool>) -> E + Send + 'static,
    ) -> Result<Self, String> {
        let cancel = Arc::new(AtomicBool::new(false));
        let (tx, events) = channel();
        let thread_cancel = Arc::clone(&cancel);
        let sink = Sink { tx, ctx };
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                super::thread_priority::lower_current_thread();
                let last = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(&sink, thread_cancel)))
                    .unwrap_or_else(|_| E::failure(format!("the {what} stopped on an internal error")));
                sink.send(last);
            })
            .map_err(|e| format!("cannot start the {what} thread: {e}"))?;
        Ok(Self {
            events,
            cancel,
            thread: Some(thread),
            started: Instant::now(),
            finished: false,
            what,
        })
    }

    /// Asks the solvers to stop (the thread returns what it has).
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

    /// Every event that arrived since the last call, in order (never waits). After the last
    /// event, nothing more.
    pub fn poll(&mut self) -> Vec<E> {
        let mut out = Vec::new();
        if self.finished {
            return out;
        }
        loop {
            match self.events.try_recv() {
                Ok(event) => {
                    let last = event.is_final();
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
                    out.push(E::failure(format!("the {} thread ended without a result", self.what)));
                    return out;
                }
            }
        }
    }
}

impl<E> Drop for WorkerThread<E> {
    fn drop(&mut self) {
        // Stop the solvers; the thread ends on its own at their next check (not waited for).
        self.cancel.store(true, Ordering::Relaxed);
        drop(self.thread.take());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq)]
    enum Event {
        Step(u32),
        Done(Result<u32, String>),
    }

    impl StreamEvent for Event {
        fn is_final(&self) -> bool {
            matches!(self, Event::Done(_))
        }
        fn failure(reason: String) -> Self {
            Event::Done(Err(reason))
        }
    }

    fn drain(worker: &mut WorkerThread<Event>) -> Vec<Event> {
        let mut all = Vec::new();
        let until = Instant::now() + Duration::from_secs(10);
        while Instant::now() < until {
            let batch = worker.poll();
            let done = batch.iter().any(Event::is_final);
            all.extend(batch);
            if done {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        all
    }

    #[test]
    fn events_arrive_in_order_then_nothing_after_the_last() {
        let mut w = WorkerThread::spawn("t", "test", egui::Context::default(), |sink, _| {
            for i in 0..3 {
                sink.send(Event::Step(i));
            }
            Event::Done(Ok(7))
        })
        .expect("a thread");
        let events = drain(&mut w);
        assert_eq!(
            events,
            [Event::Step(0), Event::Step(1), Event::Step(2), Event::Done(Ok(7))]
        );
        assert!(w.poll().is_empty());
    }

    #[test]
    fn cancel_reaches_the_thread_and_a_panic_ends_the_stream_with_a_failure() {
        let mut w = WorkerThread::spawn("t", "test", egui::Context::default(), |_, cancel| {
            while !cancel.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(1));
            }
            Event::Done(Ok(1))
        })
        .expect("a thread");
        assert!(!w.cancel_requested());
        w.cancel();
        assert!(w.cancel_requested());
        assert_eq!(drain(&mut w), [Event::Done(Ok(1))]);

        let mut w = WorkerThread::spawn("t", "test", egui::Context::default(), |_, _| -> Event {
            panic!("a solver bug")
        })
        .expect("a thread");
        assert_eq!(
            drain(&mut w),
            [Event::Done(Err("the test stopped on an internal error".into()))]
        );
    }
}
