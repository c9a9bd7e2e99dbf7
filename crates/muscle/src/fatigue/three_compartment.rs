//! Xia & Frey-Law's three-compartment fatigue model with rest recovery (3CC-r; Xia & Frey-Law
//! 2008, J Biomech 41:3046; rest recovery and constants: Frey-Law et al. 2012, Looft et al.
//! 2018, Rakshit et al. 2021). Motor units are active (M_A), resting (M_R) or fatigued (M_F):
//!
//! `dM_A/dt = C − F M_A`, `dM_R/dt = −C + R_r M_F`, `dM_F/dt = F M_A − R_r M_F`, with
//! `C = L_D (TL − M_A)` if M_A < TL and M_R > TL − M_A; `L_D M_R` if M_A < TL and M_R ≤ TL − M_A;
//! `L_R (TL − M_A)` if M_A ≥ TL. `R_r = r R` at rest (TL = 0), R under load.
//!
//! The target load TL is the muscle's activation. The force available is (M_A + M_R) F0, so the
//! factor multiplying f^ce is `1 − M_F`. Closed-form endurance time of a sustained load:
//! `ET = −ln(1 − R (1 − TL)/(F TL))/R`.

use super::{FatigueModel, clamp_activation};

/// F, R, r, L_D, L_R.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThreeCompartmentConstants {
    /// Fatigue rate F (1/s).
    pub fatigue: f64,
    /// Recovery rate R (1/s).
    pub recovery: f64,
    /// Rest recovery multiplier r (R_r = r R at rest; 1 where none was published).
    pub rest_multiplier: f64,
    /// Development gain L_D (1/s).
    pub development: f64,
    /// Relaxation gain L_R (1/s).
    pub relaxation: f64,
}

impl ThreeCompartmentConstants {
    const L: f64 = 10.0;

    /// General set (Frey-Law et al. 2012; r = 15, Looft et al. 2018).
    pub const GENERAL: Self = Self::new(0.00970, 0.00091, 15.0);
    /// Knee (Frey-Law et al. 2012), no published r.
    pub const KNEE: Self = Self::new(0.01500, 0.00149, 1.0);
    /// Ankle (Frey-Law et al. 2012), no published r.
    pub const ANKLE: Self = Self::new(0.00589, 0.00058, 1.0);
    /// Knee extensors (Rakshit et al. 2021).
    pub const KNEE_EXTENSORS: Self = Self::new(0.00825, 0.00076, 14.85);
    /// Ankle plantarflexors (Rakshit et al. 2021), no published r.
    pub const ANKLE_PLANTARFLEXORS: Self = Self::new(0.00695, 0.00096, 1.0);

    /// F, R and r with L_D = L_R = 10 /s.
    pub const fn new(fatigue: f64, recovery: f64, rest_multiplier: f64) -> Self {
        Self {
            fatigue,
            recovery,
            rest_multiplier,
            development: Self::L,
            relaxation: Self::L,
        }
    }

    /// Closed-form endurance time (s) of a sustained target load TL ∈ (0, 1]; infinite when the
    /// load can be held forever (R (1 − TL) ≥ F TL).
    pub fn endurance_time(&self, target_load: f64) -> f64 {
        let arg = 1.0 - self.recovery * (1.0 - target_load) / (self.fatigue * target_load);
        if arg > 0.0 {
            -arg.ln() / self.recovery
        } else {
            f64::INFINITY
        }
    }
}

impl Default for ThreeCompartmentConstants {
    fn default() -> Self {
        Self::GENERAL
    }
}

/// Compartment fractions (sum 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThreeCompartmentState {
    /// M_A.
    pub active: f64,
    /// M_R.
    pub resting: f64,
    /// M_F.
    pub fatigued: f64,
}

/// The 3CC-r model.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ThreeCompartment {
    /// Its constants.
    pub constants: ThreeCompartmentConstants,
}

/// Largest integration sub-step (s): RK4 on gains of 10 /s is accurate far below its stability
/// limit (≈ 0.28 s).
pub const MAX_SUBSTEP: f64 = 0.01;

impl ThreeCompartment {
    /// A model with the given constants.
    pub fn new(constants: ThreeCompartmentConstants) -> Self {
        Self { constants }
    }

    fn derivative(&self, tl: f64, ma: f64, mr: f64, mf: f64) -> (f64, f64) {
        let k = &self.constants;
        let c = if ma < tl {
            if mr > tl - ma {
                k.development * (tl - ma)
            } else {
                k.development * mr
            }
        } else {
            k.relaxation * (tl - ma)
        };
        let rr = if tl > 0.0 {
            k.recovery
        } else {
            k.rest_multiplier * k.recovery
        };
        (c - k.fatigue * ma, k.fatigue * ma - rr * mf)
    }
}

impl FatigueModel for ThreeCompartment {
    type State = ThreeCompartmentState;

    fn rested(&self) -> ThreeCompartmentState {
        ThreeCompartmentState {
            active: 0.0,
            resting: 1.0,
            fatigued: 0.0,
        }
    }

    fn advance(&self, s: &mut ThreeCompartmentState, activation: f64, dt: f64) {
        if !(dt > 0.0 && dt.is_finite()) {
            return;
        }
        let tl = clamp_activation(activation);
        let n = (dt / MAX_SUBSTEP).ceil().max(1.0);
        let h = dt / n;
        let (mut ma, mut mf) = (s.active, s.fatigued);
        for _ in 0..(n as u64) {
            let f = |ma: f64, mf: f64| self.derivative(tl, ma, 1.0 - ma - mf, mf);
            let k1 = f(ma, mf);
            let k2 = f(ma + 0.5 * h * k1.0, mf + 0.5 * h * k1.1);
            let k3 = f(ma + 0.5 * h * k2.0, mf + 0.5 * h * k2.1);
            let k4 = f(ma + h * k3.0, mf + h * k3.1);
            ma += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            mf += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
            ma = ma.clamp(0.0, 1.0);
            mf = mf.clamp(0.0, 1.0 - ma);
        }
        s.active = ma;
        s.fatigued = mf;
        s.resting = (1.0 - ma - mf).max(0.0);
    }

    fn factor(&self, s: &ThreeCompartmentState) -> f64 {
        (1.0 - s.fatigued).clamp(0.0, 1.0)
    }
}
