//! The normalized Hill-model curves of a muscle (paper §4, Figs. 3–5): tendon force–strain
//! f^t_o, active force–length f^ce_o, passive force–length f^pe_o and force–velocity g^ce, with
//! their first derivatives, chosen per muscle by its OpenSim class.
//!
//! * **Delp 1990 / SIMM** (OpenSim `Schutte1993Muscle`): interpolating cubic splines. The
//!   muscle's own curves from its model file are used; a muscle that lacks one falls back to the
//!   tabulated Delp (1990) points (source: the `Schutte1993Muscle` curves of OpenSim's
//!   `BothLegs_delp1990.osim`, Delp et al. 1990, as listed in `tests/data/reference/README` of the
//!   project, i.e. `shared/reference/README.md`). The force–velocity curve is the spline through
//!   the tabulated points of OpenSim's `RigidTendonMuscle` defaults, whose shortening branch is
//!   exactly `(1 − |x|)/(1 + 4|x|)`.
//! * **Thelen 2003** (OpenSim `Thelen2003Muscle`, Thelen 2003 J Biomech Eng 125:70): analytic
//!   curves with the parameters of the muscle file (`FmaxTendonStrain`, `FmaxMuscleStrain`,
//!   `KshapeActive`, `KshapePassive`, `Af`, `Flen`); a missing parameter takes OpenSim's class
//!   default (0.04, 0.6, 0.45, 5, 0.25, 1.4).
//! * **Millard 2012** (OpenSim `Millard2012EquilibriumMuscle`): its quintic-Bézier curves are
//!   **not** implemented. Such a muscle is modelled with the Thelen 2003 curves at the Thelen
//!   class defaults above (any Thelen-named parameter the muscle happens to carry is honoured).
//!   [`MuscleCurves::from_muscle`] reports this substitution as [`CurveSource::ThelenForMillard`].
//!
//! Every curve value is clamped at ≥ 0 (a spline may undershoot near its zero knots), with zero
//! derivative where clamped. Table force–velocity curves hold their end value beyond their
//! last knots (the curve saturates); the Thelen curve saturates at `Flen` analytically.

use sinew_core::function::Function;
use sinew_core::model::{Muscle, MuscleClass};
use sinew_core::spline::CubicSpline;

/// Delp (1990) tendon force–strain knots: x = (l^t − l^t_s)/l^t_s, y = f^t/F0.
pub const DELP_TENDON_X: [f64; 17] = [
    -10.0, -0.002, -0.001, 0.0, 0.00131, 0.00281, 0.00431, 0.00581, 0.00731, 0.00881, 0.0103, 0.0118, 0.0123, 9.2,
    9.201, 9.202, 20.0,
];
/// Delp (1990) tendon force–strain ordinates.
pub const DELP_TENDON_Y: [f64; 17] = [
    0.0, 0.0, 0.0, 0.0, 0.0108, 0.0257, 0.0435, 0.0652, 0.0915, 0.123, 0.161, 0.208, 0.227, 345.0, 345.0, 345.0, 345.0,
];
/// Delp (1990) active force–length knots: x = l^m/l^m_o.
pub const DELP_ACTIVE_X: [f64; 17] = [
    -5.0, 0.0, 0.401, 0.402, 0.4035, 0.52725, 0.62875, 0.71875, 0.86125, 1.045, 1.2175, 1.43875, 1.61875, 1.62, 1.621,
    2.2, 5.0,
];
/// Delp (1990) active force–length ordinates.
pub const DELP_ACTIVE_Y: [f64; 17] = [
    0.0, 0.0, 0.0, 0.0, 0.0, 0.226667, 0.636667, 0.856667, 0.95, 0.993333, 0.77, 0.246667, 0.0, 0.0, 0.0, 0.0, 0.0,
];
/// Delp (1990) passive force–length knots: x = l^m/l^m_o.
pub const DELP_PASSIVE_X: [f64; 13] = [-5.0, 0.998, 0.999, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.601, 1.602, 5.0];
/// Delp (1990) passive force–length ordinates.
pub const DELP_PASSIVE_Y: [f64; 13] = [0.0, 0.0, 0.0, 0.0, 0.035, 0.12, 0.26, 0.55, 1.17, 2.0, 2.0, 2.0, 2.0];
/// Force–velocity ordinates at x = −1.001, then −1, −0.95, …, 1 in steps of 0.05
/// (x = v^m/(l^m_o v_max), lengthening positive): OpenSim `RigidTendonMuscle` defaults.
pub const DELP_FORCE_VELOCITY_Y: [f64; 42] = [
    0.0, 0.0, 0.010417, 0.021739, 0.034091, 0.047619, 0.0625, 0.078947, 0.097222, 0.117647, 0.140625, 0.166667,
    0.196429, 0.230769, 0.270833, 0.318182, 0.375, 0.444444, 0.53125, 0.642857, 0.791667, 1.0, 1.482014, 1.601571,
    1.655791, 1.686739, 1.706751, 1.720753, 1.731099, 1.739055, 1.745365, 1.75049, 1.754736, 1.758312, 1.761364,
    1.763999, 1.766298, 1.768321, 1.770115, 1.771717, 1.773155, 1.774455,
];

/// The abscissae of [`DELP_FORCE_VELOCITY_Y`].
pub fn delp_force_velocity_x() -> [f64; 42] {
    let mut x = [0.0; 42];
    x[0] = -1.001;
    for (k, xi) in x.iter_mut().enumerate().skip(1) {
        *xi = -1.0 + 0.05 * (k - 1) as f64;
    }
    x
}

/// OpenSim `Thelen2003Muscle` class defaults (used when a parameter is missing).
pub mod thelen_defaults {
    /// ε0ᵀ, tendon strain at F0.
    pub const FMAX_TENDON_STRAIN: f64 = 0.04;
    /// ε0ᴹ, passive fibre strain at F0.
    pub const FMAX_MUSCLE_STRAIN: f64 = 0.6;
    /// γ, active force–length shape.
    pub const KSHAPE_ACTIVE: f64 = 0.45;
    /// k_PE, passive exponential shape.
    pub const KSHAPE_PASSIVE: f64 = 5.0;
    /// A_f, force–velocity shape.
    pub const AF: f64 = 0.25;
    /// F_len, maximal normalized lengthening force.
    pub const FLEN: f64 = 1.4;
}

/// Thelen (2003) tendon toe: exponential shape k_toe.
pub const THELEN_TOE_SHAPE: f64 = 3.0;
/// Thelen (2003) tendon toe: normalized force at the end of the toe.
pub const THELEN_TOE_FORCE: f64 = 0.33;
/// F_toe/(e^{k_toe} − 1), with e³ = 20.085536923187668.
const THELEN_TOE_SCALE: f64 = THELEN_TOE_FORCE / (20.085536923187668 - 1.0);

/// A curve error: a missing or unusable curve or parameter.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct CurveError(pub String);

/// Which curves a muscle got.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CurveSource {
    /// Delp 1990 splines; `fallbacks` counts the curves taken from the tabulated Delp points
    /// because the muscle file lacked them (force–velocity always comes from the table).
    Delp1990 {
        /// Number of tendon/active/passive curves taken from the table.
        fallbacks: u8,
    },
    /// Thelen 2003 analytic curves with the muscle's parameters.
    Thelen2003,
    /// A Millard 2012 muscle modelled with Thelen 2003 curves at the Thelen class defaults.
    ThelenForMillard,
}

/// A spline curve whose value is clamped at ≥ 0; `saturate` holds the end values outside the
/// knots instead of extrapolating.
#[derive(Clone, Debug, PartialEq)]
pub struct TableCurve {
    function: Function,
    range: Option<[f64; 2]>,
}

impl TableCurve {
    /// A curve from a model function; `saturate` clamps the argument to the knot range.
    pub fn new(function: Function, saturate: bool) -> Self {
        let range = if saturate {
            match &function {
                Function::Spline(s) => Some([s.x()[0], s.x()[s.x().len() - 1]]),
                Function::PiecewiseLinear { x, .. } => Some([x[0], x[x.len() - 1]]),
                _ => None,
            }
        } else {
            None
        };
        Self { function, range }
    }

    /// A spline through tabulated points.
    pub fn from_points(x: &[f64], y: &[f64], saturate: bool) -> Result<Self, CurveError> {
        let s = CubicSpline::new(x.to_vec(), y.to_vec()).map_err(|e| CurveError(e.to_string()))?;
        Ok(Self::new(Function::Spline(s), saturate))
    }

    /// Value and first derivative.
    #[inline]
    pub fn evaluate(&self, x: f64) -> (f64, f64) {
        let (xe, inside) = match self.range {
            Some([lo, _]) if x < lo => (lo, false),
            Some([_, hi]) if x > hi => (hi, false),
            _ => (x, true),
        };
        let (v, d, _) = self.function.evaluate(xe);
        if v > 0.0 {
            (v, if inside { d } else { 0.0 })
        } else {
            (0.0, 0.0)
        }
    }

    /// Value, first and second derivative (both 0 where the value is clamped or the argument
    /// saturated).
    #[inline]
    pub fn evaluate2(&self, x: f64) -> (f64, f64, f64) {
        let (xe, inside) = match self.range {
            Some([lo, _]) if x < lo => (lo, false),
            Some([_, hi]) if x > hi => (hi, false),
            _ => (x, true),
        };
        let (v, d, d2) = self.function.evaluate(xe);
        if v > 0.0 && inside {
            (v, d, d2)
        } else if v > 0.0 {
            (v, 0.0, 0.0)
        } else {
            (0.0, 0.0, 0.0)
        }
    }
}

/// Tendon force–strain f^t_o(ε), ε = (l^t − l^t_s)/l^t_s (paper eq 3, Fig. 3).
#[derive(Clone, Debug, PartialEq)]
pub enum TendonForceLength {
    /// Delp 1990 spline.
    Table(TableCurve),
    /// Thelen 2003: exponential toe up to ε_toe, then linear, reaching 1 at ε0ᵀ.
    Thelen {
        /// ε0ᵀ.
        strain_at_one: f64,
        /// ε_toe = 99 ε0ᵀ e³ / (166 e³ − 67): the C¹ junction.
        toe_strain: f64,
        /// k_lin = 0.67 / (ε0ᵀ − ε_toe).
        linear_stiffness: f64,
    },
}

impl TendonForceLength {
    /// The Thelen 2003 tendon with strain ε0ᵀ at F0. With k_toe = 3 and F_toe = 0.33 the toe
    /// `F_toe (e^{k ε/ε_toe} − 1)/(e^k − 1)` has slope `0.99 e³/(ε_toe (e³ − 1))` at ε_toe; the
    /// linear part `F_toe + k_lin (ε − ε_toe)` reaches 1 at ε0ᵀ when k_lin = 0.67/(ε0ᵀ − ε_toe);
    /// equal slopes give ε_toe = 99 ε0ᵀ e³/(166 e³ − 67) ≈ 0.6086 ε0ᵀ (OpenSim `Thelen2003Muscle`).
    pub fn thelen(strain_at_one: f64) -> Self {
        let e3 = THELEN_TOE_SHAPE.exp();
        let toe_strain = 99.0 * strain_at_one * e3 / (166.0 * e3 - 67.0);
        Self::Thelen {
            strain_at_one,
            toe_strain,
            linear_stiffness: (1.0 - THELEN_TOE_FORCE) / (strain_at_one - toe_strain),
        }
    }

    /// f^t_o and df/dε.
    #[inline]
    pub fn evaluate(&self, strain: f64) -> (f64, f64) {
        match self {
            Self::Table(c) => c.evaluate(strain),
            Self::Thelen {
                toe_strain,
                linear_stiffness,
                ..
            } => {
                if strain > *toe_strain {
                    (
                        THELEN_TOE_FORCE + linear_stiffness * (strain - toe_strain),
                        *linear_stiffness,
                    )
                } else if strain > 0.0 {
                    let k = THELEN_TOE_SHAPE / toe_strain;
                    let e = (k * strain).exp();
                    (THELEN_TOE_SCALE * (e - 1.0), THELEN_TOE_SCALE * k * e)
                } else {
                    (0.0, 0.0)
                }
            }
        }
    }

    /// f^t_o, df/dε and d²f/dε² (the solver's Halley steps use the curvature).
    #[inline]
    pub fn evaluate2(&self, strain: f64) -> (f64, f64, f64) {
        match self {
            Self::Table(c) => c.evaluate2(strain),
            Self::Thelen {
                toe_strain,
                linear_stiffness,
                ..
            } => {
                if strain > *toe_strain {
                    (
                        THELEN_TOE_FORCE + linear_stiffness * (strain - toe_strain),
                        *linear_stiffness,
                        0.0,
                    )
                } else if strain > 0.0 {
                    let k = THELEN_TOE_SHAPE / toe_strain;
                    let e = THELEN_TOE_SCALE * (k * strain).exp();
                    (e - THELEN_TOE_SCALE, k * e, k * k * e)
                } else {
                    (0.0, 0.0, 0.0)
                }
            }
        }
    }

    /// The exact inverse where the curve has one (Thelen: logarithm in the toe, linear above),
    /// `None` for a table or a negative or non-finite force.
    #[inline]
    pub fn closed_form_strain(&self, force: f64) -> Option<f64> {
        match self {
            Self::Thelen {
                toe_strain,
                linear_stiffness,
                ..
            } if force.is_finite() && force >= 0.0 => Some(if force > THELEN_TOE_FORCE {
                toe_strain + (force - THELEN_TOE_FORCE) / linear_stiffness
            } else {
                (force / THELEN_TOE_SCALE).ln_1p() * toe_strain / THELEN_TOE_SHAPE
            }),
            _ => None,
        }
    }

    /// [`Self::closed_form_strain`] with the tendon's compliance there, dε/df = 1/f^t_o'(ε)
    /// (Thelen: `1/(k (f + F_toe/(e^k − 1)))` in the toe with k = k_toe/ε_toe, `1/k_lin` above).
    #[inline]
    pub fn closed_form_strain_and_compliance(&self, force: f64) -> Option<(f64, f64)> {
        match self {
            Self::Thelen {
                toe_strain,
                linear_stiffness,
                ..
            } if force.is_finite() && force >= 0.0 => Some(if force > THELEN_TOE_FORCE {
                (
                    toe_strain + (force - THELEN_TOE_FORCE) / linear_stiffness,
                    1.0 / linear_stiffness,
                )
            } else {
                (
                    (force / THELEN_TOE_SCALE).ln_1p() * toe_strain / THELEN_TOE_SHAPE,
                    toe_strain / (THELEN_TOE_SHAPE * (force + THELEN_TOE_SCALE)),
                )
            }),
            _ => None,
        }
    }

    /// The strain at which the tendon carries normalized force `force` (≥ 0): the smallest
    /// such strain, found by bracketing and bisection-safeguarded Newton (exact inverse for the
    /// Thelen curve). Zero force gives strain 0 (tendon at its slack length). Returns `None`
    /// for a non-finite or negative force or one the curve never reaches.
    pub fn strain_for_force(&self, force: f64) -> Option<f64> {
        if !(force.is_finite() && force >= 0.0) {
            return None;
        }
        if force == 0.0 {
            return Some(0.0);
        }
        if let Some(e) = self.closed_form_strain(force) {
            return Some(e);
        }
        let mut hi = 0.01;
        let mut k = 0;
        while self.evaluate(hi).0 < force {
            hi *= 2.0;
            k += 1;
            if k > 60 {
                return None;
            }
        }
        let mut lo = 0.0;
        // Bisection (the table is only C²-smooth and may be flat near zero): 80 halvings of a
        // bracket below 2^61 reach the f64 resolution.
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if self.evaluate(mid).0 < force {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(hi)
    }
}

/// Active force–length f^ce_o(l̃), l̃ = l^m/l^m_o (paper eq 2, Fig. 4).
#[derive(Clone, Debug, PartialEq)]
pub enum ActiveForceLength {
    /// Delp 1990 spline.
    Table(TableCurve),
    /// Thelen 2003: exp(−(l̃ − 1)²/γ).
    Thelen {
        /// γ (`KshapeActive`).
        shape: f64,
    },
}

impl ActiveForceLength {
    /// f^ce_o and its derivative in l̃.
    #[inline]
    pub fn evaluate(&self, l: f64) -> (f64, f64) {
        match self {
            Self::Table(c) => c.evaluate(l),
            Self::Thelen { shape } => {
                let v = (-(l - 1.0) * (l - 1.0) / shape).exp();
                (v, -2.0 * (l - 1.0) / shape * v)
            }
        }
    }

    /// f^ce_o and its first and second derivatives in l̃.
    #[inline]
    pub fn evaluate2(&self, l: f64) -> (f64, f64, f64) {
        match self {
            Self::Table(c) => c.evaluate2(l),
            Self::Thelen { shape } => {
                let inv = 1.0 / shape;
                let u = l - 1.0;
                let v = (-u * u * inv).exp();
                let s = -2.0 * u * inv;
                (v, s * v, (s * s - 2.0 * inv) * v)
            }
        }
    }
}

/// Passive force–length f^pe_o(l̃) (paper eq 4, Fig. 4).
#[derive(Clone, Debug, PartialEq)]
pub enum PassiveForceLength {
    /// Delp 1990 spline.
    Table(TableCurve),
    /// Thelen 2003: (exp(k_PE (l̃ − 1)/ε0ᴹ) − 1)/(exp(k_PE) − 1) for l̃ > 1, else 0
    /// (build with [`PassiveForceLength::thelen`]).
    Thelen {
        /// k_PE (`KshapePassive`).
        shape: f64,
        /// ε0ᴹ (`FmaxMuscleStrain`).
        strain_at_one: f64,
        /// k_PE/ε0ᴹ (precomputed).
        rate: f64,
        /// 1/(exp(k_PE) − 1) (precomputed).
        scale: f64,
    },
}

impl PassiveForceLength {
    /// The Thelen 2003 passive curve with shape k_PE and strain ε0ᴹ at F0.
    pub fn thelen(shape: f64, strain_at_one: f64) -> Self {
        Self::Thelen {
            shape,
            strain_at_one,
            rate: shape / strain_at_one,
            scale: 1.0 / (shape.exp() - 1.0),
        }
    }

    /// f^pe_o and its derivative in l̃.
    #[inline]
    pub fn evaluate(&self, l: f64) -> (f64, f64) {
        match self {
            Self::Table(c) => c.evaluate(l),
            Self::Thelen { rate, scale, .. } => {
                if l > 1.0 {
                    let e = (rate * (l - 1.0)).exp();
                    ((e - 1.0) * scale, rate * e * scale)
                } else {
                    (0.0, 0.0)
                }
            }
        }
    }

    /// f^pe_o and its first and second derivatives in l̃.
    #[inline]
    pub fn evaluate2(&self, l: f64) -> (f64, f64, f64) {
        match self {
            Self::Table(c) => c.evaluate2(l),
            Self::Thelen { rate, scale, .. } => {
                if l > 1.0 {
                    let e = (rate * (l - 1.0)).exp() * scale;
                    (e - scale, rate * e, rate * rate * e)
                } else {
                    (0.0, 0.0, 0.0)
                }
            }
        }
    }
}

/// Force–velocity g^ce(ṽ), ṽ = v^m/v^o with v^o = v_max l^m_o, lengthening positive
/// (paper eq 2, Fig. 5).
#[derive(Clone, Debug, PartialEq)]
pub enum ForceVelocity {
    /// Spline through tabulated points, saturating beyond its ends.
    Table(TableCurve),
    /// Thelen 2003, written force-from-velocity at full activation: shortening
    /// `A_f (1 + ṽ)/(A_f − ṽ)` for −1 ≤ ṽ ≤ 0 (0 below −1); lengthening
    /// `(1 + c F_len ṽ)/(1 + c ṽ)` with `c = (2 + 2/A_f)/(F_len − 1)`, rising to F_len.
    /// (Inverting Thelen's eqs 6–7 for the force at a = 1; his activation-dependent v_max
    /// scaling is not used: the paper takes v^o = 10 l^o/s for every activation.)
    Thelen {
        /// A_f (`Af`).
        shape: f64,
        /// F_len (`Flen`).
        max_lengthening_force: f64,
    },
}

impl ForceVelocity {
    /// g^ce and its derivative in ṽ.
    #[inline]
    pub fn evaluate(&self, v: f64) -> (f64, f64) {
        match self {
            Self::Table(c) => c.evaluate(v),
            Self::Thelen {
                shape,
                max_lengthening_force,
            } => {
                let af = *shape;
                if v <= -1.0 {
                    (0.0, 0.0)
                } else if v <= 0.0 {
                    let den = af - v;
                    (af * (1.0 + v) / den, af * (af + 1.0) / (den * den))
                } else {
                    let c = (2.0 + 2.0 / af) / (max_lengthening_force - 1.0);
                    let den = 1.0 + c * v;
                    (
                        (1.0 + c * max_lengthening_force * v) / den,
                        c * (max_lengthening_force - 1.0) / (den * den),
                    )
                }
            }
        }
    }

    /// g^ce and its first and second derivatives in ṽ (one division per branch).
    #[inline]
    pub fn evaluate2(&self, v: f64) -> (f64, f64, f64) {
        match self {
            Self::Table(c) => c.evaluate2(v),
            Self::Thelen {
                shape,
                max_lengthening_force,
            } => {
                let af = *shape;
                if v <= -1.0 {
                    (0.0, 0.0, 0.0)
                } else if v <= 0.0 {
                    // g = A_f (1 + v)/(A_f − v) = −A_f + A_f (1 + A_f)/(A_f − v).
                    let inv = 1.0 / (af - v);
                    let d = af * (af + 1.0) * inv * inv;
                    (af * (1.0 + v) * inv, d, 2.0 * d * inv)
                } else {
                    // g = F_len − (F_len − 1)/(1 + c v).
                    let flen = *max_lengthening_force;
                    let c = (2.0 + 2.0 / af) / (flen - 1.0);
                    let inv = 1.0 / (1.0 + c * v);
                    let d = c * (flen - 1.0) * inv * inv;
                    ((1.0 + c * flen * v) * inv, d, -2.0 * c * d * inv)
                }
            }
        }
    }
}

/// The four curves of one muscle.
#[derive(Clone, Debug, PartialEq)]
pub struct MuscleCurves {
    /// f^t_o.
    pub tendon: TendonForceLength,
    /// f^ce_o.
    pub active: ActiveForceLength,
    /// f^pe_o.
    pub passive: PassiveForceLength,
    /// g^ce.
    pub velocity: ForceVelocity,
}

fn positive_parameter(m: &Muscle, name: &str, default: f64) -> Result<f64, CurveError> {
    let v = m.parameter(name).unwrap_or(default);
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(CurveError(format!(
            "muscle '{}': parameter {name} = {v} must be a positive number",
            m.name
        )))
    }
}

impl MuscleCurves {
    /// The Delp 1990 curves from the tabulated points only.
    pub fn delp1990() -> Self {
        // The tables are valid constants: building their splines cannot fail.
        let table = |x: &[f64], y: &[f64], sat: bool| match TableCurve::from_points(x, y, sat) {
            Ok(c) => c,
            Err(_) => TableCurve::new(Function::Constant { value: 0.0 }, false),
        };
        Self {
            tendon: TendonForceLength::Table(table(&DELP_TENDON_X, &DELP_TENDON_Y, false)),
            active: ActiveForceLength::Table(table(&DELP_ACTIVE_X, &DELP_ACTIVE_Y, false)),
            passive: PassiveForceLength::Table(table(&DELP_PASSIVE_X, &DELP_PASSIVE_Y, false)),
            velocity: ForceVelocity::Table(table(&delp_force_velocity_x(), &DELP_FORCE_VELOCITY_Y, true)),
        }
    }

    /// Thelen 2003 curves with the given ε0ᵀ, ε0ᴹ, γ, k_PE, A_f, F_len.
    pub fn thelen2003(
        tendon_strain: f64,
        muscle_strain: f64,
        kshape_active: f64,
        kshape_passive: f64,
        af: f64,
        flen: f64,
    ) -> Result<Self, CurveError> {
        for (name, v) in [
            ("FmaxTendonStrain", tendon_strain),
            ("FmaxMuscleStrain", muscle_strain),
            ("KshapeActive", kshape_active),
            ("KshapePassive", kshape_passive),
            ("Af", af),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(CurveError(format!(
                    "Thelen parameter {name} = {v} must be a positive number"
                )));
            }
        }
        if !(flen.is_finite() && flen > 1.0) {
            return Err(CurveError(format!("Thelen parameter Flen = {flen} must exceed 1")));
        }
        Ok(Self {
            tendon: TendonForceLength::thelen(tendon_strain),
            active: ActiveForceLength::Thelen { shape: kshape_active },
            passive: PassiveForceLength::thelen(kshape_passive, muscle_strain),
            velocity: ForceVelocity::Thelen {
                shape: af,
                max_lengthening_force: flen,
            },
        })
    }

    /// The curves of `muscle` by its class (see the module docs), and where they came from.
    pub fn from_muscle(muscle: &Muscle) -> Result<(Self, CurveSource), CurveError> {
        use thelen_defaults as d;
        match muscle.class {
            MuscleClass::Thelen2003 | MuscleClass::Millard2012Equilibrium => {
                let p = |name, default| positive_parameter(muscle, name, default);
                let curves = Self::thelen2003(
                    p("FmaxTendonStrain", d::FMAX_TENDON_STRAIN)?,
                    p("FmaxMuscleStrain", d::FMAX_MUSCLE_STRAIN)?,
                    p("KshapeActive", d::KSHAPE_ACTIVE)?,
                    p("KshapePassive", d::KSHAPE_PASSIVE)?,
                    p("Af", d::AF)?,
                    p("Flen", d::FLEN)?,
                )
                .map_err(|e| CurveError(format!("muscle '{}': {e}", muscle.name)))?;
                let source = if muscle.class == MuscleClass::Thelen2003 {
                    CurveSource::Thelen2003
                } else {
                    CurveSource::ThelenForMillard
                };
                Ok((curves, source))
            }
            MuscleClass::Schutte1993 => {
                let mut c = Self::delp1990();
                let mut fallbacks = 3u8;
                if let Some(f) = muscle.curves.get("tendon_force_length_curve") {
                    c.tendon = TendonForceLength::Table(TableCurve::new(f.clone(), false));
                    fallbacks -= 1;
                }
                if let Some(f) = muscle.curves.get("active_force_length_curve") {
                    c.active = ActiveForceLength::Table(TableCurve::new(f.clone(), false));
                    fallbacks -= 1;
                }
                if let Some(f) = muscle.curves.get("passive_force_length_curve") {
                    c.passive = PassiveForceLength::Table(TableCurve::new(f.clone(), false));
                    fallbacks -= 1;
                }
                if let Some(f) = muscle.curves.get("force_velocity_curve") {
                    c.velocity = ForceVelocity::Table(TableCurve::new(f.clone(), true));
                }
                Ok((c, CurveSource::Delp1990 { fallbacks }))
            }
        }
    }
}
