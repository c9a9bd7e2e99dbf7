//! Force limits of every muscle at one sample (paper eq 7, §4 and §5.3), Model/Data style:
//! [`HillModel`] holds the immutable musculotendons of a model, [`ForceLimits`] the per-sample
//! results and the state carried between samples, allocated once.
//!
//! Forward repetition (§5.3): at sample i the limits are solved with eq 5, `v^m = (l^m −
//! l^m_prev)/Δt`; once the force f^t of each muscle is known (from the force-sharing QP),
//! [`ForceLimits::accept_forces`] turns it into l^m (from the tendon, `l^mt` and `f^t`) and stores
//! it as l^m_prev for sample i + 1. Before any force has been accepted the limits are static.

use sinew_core::Model;

use crate::edits::MuscleEdits;
use crate::musculotendon::{FiberState, HillError, Musculotendon, Pending, Progress, Solution, Status, Velocity};

/// The musculotendons of a model, in model order.
#[derive(Clone, Debug, PartialEq)]
pub struct HillModel {
    /// One per model muscle.
    pub muscles: Vec<Musculotendon>,
}

impl HillModel {
    /// Builds every muscle's musculotendon; the first bad parameter is an error naming it.
    pub fn new(model: &Model) -> Result<Self, HillError> {
        let muscles = model
            .muscles
            .iter()
            .map(Musculotendon::from_muscle)
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { muscles })
    }

    /// Number of muscles.
    pub fn len(&self) -> usize {
        self.muscles.len()
    }

    /// Whether the model has no muscles.
    pub fn is_empty(&self) -> bool {
        self.muscles.is_empty()
    }
}

/// Per-sample force limits and the between-sample state of every muscle.
#[derive(Clone, Debug, PartialEq)]
pub struct ForceLimits {
    /// f^min (N), a = 0, after edits.
    pub min: Vec<f64>,
    /// f^max (N), a = 1, after edits and fatigue.
    pub max: Vec<f64>,
    /// l^m at f^min (m).
    pub fiber_length_at_min: Vec<f64>,
    /// l^m at f^max (m).
    pub fiber_length_at_max: Vec<f64>,
    /// Status of the f^min solution.
    pub status_min: Vec<Status>,
    /// Status of the f^max solution.
    pub status_max: Vec<Status>,
    /// Fatigue factor f^N ∈ [0, 1] per muscle (eq 21), 1 by default; set it from a
    /// [`crate::fatigue::FatigueModel`].
    pub fatigue: Vec<f64>,
    /// l^m_prev per muscle (m), valid when `has_previous`.
    pub previous_fiber_length: Vec<f64>,
    /// Whether `previous_fiber_length` holds a previous sample.
    pub has_previous: bool,
    /// Whether `fiber_length_at_min/max` hold a solution to start the next solve from (warm
    /// start: the same equilibrium in fewer iterations when consecutive calls are close).
    pub warm_start: bool,
    /// The solves in progress during [`Self::compute`] (scratch space, allocated once).
    lanes: Lanes,
}

/// One limit of one muscle whose solve is in progress.
#[derive(Clone, Copy, Debug)]
struct Lane {
    muscle: usize,
    /// f^max (else f^min).
    max: bool,
    solve: Pending,
}

/// [`ForceLimits::compute`]'s solves in progress, active (a > 0) and passive, with room for
/// every muscle's (no allocation while computing; a clone keeps the room). Scratch space: it
/// takes no part in equality.
#[derive(Debug, Default)]
struct Lanes {
    active: Vec<Lane>,
    passive: Vec<Lane>,
}

impl Lanes {
    /// Room for `n` muscles: at most one active solve (f^max) and two passive ones each.
    fn with_room(n: usize) -> Self {
        Self {
            active: Vec::with_capacity(n),
            passive: Vec::with_capacity(2 * n),
        }
    }
}

impl Clone for Lanes {
    fn clone(&self) -> Self {
        Self::with_room(self.active.capacity())
    }
}

impl PartialEq for Lanes {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl ForceLimits {
    /// A workspace for `hill` (allocates once).
    pub fn new(hill: &HillModel) -> Self {
        let n = hill.len();
        Self {
            min: vec![0.0; n],
            max: vec![0.0; n],
            fiber_length_at_min: vec![0.0; n],
            fiber_length_at_max: vec![0.0; n],
            status_min: vec![Status::Equilibrium; n],
            status_max: vec![Status::Equilibrium; n],
            fatigue: vec![1.0; n],
            previous_fiber_length: vec![0.0; n],
            has_previous: false,
            warm_start: false,
            lanes: Lanes::with_room(n),
        }
    }

    /// Forgets the previous sample (the next [`Self::compute`] is static) and the warm start.
    pub fn reset(&mut self) {
        self.has_previous = false;
        self.warm_start = false;
    }

    fn check_len(&self, what: &str, n: usize) -> Result<(), HillError> {
        if n == self.min.len() {
            Ok(())
        } else {
            Err(HillError::InvalidInput {
                muscle: String::from("(all)"),
                message: format!("{what} has {n} values for {} muscles", self.min.len()),
            })
        }
    }

    /// f^min and f^max of every muscle at musculotendon lengths `lengths` (one per muscle, e.g.
    /// `MuscleGeometry::lengths`). With `dt = Some(Δt)` and a previous sample, the fibre velocity
    /// follows eq 5; otherwise the limits are static. Allocates nothing. On an error (the first
    /// muscle's in model order) the limits of the muscles before it are computed.
    ///
    /// The solves are batched: every muscle's two solves are begun, then the ones in progress
    /// advance one iteration per round until all have converged. Each solve performs exactly the
    /// operations of [`Musculotendon::force_limits`] (the same results, bit for bit), but
    /// consecutive iterations of a round are independent, so the processor overlaps them
    /// instead of waiting on one solve's chain of dependent operations at a time.
    pub fn compute(
        &mut self,
        hill: &HillModel,
        lengths: &[f64],
        dt: Option<f64>,
        edits: &MuscleEdits,
    ) -> Result<(), HillError> {
        self.check_len("lengths", lengths.len())?;
        self.check_len("muscles", hill.len())?;
        let mut lanes = std::mem::take(&mut self.lanes);
        lanes.active.clear();
        lanes.passive.clear();
        // A no-op: the room is made once, and kept across calls and clones.
        lanes.active.reserve(hill.len());
        lanes.passive.reserve(2 * hill.len());
        let result = match dt {
            Some(dt) if self.has_previous => {
                self.compute_with::<false>(hill, lengths, Some(dt), edits, None, &mut lanes)
            }
            _ => self.compute_with::<true>(hill, lengths, None, edits, None, &mut lanes),
        };
        self.lanes = lanes;
        self.warm_start = result.is_ok();
        result
    }

    /// [`Self::compute`] for the listed muscles only (ascending model indices; others out of
    /// range are refused): the other muscles' limits, fibre lengths and statuses keep their
    /// values. Each listed muscle gets exactly what [`Self::compute`] would give it.
    pub fn compute_muscles(
        &mut self,
        hill: &HillModel,
        lengths: &[f64],
        dt: Option<f64>,
        edits: &MuscleEdits,
        muscles: &[usize],
    ) -> Result<(), HillError> {
        self.check_len("lengths", lengths.len())?;
        self.check_len("muscles", hill.len())?;
        if let Some(&m) = muscles.iter().find(|&&m| m >= hill.len()) {
            return Err(HillError::InvalidInput {
                muscle: format!("#{m}"),
                message: format!("muscle index out of range (the model has {} muscles)", hill.len()),
            });
        }
        let mut lanes = std::mem::take(&mut self.lanes);
        lanes.active.clear();
        lanes.passive.clear();
        lanes.active.reserve(hill.len());
        lanes.passive.reserve(2 * hill.len());
        let result = match dt {
            Some(dt) if self.has_previous => {
                self.compute_with::<false>(hill, lengths, Some(dt), edits, Some(muscles), &mut lanes)
            }
            _ => self.compute_with::<true>(hill, lengths, None, edits, Some(muscles), &mut lanes),
        };
        self.lanes = lanes;
        self.warm_start = result.is_ok();
        result
    }

    /// [`Self::compute`] with eq 5 (`FIXED` false, `dt` given) or static (`FIXED`), for every
    /// muscle or `only` the listed ones.
    fn compute_with<const FIXED: bool>(
        &mut self,
        hill: &HillModel,
        lengths: &[f64],
        dt: Option<f64>,
        edits: &MuscleEdits,
        only: Option<&[usize]>,
        lanes: &mut Lanes,
    ) -> Result<(), HillError> {
        let mut error: Option<(usize, HillError)> = None;
        let count = only.map_or(hill.len(), <[usize]>::len);
        for k in 0..count {
            let m = only.map_or(k, |list| list[k]);
            let mt = &hill.muscles[m];
            let velocity = match dt {
                Some(dt) => Velocity::FiniteDifference {
                    previous_fiber_length: self.previous_fiber_length[m],
                    dt,
                },
                None => Velocity::Static,
            };
            let (g_lo, g_hi) = if self.warm_start {
                (self.fiber_length_at_min[m], self.fiber_length_at_max[m])
            } else {
                (f64::NAN, f64::NAN)
            };
            // The same solves as `Musculotendon::force_limits`, without building the
            // `FiberState`s (their pennation angle costs an `asin` each).
            match mt.begin_limits::<FIXED>(lengths[m], velocity, self.fatigue[m], g_lo, g_hi) {
                Ok((min, max)) => {
                    for (progress, max) in [(min, false), (max, true)] {
                        match progress {
                            Progress::Done(s) => self.store(m, max, &s, mt, edits),
                            Progress::Running(solve) => {
                                let lane = Lane { muscle: m, max, solve };
                                if solve.a > 0.0 {
                                    lanes.active.push(lane);
                                } else {
                                    lanes.passive.push(lane);
                                }
                            }
                        }
                    }
                }
                Err(e) => {
                    error = Some((m, e));
                    break;
                }
            }
        }
        while !(lanes.active.is_empty() && lanes.passive.is_empty()) {
            self.round::<true, FIXED>(hill, edits, &mut lanes.active, &mut error);
            self.round::<false, FIXED>(hill, edits, &mut lanes.passive, &mut error);
        }
        // f^max ≥ f^min holds exactly (the active force is ≥ 0), but each is an equilibrium
        // solved to its own tolerance: where the active force vanishes (a fibre beyond the
        // active force-length curve, or shortening at v_max) the two coincide, and rounding can
        // put f^max a few 10⁻¹³ N below f^min, which no force sharing accepts as bounds (a
        // captured walk's repair ended on such a sample). The interval is closed there.
        for k in 0..count {
            let m = only.map_or(k, |list| list[k]);
            if self.max[m] < self.min[m] {
                self.max[m] = self.min[m];
            }
        }
        match error {
            Some((_, e)) => Err(e),
            None => Ok(()),
        }
    }

    /// One iteration of every solve in `lanes`: stores the converged ones and keeps the others.
    /// An error is kept if it is the first muscle's so far.
    fn round<const ACTIVE: bool, const FIXED: bool>(
        &mut self,
        hill: &HillModel,
        edits: &MuscleEdits,
        lanes: &mut Vec<Lane>,
        error: &mut Option<(usize, HillError)>,
    ) {
        let mut kept = 0;
        for i in 0..lanes.len() {
            let lane = &mut lanes[i];
            let (m, max) = (lane.muscle, lane.max);
            let mt = &hill.muscles[m];
            match mt.advance::<ACTIVE, FIXED>(&mut lane.solve) {
                Ok(Some(s)) => self.store(m, max, &s, mt, edits),
                Ok(None) => {
                    lanes.swap(kept, i);
                    kept += 1;
                }
                Err(e) => {
                    if error.as_ref().is_none_or(|(e_m, _)| m < *e_m) {
                        *error = Some((m, e));
                    }
                }
            }
        }
        lanes.truncate(kept);
    }

    /// Stores a solution of muscle `m`'s f^max (`max`) or f^min.
    #[inline]
    fn store(&mut self, m: usize, max: bool, s: &Solution, mt: &Musculotendon, edits: &MuscleEdits) {
        let force = edits.factor(m) * (mt.max_isometric_force * s.normalized_tendon_force());
        if max {
            self.max[m] = force;
            self.fiber_length_at_max[m] = s.fiber_length();
            self.status_max[m] = s.status;
        } else {
            self.min[m] = force;
            self.fiber_length_at_min[m] = s.fiber_length();
            self.status_min[m] = s.status;
        }
    }

    /// Forward repetition (§5.3): stores, as l^m_prev for the next sample, the fibre length at
    /// which each muscle's tendon carries its solved force `forces[m]` (N, after edits) at
    /// `lengths[m]`. A removed muscle (factor 0) keeps the fibre length of its f^min state.
    /// Allocates nothing.
    pub fn accept_forces(
        &mut self,
        hill: &HillModel,
        lengths: &[f64],
        forces: &[f64],
        edits: &MuscleEdits,
    ) -> Result<(), HillError> {
        self.check_len("lengths", lengths.len())?;
        self.check_len("forces", forces.len())?;
        for (m, mt) in hill.muscles.iter().enumerate() {
            let k = edits.factor(m);
            self.previous_fiber_length[m] = if k > 0.0 {
                mt.fiber_length_for_force(lengths[m], forces[m].max(0.0) / k)?
            } else {
                self.fiber_length_at_min[m]
            };
        }
        self.has_previous = true;
        Ok(())
    }

    /// Sets l^m_prev directly (e.g. from a solved [`FiberState`] of each muscle).
    pub fn set_previous(&mut self, states: &[FiberState]) -> Result<(), HillError> {
        self.check_len("states", states.len())?;
        for (p, s) in self.previous_fiber_length.iter_mut().zip(states) {
            *p = s.fiber_length;
        }
        self.has_previous = true;
        Ok(())
    }
}
