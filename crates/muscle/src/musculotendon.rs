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
//! (Numerical Recipes' `rtsafe`). The cold start is one Newton step from the upper end on eq 6
//! written through the tendon's inverse, `x − (l^mt − l^t_s) + l^t_s ε(F(x)) = 0` with F the
//! fibre force along the tendon (exact in the tendon's exponential toe), or a caller's guess
//! ([`Musculotendon::equilibrium_from`], used at a > 0); the residual at `x_min` is evaluated
//! only when an iterate needs the lower end. Iteration stops at |residual| ≤
//! [`RESIDUAL_TOLERANCE`]·F0 or at f64 resolution of the bracket. When the residual is already
//! negative at `x_min` — the musculotendon is too short for the fibre to balance the tendon above
//! its minimum length, which includes every `l^mt ≤ l^t_s + x_min` — no equilibrium exists: the
//! solution is the saturated state OpenSim also uses (fibre clamped at its minimum length,
//! tendon force from the tendon's length, often 0) with status [`Status::FiberAtMinimumLength`],
//! never hidden. A tendon at exactly its slack length with a fibre producing no force (a = 0 and
//! the fibre shorter than its passive threshold) is the upper end of the bracket: the fibre is
//! given all of `l^mt − l^t_s`, the tendon exactly its slack length (found from the upper end's
//! curves alone, without iterating). [`Musculotendon::force_limits`] solves a = 1 and a = 0 from
//! one evaluation of the upper end's curves (the residual is affine in a).

use sinew_core::model::Muscle;

use crate::curves::{CurveError, CurveSource, MuscleCurves};

/// OpenSim's maximum pennation angle: cos α_max = 0.1 (`MuscleFixedWidthPennationModel`).
pub const MAX_PENNATION_COSINE: f64 = 0.1;
/// OpenSim Thelen2003Muscle's minimum fibre length as a fraction of l^m_o.
pub const MIN_FIBER_LENGTH_FRACTION: f64 = 0.01;
/// Residual (normalized by F0) at which the equilibrium iteration stops.
pub const RESIDUAL_TOLERANCE: f64 = 1.0e-10;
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
    fn speed(&self, velocity: Velocity) -> Speed {
        let fixed = |v: f64| Speed::Fixed {
            v,
            g: self.curves.velocity.evaluate2(v * self.inv_max_fiber_velocity).0,
        };
        match velocity {
            Velocity::Static => fixed(0.0),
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

    /// The curves of eq 6 and their first two derivatives in the fibre projection x; the
    /// active part only when `active`. One square root, one division (1/l^m) and one `exp`
    /// per Thelen curve in use (a second division for eq 5's shortening or lengthening branch).
    #[inline(always)]
    fn point(&self, l_mt: f64, speed: Speed, x: f64, active: bool) -> Point {
        let h2 = self.thickness_sq;
        let inv_lo = self.inv_optimal_fiber_length;
        let inv_lts = self.inv_tendon_slack_length;
        let l = (x * x + h2).sqrt();
        // cos α = x/l, d(cos α)/dx = h²/l³, d²(cos α)/dx² = −3 h² x/l⁵ (dl/dx = cos α).
        let cos = if l > 0.0 {
            let il = 1.0 / l;
            let c = x * il;
            let c1 = h2 * il * il * il;
            [c, c1, -3.0 * c1 * c * il]
        } else {
            [1.0, 0.0, 0.0]
        };
        let (t, t1, t2) = self
            .curves
            .tendon
            .evaluate2((l_mt - x - self.tendon_slack_length) * inv_lts);
        // l̃ = l/l^m_o: dl̃/dx = cos α/l^m_o, d²l̃/dx² = (d cos α/dx)/l^m_o.
        let (n, n1, n2) = (l * inv_lo, cos[0] * inv_lo, cos[1] * inv_lo);
        let (p, p1, p2) = self.curves.passive.evaluate2(n);
        let v = match speed {
            Speed::Fixed { v, .. } => v,
            Speed::FiniteDifference { previous, inv_dt } => (l - previous) * inv_dt,
            Speed::Musculotendon(vmt) => vmt * cos[0],
        };
        let fl_fv = if active {
            let (f, f1, f2) = self.curves.active.evaluate2(n);
            match speed {
                Speed::Fixed { g, .. } => [f * g, f1 * n1 * g, (f2 * n1 * n1 + f1 * n2) * g],
                _ => {
                    // ṽ = v/v^o and its x-derivatives: eq 5 has dv/dx = cos α/Δt; v^mt cos α
                    // has dv/dx = v^mt d(cos α)/dx.
                    let ivo = self.inv_max_fiber_velocity;
                    let (w1, w2) = match speed {
                        Speed::FiniteDifference { inv_dt, .. } => (cos[0] * inv_dt * ivo, cos[1] * inv_dt * ivo),
                        Speed::Musculotendon(vmt) => (vmt * cos[1] * ivo, vmt * cos[2] * ivo),
                        Speed::Fixed { .. } => (0.0, 0.0),
                    };
                    let (g, g1, g2) = self.curves.velocity.evaluate2(v * ivo);
                    [
                        f * g,
                        f1 * n1 * g + f * g1 * w1,
                        (f2 * n1 * n1 + f1 * n2) * g + 2.0 * f1 * n1 * g1 * w1 + f * (g2 * w1 * w1 + g1 * w2),
                    ]
                }
            }
        } else {
            [0.0; 3]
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
        Point {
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
            active,
        }
    }

    fn state(&self, s: &Solution, l_mt: f64) -> FiberState {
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
        let s = self.solve(l_mt, activation * fatigue, self.speed(velocity), guess, &mut None)?;
        Ok(self.state(&s, l_mt))
    }

    /// Eq 6 at `a` = activation × fatigue (inputs already checked), from the fibre length
    /// `guess` when it lies in the bracket. `upper` caches the curves at the upper end of the
    /// bracket (tendon at its slack length) between the a = 0 and a = 1 solves of one sample.
    fn solve(
        &self,
        l_mt: f64,
        a: f64,
        speed: Speed,
        guess: f64,
        upper: &mut Option<Point>,
    ) -> Result<Solution, HillError> {
        let active = a > 0.0;
        let mut lo = self.min_projection;
        let mut hi = l_mt - self.tendon_slack_length;
        if hi <= lo {
            let p = self.point(l_mt, speed, lo, active);
            return Ok(Solution::at(&p, a, Status::FiberAtMinimumLength, 0));
        }
        // A guess is used only when a > 0: at a = 0 the upper end is cheap (no active force),
        // often the root itself (a fibre below its passive threshold with a slack tendon, where
        // the residual vanishes only at the end of the bracket and iterates from inside crawl
        // towards it), and otherwise gives a first iterate as good as a neighbour's solution.
        let x_guess = if active {
            (guess * guess - self.thickness_sq).sqrt()
        } else {
            f64::NAN
        };
        let mut x = if x_guess > lo && x_guess < hi {
            x_guess
        } else {
            let up = match *upper {
                Some(p) if p.active || !active => p,
                _ => {
                    let p = self.point(l_mt, speed, hi, active);
                    *upper = Some(p);
                    p
                }
            };
            match self.first_guess(&up, a, lo, hi)? {
                Some(x) => x,
                None => return Ok(Solution::at(&up, a, Status::Equilibrium, 0)),
            }
        };
        // r(hi) ≤ 0 is known; r(lo) > 0 is checked only when an iterate needs it (a negative
        // r(lo) means no equilibrium above the minimum fibre length).
        let mut lo_known = false;
        let mut dx = f64::INFINITY;
        for it in 1..=MAX_ITERATIONS {
            if !(x > lo && x < hi) {
                if !lo_known {
                    let p_lo = self.point(l_mt, speed, lo, active);
                    let r_lo = p_lo.residual(a)[0];
                    if r_lo < 0.0 || !r_lo.is_finite() {
                        return Ok(Solution::new(&p_lo, a, r_lo, Status::FiberAtMinimumLength, it));
                    }
                    if r_lo <= RESIDUAL_TOLERANCE {
                        return Ok(Solution::new(&p_lo, a, r_lo, Status::Equilibrium, it));
                    }
                    lo_known = true;
                }
                dx = 0.5 * (hi - lo);
                x = lo + dx;
            }
            let p = self.point(l_mt, speed, x, active);
            let [r, dr, d2r] = p.residual(a);
            if r.abs() <= RESIDUAL_TOLERANCE || (lo_known && hi - lo <= 4.0 * f64::EPSILON * hi) {
                // Converged, or the bracket is at f64 resolution around the root.
                return Ok(Solution::new(&p, a, r, Status::Equilibrium, it));
            }
            if r > 0.0 {
                lo = x;
                lo_known = true;
            } else {
                hi = x;
            }
            // Halley's step −2 r r'/(2 r'² − r r'') (cubic convergence; Newton's −r/r' where the
            // correction is large), safeguarded: bisect (at the top of the loop) when the step
            // leaves the bracket or does not halve the step before last (Numerical Recipes'
            // rtsafe).
            let dx_old = std::mem::replace(&mut dx, step(r, dr, d2r));
            if !(x + dx > lo && x + dx < hi) && dr < 0.0 {
                // Halley's step left the bracket: Newton's is shorter (or bisect).
                dx = -r / dr;
            }
            let x_new = x + dx;
            if x_new == x {
                return Ok(Solution::new(&p, a, r, Status::Equilibrium, it));
            }
            x = if dx.is_finite() && (!lo_known || 2.0 * dx.abs() <= dx_old.abs()) {
                x_new
            } else {
                f64::NAN
            };
        }
        Err(HillError::NotConverged {
            muscle: self.name.clone(),
            residual: self.point(l_mt, speed, x, active).residual(a)[0],
        })
    }

    /// The cold-start first iterate from the curves `up` at the upper end `hi` (tendon at its
    /// slack length): `None` when the upper end is already a root. Else, for a tendon with a
    /// closed-form inverse ε(f), one Newton step from `hi` on eq 6 written as
    /// `G(x) = x − hi + l^t_s ε(F(x)) = 0`, F the fibre force along the tendon: the tendon
    /// stretched to carry the upper end's fibre force F(hi) as it changes along the stretch
    /// (to first order), `hi − G/G'` with `G' = 1 + l^t_s ε'(F) F'(hi)`. In this form the
    /// tendon's toe is exact, so the step is off only by the fibre curves' curvature over the
    /// tendon's stretch. When `G'` is small (a fibre force falling steeply with length) the
    /// zeroth-order guess `hi − G` (the tendon carrying F(hi)) is used. A table tendon takes a
    /// Newton step on the residual.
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
        Ok(Some(match self.curves.tendon.closed_form_strain_and_compliance(-r) {
            Some((strain, compliance)) => {
                // F = f^t_o − r, so F' = d f^t_o/dx − r'.
                let g1 = 1.0 + lts * compliance * (up.dft - dr);
                let x = hi - lts * strain / g1;
                if g1 >= 0.5 && x > lo { x } else { hi - lts * strain }
            }
            None if dr < 0.0 => hi - r / dr,
            None => 0.5 * (lo + hi),
        }))
    }

    /// Eq 7 at one sample (inputs already checked but for the velocity's): the a = 0 (f^min)
    /// and a = f^N (f^max) solutions, from the fibre lengths `guess_min` and `guess_max` when
    /// they lie in the bracket, sharing the curves at the bracket's upper end.
    pub(crate) fn limit_solutions(
        &self,
        l_mt: f64,
        velocity: Velocity,
        fatigue: f64,
        guess_min: f64,
        guess_max: f64,
    ) -> Result<(Solution, Solution), HillError> {
        self.check_inputs(l_mt, 1.0, velocity, fatigue)?;
        let speed = self.speed(velocity);
        let mut upper = None;
        // a = 1 first: its upper-end curves include the active part, which a = 0 ignores.
        let max = self.solve(l_mt, fatigue, speed, guess_max, &mut upper)?;
        let min = self.solve(l_mt, 0.0, speed, guess_min, &mut upper)?;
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
        Ok((self.state(&min, l_mt), self.state(&max, l_mt)))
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
        let p = self.point(l_mt, self.speed(velocity), x, true);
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
