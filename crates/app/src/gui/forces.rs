//! Muscle forces along the displayed motion, for the colours: the feasibility QP of every sample
//! with forward repetition of the fibre lengths (paper §5.3), exactly as the repair evaluates
//! them, kept per sample. A force at one time depends on the fibre lengths of the samples before
//! it, so the cheapest correct answer for "the forces now" is one forward pass per motion (per
//! iterate), cached, and a look-up per frame; between two samples the shares are interpolated
//! linearly. The pass runs on its own thread (about 12 ms for the kick's 20 samples in release)
//! so that neither the UI nor the repair waits for it.

use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

use eframe::egui;
use glam::DVec3;
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::motion::SplineMotion;
use sinew_optim::sample::{SampleWorkspace, accept_sample};

/// A force this close to f^max (as a share) counts as "at f^max".
pub const AT_MAX_SHARE: f64 = 0.98;

/// One sample's outcome, as the viewport draws it.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleForces {
    /// Time of the sample (s).
    pub t: f64,
    /// f / f^max of each muscle, in [0, 1] (0 where f^max is 0: a removed or slack muscle).
    pub share: Vec<f32>,
    /// f (N) of each muscle.
    pub force: Vec<f64>,
    /// f^max (N) of each muscle.
    pub max: Vec<f64>,
    /// τ_ext per model coordinate (N·m or N): what the muscles (or a torque-driven DOF's
    /// actuator) cannot supply.
    pub tau_ext: Vec<f64>,
    /// K of the sample (N²·m²).
    pub k: f64,
    /// The ZMP, when the ground is pressed.
    pub zmp: Option<DVec3>,
}

/// The forward pass over one motion.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionForces {
    /// Which displayed motion this is (the app's motion version).
    pub version: u64,
    /// The motion's t_f (s).
    pub t_f: f64,
    /// Per sample, in time order (n_s ≥ 2 entries).
    pub samples: Vec<SampleForces>,
}

/// What the viewport needs at one time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ForcesAt {
    /// f / f^max per muscle.
    pub share: Vec<f32>,
    /// Whether each muscle is at f^max (at the nearer sample).
    pub at_max: Vec<bool>,
    /// τ_ext per model coordinate (N·m or N), interpolated linearly between the samples.
    pub tau_ext: Vec<f64>,
    /// f (N) per muscle, interpolated linearly.
    pub force: Vec<f64>,
    /// f^max (N) per muscle, interpolated linearly.
    pub max: Vec<f64>,
    /// K at the nearer sample.
    pub k: f64,
    /// The ZMP (interpolated when both neighbouring samples have one).
    pub zmp: Option<DVec3>,
    /// The nearer sample's index.
    pub sample: usize,
}

impl MotionForces {
    /// max K over the samples.
    pub fn max_k(&self) -> f64 {
        self.samples.iter().map(|s| s.k).fold(0.0, f64::max)
    }

    /// The forces at time `t` (s), clamped to [0, t_f]: shares interpolated linearly between
    /// the two samples around `t`.
    pub fn at(&self, t: f64, out: &mut ForcesAt) {
        out.share.clear();
        out.at_max.clear();
        out.tau_ext.clear();
        out.force.clear();
        out.max.clear();
        let n = self.samples.len();
        if n == 0 {
            out.k = 0.0;
            out.zmp = None;
            out.sample = 0;
            return;
        }
        let span = if self.t_f > 0.0 { self.t_f } else { 1.0 };
        let x = if t.is_finite() { (t / span).clamp(0.0, 1.0) } else { 0.0 } * (n - 1) as f64;
        let i = (x.floor() as usize).min(n - 1);
        let j = (i + 1).min(n - 1);
        let w = (x - i as f64).clamp(0.0, 1.0);
        let (a, b) = (&self.samples[i], &self.samples[j]);
        let near = if w < 0.5 { a } else { b };
        out.share
            .extend(a.share.iter().zip(&b.share).map(|(&p, &q)| p + (q - p) * w as f32));
        let lerp =
            |p: &[f64], q: &[f64], out: &mut Vec<f64>| out.extend(p.iter().zip(q).map(|(&p, &q)| p + (q - p) * w));
        lerp(&a.tau_ext, &b.tau_ext, &mut out.tau_ext);
        lerp(&a.force, &b.force, &mut out.force);
        lerp(&a.max, &b.max, &mut out.max);
        out.at_max.extend(
            near.force
                .iter()
                .zip(&near.max)
                .map(|(&f, &m)| m > 0.0 && f >= AT_MAX_SHARE * m),
        );
        out.k = near.k;
        out.zmp = match (a.zmp, b.zmp) {
            (Some(p), Some(q)) => Some(p.lerp(q, w)),
            (p, q) => {
                if w < 0.5 {
                    p
                } else {
                    q
                }
            }
        };
        out.sample = if w < 0.5 { i } else { j };
    }
}

/// One forward pass over `motion` (see the module doc). `ws` is a workspace for the problem's
/// body.
pub fn evaluate(
    problem: &FeasibilityProblem,
    motion: &SplineMotion,
    version: u64,
    ws: &mut SampleWorkspace,
) -> Result<MotionForces, String> {
    if motion.dofs != problem.dofs.len() || motion.control_points != problem.control_points {
        return Err(format!(
            "the motion has {} DOFs × {} control points, the problem {} × {}",
            motion.dofs,
            motion.control_points,
            problem.dofs.len(),
            problem.control_points
        ));
    }
    if !(motion.t_f.is_finite() && motion.t_f > 0.0) {
        return Err(format!("t_f = {} is not a positive time", motion.t_f));
    }
    ws.limits.reset();
    let n = problem.n_samples;
    let mut samples = Vec::with_capacity(n);
    for i in 0..n {
        let result = problem
            .sample_k(motion, i, ws)
            .map_err(|e| format!("sample {i}: {e}"))?;
        let share = ws
            .forces
            .iter()
            .zip(&ws.limits.max)
            .map(|(&f, &m)| {
                if m > 0.0 && f.is_finite() {
                    (f / m).clamp(0.0, 1.0) as f32
                } else {
                    0.0
                }
            })
            .collect();
        samples.push(SampleForces {
            t: problem.sample_u(i) * motion.t_f,
            share,
            force: ws.forces.clone(),
            max: ws.limits.max.clone(),
            tau_ext: ws.tau_ext.clone(),
            k: result.k,
            zmp: result.zmp,
        });
        accept_sample(&problem.body, ws).map_err(|e| format!("sample {i}: {e}"))?;
    }
    Ok(MotionForces {
        version,
        t_f: motion.t_f,
        samples,
    })
}

/// The latest request and whether the thread should stop.
#[derive(Default)]
struct Slot {
    request: Option<(u64, SplineMotion)>,
    stop: bool,
}

/// The forward passes on their own thread. Requests replace each other: the thread always
/// evaluates the newest motion it has been given, so a fast stream of iterates is thinned out
/// rather than queued.
pub struct ForceEvaluator {
    slot: Arc<(Mutex<Slot>, Condvar)>,
    results: Receiver<Result<MotionForces, String>>,
    thread: Option<JoinHandle<()>>,
}

impl ForceEvaluator {
    /// Starts the thread; `ctx` is asked to repaint after each pass.
    pub fn start(problem: Arc<FeasibilityProblem>, ctx: egui::Context) -> Result<Self, String> {
        let slot: Arc<(Mutex<Slot>, Condvar)> = Arc::default();
        let (tx, results) = channel();
        let thread_slot = Arc::clone(&slot);
        let thread = std::thread::Builder::new()
            .name("sinew-forces".into())
            .spawn(move || evaluator_loop(&problem, &thread_slot, &tx, &ctx))
            .map_err(|e| format!("cannot start the force evaluation thread: {e}"))?;
        Ok(Self {
            slot,
            results,
            thread: Some(thread),
        })
    }

    /// Asks for the forces of `motion` (replacing any request not yet started).
    pub fn request(&self, version: u64, motion: &SplineMotion) {
        let (lock, signal) = &*self.slot;
        let mut slot = lock.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        slot.request = Some((version, motion.clone()));
        signal.notify_one();
    }

    /// The newest finished pass, if any arrived since the last call (never waits).
    pub fn poll(&self) -> Option<Result<MotionForces, String>> {
        let mut latest = None;
        loop {
            match self.results.try_recv() {
                Ok(r) => latest = Some(r),
                Err(TryRecvError::Empty) => return latest,
                Err(TryRecvError::Disconnected) => {
                    return latest.or_else(|| Some(Err("the force evaluation thread stopped".into())));
                }
            }
        }
    }
}

impl Drop for ForceEvaluator {
    fn drop(&mut self) {
        let (lock, signal) = &*self.slot;
        if let Ok(mut slot) = lock.lock() {
            slot.stop = true;
            slot.request = None;
        }
        signal.notify_one();
        // The thread finishes the pass it is in (milliseconds) and ends; it is not waited for.
        drop(self.thread.take());
    }
}

fn evaluator_loop(
    problem: &FeasibilityProblem,
    slot: &(Mutex<Slot>, Condvar),
    tx: &Sender<Result<MotionForces, String>>,
    ctx: &egui::Context,
) {
    let mut ws = SampleWorkspace::new(&problem.body);
    loop {
        let (version, motion) = {
            let (lock, signal) = slot;
            let mut guard = lock.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
            loop {
                if guard.stop {
                    return;
                }
                if let Some(request) = guard.request.take() {
                    break request;
                }
                guard = signal.wait(guard).unwrap_or_else(|poisoned| poisoned.into_inner());
            }
        };
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            evaluate(problem, &motion, version, &mut ws)
        }))
        .unwrap_or_else(|_| {
            ws = SampleWorkspace::new(&problem.body);
            Err("the force evaluation failed unexpectedly".into())
        });
        if tx.send(result).is_err() {
            return;
        }
        ctx.request_repaint();
    }
}
