//! The infeasibility of a whole motion (paper §7, eqs 28–30): K at n_s samples with forward
//! repetition of the fibre lengths, and each Kᵢ's gradient with respect to x = (control points,
//! t_f) (DESIGN §5).
//!
//! Gradients use the envelope theorem at each sample's QP optimum: with the QP's multipliers
//! (z for the torque equalities, μ for the bounds), `dK = −zᵀ(dτ − dR f) + μ_loᵀ d(f^min/F0) −
//! μ_hiᵀ d(f^max/F0) + d(the rest of K)`, and dτ, dR, df^{min,max} and the rest come from
//! one-sided differences of the cheap parts (dynamics, geometry, Hill equilibria — never the
//! QP) in each DOF's q, q̇, q̈ and in the sample interval. B-spline local support then maps
//! them to the 4 control points per DOF that touch the sample, and to t_f. Kᵢ also depends on
//! the samples before it through the previous fibre lengths (eq 5); a history term carries
//! their derivatives forward (`FeasibilityProblem::add_history_terms`), where DESIGN §5 held
//! them fixed: at the kick's stalled optimum that left the gradients of the samples on their
//! bound up to 2.7× off (5× on a captured walk's repair).

use sinew_core::kinematics::{KinematicsData, update_kinematics};

use crate::bspline::CubicBasis;
use rayon::prelude::*;

use crate::contact::{ContactSchedule, Stance};
use crate::face_cuts::{cut_value, cut_value_from_terms, support_terms};
use crate::force_sharing::FeasibilitySolution;
use crate::motion::SplineMotion;
use crate::sample::{
    BodySetup, PlantedFeet, SampleResult, SampleTerms, SampleWorkspace, accept_sample, evaluate_sample,
    prepare_dynamics, prepare_dynamics_rates, prepare_muscles, prepare_muscles_crossing,
};

/// Step of the one-sided differences of the cheap per-sample parts.
const STEP: f64 = 1e-6;

/// Step (m) of the one-sided differences in the previous fibre lengths (a fibre is 2–50 cm).
const FIBER_STEP: f64 = 1e-7;

/// The step of the one-sided difference in coordinate `c` at `value`: +[`STEP`], or −STEP where
/// that would leave the coordinate's range. The model is defined inside the range only, and is
/// not continuous across its ends: gait2392's hamstrings and gracilis have conditional path
/// points active up to exactly the knee's extension limit (10°), so a forward difference at a
/// fully extended knee (where the kick optimization puts it) sees the path jump, semimembranosus'
/// passive force by ~200 N, and reported gradients of K ~250× the true ones (measured against
/// central differences of the whole motion's K with the fibre lengths replayed).
fn inward_step(c: &sinew_core::model::Coordinate, value: f64) -> f64 {
    if value + STEP > c.range[1] && value - STEP >= c.range[0] {
        -STEP
    } else {
        STEP
    }
}

/// A motion feasibility problem: the body, which model coordinates the motion moves, the
/// contact schedule, the samples and the bounds on x.
#[derive(Clone)]
pub struct FeasibilityProblem {
    /// The body.
    pub body: BodySetup,
    /// Motion DOF d moves model coordinate `dofs[d]`; other coordinates keep their defaults.
    pub dofs: Vec<usize>,
    /// Which feet support the body when.
    pub schedule: ContactSchedule,
    /// n_s.
    pub n_samples: usize,
    /// Where each phase's supporting feet are planted (sole vertices on the floor).
    pub planted: Vec<PlantedFeet>,
    /// Lower bounds on x.
    pub lower: Vec<f64>,
    /// Upper bounds on x.
    pub upper: Vec<f64>,
    /// Control points per DOF.
    pub control_points: usize,
    /// Pairs of x's variables the solvers keep equal (the motion's rest conditions, see
    /// [`crate::at_rest::AtRest`]); empty by default.
    pub ties: Vec<(usize, usize)>,
    basis: CubicBasis,
}

/// A motion's evaluation with its workspaces, for the SQPs: it remembers the x it holds, so that
/// asking for the gradients at the point a line search has just evaluated costs no second pass
/// over the samples.
pub struct MotionEvaluator<'p> {
    /// The problem.
    pub problem: &'p FeasibilityProblem,
    /// The motion last evaluated.
    pub motion: SplineMotion,
    /// The sequential pass's workspace.
    pub ws: SampleWorkspace,
    /// Scratch for the gradients (and for other per-motion work of the caller).
    pub scratch: SampleWorkspace,
    /// The last evaluation (with snapshots).
    pub eval: Evaluation,
    /// The x whose complete evaluation `eval` holds, when `holds`.
    held: Vec<f64>,
    holds: bool,
}

impl<'p> MotionEvaluator<'p> {
    /// An evaluator for motions shaped like `template`.
    pub fn new(problem: &'p FeasibilityProblem, template: &SplineMotion) -> Self {
        Self {
            problem,
            motion: template.clone(),
            ws: SampleWorkspace::new(&problem.body),
            scratch: SampleWorkspace::new(&problem.body),
            eval: Evaluation::default(),
            held: Vec::new(),
            holds: false,
        }
    }

    /// K at every sample of the motion x into `self.eval` (skipped when it already holds x's
    /// evaluation and gradients are asked), then with `gradients` every ∇Kᵢ.
    pub fn evaluate(&mut self, x: &[f64], gradients: bool) -> Result<(), String> {
        self.evaluate_with_cuts(x, gradients, &[])
    }

    /// [`Self::evaluate`], with the gradients of the face cuts of `normals` (per sample, see
    /// [`FeasibilityProblem::gradients_with_cuts`]).
    pub fn evaluate_with_cuts(&mut self, x: &[f64], gradients: bool, normals: &[Vec<Vec<f64>>]) -> Result<(), String> {
        if !(gradients && self.holds && self.held == x) {
            self.holds = false;
            self.motion.set_from_vector(x);
            self.problem
                .evaluate_samples(&self.motion, &mut self.ws, true, &mut self.eval)?;
            self.hold(x);
        }
        if gradients {
            self.problem
                .gradients_with_cuts(self.motion.t_f, &mut self.scratch, normals, &mut self.eval)?;
        }
        Ok(())
    }

    /// Whether `self.eval` holds the complete evaluation (with snapshots) of the motion x.
    pub fn holds(&self, x: &[f64]) -> bool {
        self.holds && self.held == x
    }

    /// Whether max K of the motion x is ≤ `threshold` (N²·m²), stopping at the first sample
    /// above it (see [`FeasibilityProblem::evaluate_samples_below`]).
    pub fn evaluate_below(&mut self, x: &[f64], threshold: f64) -> Result<bool, String> {
        self.holds = false;
        self.motion.set_from_vector(x);
        let below = self
            .problem
            .evaluate_samples_below(&self.motion, &mut self.ws, true, threshold, &mut self.eval)?;
        if below {
            self.hold(x);
        }
        Ok(below)
    }

    fn hold(&mut self, x: &[f64]) {
        self.held.clear();
        self.held.extend_from_slice(x);
        self.holds = true;
    }
}

/// What a sample's gradient needs from the sequential pass.
#[derive(Clone, Debug, Default)]
pub struct SampleBase {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    u: f64,
    stance: Stance,
    dt: Option<f64>,
    phase: usize,
    terms: SampleTerms,
    solution: FeasibilitySolution,
    forces: Vec<f64>,
    min: Vec<f64>,
    max: Vec<f64>,
    fiber_min: Vec<f64>,
    fiber_max: Vec<f64>,
    previous: Vec<f64>,
    has_previous: bool,
}

impl SampleBase {
    /// The sample's solved muscle forces f (N, model muscle order).
    pub fn forces(&self) -> &[f64] {
        &self.forces
    }

    /// The sample's f^max per muscle (N, after the strength edits).
    pub fn max_forces(&self) -> &[f64] {
        &self.max
    }

    /// The sample's τ_ext per QP row (N·m).
    pub fn tau_ext_rows(&self) -> &[f64] {
        &self.solution.tau_ext
    }

    /// The face cut `nᵀτ − h_C(n)` of this sample (see [`crate::face_cuts`]); `a` is scratch.
    pub fn cut(&self, muscles_of_dof: &[Vec<usize>], normal: &[f64], a: &mut Vec<f64>) -> f64 {
        cut_value(
            muscles_of_dof,
            normal,
            &self.terms.tau_rows,
            &self.terms.arms,
            &self.min,
            &self.max,
            a,
        )
    }
}

/// How one sample's fibre lengths at f^min and f^max, and the limits themselves, move with the
/// sample's variables and with the previous fibre lengths: what the history term of the
/// gradients (see [`FeasibilityProblem::add_history_terms`]) carries from sample to sample.
#[derive(Clone, Debug, Default)]
pub struct FiberSensitivity {
    /// Per motion DOF: (muscle, ∂l^m(f^max)/∂q, ∂l^m(f^min)/∂q) of the muscles whose geometry
    /// the DOF's coordinate moves.
    by_dof: Vec<Vec<(usize, f64, f64)>>,
    /// Per muscle: ∂l^m(f^max)/∂Δt, ∂l^m(f^min)/∂Δt.
    by_dt: Vec<[f64; 2]>,
    /// Per muscle: ∂f^max/∂l^m_prev, ∂f^min/∂l^m_prev (N/m), ∂l^m(f^max)/∂l^m_prev,
    /// ∂l^m(f^min)/∂l^m_prev; zero at a static sample.
    by_previous: Vec<[f64; 4]>,
}

/// The face cuts whose gradients one sample's gradient pass also computes.
struct Cuts<'a> {
    normals: &'a [Vec<f64>],
    gradients: &'a mut [Vec<f64>],
}

/// A motion's evaluation.
#[derive(Clone, Debug, Default)]
pub struct Evaluation {
    /// Snapshots of the samples for the gradients.
    pub bases: Vec<SampleBase>,
    /// Per sample.
    pub samples: Vec<SampleResult>,
    /// ∇Kᵢ (dense, one per sample), when asked for.
    pub gradients: Vec<Vec<f64>>,
    /// ∇ of each sample's signed ZMP distance, when asked for.
    pub zmp_gradients: Vec<Vec<f64>>,
    /// Each sample's planted-foot residuals (see `SampleTerms::planted_residual`).
    pub planted_residuals: Vec<Vec<f64>>,
    /// ∇ of each of them (per sample, per residual), when asked for.
    pub planted_gradients: Vec<Vec<Vec<f64>>>,
    /// ∇ of each face cut (per sample, per normal given to
    /// [`FeasibilityProblem::gradients_with_cuts`]; none otherwise).
    pub cut_gradients: Vec<Vec<Vec<f64>>>,
    /// Per sample, for the history term of the gradients.
    fibers: Vec<FiberSensitivity>,
    /// Scratch of the history term: ∂l_prev/∂x, one row per muscle, and the next sample's.
    history: Vec<f64>,
    history_next: Vec<f64>,
    /// Per muscle at the sample being carried: 0 at f^max, 1 at f^min (or removed), 2 between.
    history_limits: Vec<u8>,
}

impl Evaluation {
    /// max Kᵢ.
    pub fn max_k(&self) -> f64 {
        self.samples.iter().map(|s| s.k).fold(0.0, f64::max)
    }
}

impl FeasibilityProblem {
    /// Sets up the problem for motions shaped like `initial` (its DOF count and control points).
    /// A foot is planted where `initial` has it at the start of its stance, dropped onto the
    /// floor, for as long as its stance lasts, across phase boundaries. x's bounds: each DOF's
    /// control points within its coordinate range; t_f within `t_f_range`.
    pub fn new(
        body: BodySetup,
        dofs: Vec<usize>,
        initial: &SplineMotion,
        schedule: ContactSchedule,
        n_samples: usize,
        t_f_range: (f64, f64),
    ) -> Result<Self, String> {
        schedule.validate()?;
        if initial.dofs != dofs.len() {
            return Err(format!(
                "the motion has {} DOFs but {} coordinates are named",
                initial.dofs,
                dofs.len()
            ));
        }
        if n_samples < 2 {
            return Err(format!("at least 2 samples are needed, got {n_samples}"));
        }
        if let Some(&c) = dofs.iter().find(|&&c| c >= body.model.coordinates.len()) {
            return Err(format!("coordinate index {c} is out of range"));
        }
        if !(t_f_range.0 > 0.0 && t_f_range.0 <= t_f_range.1) {
            return Err(format!(
                "t_f range [{}, {}] is not a positive interval",
                t_f_range.0, t_f_range.1
            ));
        }
        let m = initial.control_points;
        let basis = CubicBasis::new(m)?;
        let mut lower = Vec::with_capacity(dofs.len() * m + 1);
        let mut upper = Vec::with_capacity(dofs.len() * m + 1);
        for &c in &dofs {
            let r = body.model.coordinates[c].range;
            lower.extend(std::iter::repeat_n(r[0], m));
            upper.extend(std::iter::repeat_n(r[1], m));
        }
        lower.push(t_f_range.0);
        upper.push(t_f_range.1);
        let mut problem = Self {
            body,
            dofs,
            schedule,
            n_samples,
            planted: Vec::new(),
            lower,
            upper,
            control_points: m,
            ties: Vec::new(),
            basis,
        };
        problem.planted = problem.plant_feet(initial);
        Ok(problem)
    }

    /// Where each phase's supporting feet are planted: a foot is planted where `motion` has it
    /// when it comes down (at the start of the first phase of its stance), dropped onto the
    /// floor, and stays planted there while its stance lasts, across phase boundaries (left →
    /// both → right keeps the left foot where it was). Planting it anew at every phase start
    /// would ask the foot to be at two places at once at each boundary wherever the motion lets
    /// it drift (a captured walk's 15 phases: every boundary infeasible by centimetres).
    fn plant_feet(&self, motion: &SplineMotion) -> Vec<PlantedFeet> {
        let model = &self.body.model;
        let mut kin = KinematicsData::new(model);
        let (mut mq, mut mqd, mut mqdd) = (
            vec![0.0; self.dofs.len()],
            vec![0.0; self.dofs.len()],
            vec![0.0; self.dofs.len()],
        );
        let mut q = model.default_coordinates();
        let mut planted: Vec<PlantedFeet> = Vec::with_capacity(self.schedule.phases.len());
        let mut previous = Stance::None;
        for phase in &self.schedule.phases {
            motion.evaluate(&self.basis, phase.start, &mut mq, &mut mqd, &mut mqdd);
            self.scatter(&mq, &mut q);
            update_kinematics(model, &mut kin, &q);
            let drop = |s: usize| -> Vec<glam::DVec3> {
                let sole = &model.soles[s];
                sole.polygon
                    .iter()
                    .map(|v| {
                        let p = kin.point(sole.body, *v);
                        glam::DVec3::new(p.x, 0.0, p.z)
                    })
                    .collect()
            };
            let last = planted.last();
            let left = match last {
                Some(p) if previous.left() && phase.stance.left() => p.left.clone(),
                _ => drop(self.body.soles.0),
            };
            let right = match last {
                Some(p) if previous.right() && phase.stance.right() => p.right.clone(),
                _ => drop(self.body.soles.1),
            };
            planted.push(PlantedFeet { left, right });
            previous = phase.stance;
        }
        planted
    }

    /// Number of optimization variables.
    pub fn n_variables(&self) -> usize {
        self.dofs.len() * self.control_points + 1
    }

    /// Normalized time of sample i.
    pub fn sample_u(&self, i: usize) -> f64 {
        i as f64 / (self.n_samples - 1) as f64
    }

    fn phase_index(&self, u: f64) -> usize {
        self.schedule
            .phases
            .iter()
            .position(|p| u >= p.start && u < p.end)
            .unwrap_or(self.schedule.phases.len() - 1)
    }

    /// Writes motion DOF values into a full coordinate vector (others untouched).
    fn scatter(&self, values: &[f64], full: &mut [f64]) {
        for (d, &c) in self.dofs.iter().enumerate() {
            full[c] = values[d];
        }
    }

    /// Evaluates sample `i` alone with the fibre lengths currently held in `ws.limits` as the
    /// previous ones (no forward repetition): what the gradients differentiate.
    pub fn sample_k(&self, motion: &SplineMotion, i: usize, ws: &mut SampleWorkspace) -> Result<SampleResult, String> {
        let model = &self.body.model;
        let nd = self.dofs.len();
        let (mut mq, mut mqd, mut mqdd) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
        let mut q = model.default_coordinates();
        let mut qd = vec![0.0; q.len()];
        let mut qdd = vec![0.0; q.len()];
        let u = self.sample_u(i);
        motion.evaluate(&self.basis, u, &mut mq, &mut mqd, &mut mqdd);
        self.scatter(&mq, &mut q);
        self.scatter(&mqd, &mut qd);
        self.scatter(&mqdd, &mut qdd);
        let dt = (i > 0).then_some(motion.t_f / (self.n_samples - 1) as f64);
        let planted = &self.planted[self.phase_index(u)];
        evaluate_sample(&self.body, ws, &q, &qd, &qdd, self.schedule.stance_at(u), dt, planted)
    }

    /// Evaluates the samples before sample `i` in order into `ws` (forward repetition), so that
    /// its force limits hold the previous fibre lengths sample i sees: [`Self::sample_k`] then
    /// evaluates sample i as the sequential pass does.
    pub fn replay_samples_before(
        &self,
        motion: &SplineMotion,
        i: usize,
        ws: &mut SampleWorkspace,
    ) -> Result<(), String> {
        ws.limits.reset();
        for k in 0..i.min(self.n_samples) {
            self.sample_k(motion, k, ws)?;
            accept_sample(&self.body, ws).map_err(|e| format!("sample {k}: {e}"))?;
        }
        Ok(())
    }

    /// Evaluates every sample of `motion`, without gradients, in fresh workspaces: for one-off
    /// evaluations (reports, checks, tests); solvers keep their workspaces and call
    /// [`Self::evaluate`].
    pub fn evaluate_once(&self, motion: &SplineMotion) -> Result<Evaluation, String> {
        let mut ws = SampleWorkspace::new(&self.body);
        let mut eval = Evaluation::default();
        self.evaluate_samples(motion, &mut ws, false, &mut eval)?;
        Ok(eval)
    }

    /// [`Self::evaluate_once`] with every ∇Kᵢ.
    pub fn evaluate_once_with_gradients(&self, motion: &SplineMotion) -> Result<Evaluation, String> {
        let mut ws = SampleWorkspace::new(&self.body);
        let mut scratch = SampleWorkspace::new(&self.body);
        let mut eval = Evaluation::default();
        self.evaluate(motion, &mut ws, &mut scratch, true, &mut eval)?;
        Ok(eval)
    }

    /// Evaluates every sample of `motion` (and, with `gradients`, every ∇Kᵢ). `ws` and
    /// `scratch` are workspaces for this problem's body.
    pub fn evaluate(
        &self,
        motion: &SplineMotion,
        ws: &mut SampleWorkspace,
        scratch: &mut SampleWorkspace,
        gradients: bool,
        out: &mut Evaluation,
    ) -> Result<(), String> {
        self.evaluate_samples(motion, ws, gradients, out)?;
        if gradients {
            self.gradients_from_snapshots(motion.t_f, scratch, out)?;
        }
        Ok(())
    }

    /// Evaluates every sample of `motion` in order (forward repetition). With `snapshots`, also
    /// keeps in `out.bases` what [`Self::gradients_from_snapshots`] needs, so that the gradients
    /// at this motion can be had later without evaluating it again.
    pub fn evaluate_samples(
        &self,
        motion: &SplineMotion,
        ws: &mut SampleWorkspace,
        snapshots: bool,
        out: &mut Evaluation,
    ) -> Result<(), String> {
        self.evaluate_samples_below(motion, ws, snapshots, f64::INFINITY, out)
            .map(|_| ())
    }

    /// [`Self::evaluate_samples`] that stops after the first sample whose K exceeds
    /// `threshold` (N²·m²) and then returns `Ok(false)`; `Ok(true)` when every sample was
    /// evaluated and max K ≤ `threshold`. With a finite threshold every sample's muscle-free
    /// part of K is screened first (see [`Self::muscle_free_parts_below`]): when that rejects
    /// the motion, `out.samples` is left empty; otherwise it holds the samples of the sequential
    /// pass up to and including the first above the threshold.
    pub fn evaluate_samples_below(
        &self,
        motion: &SplineMotion,
        ws: &mut SampleWorkspace,
        snapshots: bool,
        threshold: f64,
        out: &mut Evaluation,
    ) -> Result<bool, String> {
        // Run on one of rayon's workers: each sample solves its leg blocks side by side, and a
        // parallel call from outside the pool is injected and waited for through a lock, once
        // per sample; from a worker it is a join (`cargo bench --bench repair`: the first SQP
        // iteration at n_s = 52, 40 → 36 ms).
        rayon::scope(|_| self.evaluate_samples_below_in_pool(motion, ws, snapshots, threshold, out))
    }

    /// Whether at every sample the part of K that the muscles cannot change (the balance term
    /// s², the torque-driven and unactuated DOFs' excess, the planted feet's drift: everything
    /// but the QP's |τ_ext|² ≥ 0, from the dynamics alone) is ≤ `threshold`. It is a lower
    /// bound of each Kᵢ that needs neither the fibre lengths of the samples before nor a QP, so
    /// a motion it rejects is one the sequential pass would reject, at a small part of the cost.
    /// The samples are visited from both ends inwards, where a sketch's keyframed poses (and a
    /// too-long line-search step's worst balance) usually lie.
    fn muscle_free_parts_below(&self, motion: &SplineMotion, ws: &mut SampleWorkspace, threshold: f64) -> bool {
        let nd = self.dofs.len();
        let n = self.n_samples;
        let (mut mq, mut mqd, mut mqdd) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
        let mut q = self.body.model.default_coordinates();
        let mut qd = vec![0.0; q.len()];
        let mut qdd = vec![0.0; q.len()];
        for k in 0..n {
            let i = if k % 2 == 0 { k / 2 } else { n - 1 - k / 2 };
            let u = self.sample_u(i);
            motion.evaluate(&self.basis, u, &mut mq, &mut mqd, &mut mqdd);
            self.scatter(&mq, &mut q);
            self.scatter(&mqd, &mut qd);
            self.scatter(&mqdd, &mut qdd);
            let planted = &self.planted[self.phase_index(u)];
            prepare_dynamics(&self.body, ws, &q, &qd, &qdd, self.schedule.stance_at(u), planted);
            if ws.terms.other > threshold {
                return false;
            }
        }
        true
    }

    fn evaluate_samples_below_in_pool(
        &self,
        motion: &SplineMotion,
        ws: &mut SampleWorkspace,
        snapshots: bool,
        threshold: f64,
        out: &mut Evaluation,
    ) -> Result<bool, String> {
        let gradients = snapshots;
        let model = &self.body.model;
        let nd = self.dofs.len();
        let (mut mq, mut mqd, mut mqdd) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
        let mut q = model.default_coordinates();
        let mut qd = vec![0.0; q.len()];
        let mut qdd = vec![0.0; q.len()];
        let dt = motion.t_f / (self.n_samples - 1) as f64;
        out.samples.clear();
        if threshold.is_finite() && !self.muscle_free_parts_below(motion, ws, threshold) {
            return Ok(false);
        }
        ws.limits.reset();
        out.planted_residuals.resize(self.n_samples, Vec::new());
        if gradients {
            out.bases.resize(self.n_samples, SampleBase::default());
        }
        for i in 0..self.n_samples {
            let u = self.sample_u(i);
            motion.evaluate(&self.basis, u, &mut mq, &mut mqd, &mut mqdd);
            self.scatter(&mq, &mut q);
            self.scatter(&mqd, &mut qd);
            self.scatter(&mqdd, &mut qdd);
            let stance = self.schedule.stance_at(u);
            let phase = self.phase_index(u);
            let sample_dt = (i > 0).then_some(dt);
            if gradients {
                // The state the gradient holds fixed: previous fibre lengths before this sample.
                let b = &mut out.bases[i];
                b.previous.clone_from(&ws.limits.previous_fiber_length);
                b.has_previous = ws.limits.has_previous;
            }
            // Each sample's QP starts from the working set of the one before, the first from all
            // muscles at their lower bounds (set each sample, so that a pass that ended in an
            // error leaves the next nothing): the pass depends only on its motion. 27 → 12
            // working-set changes per solve over the kick's optimization.
            ws.qp.set_warm_start(i > 0);
            let result = evaluate_sample(&self.body, ws, &q, &qd, &qdd, stance, sample_dt, &self.planted[phase])
                .map_err(|e| format!("sample {i} (u = {u:.3}): {e}"))?;
            if gradients {
                let b = &mut out.bases[i];
                b.q.clone_from(&q);
                b.qd.clone_from(&qd);
                b.qdd.clone_from(&qdd);
                b.u = u;
                b.stance = stance;
                b.dt = sample_dt;
                b.phase = phase;
                b.terms.clone_from(&ws.terms);
                b.solution.clone_from(&ws.qp.solution);
                b.forces.clone_from(&ws.forces);
                b.min.clone_from(&ws.limits.min);
                b.max.clone_from(&ws.limits.max);
                b.fiber_min.clone_from(&ws.limits.fiber_length_at_min);
                b.fiber_max.clone_from(&ws.limits.fiber_length_at_max);
            }
            out.planted_residuals[i].clone_from(&ws.terms.planted_residual);
            let above = result.k > threshold;
            out.samples.push(result);
            if above {
                return Ok(false);
            }
            accept_sample(&self.body, ws).map_err(|e| format!("sample {i}: {e}"))?;
        }
        Ok(true)
    }

    /// Every ∇Kᵢ (and the ZMP and planted-foot gradients) of the motion last evaluated into
    /// `out` by [`Self::evaluate_samples`] with snapshots; `t_f` is that motion's end time.
    pub fn gradients_from_snapshots(
        &self,
        t_f: f64,
        scratch: &mut SampleWorkspace,
        out: &mut Evaluation,
    ) -> Result<(), String> {
        self.gradients_with_cuts(t_f, scratch, &[], out)
    }

    /// [`Self::gradients_from_snapshots`], and into `out.cut_gradients` the gradient of each
    /// face cut `nᵀτ − h_C(n)` (see [`crate::face_cuts`]) whose normal n `normals` lists for
    /// its sample (one list per sample, or none at all).
    pub fn gradients_with_cuts(
        &self,
        t_f: f64,
        scratch: &mut SampleWorkspace,
        normals: &[Vec<Vec<f64>>],
        out: &mut Evaluation,
    ) -> Result<(), String> {
        if out.bases.len() != self.n_samples || out.samples.len() != self.n_samples {
            return Err("gradients asked for before an evaluation with snapshots".into());
        }
        if !(normals.is_empty() || normals.len() == self.n_samples) {
            return Err(format!(
                "face cuts for {} samples, not {}",
                normals.len(),
                self.n_samples
            ));
        }
        self.gradients_in_parallel(t_f, scratch, normals, out)
    }

    /// The change of this sample's K for the cheap-part change held in `scratch` (relative to
    /// the solved sample in `ws`); `muscles` says whether arms and limits were recomputed.
    /// Every sample's gradients from the snapshots of the sequential pass, samples split in
    /// contiguous chunks over rayon's threads, one scratch workspace per chunk. Each gradient
    /// depends only on its snapshot, so the result is bit-identical whatever the thread count.
    fn gradients_in_parallel(
        &self,
        t_f: f64,
        scratch: &mut SampleWorkspace,
        normals: &[Vec<Vec<f64>>],
        out: &mut Evaluation,
    ) -> Result<(), String> {
        let normals_of = |i: usize| normals.get(i).map_or(&[][..], Vec::as_slice);
        let n = self.n_samples;
        let nv = self.n_variables();
        let n_residual = out.bases.first().map_or(0, |b| b.terms.planted_residual.len());
        out.gradients.resize(n, Vec::new());
        out.zmp_gradients.resize(n, Vec::new());
        out.planted_gradients.resize(n, Vec::new());
        out.cut_gradients.resize(n, Vec::new());
        out.fibers.resize(n, FiberSensitivity::default());
        for i in 0..n {
            out.cut_gradients[i].resize(normals_of(i).len(), Vec::new());
            for row in out.cut_gradients[i].iter_mut() {
                row.clear();
                row.resize(nv, 0.0);
            }
            out.gradients[i].clear();
            out.gradients[i].resize(nv, 0.0);
            out.zmp_gradients[i].clear();
            out.zmp_gradients[i].resize(nv, 0.0);
            out.planted_gradients[i].resize(n_residual, Vec::new());
            for row in out.planted_gradients[i].iter_mut() {
                row.clear();
                row.resize(nv, 0.0);
            }
        }
        let workers = rayon::current_num_threads().clamp(1, n);
        let mut pool = std::mem::take(&mut scratch.helpers);
        while pool.len() + 1 < workers {
            pool.push(SampleWorkspace::new(&self.body));
        }
        let chunk = n.div_ceil(workers);
        let result = {
            let mut scratches: Vec<&mut SampleWorkspace> = Vec::with_capacity(workers);
            scratches.push(scratch);
            scratches.extend(pool.iter_mut().take(workers - 1));
            out.gradients
                .par_chunks_mut(chunk)
                .zip(out.zmp_gradients.par_chunks_mut(chunk))
                .zip(out.planted_gradients.par_chunks_mut(chunk))
                .zip(out.bases.par_chunks(chunk))
                .zip(out.cut_gradients.par_chunks_mut(chunk))
                .zip(out.fibers.par_chunks_mut(chunk))
                .zip(scratches.into_par_iter())
                .enumerate()
                .try_for_each(|(c, ((((((g, gz), gp), bases), gc), fib), scratch))| {
                    for (k, base) in bases.iter().enumerate() {
                        let cuts = Cuts {
                            normals: normals_of(c * chunk + k),
                            gradients: &mut gc[k],
                        };
                        self.sample_gradient(base, scratch, t_f, &mut g[k], &mut gz[k], &mut gp[k], cuts, &mut fib[k])
                            .map_err(|e| format!("sample {} (u = {:.3}) gradient: {e}", c * chunk + k, base.u))?;
                    }
                    Ok::<(), String>(())
                })
        };
        scratch.helpers = pool;
        result?;
        self.add_history_terms(t_f, out);
        Ok(())
    }

    /// Adds to each ∇Kᵢ what the per-sample gradients hold fixed: Kᵢ depends on the previous
    /// fibre lengths (eq 5's fibre velocity in f^max and f^min), and they on the samples before
    /// (forward repetition, §5.3: the fibre length at which the tendon carries the solved
    /// force). Carried forward as D_i = ∂l_prev,i/∂x, one row per muscle:
    ///
    /// * a muscle at its f^max (or f^min, or removed) at sample i continues from the fibre
    ///   length of that limit's equilibrium, whose derivatives the gradient pass measured (its
    ///   own q and Δt, and the previous fibre length, which chains D_{i−1});
    /// * a muscle between its limits continues from the fibre length at its solved force, taken
    ///   as held: the tendon keeps its length, so the fibre takes the musculotendon's change,
    ///   `∂l^m = cos α ∂l^mt = −cos α · r ∂q`. (The force's own change would need the QP's
    ///   solution sensitivity; left out.)
    ///
    /// Then `∇Kᵢ += Σ_m (μ_lo,m ∂f^min_m/∂l_prev − μ_hi,m ∂f^max_m/∂l_prev)/F0_m · D_i[m]`, the
    /// envelope theorem as for the other limit changes.
    ///
    /// Measured on the kick's optimization where it stalls: held, the gradients of the samples
    /// on their bound were up to 2.7× off central differences of the whole pass; on a captured
    /// walk's repair up to 5×, some with the wrong sign.
    fn add_history_terms(&self, t_f: f64, out: &mut Evaluation) {
        let n = self.n_samples;
        let nv = self.n_variables();
        let nm = self.body.hill.muscles.len();
        let cp = self.control_points;
        let mut d = std::mem::take(&mut out.history);
        let mut next = std::mem::take(&mut out.history_next);
        let mut limit = std::mem::take(&mut out.history_limits);
        limit.resize(nm, 2);
        d.clear();
        d.resize(nm * nv, 0.0);
        next.clear();
        next.resize(nm * nv, 0.0);
        let f0 = |m: usize| self.body.model.muscles[m].max_isometric_force;
        for i in 0..n {
            let base = &out.bases[i];
            let fib = &out.fibers[i];
            let chained = base.has_previous && base.dt.is_some();
            if chained {
                let sol = &base.solution;
                let g = &mut out.gradients[i];
                for m in 0..nm {
                    let [dfmax, dfmin, _, _] = fib.by_previous[m];
                    let c = (sol.dual_lower[m] * dfmin - sol.dual_upper[m] * dfmax) / f0(m);
                    if c != 0.0 {
                        for (gj, dj) in g.iter_mut().zip(&d[m * nv..(m + 1) * nv]) {
                            *gj += c * dj;
                        }
                    }
                }
            }
            if i + 1 == n {
                break;
            }
            // Which state each muscle continues from.
            let at = self.basis.evaluate(base.u);
            let dt_per_t_f = base.dt.map_or(0.0, |dt| dt / t_f);
            let next_previous = &out.bases[i + 1].previous;
            next.fill(0.0);
            for (m, which) in limit.iter_mut().enumerate() {
                let tol = 1e-6 * f0(m);
                let f = base.forces[m];
                *which = if self.body.edits.factor(m) == 0.0 || f - base.min[m] <= tol {
                    1
                } else if base.max[m] - f <= tol {
                    0
                } else {
                    2
                };
                if *which < 2 {
                    let k = *which as usize;
                    let row = &mut next[m * nv..(m + 1) * nv];
                    if chained {
                        let a = fib.by_previous[m][2 + k];
                        if a != 0.0 {
                            for (r, dj) in row.iter_mut().zip(&d[m * nv..(m + 1) * nv]) {
                                *r = a * dj;
                            }
                        }
                    }
                    if base.dt.is_some() {
                        row[nv - 1] += fib.by_dt[m][k] * dt_per_t_f;
                    }
                }
            }
            for (dof, list) in fib.by_dof.iter().enumerate() {
                for &(m, dmax, dmin) in list {
                    let v = match limit[m] {
                        0 => dmax,
                        1 => dmin,
                        _ => continue,
                    };
                    for (k, w) in at.value.iter().enumerate() {
                        next[m * nv + dof * cp + at.first + k] += v * w;
                    }
                }
            }
            for (row, &c) in self.body.muscle_dofs.iter().enumerate() {
                let Some(dof) = self.dofs.iter().position(|&x| x == c) else {
                    continue;
                };
                for (k, &m) in self.body.pattern.muscles_of_dof[row].iter().enumerate() {
                    if limit[m] < 2 {
                        continue;
                    }
                    let cos = self.body.hill.muscles[m].pennation_angle(next_previous[m]).cos();
                    let v = -cos * base.terms.arms[row][k];
                    for (kk, w) in at.value.iter().enumerate() {
                        next[m * nv + dof * cp + at.first + kk] += v * w;
                    }
                }
            }
            std::mem::swap(&mut d, &mut next);
        }
        out.history = d;
        out.history_next = next;
        out.history_limits = limit;
    }

    fn delta_k(&self, base_sample: &SampleBase, scratch: &SampleWorkspace, muscles: bool) -> f64 {
        let sol = &base_sample.solution;
        let (base, pert) = (&base_sample.terms, &scratch.terms);
        let mut d = pert.other - base.other;
        for (row, ms) in self.body.pattern.muscles_of_dof.iter().enumerate() {
            let mut dtau = pert.tau_rows[row] - base.tau_rows[row];
            if muscles {
                for (k, &m) in ms.iter().enumerate() {
                    dtau -= (pert.arms[row][k] - base.arms[row][k]) * base_sample.forces[m];
                }
            }
            d -= sol.dual_torque[row] * dtau;
        }
        if muscles {
            for m in 0..scratch.f0.len() {
                let dlo = scratch.limits.min[m] - base_sample.min[m];
                let dhi = scratch.limits.max[m] - base_sample.max[m];
                d += (sol.dual_lower[m] * dlo - sol.dual_upper[m] * dhi) / scratch.f0[m];
            }
        }
        d
    }

    #[allow(clippy::too_many_arguments)]
    fn sample_gradient(
        &self,
        base: &SampleBase,
        scratch: &mut SampleWorkspace,
        t_f: f64,
        g: &mut [f64],
        gz: &mut [f64],
        gp: &mut [Vec<f64>],
        cuts: Cuts<'_>,
        fib: &mut FiberSensitivity,
    ) -> Result<(), String> {
        let body = &self.body;
        let pattern = &body.pattern.muscles_of_dof;
        let nv = self.n_variables();
        // Rᵀn scratch, the cuts at the base sample and their q̇ derivatives (taken from the
        // workspace, put back at the end). The cut gradient rows come zeroed.
        let [mut a, mut c0, mut cqd, mut terms] = std::mem::take(&mut scratch.cut_buffers);
        c0.clear();
        for n in cuts.normals {
            c0.push(base.cut(pattern, n, &mut a));
        }
        // Each cut's support terms at the base sample's arms and limits, for the directions
        // that keep them (q̇, q̈, and q where no muscle crosses the coordinate): there only τ moves.
        let n_muscles = base.min.len();
        terms.clear();
        terms.resize(cuts.normals.len() * n_muscles, 0.0);
        for (n, t) in cuts.normals.iter().zip(terms.chunks_exact_mut(n_muscles.max(1))) {
            support_terms(pattern, n, &base.terms.arms, &base.min, &base.max, &mut a, t);
        }
        let base_terms = |i: usize| &terms[i * n_muscles..(i + 1) * n_muscles];
        let (q, qd, qdd) = (&base.q[..], &base.qd[..], &base.qdd[..]);
        let (u, stance, dt) = (base.u, base.stance, base.dt);
        let planted = &self.planted[base.phase];
        scratch.limits.previous_fiber_length.copy_from_slice(&base.previous);
        scratch.limits.has_previous = base.has_previous;
        scratch.limits.fiber_length_at_min.copy_from_slice(&base.fiber_min);
        scratch.limits.fiber_length_at_max.copy_from_slice(&base.fiber_max);
        scratch.limits.warm_start = true;
        scratch.terms.arms.clone_from(&base.terms.arms);
        let at = self.basis.evaluate(u);
        let m = self.control_points;
        // Taken from the workspace and put back at the end (after an error they are rebuilt).
        let [mut qp, mut qdp, mut qddp] = std::mem::take(&mut scratch.perturbed);
        for (buffer, values) in [(&mut qp, q), (&mut qdp, qd), (&mut qddp, qdd)] {
            buffer.clear();
            buffer.extend_from_slice(values);
        }
        let mut dk_dt_f = 0.0;
        let mut dz_dt_f = 0.0;
        let z0 = base.terms.zmp_distance;
        // q̇ and q̈ directions first: only the dynamics change, and q stays, so the q-only parts
        // of the base evaluation below are reused.
        prepare_dynamics(body, scratch, q, qd, qdd, stance, planted);
        for (d, &c) in self.dofs.iter().enumerate() {
            qdp[c] = qd[c] + STEP;
            prepare_dynamics_rates(body, scratch, q, &qdp, qdd, stance);
            let gqd = self.delta_k(base, scratch, false) / STEP;
            let zqd = (scratch.terms.zmp_distance - z0) / STEP;
            // The cuts in the q̇ direction (kept for the q̈ one below): only τ moves, the arms
            // and limits stay the base sample's.
            cqd.clear();
            for (i, (n, at_base)) in cuts.normals.iter().zip(&c0).enumerate() {
                let t = &scratch.terms.tau_rows;
                cqd.push((cut_value_from_terms(n, t, base_terms(i)) - at_base) / STEP);
            }
            qdp[c] = qd[c];
            qddp[c] = qdd[c] + STEP;
            prepare_dynamics_rates(body, scratch, q, qd, &qddp, stance);
            let gqdd = self.delta_k(base, scratch, false) / STEP;
            let zqdd = (scratch.terms.zmp_distance - z0) / STEP;
            for (i, ((n, row), (at_base, cqd))) in cuts
                .normals
                .iter()
                .zip(cuts.gradients.iter_mut())
                .zip(c0.iter().zip(&cqd))
                .enumerate()
            {
                let t = &scratch.terms.tau_rows;
                let cqdd = (cut_value_from_terms(n, t, base_terms(i)) - at_base) / STEP;
                for k in 0..4 {
                    row[d * m + at.first + k] = cqd * at.d1[k] / t_f + cqdd * at.d2[k] / (t_f * t_f);
                }
                row[nv - 1] += cqd * (-qd[c] / t_f) + cqdd * (-2.0 * qdd[c] / t_f);
            }
            qddp[c] = qdd[c];
            for a in 0..4 {
                let j = d * m + at.first + a;
                g[j] = gqd * at.d1[a] / t_f + gqdd * at.d2[a] / (t_f * t_f);
                gz[j] = zqd * at.d1[a] / t_f + zqdd * at.d2[a] / (t_f * t_f);
            }
            dk_dt_f += gqd * (-qd[c] / t_f) + gqdd * (-2.0 * qdd[c] / t_f);
            dz_dt_f += zqd * (-qd[c] / t_f) + zqdd * (-2.0 * qdd[c] / t_f);
        }
        // The q directions recompute only the muscles crossing the coordinate (the others move
        // whole paths rigidly: lengths, arms and limits stay), so the workspace starts from the
        // base sample's and each direction puts back what it changed.
        scratch.limits.min.copy_from_slice(&base.min);
        scratch.limits.max.copy_from_slice(&base.max);
        fib.by_dof.resize(self.dofs.len(), Vec::new());
        fib.by_dt.clear();
        fib.by_dt.resize(n_muscles, [0.0; 2]);
        fib.by_previous.clear();
        fib.by_previous.resize(n_muscles, [0.0; 4]);
        for (d, &c) in self.dofs.iter().enumerate() {
            fib.by_dof[d].clear();
            let h = inward_step(&body.model.coordinates[c], q[c]);
            qp[c] = q[c] + h;
            prepare_dynamics(body, scratch, &qp, qd, qdd, stance, planted);
            let crossing = body.plan.muscles_crossing(c);
            let crossed = !crossing.is_empty() && body.muscle_dofs.contains(&c);
            if crossed {
                prepare_muscles_crossing(body, scratch, &qp, dt, c)?;
            }
            let gq = self.delta_k(base, scratch, crossed) / h;
            // The cuts: the arms and limits in the workspace are the base's but for the crossing
            // muscles'.
            let (arms, min, max) = if crossed {
                (&scratch.terms.arms, &scratch.limits.min, &scratch.limits.max)
            } else {
                (&base.terms.arms, &base.min, &base.max)
            };
            for (i, ((n, row), at_base)) in cuts.normals.iter().zip(cuts.gradients.iter_mut()).zip(&c0).enumerate() {
                let value = if crossed {
                    cut_value(pattern, n, &scratch.terms.tau_rows, arms, min, max, &mut a)
                } else {
                    cut_value_from_terms(n, &scratch.terms.tau_rows, base_terms(i))
                };
                let dc = (value - at_base) / h;
                for (k, v) in at.value.iter().enumerate() {
                    row[d * m + at.first + k] += dc * v;
                }
            }
            if crossed {
                for &mu in crossing {
                    fib.by_dof[d].push((
                        mu,
                        (scratch.limits.fiber_length_at_max[mu] - base.fiber_max[mu]) / h,
                        (scratch.limits.fiber_length_at_min[mu] - base.fiber_min[mu]) / h,
                    ));
                }
                for &mu in crossing {
                    scratch.limits.min[mu] = base.min[mu];
                    scratch.limits.max[mu] = base.max[mu];
                    scratch.limits.fiber_length_at_min[mu] = base.fiber_min[mu];
                    scratch.limits.fiber_length_at_max[mu] = base.fiber_max[mu];
                }
                scratch.terms.arms.clone_from(&base.terms.arms);
            }
            let zq = (scratch.terms.zmp_distance - z0) / h;
            for a in 0..4 {
                let j = d * m + at.first + a;
                g[j] += gq * at.value[a];
                gz[j] += zq * at.value[a];
                // Foot positions depend on q only.
                for (r, row) in gp.iter_mut().enumerate() {
                    row[j] = (scratch.terms.planted_residual[r] - base.terms.planted_residual[r]) / h * at.value[a];
                }
            }
            qp[c] = q[c];
        }
        // The fibre velocity's sample interval dt = t_f / (n_s − 1).
        if let Some(dt) = dt {
            prepare_dynamics(body, scratch, q, qd, qdd, stance, planted);
            prepare_muscles(body, scratch, q, Some(dt * (1.0 + STEP)))?;
            let gdt = self.delta_k(base, scratch, true) / (dt * STEP);
            dk_dt_f += gdt * dt / t_f;
            let (t, limits) = (&scratch.terms, &scratch.limits);
            for ((n, row), at_base) in cuts.normals.iter().zip(cuts.gradients.iter_mut()).zip(&c0) {
                let dc = cut_value(pattern, n, &t.tau_rows, &t.arms, &limits.min, &limits.max, &mut a) - at_base;
                row[nv - 1] += dc / (dt * STEP) * dt / t_f;
            }
            for (m, v) in fib.by_dt.iter_mut().enumerate() {
                *v = [
                    (limits.fiber_length_at_max[m] - base.fiber_max[m]) / (dt * STEP),
                    (limits.fiber_length_at_min[m] - base.fiber_min[m]) / (dt * STEP),
                ];
            }
            // The previous fibre lengths, all moved at once (each muscle's limits depend on its
            // own only).
            if base.has_previous {
                for (p, b) in scratch.limits.previous_fiber_length.iter_mut().zip(&base.previous) {
                    *p = b + FIBER_STEP;
                }
                prepare_muscles(body, scratch, q, Some(dt))?;
                let l = &scratch.limits;
                for (m, v) in fib.by_previous.iter_mut().enumerate() {
                    *v = [
                        (l.max[m] - base.max[m]) / FIBER_STEP,
                        (l.min[m] - base.min[m]) / FIBER_STEP,
                        (l.fiber_length_at_max[m] - base.fiber_max[m]) / FIBER_STEP,
                        (l.fiber_length_at_min[m] - base.fiber_min[m]) / FIBER_STEP,
                    ];
                }
                scratch.limits.previous_fiber_length.copy_from_slice(&base.previous);
            }
        }
        g[nv - 1] = dk_dt_f;
        gz[nv - 1] = dz_dt_f;
        scratch.perturbed = [qp, qdp, qddp];
        scratch.cut_buffers = [a, c0, cqd, terms];
        Ok(())
    }
}
