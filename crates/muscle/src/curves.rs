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

/// 2^(j/64) for j = 0..63, correctly rounded (bit patterns).
const EXP2_TABLE: [u64; 64] = [
    0x3ff0000000000000,
    0x3ff02c9a3e778061,
    0x3ff059b0d3158574,
    0x3ff0874518759bc8,
    0x3ff0b5586cf9890f,
    0x3ff0e3ec32d3d1a2,
    0x3ff11301d0125b51,
    0x3ff1429aaea92de0,
    0x3ff172b83c7d517b,
    0x3ff1a35beb6fcb75,
    0x3ff1d4873168b9aa,
    0x3ff2063b88628cd6,
    0x3ff2387a6e756238,
    0x3ff26b4565e27cdd,
    0x3ff29e9df51fdee1,
    0x3ff2d285a6e4030b,
    0x3ff306fe0a31b715,
    0x3ff33c08b26416ff,
    0x3ff371a7373aa9cb,
    0x3ff3a7db34e59ff7,
    0x3ff3dea64c123422,
    0x3ff4160a21f72e2a,
    0x3ff44e086061892d,
    0x3ff486a2b5c13cd0,
    0x3ff4bfdad5362a27,
    0x3ff4f9b2769d2ca7,
    0x3ff5342b569d4f82,
    0x3ff56f4736b527da,
    0x3ff5ab07dd485429,
    0x3ff5e76f15ad2148,
    0x3ff6247eb03a5585,
    0x3ff6623882552225,
    0x3ff6a09e667f3bcd,
    0x3ff6dfb23c651a2f,
    0x3ff71f75e8ec5f74,
    0x3ff75feb564267c9,
    0x3ff7a11473eb0187,
    0x3ff7e2f336cf4e62,
    0x3ff82589994cce13,
    0x3ff868d99b4492ed,
    0x3ff8ace5422aa0db,
    0x3ff8f1ae99157736,
    0x3ff93737b0cdc5e5,
    0x3ff97d829fde4e50,
    0x3ff9c49182a3f090,
    0x3ffa0c667b5de565,
    0x3ffa5503b23e255d,
    0x3ffa9e6b5579fdbf,
    0x3ffae89f995ad3ad,
    0x3ffb33a2b84f15fb,
    0x3ffb7f76f2fb5e47,
    0x3ffbcc1e904bc1d2,
    0x3ffc199bdd85529c,
    0x3ffc67f12e57d14b,
    0x3ffcb720dcef9069,
    0x3ffd072d4a07897c,
    0x3ffd5818dcfba487,
    0x3ffda9e603db3285,
    0x3ffdfc97337b9b5f,
    0x3ffe502ee78b3ff6,
    0x3ffea4afa2a490da,
    0x3ffefa1bee615a27,
    0x3fff50765b6e4540,
    0x3fffa7c1819e90d8,
];

/// e^x, inlined into the equilibrium solver's curve evaluations (a call to the C library's `exp`
/// makes the caller save every live floating-point register around it, which costs the solver
/// more than the function itself). The usual table method: x = (64 e + j) ln 2/64 + r with
/// |r| ≤ ln 2/128 (Cody–Waite, a two-part ln 2/64 whose leading part times the integer is
/// exact), e^x = 2^e · 2^(j/64) · e^r with e^r − 1 by its Taylor polynomial of degree 5
/// (truncation below 4e-17 relative): within about one ulp of the correctly rounded value.
/// Outside (−708, 709) (subnormal results, overflow, NaN) it is `f64::exp`.
#[inline(always)]
pub(crate) fn exp(x: f64) -> f64 {
    // 64/ln 2, and ln 2/64 split as fdlibm's ln 2 (the leading part has 32 significant bits).
    const INV_STEP: f64 = 92.332_482_616_893_66;
    const STEP_HI: f64 = 6.931_471_803_691_238e-1 / 64.0;
    const STEP_LO: f64 = 1.908_214_929_270_587_7e-10 / 64.0;
    // 1.5 × 2^52: adding and subtracting it rounds to the nearest integer.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    if !(x > -708.0 && x < 709.0) {
        return exp_outside(x);
    }
    let shifted = x * INV_STEP + ROUND;
    let kf = shifted - ROUND;
    let r = (x - kf * STEP_HI) - kf * STEP_LO;
    // `shifted` = ROUND + k with a unit last place: k is the difference of the bit patterns.
    let k = shifted.to_bits() as i64 - ROUND.to_bits() as i64;
    let t = f64::from_bits(EXP2_TABLE[(k & 63) as usize]);
    // e^r − 1 = r + r²(1/2 + r/6) + r⁴(1/24 + r/120) (Estrin: short dependency chains).
    let r2 = r * r;
    let p = r + r2 * ((0.5 + r * (1.0 / 6.0)) + r2 * (1.0 / 24.0 + r * (1.0 / 120.0)));
    // 2^e with e = ⌊k/64⌋ ∈ [−1022, 1022]: a normal number.
    (t + t * p) * f64::from_bits((((k >> 6) + 1023) as u64) << 52)
}

/// ln y for finite y ≥ 1, within 2e-14 of the true value (plus the result's rounding, 2^-52 ln y):
/// for the solver's first iterate (a closed-form tendon inverse), inlined like [`exp`].
/// y = m 2^e with m ∈ [√½, √2), ln y = e ln 2 + 2 atanh s, s = (m − 1)/(m + 1), |s| ≤ 0.1716, by
/// its series to s¹⁵.
#[inline(always)]
fn ln_start(y: f64) -> f64 {
    let bits = y.to_bits();
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    let high = m > std::f64::consts::SQRT_2;
    let m = if high { 0.5 * m } else { m };
    let e = ((bits >> 52) & 0x7ff) as i64 - 1023 + i64::from(high);
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let s4 = s2 * s2;
    // 1 + s²/3 + s⁴/5 + … + s¹⁴/15 (Estrin).
    let q = (1.0 + s2 * (1.0 / 3.0))
        + s4 * ((1.0 / 5.0 + s2 * (1.0 / 7.0))
            + s4 * ((1.0 / 9.0 + s2 * (1.0 / 11.0)) + s4 * (1.0 / 13.0 + s2 * (1.0 / 15.0))));
    e as f64 * std::f64::consts::LN_2 + 2.0 * s * q
}

/// [`exp`] outside its table range (kept out of line: the solver's loops never get there).
#[cold]
#[inline(never)]
fn exp_outside(x: f64) -> f64 {
    x.exp()
}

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

    /// [`Self::evaluate2`] with an unknown (NaN) third derivative: a table's pieces and clamps
    /// are not tracked, so the solver never extrapolates a table curve (see
    /// [`TendonForceLength::evaluate3`]).
    #[inline(always)]
    pub fn evaluate3(&self, x: f64) -> [f64; 4] {
        let (v, d, d2) = self.evaluate2(x);
        [v, d, d2, f64::NAN]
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
        /// k_toe/ε_toe, the toe's exponential rate (precomputed).
        toe_rate: f64,
        /// 1/k_lin (precomputed).
        linear_compliance: f64,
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
        let linear_stiffness = (1.0 - THELEN_TOE_FORCE) / (strain_at_one - toe_strain);
        Self::Thelen {
            strain_at_one,
            toe_strain,
            linear_stiffness,
            toe_rate: THELEN_TOE_SHAPE / toe_strain,
            linear_compliance: 1.0 / linear_stiffness,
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
        let [v, d, d2, _] = self.evaluate3(strain);
        (v, d, d2)
    }

    /// f^t_o and its first three derivatives in ε (the same first three values as
    /// [`Self::evaluate2`]); the third is NaN for a table, whose pieces are not tracked. With
    /// [`Self::piece`] and [`Self::rate`] it bounds the error of a step extrapolated from one
    /// evaluation (the equilibrium solver's predicted stop).
    #[inline(always)]
    pub fn evaluate3(&self, strain: f64) -> [f64; 4] {
        match self {
            Self::Table(c) => c.evaluate3(strain),
            Self::Thelen {
                toe_strain,
                linear_stiffness,
                toe_rate,
                ..
            } => {
                if strain > *toe_strain {
                    [
                        THELEN_TOE_FORCE + linear_stiffness * (strain - toe_strain),
                        *linear_stiffness,
                        0.0,
                        0.0,
                    ]
                } else if strain > 0.0 {
                    let k = *toe_rate;
                    let e = THELEN_TOE_SCALE * exp(k * strain);
                    let e1 = k * e;
                    let e2 = k * e1;
                    [e - THELEN_TOE_SCALE, e1, e2, k * e2]
                } else {
                    [0.0; 4]
                }
            }
        }
    }

    /// The smooth piece of the curve that `strain` lies on (Thelen: slack, toe, linear; a table
    /// is one piece): the curve is C^∞ within a piece, only C⁰ or C¹ across pieces.
    #[inline(always)]
    pub fn piece(&self, strain: f64) -> u8 {
        match self {
            Self::Table(_) => 0,
            Self::Thelen { toe_strain, .. } => u8::from(strain > 0.0) + u8::from(strain > *toe_strain),
        }
    }

    /// A bound on how fast the curve's derivatives change relative to themselves, per unit
    /// strain, within a piece (Thelen: the toe's exponential rate k_toe/ε_toe); infinite for a
    /// table.
    pub fn rate(&self) -> f64 {
        match self {
            Self::Table(_) => f64::INFINITY,
            Self::Thelen { toe_strain, .. } => THELEN_TOE_SHAPE / toe_strain,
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

    /// [`Self::closed_form_strain_and_compliance`] with the compliance's derivative d²ε/df²
    /// (Thelen: `−(dε/df)/(f + F_toe/(e^k − 1))` in the toe, 0 above), as `[ε, ε', ε'']`, for an
    /// iteration's start: the toe's logarithm is an inlined one within 2e-14 (the strain within
    /// 2e-16).
    #[inline]
    pub fn closed_form_inverse2(&self, force: f64) -> Option<[f64; 3]> {
        match self {
            Self::Thelen {
                toe_strain,
                linear_compliance,
                ..
            } if force.is_finite() && force >= 0.0 => Some(if force > THELEN_TOE_FORCE {
                [
                    toe_strain + (force - THELEN_TOE_FORCE) * linear_compliance,
                    *linear_compliance,
                    0.0,
                ]
            } else {
                let inv = 1.0 / (force + THELEN_TOE_SCALE);
                let compliance = toe_strain / THELEN_TOE_SHAPE * inv;
                [
                    ln_start(1.0 + force * (1.0 / THELEN_TOE_SCALE)) * toe_strain / THELEN_TOE_SHAPE,
                    compliance,
                    -compliance * inv,
                ]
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
        /// 1/γ (precomputed).
        inv_shape: f64,
    },
}

impl ActiveForceLength {
    /// The Thelen 2003 curve with shape γ.
    pub fn thelen(shape: f64) -> Self {
        Self::Thelen {
            shape,
            inv_shape: 1.0 / shape,
        }
    }

    /// f^ce_o and its derivative in l̃.
    #[inline]
    pub fn evaluate(&self, l: f64) -> (f64, f64) {
        match self {
            Self::Table(c) => c.evaluate(l),
            Self::Thelen { shape, .. } => {
                let v = (-(l - 1.0) * (l - 1.0) / shape).exp();
                (v, -2.0 * (l - 1.0) / shape * v)
            }
        }
    }

    /// f^ce_o and its first and second derivatives in l̃.
    #[inline]
    pub fn evaluate2(&self, l: f64) -> (f64, f64, f64) {
        let [v, d, d2, _] = self.evaluate3(l);
        (v, d, d2)
    }

    /// f^ce_o and its first three derivatives in l̃ (NaN third for a table; see
    /// [`TendonForceLength::evaluate3`]).
    #[inline(always)]
    pub fn evaluate3(&self, l: f64) -> [f64; 4] {
        match self {
            Self::Table(c) => c.evaluate3(l),
            Self::Thelen { inv_shape, .. } => {
                let inv = *inv_shape;
                let u = l - 1.0;
                let v = exp(-u * u * inv);
                let s = -2.0 * u * inv;
                [v, s * v, (s * s - 2.0 * inv) * v, s * (s * s - 6.0 * inv) * v]
            }
        }
    }

    /// The smooth piece `l` lies on (the Thelen curve is one, C^∞).
    #[inline(always)]
    pub fn piece(&self, _l: f64) -> u8 {
        0
    }

    /// Bounds on |f'|, |f''| and |f'''| over every l̃ (their derivatives cross zero, so a bound
    /// on a step cannot be taken from their values at one end). Thelen, with w = (l̃ − 1)/√γ:
    /// `f' = −(2/√γ) w e^{−w²}`, `f'' = (2/γ)(2w² − 1) e^{−w²}`,
    /// `f''' = −(2/γ^{3/2}) w (4w² − 6) e^{−w²}`, whose maxima over w are 0.42889, 1 and 1.95179
    /// times their factors (rounded up here); infinite for a table.
    pub fn derivative_maxima(&self) -> [f64; 3] {
        match self {
            Self::Table(_) => [f64::INFINITY; 3],
            Self::Thelen { shape, .. } => [0.858 / shape.sqrt(), 2.0 / shape, 3.904 / (shape * shape.sqrt())],
        }
    }

    /// A bound on how fast the curve's derivatives change relative to themselves per unit l̃
    /// (Thelen: |s| + √(2/γ) with s = −2(l̃ − 1)/γ, taken at |l̃ − 1| = 3, beyond which the
    /// curve is below e^{−9/γ} of its peak); infinite for a table.
    pub fn rate(&self) -> f64 {
        match self {
            Self::Table(_) => f64::INFINITY,
            Self::Thelen { shape, .. } => 6.0 / shape + (2.0 / shape).sqrt(),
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
        let [v, d, d2, _] = self.evaluate3(l);
        (v, d, d2)
    }

    /// f^pe_o and its first three derivatives in l̃ (NaN third for a table; see
    /// [`TendonForceLength::evaluate3`]).
    #[inline(always)]
    pub fn evaluate3(&self, l: f64) -> [f64; 4] {
        match self {
            Self::Table(c) => c.evaluate3(l),
            Self::Thelen { rate, scale, .. } => {
                if l > 1.0 {
                    let e = exp(rate * (l - 1.0)) * scale;
                    let e1 = rate * e;
                    let e2 = rate * e1;
                    [e - scale, e1, e2, rate * e2]
                } else {
                    [0.0; 4]
                }
            }
        }
    }

    /// The smooth piece `l` lies on (Thelen: slack up to l̃ = 1, exponential above).
    #[inline(always)]
    pub fn piece(&self, l: f64) -> u8 {
        match self {
            Self::Table(_) => 0,
            Self::Thelen { .. } => u8::from(l > 1.0),
        }
    }

    /// A bound on how fast the curve's derivatives change relative to themselves per unit l̃
    /// (Thelen: k_PE/ε0ᴹ); infinite for a table.
    pub fn rate(&self) -> f64 {
        match self {
            Self::Table(_) => f64::INFINITY,
            Self::Thelen { rate, .. } => *rate,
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
        let [g, d, d2, _] = self.evaluate3(v);
        (g, d, d2)
    }

    /// g^ce and its first three derivatives in ṽ (NaN third for a table; see
    /// [`TendonForceLength::evaluate3`]).
    #[inline(always)]
    pub fn evaluate3(&self, v: f64) -> [f64; 4] {
        match self {
            Self::Table(c) => c.evaluate3(v),
            Self::Thelen {
                shape,
                max_lengthening_force,
            } => {
                let af = *shape;
                if v <= -1.0 {
                    [0.0; 4]
                } else if v <= 0.0 {
                    // g = A_f (1 + v)/(A_f − v) = −A_f + A_f (1 + A_f)/(A_f − v).
                    let inv = 1.0 / (af - v);
                    let d = af * (af + 1.0) * inv * inv;
                    let d2 = 2.0 * d * inv;
                    [af * (1.0 + v) * inv, d, d2, 3.0 * d2 * inv]
                } else {
                    // g = F_len − (F_len − 1)/(1 + c v).
                    let flen = *max_lengthening_force;
                    let c = (2.0 + 2.0 / af) / (flen - 1.0);
                    let inv = 1.0 / (1.0 + c * v);
                    let d = c * (flen - 1.0) * inv * inv;
                    let d2 = -2.0 * c * d * inv;
                    [(1.0 + c * flen * v) * inv, d, d2, -3.0 * c * d2 * inv]
                }
            }
        }
    }

    /// The smooth piece `v` lies on (Thelen: stalled at ṽ ≤ −1, shortening, lengthening).
    #[inline(always)]
    pub fn piece(&self, v: f64) -> u8 {
        match self {
            Self::Table(_) => 0,
            Self::Thelen { .. } => u8::from(v > -1.0) + u8::from(v > 0.0),
        }
    }

    /// A bound on how fast the curve's first three derivatives change relative to themselves
    /// per unit ṽ within a piece (Thelen: g^(k) ∝ (A_f − ṽ)^{−k−1} shortening and
    /// (1 + c ṽ)^{−k−1} lengthening, so 4/A_f and 4c); infinite for a table.
    pub fn rate(&self) -> f64 {
        match self {
            Self::Table(_) => f64::INFINITY,
            Self::Thelen {
                shape,
                max_lengthening_force,
            } => {
                let c = (2.0 + 2.0 / shape) / (max_lengthening_force - 1.0);
                (4.0 / shape).max(4.0 * c)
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
            active: ActiveForceLength::thelen(kshape_active),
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

#[cfg(test)]
mod tests {
    use super::exp;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn starting_logarithm_is_within_its_bound() {
        let mut worst = 0.0f64;
        for k in 0..=200_000 {
            // [1, 25] (the toe's 1 + f/S) densely, then up to 1e300.
            let y = if k <= 100_000 {
                1.0 + 24.0 * k as f64 / 1e5
            } else {
                10f64.powf(3e-3 * (k - 100_000) as f64)
            };
            // Within 2e-14 plus the result's own rounding.
            let ln = y.ln();
            worst = worst.max((super::ln_start(y) - ln).abs() - ln * f64::EPSILON);
        }
        assert!(worst < 2e-14, "{worst:e}");
        assert_eq!(super::ln_start(1.0), 0.0);
    }

    #[test]
    fn inlined_exp_is_within_one_ulp_of_the_library_exp() {
        let mut worst = 0;
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        for k in 0..2_000_000 {
            // Uniform over the curves' arguments [−40, 40] and over the whole finite range.
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            let x = if k % 2 == 0 {
                -40.0 + 80.0 * u
            } else {
                -745.0 + 1455.0 * u
            };
            worst = worst.max(ulps(exp(x), x.exp()));
        }
        assert!(worst <= 1, "worst {worst} ulp");
        for x in [
            0.0, -0.0, 1e-300, -1e-300, 1.0, -1.0, 708.9, -707.9, 709.7, -745.1, -1e9, 1e9,
        ] {
            assert!(ulps(exp(x), x.exp()) <= 1, "{x}");
        }
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
    }
}
