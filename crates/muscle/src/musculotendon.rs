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
//! A sign change is a guaranteed bracket, refined by Newton's method safeguarded by bisection
//! (Numerical Recipes' `rtsafe`), started from the tendon stretched to carry the upper end's
//! fibre force (or from a caller's guess, [`Musculotendon::equilibrium_from`]); the residual at
//! `x_min` is evaluated only when an iterate needs the lower end. Iteration stops at
//! |residual| ≤ [`RESIDUAL_TOLERANCE`]·F0 or at f64 resolution of the bracket. When the residual is already negative at `x_min` — the
//! musculotendon is too short for the fibre to balance the tendon above its minimum length,
//! which includes every `l^mt ≤ l^t_s + x_min` — no equilibrium exists: the solution is the
//! saturated state OpenSim also uses (fibre clamped at its minimum length, tendon force from the
//! tendon's length, often 0) with status [`Status::FiberAtMinimumLength`], never hidden.
//! A tendon at exactly its slack length with a fibre producing no force (a = 0 and the fibre
//! shorter than its passive threshold) is the upper end of the bracket: the fibre is given all
//! of `l^mt − l^t_s`, the tendon exactly its slack length.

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
}

/// Normalized residual pieces at one fibre projection.
#[derive(Clone, Copy, Debug)]
struct Eval {
    r: f64,
    dr: f64,
    l: f64,
    cos: f64,
    v: f64,
    fl_fv: f64,
    fpe: f64,
    ft: f64,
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

    /// Normalized residual of eq 6 and its derivative in the fibre projection x.
    #[inline]
    fn eval(&self, l_mt: f64, a: f64, velocity: Velocity, x: f64) -> Eval {
        let h = self.thickness;
        let lo = self.optimal_fiber_length;
        let lts = self.tendon_slack_length;
        let l = (x * x + h * h).sqrt();
        let (cos, dcos) = if l > 0.0 {
            (x / l, h * h / (l * l * l))
        } else {
            (1.0, 0.0)
        };
        let vo = self.max_fiber_velocity();
        let (v, dv) = match velocity {
            Velocity::Static => (0.0, 0.0),
            Velocity::FiniteDifference {
                previous_fiber_length,
                dt,
            } => ((l - previous_fiber_length) / dt, cos / dt),
            Velocity::Fiber(v) => (v, 0.0),
            Velocity::Musculotendon(vmt) => (vmt * cos, vmt * dcos),
        };
        let (ft, dft) = self.curves.tendon.evaluate((l_mt - x - lts) / lts);
        let (fpe, dfpe) = self.curves.passive.evaluate(l / lo);
        // The active force only matters (and is only computed) when a > 0.
        let (fl_fv, dfl_fv) = if a > 0.0 {
            let (fl, dfl) = self.curves.active.evaluate(l / lo);
            let (fv, dfv) = self.curves.velocity.evaluate(v / vo);
            (fl * fv, dfl * cos / lo * fv + fl * dfv * dv / vo)
        } else {
            (0.0, 0.0)
        };
        let fm = a * fl_fv + fpe;
        let dfm = a * dfl_fv + dfpe * cos / lo;
        Eval {
            r: ft - fm * cos,
            dr: -dft / lts - dfm * cos - fm * dcos,
            l,
            cos,
            v,
            fl_fv,
            fpe,
            ft,
        }
    }

    fn state(&self, e: &Eval, a: f64, l_mt: f64, status: Status, iterations: u32) -> FiberState {
        let f0 = self.max_isometric_force;
        let x = e.l * e.cos;
        FiberState {
            fiber_length: e.l,
            pennation_angle: self.pennation_angle(e.l),
            tendon_length: l_mt - x,
            fiber_velocity: e.v,
            active_fiber_force: f0 * a * e.fl_fv,
            passive_fiber_force: f0 * e.fpe,
            tendon_force: f0 * e.ft,
            residual: f0 * e.r,
            status,
            iterations,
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

    /// [`Self::equilibrium`] starting Newton's method from the fibre length `guess` (e.g. the
    /// solution at the previous sample or iterate). The result is the same equilibrium to the
    /// tolerance; a guess outside the bracket (or NaN) is ignored. With a guess inside, the
    /// upper end's residual is not evaluated: it is ≤ 0 by construction (curves ≥ 0).
    pub fn equilibrium_from(
        &self,
        l_mt: f64,
        activation: f64,
        velocity: Velocity,
        fatigue: f64,
        guess: f64,
    ) -> Result<FiberState, HillError> {
        self.check_inputs(l_mt, activation, velocity, fatigue)?;
        let a = activation * fatigue;
        let mut lo = self.min_projection;
        let mut hi = l_mt - self.tendon_slack_length;
        if hi <= lo {
            let e_lo = self.eval(l_mt, a, velocity, lo);
            return Ok(self.state(&e_lo, a, l_mt, Status::FiberAtMinimumLength, 0));
        }
        let h = self.thickness;
        let x_guess = (guess * guess - h * h).sqrt();
        let mut x = if x_guess > lo && x_guess < hi {
            x_guess
        } else {
            self.first_guess(l_mt, a, velocity, lo, hi)?
        };
        if x == hi {
            return Ok(self.state(&self.eval(l_mt, a, velocity, hi), a, l_mt, Status::Equilibrium, 0));
        }
        // r(hi) ≤ 0 is known; r(lo) > 0 is checked only when an iterate needs it (a negative
        // r(lo) means no equilibrium above the minimum fibre length).
        let mut lo_known = false;
        let mut dx = f64::INFINITY;
        for it in 1..=MAX_ITERATIONS {
            if !(x > lo && x < hi) {
                if !lo_known {
                    let e_lo = self.eval(l_mt, a, velocity, lo);
                    if e_lo.r < 0.0 || !e_lo.r.is_finite() {
                        return Ok(self.state(&e_lo, a, l_mt, Status::FiberAtMinimumLength, it));
                    }
                    if e_lo.r <= RESIDUAL_TOLERANCE {
                        return Ok(self.state(&e_lo, a, l_mt, Status::Equilibrium, it));
                    }
                    lo_known = true;
                }
                dx = 0.5 * (hi - lo);
                x = lo + dx;
            }
            let e = self.eval(l_mt, a, velocity, x);
            if e.r.abs() <= RESIDUAL_TOLERANCE || (lo_known && hi - lo <= 4.0 * f64::EPSILON * hi) {
                // Converged, or the bracket is at f64 resolution around the root.
                return Ok(self.state(&e, a, l_mt, Status::Equilibrium, it));
            }
            if e.r > 0.0 {
                lo = x;
                lo_known = true;
            } else {
                hi = x;
            }
            // Newton, safeguarded: bisect (at the top of the loop) when the step leaves the
            // bracket or does not halve the step before last (Numerical Recipes' rtsafe).
            let dx_old = std::mem::replace(&mut dx, if e.dr < 0.0 { -e.r / e.dr } else { f64::NAN });
            let x_new = x + dx;
            if x_new == x {
                return Ok(self.state(&e, a, l_mt, Status::Equilibrium, it));
            }
            x = if dx.is_finite() && (!lo_known || 2.0 * dx.abs() <= dx_old.abs()) {
                x_new
            } else {
                f64::NAN
            };
        }
        Err(HillError::NotConverged {
            muscle: self.name.clone(),
            residual: self.eval(l_mt, a, velocity, x).r,
        })
    }

    /// The cold-start first iterate: `hi` itself when the upper end (tendon at its slack length)
    /// is already a root; else the tendon stretched to carry the fibre force of the upper end
    /// (exact when the fibre force does not change over the tendon's stretch), or a Newton step
    /// from the upper end for a table tendon.
    fn first_guess(&self, l_mt: f64, a: f64, velocity: Velocity, lo: f64, hi: f64) -> Result<f64, HillError> {
        // Upper end: tendon at its slack length, r = −(fibre force)·cos α ≤ 0.
        let e_hi = self.eval(l_mt, a, velocity, hi);
        if e_hi.r.abs() <= RESIDUAL_TOLERANCE {
            return Ok(hi);
        }
        if e_hi.r > 0.0 || !e_hi.r.is_finite() {
            // Cannot happen with curves clamped at ≥ 0; reported rather than assumed.
            return Err(HillError::NotConverged {
                muscle: self.name.clone(),
                residual: e_hi.r,
            });
        }
        Ok(match self.curves.tendon.closed_form_strain(-e_hi.r) {
            Some(strain) => hi - self.tendon_slack_length * strain,
            None if e_hi.dr < 0.0 => hi - e_hi.r / e_hi.dr,
            None => 0.5 * (lo + hi),
        })
    }

    /// Eq 7: the states at a = 0 (f^min) and a = 1 (f^max), with the same velocity treatment
    /// and fatigue factor.
    pub fn force_limits(
        &self,
        l_mt: f64,
        velocity: Velocity,
        fatigue: f64,
    ) -> Result<(FiberState, FiberState), HillError> {
        Ok((
            self.equilibrium(l_mt, 0.0, velocity, fatigue)?,
            self.equilibrium(l_mt, 1.0, velocity, fatigue)?,
        ))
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
        let x = (l * l - self.thickness * self.thickness).max(0.0).sqrt();
        let e = self.eval(l_mt, 1.0, velocity, x);
        let denom = e.fl_fv * fatigue;
        if denom.is_nan() || denom <= 0.0 || e.cos <= 0.0 {
            return Err(HillError::NoActiveForce {
                muscle: self.name.clone(),
            });
        }
        Ok((tendon_force / (self.max_isometric_force * e.cos) - e.fpe) / denom)
    }
}
