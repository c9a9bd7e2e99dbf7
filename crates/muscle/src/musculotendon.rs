//! The paper's Hill-type musculotendon (§4, eqs 1–7): a contractile element (CE) and a parallel
//! elastic element (PEE) in a pennated fibre, in series with an elastic tendon (SEE).
//!
//! * `l^mt = l^m cos α + l^t`; constant-thickness pennation `l^m sin α = l^m_o sin α_o`.
//! * eq 1: `f^t = (f^ce + f^pe) cos α`; eq 2: `f^ce = F0 · f^ce_o(l^m/l^m_o) · g^ce(v^m/v^o) · a`
//!   (times the fatigue factor f^N of eq 21, 1 when fresh); eq 3: `f^t = F0 f^t_o(ε)`;
//!   eq 4: `f^pe = F0 f^pe_o(l^m/l^m_o)`.
//! * `v^o = v_max · l^m_o` with `v_max` the muscle's `max_contraction_velocity` (10 /s in
//!   Delp's and gait2392's files: the paper's 10 l^o/s, Pandy et al. 1990).
//! * eq 5: `v^m = (l^m − l^m_prev)/Δt` (shortening negative), or static `v^m = 0`.
//! * eq 6, solved for l^m: `f^t_o(ε(l^m)) − (a f^ce_o g^ce + f^pe_o) cos α = 0` (normalized by F0;
//!   the fibre length at equilibrium does not depend on F0, which only scales the forces).
//! * eq 7: `f^min = f^t(a = 0) ≤ f^t ≤ f^max = f^t(a = 1)`.
//!
//! The unknown is the fibre's projection on the tendon, `x = l^m cos α = √(l^m² − h²)` with
//! `h = l^m_o sin α_o`, searched on `[x_min, l^mt − l^t_s]`: at the upper end the tendon is at its
//! slack length and carries nothing, so the residual is ≤ 0 there; at `x_min` (OpenSim's minimum
//! fibre length, `max(0.01 l^m_o, h / sin α_max)` with `cos α_max = 0.1`) it is normally > 0.
//! A sign change is a guaranteed bracket, refined by Halley's method (the curves' first and
//! second derivatives are analytic; cubic convergence) safeguarded by Newton steps and bisection
//! (Numerical Recipes' `rtsafe`). The cold start is one Halley step (Newton's where Halley's
//! correction is large) from the upper end on eq 6 written through the tendon's inverse,
//! `G(x) = x − (l^mt − l^t_s) + l^t_s ε(F(x)) = 0` with F the fibre force along the tendon (exact
//! in the tendon's exponential toe), or a caller's guess ([`Musculotendon::equilibrium_from`],
//! used at a > 0); the residual at `x_min` is evaluated only when an iterate needs the lower end.
//! Iteration stops at |residual| ≤ [`RESIDUAL_TOLERANCE`]·F0, at f64 resolution of the bracket,
//! or with a *predicted stop*: when Taylor's bound on the residual after the step just computed,
//! `|r + r' Δx + r'' Δx²/2| + M₃ |Δx|³/6` with M₃ a bound on |r'''| over the step (from the
//! curves' analytic third derivatives, every term of the chain and product rules in absolute
//! value: monotone terms within twice their value at the evaluated point, the step being small
//! against their rates of change ([`MAX_PREDICTED_STEP`]), terms that change sign at their maxima
//! or with a mean-value term), is within [`PREDICTED_TOLERANCE`] (a tenth of the tolerance), and
//! the new point lies on the same smooth piece of every curve. The solution is then the new
//! point, where only the tendon is evaluated (its force is exact there; the residual is bounded,
//! not evaluated, which saves one evaluation of the fibre's curves per solve). Table (Delp)
//! curves, and v^m = v^mt cos α, do not predict: their solves always stop on an evaluated
//! residual. The state of a predicted stop ([`Musculotendon::equilibrium`],
//! [`Musculotendon::force_limits`]) evaluates the fibre's curves there for its forces and its
//! residual. When the residual is already
//! negative at `x_min` — the musculotendon is too short for the fibre to balance the tendon above
//! its minimum length, which includes every `l^mt ≤ l^t_s + x_min` — no equilibrium exists: the
//! solution is the saturated state OpenSim also uses (fibre clamped at its minimum length,
//! tendon force from the tendon's length, often 0) with status [`Status::FiberAtMinimumLength`],
//! never hidden. A tendon at exactly its slack length with a fibre producing no force (a = 0 and
//! the fibre shorter than its passive threshold) is the upper end of the bracket: the fibre is
//! given all of `l^mt − l^t_s`, the tendon exactly its slack length (found from the upper end's
//! curves alone, without iterating; the upper end's tendon is evaluated at strain exactly 0).
//! [`Musculotendon::force_limits`] solves a = 1 and a = 0 from one evaluation of the upper end's
//! curves (the residual is affine in a). The iteration is split into its start and single steps
//! (`Musculotendon::begin`, `Musculotendon::advance`) so that [`crate::ForceLimits`] can
//! advance the solves of all muscles in rounds (the same operations per solve, interleaved).

use sinew_core::model::Muscle;

use crate::curves::{CurveError, CurveSource, MuscleCurves};

/// OpenSim's maximum pennation angle: cos α_max = 0.1 (`MuscleFixedWidthPennationModel`).
pub const MAX_PENNATION_COSINE: f64 = 0.1;
/// OpenSim Thelen2003Muscle's minimum fibre length as a fraction of l^m_o.
pub const MIN_FIBER_LENGTH_FRACTION: f64 = 0.01;
/// Residual (normalized by F0) at which the equilibrium iteration stops.
pub const RESIDUAL_TOLERANCE: f64 = 1.0e-10;
/// Bound on the residual (normalized by F0) at which a step is taken without evaluating eq 6
/// after it (the predicted stop, see the module docs): a tenth of [`RESIDUAL_TOLERANCE`].
pub const PREDICTED_TOLERANCE: f64 = 0.1 * RESIDUAL_TOLERANCE;
/// Largest step of a predicted stop relative to the curves' scales: |Δx| times the bound on the
/// relative rate of change of the residual's third-derivative terms, so that each factor of
/// those terms changes by less than e^{0.2} ≈ 1.22 over the step (products of up to three such
/// factors stay within the factor 2 the bound allows over their value at the evaluated point).
pub const MAX_PREDICTED_STEP: f64 = 0.2;
/// The pennation's rate of change along x, times x: with cos α = x/l^m, d ln|d^k(cos α)/dx^k|/dx
/// is at most 1/x, 3/x, 5/x for k = 0, 1, 2 and, above x = h (where the third no longer changes
/// sign), 7/x for k = 3 (`8x/(4x² − h²) − 7x/l²`); rounded up.
const PENNATION_RATE: f64 = 7.5;
/// Iteration cap of the safeguarded Newton method (bisection alone needs ≤ 60 to reach f64
/// resolution on any bracket).
pub const MAX_ITERATIONS: u32 = 200;

/// Errors of the musculotendon model: bad parameters or inputs. A missing equilibrium is not an
/// error but [`Status::FiberAtMinimumLength`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum HillError {
    /// A muscle parameter is not usable (non-positive, NaN, …).
    #[error("muscle '{muscle}': {message}")]
    InvalidParameter {
        /// Muscle name.
        muscle: String,
        /// What is wrong.
        message: String,
    },
    /// An input of a computation is not usable (NaN length, activation outside [0, 1], Δt ≤ 0…).
    #[error("muscle '{muscle}': {message}")]
    InvalidInput {
        /// Muscle name.
        muscle: String,
        /// What is wrong.
        message: String,
    },
    /// The fibre cannot produce the active force the inverse asks of it (f^ce_o g^ce f^N = 0).
    #[error("muscle '{muscle}': the fibre produces no active force at this length and speed")]
    NoActiveForce {
        /// Muscle name.
        muscle: String,
    },
    /// The safeguarded iteration stopped without meeting its tolerance (not seen in practice:
    /// bisection alone converges within the cap).
    #[error("muscle '{muscle}': equilibrium did not converge (residual {residual:e} of F0)")]
    NotConverged {
        /// Muscle name.
        muscle: String,
        /// Last normalized residual.
        residual: f64,
    },
}

/// How the fibre velocity v^m is set while solving eq 6.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Velocity {
    /// v^m = 0 (the body at rest, paper §4).
    Static,
    /// Paper eq 5: v^m = (l^m − l^m_prev)/Δt.
    FiniteDifference {
        /// l^m at the previous time step (m).
        previous_fiber_length: f64,
        /// Δt (s), > 0.
        dt: f64,
    },
    /// A given fibre velocity (m/s, lengthening positive).
    Fiber(f64),
    /// A given musculotendon lengthening speed v^mt (m/s), split as if the tendon were rigid in
    /// rate: the fibre projection moves with the musculotendon, `d(l^m cos α)/dt = v^mt`, so with
    /// constant thickness `v^m = v^mt cos α` (tendon strains stay below a few percent).
    Musculotendon(f64),
}

/// Whether eq 6 had a solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Status {
    /// Eq 6 holds to [`RESIDUAL_TOLERANCE`].
    #[default]
    Equilibrium,
    /// No equilibrium above the minimum fibre length: the fibre is clamped there and the force
    /// is the tendon's (saturation, as OpenSim does).
    FiberAtMinimumLength,
}

/// The state of one musculotendon at a solution of eq 6.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct FiberState {
    /// l^m (m).
    pub fiber_length: f64,
    /// α (rad).
    pub pennation_angle: f64,
    /// l^t (m).
    pub tendon_length: f64,
    /// v^m (m/s, lengthening positive).
    pub fiber_velocity: f64,
    /// f^ce along the fibre (N), including activation and fatigue.
    pub active_fiber_force: f64,
    /// f^pe along the fibre (N).
    pub passive_fiber_force: f64,
    /// f^t (N).
    pub tendon_force: f64,
    /// f^t − (f^ce + f^pe) cos α (N).
    pub residual: f64,
    /// Whether this is an equilibrium or the saturated state.
    pub status: Status,
    /// Iterations used.
    pub iterations: u32,
}

/// The scalar parameters of a musculotendon.
#[derive(Clone, Debug, PartialEq)]
pub struct MusculotendonParameters {
    /// Name, for errors.
    pub name: String,
    /// F0 (N).
    pub max_isometric_force: f64,
    /// l^m_o (m).
    pub optimal_fiber_length: f64,
    /// l^t_s (m).
    pub tendon_slack_length: f64,
    /// α_o (rad).
    pub pennation_angle_at_optimal: f64,
    /// v_max in optimal fibre lengths per second (the paper: 10).
    pub max_contraction_velocity: f64,
}

/// One musculotendon's parameters and curves (immutable).
#[derive(Clone, Debug, PartialEq)]
pub struct Musculotendon {
    /// Name, for errors.
    pub name: String,
    /// F0 (N), > 0.
    pub max_isometric_force: f64,
    /// l^m_o (m), > 0.
    pub optimal_fiber_length: f64,
    /// l^t_s (m), > 0.
    pub tendon_slack_length: f64,
    /// α_o (rad), in [0, π/2).
    pub pennation_angle_at_optimal: f64,
    /// v_max in optimal fibre lengths per second, > 0 (v^o = v_max l^m_o).
    pub max_contraction_velocity: f64,
    /// The normalized curves.
    pub curves: MuscleCurves,
    /// Where the curves came from.
    pub curve_source: CurveSource,
    /// h = l^m_o sin α_o, the constant fibre thickness term.
    thickness: f64,
    /// Minimum fibre length (m).
    min_fiber_length: f64,
    /// Fibre projection at the minimum fibre length (m).
    min_projection: f64,
    /// h², 1/l^m_o, 1/l^t_s and 1/v^o: the solver's inner loop multiplies instead of dividing.
    thickness_sq: f64,
    inv_optimal_fiber_length: f64,
    inv_tendon_slack_length: f64,
    inv_max_fiber_velocity: f64,
    /// g^ce(0), the force–velocity factor of a static fibre.
    static_force_velocity: f64,
    /// max |d⁴(cos α)/dx⁴| = 8.1/h⁴ (3 max|q'| with q(t) = (4t² − 1)/(1 + t²)^{7/2}, t = x/h,
    /// max|q'| = 2.6872), 0 without pennation.
    pennation_slack: f64,
    /// [`crate::curves::ActiveForceLength::derivative_maxima`] (precomputed).
    active_maxima: [f64; 3],
    /// Bound (1/m) on the relative rate of change along x of the residual's third-derivative
    /// terms from the tendon and the fibre's force–length curves (infinite when a curve is a
    /// table: no predicted stop); the pennation's is `PENNATION_RATE`/x.
    rate: f64,
}

/// The normalized curve values of eq 6 at one fibre projection x, and the residual split as
/// `r(a) = r_p + a r_a` with both parts as `[r, dr/dx, d²r/dx²]` (the solver takes Halley
/// steps, so it needs the curvature too; the split lets the a = 0 and a = 1 solves share one
/// evaluation).
#[derive(Clone, Copy, Debug)]
struct Point {
    /// Fibre projection x = l^m cos α (m).
    x: f64,
    /// l^m (m).
    l: f64,
    /// cos α = x/l^m.
    cos: f64,
    /// v^m (m/s).
    v: f64,
    /// f^t_o(ε(x)) and its derivative in x.
    ft: f64,
    dft: f64,
    /// f^pe_o(l^m/l^m_o).
    fpe: f64,
    /// f^ce_o g^ce (0 when the active part was not computed).
    fl_fv: f64,
    /// `f^t_o − f^pe_o cos α` and its derivatives.
    r_passive: [f64; 3],
    /// `−f^ce_o g^ce cos α` and its derivatives (zero when not computed).
    r_active: [f64; 3],
    /// Whether the active part was computed (it is needed only when a > 0).
    active: bool,
}

impl Point {
    /// Eq 6's residual `f^t_o − (a f^ce_o g^ce + f^pe_o) cos α` and its first and second
    /// derivatives in x, at activation (times fatigue) `a`.
    #[inline]
    fn residual(&self, a: f64) -> [f64; 3] {
        let (p, q) = (&self.r_passive, &self.r_active);
        [p[0] + a * q[0], p[1] + a * q[1], p[2] + a * q[2]]
    }
}

/// What a point of the iteration adds for a predicted stop ([`Musculotendon::predicted`]):
/// bounds on the residual's third derivative and the curves' smooth pieces.
#[derive(Clone, Copy, Debug)]
struct Third {
    /// [`Musculotendon::third_bounds`].
    bounds: [f64; 4],
    /// [`Musculotendon::pieces`] at the point.
    pieces: u8,
}

/// The ingredients of [`Third::bounds`]: the curves' values with their first three derivatives
/// (in their own arguments), cos α with its first two x-derivatives, and 1/l^m.
#[derive(Clone, Copy, Debug)]
struct Ingredients {
    tendon: [f64; 4],
    passive: [f64; 4],
    /// Zero when the active part was not computed.
    active: [f64; 4],
    /// g^ce and its derivatives in ṽ (only the value for a fixed speed).
    velocity: [f64; 4],
    cos: [f64; 3],
    il: f64,
    /// max |d⁴(cos α)/dx⁴| where d³(cos α)/dx³ may change sign or vary fast over a step
    /// (x ≤ 1.1 h), else 0.
    slack: f64,
}

/// A solve of eq 6 begun by [`Musculotendon::begin`] and not yet converged: its inputs and the
/// state of the safeguarded iteration between two evaluations ([`Musculotendon::advance`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pending {
    l_mt: f64,
    /// Activation × fatigue (> 0 for an active solve).
    pub(crate) a: f64,
    speed: Speed,
    /// The next iterate (NaN: bisect).
    x: f64,
    lo: f64,
    hi: f64,
    /// The last step.
    dx: f64,
    /// [`Musculotendon::step_rate`] for `speed`.
    rate: f64,
    /// Whether the residual at `lo` is known to be positive.
    lo_known: bool,
    iterations: u32,
}

/// The state of a solve of eq 6: its solution, or an iteration to continue.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Progress {
    Done(Solution),
    Running(Pending),
}

/// [`Velocity`] prepared for one solve: 1/Δt for eq 5, and the force–velocity factor evaluated
/// once where the speed does not depend on the fibre length.
#[derive(Clone, Copy, Debug)]
enum Speed {
    /// A speed independent of l^m (static or given): v^m (m/s) and g^ce(ṽ).
    Fixed { v: f64, g: f64 },
    /// Eq 5: v^m = (l^m − l_prev) / Δt.
    FiniteDifference { previous: f64, inv_dt: f64 },
    /// v^m = v^mt cos α.
    Musculotendon(f64),
}

/// A solution of eq 6 (or the saturated state) before it is turned into a [`FiberState`]
/// (which needs α itself, an `asin` the force limits do without).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Solution {
    x: f64,
    l: f64,
    v: f64,
    ft: f64,
    fpe: f64,
    fl_fv: f64,
    a: f64,
    r: f64,
    /// Whether this is an equilibrium or the saturated state.
    pub(crate) status: Status,
    iterations: u32,
    /// A predicted stop: x, l, v and f^t are exact, the fibre forces were not evaluated (NaN)
    /// and `r` is the bound on the residual.
    predicted: bool,
}

impl Solution {
    fn new(p: &Point, a: f64, r: f64, status: Status, iterations: u32) -> Self {
        Self {
            x: p.x,
            l: p.l,
            v: p.v,
            ft: p.ft,
            fpe: p.fpe,
            fl_fv: p.fl_fv,
            a,
            r,
            status,
            iterations,
            predicted: false,
        }
    }

    /// At `p`, computing the residual.
    fn at(p: &Point, a: f64, status: Status, iterations: u32) -> Self {
        Self::new(p, a, p.residual(a)[0], status, iterations)
    }

    /// l^m (m).
    pub(crate) fn fiber_length(&self) -> f64 {
        self.l
    }

    /// f^t normalized by F0.
    pub(crate) fn normalized_tendon_force(&self) -> f64 {
        self.ft
    }
}

impl Musculotendon {
    /// A musculotendon from parameters; checks them (non-positive or NaN F0, l^m_o, l^t_s or
    /// v_max, or α_o outside [0, π/2), is an [`HillError::InvalidParameter`]).
    pub fn new(p: MusculotendonParameters, curves: MuscleCurves, curve_source: CurveSource) -> Result<Self, HillError> {
        let MusculotendonParameters {
            name,
            max_isometric_force,
            optimal_fiber_length,
            tendon_slack_length,
            pennation_angle_at_optimal,
            max_contraction_velocity,
        } = p;
        let bad = |message: String| HillError::InvalidParameter {
            muscle: name.clone(),
            message,
        };
        for (what, v) in [
            ("max isometric force F0", max_isometric_force),
            ("optimal fibre length", optimal_fiber_length),
            ("tendon slack length", tendon_slack_length),
            ("max contraction velocity", max_contraction_velocity),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(format!("{what} = {v} must be a positive number")));
            }
        }
        let a0 = pennation_angle_at_optimal;
        if !(a0.is_finite() && (0.0..std::f64::consts::FRAC_PI_2).contains(&a0)) {
            return Err(bad(format!(
                "pennation angle at optimal = {a0} rad must lie in [0, π/2)"
            )));
        }
        let thickness = optimal_fiber_length * a0.sin();
        let max_sin = (1.0 - MAX_PENNATION_COSINE * MAX_PENNATION_COSINE).sqrt();
        let min_fiber_length = (MIN_FIBER_LENGTH_FRACTION * optimal_fiber_length).max(thickness / max_sin);
        let min_projection = (min_fiber_length * min_fiber_length - thickness * thickness)
            .max(0.0)
            .sqrt();
        let static_force_velocity = curves.velocity.evaluate2(0.0).0;
        let active_maxima = curves.active.derivative_maxima();
        // The tendon's strain and the normalized fibre length change at most at 1/l^t_s and
        // 1/l^m_o per metre of x (the pennation's rate depends on x: see `predicted`).
        let pennation_slack = if thickness > 0.0 {
            8.1 / (thickness * thickness * thickness * thickness)
        } else {
            0.0
        };
        let rate = (curves.tendon.rate() / tendon_slack_length)
            .max(curves.passive.rate() / optimal_fiber_length)
            .max(curves.active.rate() / optimal_fiber_length);
        Ok(Self {
            name,
            max_isometric_force,
            optimal_fiber_length,
            tendon_slack_length,
            pennation_angle_at_optimal: a0,
            max_contraction_velocity,
            curves,
            curve_source,
            thickness,
            min_fiber_length,
            min_projection,
            thickness_sq: thickness * thickness,
            inv_optimal_fiber_length: 1.0 / optimal_fiber_length,
            inv_tendon_slack_length: 1.0 / tendon_slack_length,
            inv_max_fiber_velocity: 1.0 / (max_contraction_velocity * optimal_fiber_length),
            rate,
            static_force_velocity,
            pennation_slack,
            active_maxima,
        })
    }

    /// The musculotendon of a model muscle, with the curves its class calls for.
    pub fn from_muscle(m: &Muscle) -> Result<Self, HillError> {
        let (curves, source) =
            MuscleCurves::from_muscle(m).map_err(|CurveError(message)| HillError::InvalidParameter {
                muscle: m.name.clone(),
                message,
            })?;
        Self::new(
            MusculotendonParameters {
                name: m.name.clone(),
                max_isometric_force: m.max_isometric_force,
                optimal_fiber_length: m.optimal_fiber_length,
                tendon_slack_length: m.tendon_slack_length,
                pennation_angle_at_optimal: m.pennation_angle_at_optimal,
                max_contraction_velocity: m.max_contraction_velocity,
            },
            curves,
            source,
        )
    }

    /// The minimum fibre length (m): `max(0.01 l^m_o, h / sin α_max)`.
    pub fn min_fiber_length(&self) -> f64 {
        self.min_fiber_length
    }

    /// v^o = v_max l^m_o (m/s).
    pub fn max_fiber_velocity(&self) -> f64 {
        self.max_contraction_velocity * self.optimal_fiber_length
    }

    /// Pennation angle α at fibre length `l` (constant thickness): sin α = l^m_o sin α_o / l.
    pub fn pennation_angle(&self, fiber_length: f64) -> f64 {
        if fiber_length <= self.thickness {
            std::f64::consts::FRAC_PI_2
        } else {
            (self.thickness / fiber_length).asin()
        }
    }

    fn invalid(&self, message: String) -> HillError {
        HillError::InvalidInput {
            muscle: self.name.clone(),
            message,
        }
    }

    #[inline(always)]
    fn check_inputs(&self, l_mt: f64, activation: f64, velocity: Velocity, fatigue: f64) -> Result<(), HillError> {
        if !(l_mt.is_finite() && l_mt > 0.0) {
            return Err(self.invalid(format!("musculotendon length {l_mt} must be a positive number")));
        }
        if !(activation.is_finite() && (0.0..=1.0).contains(&activation)) {
            return Err(self.invalid(format!("activation {activation} must lie in [0, 1]")));
        }
        if !(fatigue.is_finite() && (0.0..=1.0).contains(&fatigue)) {
            return Err(self.invalid(format!("fatigue factor {fatigue} must lie in [0, 1]")));
        }
        match velocity {
            Velocity::Static => Ok(()),
            Velocity::FiniteDifference {
                previous_fiber_length: p,
                dt,
            } => {
                if !(p.is_finite() && p > 0.0) {
                    Err(self.invalid(format!("previous fibre length {p} must be a positive number")))
                } else if !(dt.is_finite() && dt > 0.0) {
                    Err(self.invalid(format!("time step {dt} must be a positive number")))
                } else {
                    Ok(())
                }
            }
            Velocity::Fiber(v) | Velocity::Musculotendon(v) => {
                if v.is_finite() {
                    Ok(())
                } else {
                    Err(self.invalid(format!("velocity {v} must be finite")))
                }
            }
        }
    }

    /// The per-solve form of `velocity` (its `g^ce` evaluated once when it is constant).
    #[inline(always)]
    fn speed(&self, velocity: Velocity) -> Speed {
        let fixed = |v: f64| Speed::Fixed {
            v,
            g: self.curves.velocity.evaluate2(v * self.inv_max_fiber_velocity).0,
        };
        match velocity {
            Velocity::Static => Speed::Fixed {
                v: 0.0,
                g: self.static_force_velocity,
            },
            Velocity::Fiber(v) => fixed(v),
            Velocity::FiniteDifference {
                previous_fiber_length,
                dt,
            } => Speed::FiniteDifference {
                previous: previous_fiber_length,
                inv_dt: 1.0 / dt,
            },
            Velocity::Musculotendon(vmt) => Speed::Musculotendon(vmt),
        }
    }

    /// The curves of eq 6 and their first two derivatives in the fibre projection x, with the
    /// active part only when `ACTIVE` (`FIXED`: the speed does not depend on the fibre length,
    /// [`Speed::Fixed`]), and what a predicted stop needs ([`Third`]). One square root, one
    /// division (1/l^m) and one `exp` per Thelen curve in use (a second division for eq 5's
    /// shortening or lengthening branch).
    #[inline(always)]
    fn point<const ACTIVE: bool, const FIXED: bool>(&self, l_mt: f64, speed: Speed, x: f64) -> (Point, Third) {
        let h2 = self.thickness_sq;
        let inv_lo = self.inv_optimal_fiber_length;
        let inv_lts = self.inv_tendon_slack_length;
        let l2 = x * x + h2;
        let l = l2.sqrt();
        // cos α = x/l, d(cos α)/dx = h²/l³, d²(cos α)/dx² = −3 h² x/l⁵, d³(cos α)/dx³ =
        // 3 h² (4x² − h²)/l⁷ = 3 (h²/l³)(5 cos² α − 1)/l² (dl/dx = cos α). 1/l as l/l² (the
        // division runs alongside the square root instead of after it).
        let (cos, il) = if l > 0.0 {
            let il = l * (1.0 / l2);
            let c = x * il;
            let c1 = h2 * il * il * il;
            ([c, c1, -3.0 * c1 * c * il], il)
        } else {
            ([1.0, 0.0, 0.0], 0.0)
        };
        let strain = (l_mt - x - self.tendon_slack_length) * inv_lts;
        let tendon = self.curves.tendon.evaluate3(strain);
        let [t, t1, t2, _] = tendon;
        // l̃ = l/l^m_o: dl̃/dx = cos α/l^m_o, d²l̃/dx² = (d cos α/dx)/l^m_o.
        let (n, n1, n2) = (l * inv_lo, cos[0] * inv_lo, cos[1] * inv_lo);
        let passive = self.curves.passive.evaluate3(n);
        let [p, p1, p2, _] = passive;
        let (v, velocity) = if FIXED {
            match speed {
                Speed::Fixed { v, g } => (v, [g, 0.0, 0.0, 0.0]),
                _ => (f64::NAN, [f64::NAN; 4]),
            }
        } else {
            let v = match speed {
                Speed::Fixed { v, .. } => v,
                Speed::FiniteDifference { previous, inv_dt } => (l - previous) * inv_dt,
                Speed::Musculotendon(vmt) => vmt * cos[0],
            };
            (v, self.curves.velocity.evaluate3(v * self.inv_max_fiber_velocity))
        };
        let (fl_fv, active) = if ACTIVE {
            let active = self.curves.active.evaluate3(n);
            let [f, f1, f2, _] = active;
            let fl = [f, f1 * n1, f2 * n1 * n1 + f1 * n2];
            let fl_fv = if FIXED {
                let g = velocity[0];
                [fl[0] * g, fl[1] * g, fl[2] * g]
            } else {
                // ṽ = v/v^o and its x-derivatives: eq 5 has dv/dx = cos α/Δt; v^mt cos α
                // has dv/dx = v^mt d(cos α)/dx.
                let [g, g1, g2, _] = velocity;
                let (w1, w2) = self.velocity_derivatives(speed, cos);
                let gv = [g, g1 * w1, g2 * w1 * w1 + g1 * w2];
                [
                    fl[0] * gv[0],
                    fl[1] * gv[0] + fl[0] * gv[1],
                    fl[2] * gv[0] + 2.0 * fl[1] * gv[1] + fl[0] * gv[2],
                ]
            };
            (fl_fv, active)
        } else {
            ([0.0; 3], [0.0; 4])
        };
        let ft = [t, -t1 * inv_lts, t2 * inv_lts * inv_lts];
        let fpe = [p, p1 * n1, p2 * n1 * n1 + p1 * n2];
        // (f c)' = f' c + f c', (f c)'' = f'' c + 2 f' c' + f c''.
        let times_cos = |f: [f64; 3]| {
            [
                f[0] * cos[0],
                f[1] * cos[0] + f[0] * cos[1],
                f[2] * cos[0] + 2.0 * f[1] * cos[1] + f[0] * cos[2],
            ]
        };
        let pc = times_cos(fpe);
        let ac = times_cos(fl_fv);
        let point = Point {
            x,
            l,
            cos: cos[0],
            v,
            ft: t,
            dft: ft[1],
            fpe: p,
            fl_fv: fl_fv[0],
            r_passive: [ft[0] - pc[0], ft[1] - pc[1], ft[2] - pc[2]],
            r_active: [-ac[0], -ac[1], -ac[2]],
            active: ACTIVE,
        };
        let ingredients = Ingredients {
            tendon,
            passive,
            active,
            velocity,
            cos,
            il,
            slack: if x > 1.1 * self.thickness {
                0.0
            } else {
                self.pennation_slack
            },
        };
        let third = Third {
            bounds: self.third_bounds::<ACTIVE, FIXED>(&ingredients, speed),
            pieces: self.pieces(strain, n, v * self.inv_max_fiber_velocity, !FIXED && ACTIVE),
        };
        (point, third)
    }

    /// The curves at the upper end of the bracket, x = `hi` = l^mt − l^t_s: the tendon exactly at
    /// its slack length (evaluated at strain 0, from the left: no force, no stiffness), the
    /// fibre as in [`Self::point`] (no third derivatives: the first guess uses two).
    #[inline(always)]
    fn upper_point<const ACTIVE: bool, const FIXED: bool>(&self, speed: Speed, hi: f64) -> Point {
        let h2 = self.thickness_sq;
        let inv_lo = self.inv_optimal_fiber_length;
        let inv_lts = self.inv_tendon_slack_length;
        let l2 = hi * hi + h2;
        let l = l2.sqrt();
        let cos = if l > 0.0 {
            let il = l * (1.0 / l2);
            let c = hi * il;
            let c1 = h2 * il * il * il;
            [c, c1, -3.0 * c1 * c * il]
        } else {
            [1.0, 0.0, 0.0]
        };
        let (t, t1, t2) = self.curves.tendon.evaluate2(0.0);
        let (n, n1, n2) = (l * inv_lo, cos[0] * inv_lo, cos[1] * inv_lo);
        let (p, p1, p2) = self.curves.passive.evaluate2(n);
        let v = match speed {
            Speed::Fixed { v, .. } => v,
            Speed::FiniteDifference { previous, inv_dt } => (l - previous) * inv_dt,
            Speed::Musculotendon(vmt) => vmt * cos[0],
        };
        let fl_fv = if ACTIVE {
            let (f, f1, f2) = self.curves.active.evaluate2(n);
            let fl = [f, f1 * n1, f2 * n1 * n1 + f1 * n2];
            match speed {
                Speed::Fixed { g, .. } if FIXED => [fl[0] * g, fl[1] * g, fl[2] * g],
                _ => {
                    let (g, g1, g2) = self.curves.velocity.evaluate2(v * self.inv_max_fiber_velocity);
                    let (w1, w2) = self.velocity_derivatives(speed, cos);
                    let gv = [g, g1 * w1, g2 * w1 * w1 + g1 * w2];
                    [
                        fl[0] * gv[0],
                        fl[1] * gv[0] + fl[0] * gv[1],
                        fl[2] * gv[0] + 2.0 * fl[1] * gv[1] + fl[0] * gv[2],
                    ]
                }
            }
        } else {
            [0.0; 3]
        };
        let ft = [t, -t1 * inv_lts, t2 * inv_lts * inv_lts];
        let fpe = [p, p1 * n1, p2 * n1 * n1 + p1 * n2];
        let times_cos = |f: [f64; 3]| {
            [
                f[0] * cos[0],
                f[1] * cos[0] + f[0] * cos[1],
                f[2] * cos[0] + 2.0 * f[1] * cos[1] + f[0] * cos[2],
            ]
        };
        let pc = times_cos(fpe);
        let ac = times_cos(fl_fv);
        Point {
            x: hi,
            l,
            cos: cos[0],
            v,
            ft: t,
            dft: ft[1],
            fpe: p,
            fl_fv: fl_fv[0],
            r_passive: [ft[0] - pc[0], ft[1] - pc[1], ft[2] - pc[2]],
            r_active: [-ac[0], -ac[1], -ac[2]],
            active: ACTIVE,
        }
    }

    /// [`Self::point`] with the active part and the speed's kind chosen at run time.
    fn point_dyn(&self, l_mt: f64, speed: Speed, x: f64, active: bool) -> Point {
        match (active, matches!(speed, Speed::Fixed { .. })) {
            (true, true) => self.point::<true, true>(l_mt, speed, x).0,
            (true, false) => self.point::<true, false>(l_mt, speed, x).0,
            (false, true) => self.point::<false, true>(l_mt, speed, x).0,
            (false, false) => self.point::<false, false>(l_mt, speed, x).0,
        }
    }

    /// dṽ/dx and d²ṽ/dx² for a fibre-length dependent speed, from cos α and its derivatives.
    #[inline(always)]
    fn velocity_derivatives(&self, speed: Speed, cos: [f64; 3]) -> (f64, f64) {
        let ivo = self.inv_max_fiber_velocity;
        match speed {
            Speed::FiniteDifference { inv_dt, .. } => (cos[0] * inv_dt * ivo, cos[1] * inv_dt * ivo),
            Speed::Musculotendon(vmt) => (vmt * cos[1] * ivo, vmt * cos[2] * ivo),
            Speed::Fixed { .. } => (0.0, 0.0),
        }
    }

    /// The smooth pieces of the curves at tendon strain `strain`, normalized fibre length `n`
    /// and normalized fibre velocity `vt` (the velocity's only when `with_velocity`: it depends
    /// on the fibre length and the active part counts), packed in one byte: within the same
    /// pieces the residual is C^∞ along the segment between two points.
    #[inline(always)]
    fn pieces(&self, strain: f64, n: f64, vt: f64, with_velocity: bool) -> u8 {
        let c = &self.curves;
        let k = c.tendon.piece(strain) | (c.passive.piece(n) << 2) | (c.active.piece(n) << 4);
        if with_velocity {
            k | (c.velocity.piece(vt) << 6)
        } else {
            k
        }
    }

    /// Bound (1/m) on the relative rate of change along x of all third-derivative terms of the
    /// residual, for `speed` (a fibre-length dependent speed adds the force–velocity curve's).
    fn step_rate(&self, speed: Speed) -> f64 {
        match speed {
            Speed::Fixed { .. } => self.rate,
            // dṽ/dx = cos α/(Δt v^o) ≤ 1/(Δt v^o).
            Speed::FiniteDifference { inv_dt, .. } => self
                .rate
                .max(self.curves.velocity.rate() * inv_dt * self.inv_max_fiber_velocity),
            // No predicted stop (see `third_bounds`).
            Speed::Musculotendon(_) => f64::INFINITY,
        }
    }

    /// The predicted stop: after the step `dx` from the evaluated point `p` (residual and
    /// derivatives `r` at activation `a`), the solution at `p.x + dx` when Taylor's bound on its
    /// residual, `|r + r' dx + r'' dx²/2| + M₃ |dx|³/6` with M₃ the bound on |r'''| over the
    /// step ([`Self::third_bounds`]), is within [`PREDICTED_TOLERANCE`], the step is small
    /// against the curves' scales (`rate`, [`MAX_PREDICTED_STEP`]) and the new point lies on the
    /// same smooth pieces of every curve. Only the tendon is evaluated there (f^t); the fibre is
    /// not.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn predicted<const ACTIVE: bool, const FIXED: bool>(
        &self,
        p: &Point,
        third: &Third,
        l_mt: f64,
        speed: Speed,
        a: f64,
        r: [f64; 3],
        dx: f64,
        rate: f64,
        iterations: u32,
    ) -> Option<Solution> {
        let adx = dx.abs();
        let quadratic = (r[0] + dx * (r[1] + 0.5 * r[2] * dx)).abs();
        // With pennation, cos α and its derivatives change at up to PENNATION_RATE/x.
        let pennation = if self.thickness > 0.0 { PENNATION_RATE } else { 0.0 };
        if !(quadratic <= PREDICTED_TOLERANCE
            && adx * rate <= MAX_PREDICTED_STEP
            && adx * pennation <= MAX_PREDICTED_STEP * p.x)
        {
            return None;
        }
        let [p3, a3, p4, a4] = third.bounds;
        let bound = quadratic + (p3 + a * a3 + adx * (p4 + a * a4)) * adx * adx * adx * (1.0 / 3.0);
        // (False for a NaN bound: a table curve's unknown third derivative.)
        let within = bound <= PREDICTED_TOLERANCE;
        if !within {
            return None;
        }
        let x = p.x + dx;
        let l = (x * x + self.thickness_sq).sqrt();
        let strain = (l_mt - x - self.tendon_slack_length) * self.inv_tendon_slack_length;
        let v = match speed {
            Speed::Fixed { v, .. } => v,
            Speed::FiniteDifference { previous, inv_dt } => (l - previous) * inv_dt,
            Speed::Musculotendon(vmt) => vmt * (x / l),
        };
        let n = l * self.inv_optimal_fiber_length;
        if self.pieces(strain, n, v * self.inv_max_fiber_velocity, !FIXED && ACTIVE) != third.pieces {
            return None;
        }
        Some(Solution {
            x,
            l,
            v,
            ft: self.curves.tendon.evaluate3(strain)[0],
            fpe: f64::NAN,
            fl_fv: f64::NAN,
            a,
            r: bound,
            status: Status::Equilibrium,
            iterations,
            predicted: true,
        })
    }

    /// Bounds on |d³r/dx³| over a step `Δx` from the point of `t`, as `[p, a, p', a']`: the
    /// passive part (with the tendon) is within `2 (p + |Δx| p')`, the active part (per unit
    /// activation) within `2 (a + |Δx| a')`. Every term of the chain and product rules is taken
    /// in absolute value. Terms of one sign that change monotonically along x (the tendon's and
    /// the passive curve's exponentials, g^ce within a piece, cos α and its first two
    /// derivatives) are taken at the point; the factor 2 covers their change over a step with
    /// `rate |Δx|` ≤ [`MAX_PREDICTED_STEP`]. The active curve's derivatives, which cross zero,
    /// are taken at their maxima over every length
    /// ([`crate::curves::ActiveForceLength::derivative_maxima`]); d³(cos α)/dx³ changes sign at
    /// x = h/2, so below x = 1.1 h it gets the mean-value term `|Δx| max|d⁴(cos α)/dx⁴|`
    /// (p', a'), and the pennation's other terms are checked against `PENNATION_RATE`/x.
    /// NaN or infinite when a curve is a table.
    #[inline(always)]
    fn third_bounds<const ACTIVE: bool, const FIXED: bool>(&self, t: &Ingredients, speed: Speed) -> [f64; 4] {
        let inv_lo = self.inv_optimal_fiber_length;
        let inv_lts = self.inv_tendon_slack_length;
        let [c, c1, c2] = t.cos;
        let c3 = (3.0 * c1 * (5.0 * c * c - 1.0) * t.il * t.il).abs();
        let cos = [c, c1, c2, c3];
        let (n1, n2, n3) = (c * inv_lo, c1 * inv_lo, c2 * inv_lo);
        let tendon = (t.tendon[3] * inv_lts * inv_lts * inv_lts).abs();
        let passive = abs_chain(t.passive, n1, n2, n3);
        let p = tendon + abs_product(passive, cos)[3];
        let p1 = passive[0] * t.slack;
        if !ACTIVE {
            return [p, 0.0, p1, 0.0];
        }
        let m = self.active_maxima;
        let fl = abs_chain([t.active[0], m[0], m[1], m[2]], n1, n2, n3);
        let fl_fv = if FIXED {
            let g = t.velocity[0].abs();
            [fl[0] * g, fl[1] * g, fl[2] * g, fl[3] * g]
        } else {
            // Eq 5 (a predicted stop is not tried with v^m = v^mt cos α, whose third derivative
            // has the sign change of d³(cos α)/dx³).
            let k = match speed {
                Speed::FiniteDifference { inv_dt, .. } => inv_dt * self.inv_max_fiber_velocity,
                _ => f64::NAN,
            };
            abs_product(fl, abs_chain(t.velocity, c * k, c1 * k, c2 * k))
        };
        [p, abs_product(fl_fv, cos)[3], p1, fl_fv[0] * t.slack]
    }

    /// The state at a solution; a predicted stop's fibre forces and residual are evaluated here.
    fn state(&self, s: &Solution, l_mt: f64, speed: Speed) -> FiberState {
        let s = &if s.predicted {
            Solution::at(
                &self.point_dyn(l_mt, speed, s.x, s.a > 0.0),
                s.a,
                s.status,
                s.iterations,
            )
        } else {
            *s
        };
        let f0 = self.max_isometric_force;
        FiberState {
            fiber_length: s.l,
            pennation_angle: self.pennation_angle(s.l),
            tendon_length: l_mt - s.x,
            fiber_velocity: s.v,
            active_fiber_force: f0 * s.a * s.fl_fv,
            passive_fiber_force: f0 * s.fpe,
            tendon_force: f0 * s.ft,
            residual: f0 * s.r,
            status: s.status,
            iterations: s.iterations,
        }
    }

    /// Solves eq 6 for l^m at musculotendon length `l_mt`, activation `a` ∈ [0, 1], the given
    /// velocity treatment and fatigue factor f^N ∈ [0, 1] (eq 21; 1 when fresh). See the module
    /// docs for the bracket and the saturated no-equilibrium case. Errors only on bad inputs.
    pub fn equilibrium(
        &self,
        l_mt: f64,
        activation: f64,
        velocity: Velocity,
        fatigue: f64,
    ) -> Result<FiberState, HillError> {
        self.equilibrium_from(l_mt, activation, velocity, fatigue, f64::NAN)
    }

    /// [`Self::equilibrium`] starting the iteration from the fibre length `guess` (e.g. the
    /// solution at the previous sample or iterate). The result is the same equilibrium to the
    /// tolerance; a guess outside the bracket (or NaN) is ignored, and so is any guess at
    /// a × f^N = 0, whose cold start is cheaper and as close. With a guess inside, the upper
    /// end's residual is not evaluated: it is ≤ 0 by construction (curves ≥ 0).
    pub fn equilibrium_from(
        &self,
        l_mt: f64,
        activation: f64,
        velocity: Velocity,
        fatigue: f64,
        guess: f64,
    ) -> Result<FiberState, HillError> {
        self.check_inputs(l_mt, activation, velocity, fatigue)?;
        let speed = self.speed(velocity);
        let a = activation * fatigue;
        let mut upper = None;
        let s = match (a > 0.0, matches!(speed, Speed::Fixed { .. })) {
            (true, true) => self.solve::<true, true>(l_mt, a, speed, guess, &mut upper),
            (true, false) => self.solve::<true, false>(l_mt, a, speed, guess, &mut upper),
            (false, true) => self.solve::<false, true>(l_mt, a, speed, guess, &mut upper),
            (false, false) => self.solve::<false, false>(l_mt, a, speed, guess, &mut upper),
        }?;
        Ok(self.state(&s, l_mt, speed))
    }

    /// Eq 6 at `a` = activation × fatigue (inputs already checked; `ACTIVE` is `a > 0`, `FIXED`
    /// whether `speed` is [`Speed::Fixed`]), from the fibre length `guess` when it lies in the
    /// bracket. `upper` caches the curves at the upper end of the bracket (tendon at its slack
    /// length) between the a = 0 and a = 1 solves of one sample.
    fn solve<const ACTIVE: bool, const FIXED: bool>(
        &self,
        l_mt: f64,
        a: f64,
        speed: Speed,
        guess: f64,
        upper: &mut Option<Point>,
    ) -> Result<Solution, HillError> {
        match self.begin::<ACTIVE, FIXED>(l_mt, a, speed, guess, upper)? {
            Progress::Done(s) => Ok(s),
            Progress::Running(mut p) => self.finish::<ACTIVE, FIXED>(&mut p),
        }
    }

    /// Iterates a solve begun by [`Self::begin`] to its solution.
    fn finish<const ACTIVE: bool, const FIXED: bool>(&self, p: &mut Pending) -> Result<Solution, HillError> {
        loop {
            if let Some(s) = self.advance::<ACTIVE, FIXED>(p)? {
                return Ok(s);
            }
        }
    }

    /// The start of [`Self::solve`]: the bracket, the saturated case, and the first iterate (a
    /// guess in the bracket or the cold start from the upper end, which may already be the
    /// root); the iteration itself is [`Self::advance`], one evaluation of eq 6 per call.
    #[inline(always)]
    fn begin<const ACTIVE: bool, const FIXED: bool>(
        &self,
        l_mt: f64,
        a: f64,
        speed: Speed,
        guess: f64,
        upper: &mut Option<Point>,
    ) -> Result<Progress, HillError> {
        let a = if ACTIVE { a } else { 0.0 };
        let lo = self.min_projection;
        let hi = l_mt - self.tendon_slack_length;
        if hi <= lo {
            let p = self.point::<ACTIVE, FIXED>(l_mt, speed, lo).0;
            return Ok(Progress::Done(Solution::at(&p, a, Status::FiberAtMinimumLength, 0)));
        }
        // A guess is used only when a > 0: at a = 0 the upper end is cheap (no active force),
        // often the root itself (a fibre below its passive threshold with a slack tendon, where
        // the residual vanishes only at the end of the bracket and iterates from inside crawl
        // towards it), and otherwise gives a first iterate as good as a neighbour's solution.
        let x_guess = if ACTIVE && guess > 0.0 {
            (guess * guess - self.thickness_sq).sqrt()
        } else {
            f64::NAN
        };
        let x = if x_guess > lo && x_guess < hi {
            x_guess
        } else {
            let up: &Point = match upper {
                Some(p) if p.active || !ACTIVE => p,
                _ => upper.insert(self.upper_point::<ACTIVE, FIXED>(speed, hi)),
            };
            match self.first_guess(up, a, lo, hi)? {
                Some(x) => x,
                None => return Ok(Progress::Done(Solution::at(up, a, Status::Equilibrium, 0))),
            }
        };
        // r(hi) ≤ 0 is known; r(lo) > 0 is checked only when an iterate needs it (a negative
        // r(lo) means no equilibrium above the minimum fibre length).
        Ok(Progress::Running(Pending {
            l_mt,
            a,
            speed,
            x,
            lo,
            hi,
            dx: f64::INFINITY,
            rate: self.step_rate(speed),
            lo_known: false,
            iterations: 0,
        }))
    }

    /// One iteration of a solve begun by [`Self::begin`]: evaluates eq 6 at the current iterate
    /// and returns the solution, or takes the safeguarded step and returns `None`.
    #[inline(always)]
    pub(crate) fn advance<const ACTIVE: bool, const FIXED: bool>(
        &self,
        state: &mut Pending,
    ) -> Result<Option<Solution>, HillError> {
        let Pending {
            l_mt,
            a,
            speed,
            mut x,
            mut lo,
            mut hi,
            mut dx,
            rate,
            mut lo_known,
            iterations,
        } = *state;
        let it = iterations + 1;
        if it > MAX_ITERATIONS {
            return Err(HillError::NotConverged {
                muscle: self.name.clone(),
                residual: self.point::<ACTIVE, FIXED>(l_mt, speed, x).0.residual(a)[0],
            });
        }
        if !(x > lo && x < hi) {
            if !lo_known {
                let p_lo = self.point::<ACTIVE, FIXED>(l_mt, speed, lo).0;
                let r_lo = p_lo.residual(a)[0];
                if r_lo < 0.0 || !r_lo.is_finite() {
                    return Ok(Some(Solution::new(&p_lo, a, r_lo, Status::FiberAtMinimumLength, it)));
                }
                if r_lo <= RESIDUAL_TOLERANCE {
                    return Ok(Some(Solution::new(&p_lo, a, r_lo, Status::Equilibrium, it)));
                }
                lo_known = true;
            }
            dx = 0.5 * (hi - lo);
            x = lo + dx;
        }
        let (p, third) = self.point::<ACTIVE, FIXED>(l_mt, speed, x);
        let [r, dr, d2r] = p.residual(a);
        if r.abs() <= RESIDUAL_TOLERANCE || (lo_known && hi - lo <= 4.0 * f64::EPSILON * hi) {
            // Converged, or the bracket is at f64 resolution around the root.
            return Ok(Some(Solution::new(&p, a, r, Status::Equilibrium, it)));
        }
        if r > 0.0 {
            lo = x;
            lo_known = true;
        } else {
            hi = x;
        }
        // Halley's step −2 r r'/(2 r'² − r r'') (cubic convergence; Newton's −r/r' where the
        // correction is large), safeguarded: bisect (at the top of the next iteration) when the
        // step leaves the bracket or does not halve the step before last (Numerical Recipes'
        // rtsafe).
        let dx_old = std::mem::replace(&mut dx, step(r, dr, d2r));
        if !(x + dx > lo && x + dx < hi) && dr < 0.0 {
            // Halley's step left the bracket: Newton's is shorter (or bisect).
            dx = -r / dr;
        }
        let x_new = x + dx;
        if x_new == x {
            return Ok(Some(Solution::new(&p, a, r, Status::Equilibrium, it)));
        }
        let take = dx.is_finite() && (!lo_known || 2.0 * dx.abs() <= dx_old.abs());
        if take
            && x_new > lo
            && x_new < hi
            && let Some(s) = self.predicted::<ACTIVE, FIXED>(&p, &third, l_mt, speed, a, [r, dr, d2r], dx, rate, it)
        {
            return Ok(Some(s));
        }
        *state = Pending {
            x: if take { x_new } else { f64::NAN },
            lo,
            hi,
            dx,
            lo_known,
            iterations: it,
            ..*state
        };
        Ok(None)
    }

    /// The cold-start first iterate from the curves `up` at the upper end `hi` (tendon at its
    /// slack length): `None` when the upper end is already a root. Else, for a tendon with a
    /// closed-form inverse ε(f), one Halley step from `hi` on eq 6 written as
    /// `G(x) = x − hi + l^t_s ε(F(x)) = 0`, F the fibre force along the tendon: the tendon
    /// stretched to carry the upper end's fibre force F(hi) as it changes along the stretch
    /// (to second order; `G' = 1 + l^t_s ε'(F) F'`, `G'' = l^t_s (ε''(F) F'² + ε'(F) F'')`;
    /// Newton's step where Halley's correction is large). In this form the tendon's toe is
    /// exact, so the step is off only by the fibre curves' variation over the tendon's stretch.
    /// When `G'` is small (a fibre force falling steeply with length) or the step leaves the
    /// bracket, the zeroth-order guess `hi − G` (the tendon carrying F(hi)) is used. A table
    /// tendon takes a Newton step on the residual.
    #[inline(always)]
    fn first_guess(&self, up: &Point, a: f64, lo: f64, hi: f64) -> Result<Option<f64>, HillError> {
        // Upper end: tendon at its slack length, r = −(fibre force)·cos α ≤ 0.
        let [r, dr, _] = up.residual(a);
        if r.abs() <= RESIDUAL_TOLERANCE {
            return Ok(None);
        }
        if r > 0.0 || !r.is_finite() {
            // Cannot happen with curves clamped at ≥ 0; reported rather than assumed.
            return Err(HillError::NotConverged {
                muscle: self.name.clone(),
                residual: r,
            });
        }
        let lts = self.tendon_slack_length;
        let d2r = up.r_passive[2] + a * up.r_active[2];
        Ok(Some(match self.curves.tendon.closed_form_inverse2(-r) {
            Some([strain, compliance, dcompliance]) => {
                // F = f^t_o − r, so F' = d f^t_o/dx − r'.
                let f1 = up.dft - dr;
                let f2 = -d2r;
                let g = lts * strain;
                let g1 = 1.0 + lts * compliance * f1;
                let g2 = lts * (dcompliance * f1 * f1 + compliance * f2);
                // Halley's step on G where its correction to Newton's is at most a factor of 2
                // (as in the iteration's `step`), else Newton's; one division either way.
                let (num, den) = if (g * g2).abs() <= g1 * g1 {
                    (2.0 * g * g1, 2.0 * g1 * g1 - g * g2)
                } else {
                    (g, g1)
                };
                let x = hi - num / den;
                if g1 >= 0.5 && x > lo && x < hi { x } else { hi - g }
            }
            None if dr < 0.0 => hi - r / dr,
            None => 0.5 * (lo + hi),
        }))
    }

    /// Eq 7 at one sample: the a = 0 (f^min) and a = f^N (f^max) solutions, from the fibre
    /// lengths `guess_min` and `guess_max` when they lie in the bracket, sharing the curves at
    /// the bracket's upper end.
    pub(crate) fn limit_solutions(
        &self,
        l_mt: f64,
        velocity: Velocity,
        fatigue: f64,
        guess_min: f64,
        guess_max: f64,
    ) -> Result<(Solution, Solution), HillError> {
        if matches!(velocity, Velocity::Static | Velocity::Fiber(_)) {
            self.limits_for::<true>(l_mt, velocity, fatigue, guess_min, guess_max)
        } else {
            self.limits_for::<false>(l_mt, velocity, fatigue, guess_min, guess_max)
        }
    }

    /// [`Self::limit_solutions`] for a velocity of kind `FIXED` (independent of the fibre
    /// length).
    fn limits_for<const FIXED: bool>(
        &self,
        l_mt: f64,
        velocity: Velocity,
        fatigue: f64,
        guess_min: f64,
        guess_max: f64,
    ) -> Result<(Solution, Solution), HillError> {
        let (min, max) = self.begin_limits::<FIXED>(l_mt, velocity, fatigue, guess_min, guess_max)?;
        let max = match max {
            Progress::Done(s) => s,
            Progress::Running(mut p) if p.a > 0.0 => self.finish::<true, FIXED>(&mut p)?,
            Progress::Running(mut p) => self.finish::<false, FIXED>(&mut p)?,
        };
        let min = match min {
            Progress::Done(s) => s,
            Progress::Running(mut p) => self.finish::<false, FIXED>(&mut p)?,
        };
        Ok((min, max))
    }

    /// The start of eq 7's two solves, `(f^min, f^max)`, each done or to be iterated with
    /// [`Self::advance`] (`ACTIVE` as the pending solve's `a > 0`; the f^min solve is passive).
    /// `FIXED` must be whether `velocity` is independent of the fibre length (static or given).
    #[inline(always)]
    pub(crate) fn begin_limits<const FIXED: bool>(
        &self,
        l_mt: f64,
        velocity: Velocity,
        fatigue: f64,
        guess_min: f64,
        guess_max: f64,
    ) -> Result<(Progress, Progress), HillError> {
        self.check_inputs(l_mt, 1.0, velocity, fatigue)?;
        let speed = self.speed(velocity);
        debug_assert_eq!(FIXED, matches!(speed, Speed::Fixed { .. }));
        let mut upper = None;
        // a = f^N first: its upper-end curves include the active part, which a = 0 ignores.
        let max = if fatigue > 0.0 {
            self.begin::<true, FIXED>(l_mt, fatigue, speed, guess_max, &mut upper)?
        } else {
            self.begin::<false, FIXED>(l_mt, 0.0, speed, guess_max, &mut upper)?
        };
        let min = self.begin::<false, FIXED>(l_mt, 0.0, speed, guess_min, &mut upper)?;
        Ok((min, max))
    }

    /// Eq 7: the states at a = 0 (f^min) and a = 1 (f^max), with the same velocity treatment
    /// and fatigue factor.
    pub fn force_limits(
        &self,
        l_mt: f64,
        velocity: Velocity,
        fatigue: f64,
    ) -> Result<(FiberState, FiberState), HillError> {
        let (min, max) = self.limit_solutions(l_mt, velocity, fatigue, f64::NAN, f64::NAN)?;
        let speed = self.speed(velocity);
        Ok((self.state(&min, l_mt, speed), self.state(&max, l_mt, speed)))
    }

    /// The fibre length at which the tendon carries `tendon_force` (N) at musculotendon length
    /// `l_mt`: from the tendon alone, `l^t = l^t_s (1 + ε(f^t))`, `l^m cos α = l^mt − l^t`
    /// (paper §5.3: "we use f^t and l^mt to calculate l^m"). Zero force puts the tendon at its
    /// slack length. A projection below the minimum saturates at the minimum fibre length.
    pub fn fiber_length_for_force(&self, l_mt: f64, tendon_force: f64) -> Result<f64, HillError> {
        if !(l_mt.is_finite() && l_mt > 0.0) {
            return Err(self.invalid(format!("musculotendon length {l_mt} must be a positive number")));
        }
        let f = tendon_force / self.max_isometric_force;
        let strain = self.curves.tendon.strain_for_force(f).ok_or_else(|| {
            self.invalid(format!(
                "tendon force {tendon_force} N is negative, not finite or beyond the tendon curve"
            ))
        })?;
        let x = (l_mt - self.tendon_slack_length * (1.0 + strain)).max(self.min_projection);
        Ok((x * x + self.thickness * self.thickness).sqrt())
    }

    /// The inverse of eq 6: the activation at which the musculotendon carries `tendon_force`
    /// (N) at `l_mt` with the given velocity and fatigue factor. The fibre length comes from
    /// the tendon ([`Self::fiber_length_for_force`]); then `a = (f^t/(F0 cos α) − f^pe_o) /
    /// (f^ce_o g^ce f^N)`. The value is not clamped: below 0 the force is under f^min, above 1
    /// over f^max.
    pub fn activation_for_force(
        &self,
        l_mt: f64,
        tendon_force: f64,
        velocity: Velocity,
        fatigue: f64,
    ) -> Result<f64, HillError> {
        self.check_inputs(l_mt, 0.0, velocity, fatigue)?;
        let l = self.fiber_length_for_force(l_mt, tendon_force)?;
        let x = (l * l - self.thickness_sq).max(0.0).sqrt();
        let p = self.point_dyn(l_mt, self.speed(velocity), x, true);
        let denom = p.fl_fv * fatigue;
        if denom.is_nan() || denom <= 0.0 || p.cos <= 0.0 {
            return Err(HillError::NoActiveForce {
                muscle: self.name.clone(),
            });
        }
        Ok((tendon_force / (self.max_isometric_force * p.cos) - p.fpe) / denom)
    }
}

/// The safeguarded solver's step from residual `r` with slope `dr` < 0 and curvature `d2r`:
/// Halley's `−2 r r'/(2 r'² − r r'')` where its correction to Newton's step is at most a factor
/// of 2 (|r r''| ≤ r'²), Newton's `−r/r'` otherwise; NaN (bisect) when the slope is not negative.
#[inline]
fn step(r: f64, dr: f64, d2r: f64) -> f64 {
    if dr < 0.0 {
        let rd2 = r * d2r;
        let dr2 = dr * dr;
        if rd2.abs() <= dr2 {
            -2.0 * r * dr / (2.0 * dr2 - rd2)
        } else {
            -r / dr
        }
    } else {
        f64::NAN
    }
}

/// Bounds on the absolute values of f(n(x)) and its first three x-derivatives from bounds (or
/// values) `f` of f and its first three derivatives and n's x-derivatives `n1`, `n2`, `n3`: the
/// chain rule's terms in absolute value, `|f⁽³⁾ n1³| + 3 |f⁽²⁾ n1 n2| + |f⁽¹⁾ n3|` for the third.
#[inline(always)]
fn abs_chain(f: [f64; 4], n1: f64, n2: f64, n3: f64) -> [f64; 4] {
    let (f0, f1, f2, f3) = (f[0].abs(), f[1].abs(), f[2].abs(), f[3].abs());
    let (n1, n2, n3) = (n1.abs(), n2.abs(), n3.abs());
    [
        f0,
        f1 * n1,
        f2 * n1 * n1 + f1 * n2,
        f3 * n1 * n1 * n1 + 3.0 * f2 * n1 * n2 + f1 * n3,
    ]
}

/// Bounds on the absolute values of a product f g and its first three derivatives from bounds
/// (or values) of the factors' (Leibniz's terms in absolute value).
#[inline(always)]
fn abs_product(f: [f64; 4], g: [f64; 4]) -> [f64; 4] {
    let (f0, f1, f2, f3) = (f[0].abs(), f[1].abs(), f[2].abs(), f[3].abs());
    let (g0, g1, g2, g3) = (g[0].abs(), g[1].abs(), g[2].abs(), g[3].abs());
    [
        f0 * g0,
        f1 * g0 + f0 * g1,
        f2 * g0 + 2.0 * f1 * g1 + f0 * g2,
        f3 * g0 + 3.0 * (f2 * g1 + f1 * g2) + f0 * g3,
    ]
}
