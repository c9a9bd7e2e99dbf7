//! The paper's fatigue model (§6, eqs 17–21), after Giat et al. (1993, 1996): intracellular pH
//! falls along a tanh curve while the muscle works hard and rises along another while it rests;
//! the force the CE can exert follows pH.
//!
//! * eq 17, fatigue phase (activation > 0.5): `pH^F(t) = c1 − c2 tanh(c3 (t − c4))`;
//! * eq 18, recovery phase: `pH^R(t) = d1 + d2 tanh(d3 (t − d4))`;
//! * eq 19: `f_pH(pH) = d5 (1 − e^{d6 (pH − d7)})`; eq 20: `f^N = f_pH(pH)/f_pH(pH0)`;
//! * eq 21: `f^ce ← f^ce · f^N`.
//!
//! t is the time spent in the current phase. On a phase switch the other curve is re-entered at
//! the current pH by inverting its tanh (`t = c4 + atanh((c1 − pH)/c2)/c3`, resp.
//! `t = d4 + atanh((pH − d1)/d2)/d3`), so pH is continuous. A pH outside a curve's open range
//! re-enters at its end (the atanh argument is clamped to ±(1 − 1e-12)). Recovery stops at the
//! resting pH0 (a rested muscle stays rested), so f^N ≤ 1.
//!
//! **The default constants are not Giat's** (their fitted values are not available to this
//! project). They are chosen to match documented physiology: resting pH ≈ 7.0–7.1, ≈ 6.5–6.6
//! after a couple of minutes of maximal effort, recovery over minutes, and f^N bottoming out
//! near 0.4–0.5. See [`PhConstants::physiological_default`].

use super::{FatigueModel, clamp_activation};

/// The constants of eqs 17–19 and the phase threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhConstants {
    /// c1…c4 of eq 17 (pH, pH, 1/s, s).
    pub c: [f64; 4],
    /// d1…d7 of eqs 18–19 (pH, pH, 1/s, s, –, 1/pH, pH).
    pub d: [f64; 7],
    /// Resting pH0 (the pH at t0 of eq 20).
    pub resting_ph: f64,
    /// Activation above which a muscle is in the fatigue phase (paper: 0.5).
    pub threshold: f64,
}

impl PhConstants {
    /// The default set, **chosen to match documented physiology, not Giat et al.'s values**:
    /// * pH0 = 7.05 (resting intracellular pH ≈ 7.0–7.1);
    /// * eq 17: c = (6.8, 0.27, 0.025 /s, 65 s): pH^F(0) ≈ 7.05, pH^F(120 s) ≈ 6.57, asymptote
    ///   6.53 (≈ 6.5–6.6 after a couple of minutes of maximal effort);
    /// * eq 18: d1…d4 = (6.8, 0.27, 0.01 /s, 200 s): from the bottom, half-way back after
    ///   ≈ 3 min, within 0.05 of rest after ≈ 5 min (recovery over minutes);
    /// * eq 19: d5…d7 = (1, −2 /pH, 6.3): f^N(6.53) ≈ 0.47, f^N(6.6) ≈ 0.55 (bottoming out near
    ///   0.4–0.5).
    pub fn physiological_default() -> Self {
        Self {
            c: [6.8, 0.27, 0.025, 65.0],
            d: [6.8, 0.27, 0.01, 200.0, 1.0, -2.0, 6.3],
            resting_ph: 7.05,
            threshold: 0.5,
        }
    }
}

impl Default for PhConstants {
    fn default() -> Self {
        Self::physiological_default()
    }
}

/// Which curve a muscle is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhPhase {
    /// Eq 17 (activation above the threshold).
    Fatigue,
    /// Eq 18.
    Recovery,
}

/// One muscle's pH state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhState {
    /// Intracellular pH.
    pub ph: f64,
    /// The current phase.
    pub phase: PhPhase,
    /// Time on the current phase's curve (s).
    pub time_in_phase: f64,
}

/// The pH fatigue model.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PhFatigue {
    /// Its constants.
    pub constants: PhConstants,
}

const ATANH_LIMIT: f64 = 1.0 - 1.0e-12;

impl PhFatigue {
    /// A model with the given constants.
    pub fn new(constants: PhConstants) -> Self {
        Self { constants }
    }

    /// Eq 17.
    pub fn fatigue_ph(&self, t: f64) -> f64 {
        let [c1, c2, c3, c4] = self.constants.c;
        c1 - c2 * (c3 * (t - c4)).tanh()
    }

    /// Eq 18.
    pub fn recovery_ph(&self, t: f64) -> f64 {
        let [d1, d2, d3, d4, ..] = self.constants.d;
        d1 + d2 * (d3 * (t - d4)).tanh()
    }

    /// The time at which eq 17 (or 18) passes through `ph`: the inverse of its tanh.
    pub fn time_at(&self, phase: PhPhase, ph: f64) -> f64 {
        match phase {
            PhPhase::Fatigue => {
                let [c1, c2, c3, c4] = self.constants.c;
                c4 + ((c1 - ph) / c2).clamp(-ATANH_LIMIT, ATANH_LIMIT).atanh() / c3
            }
            PhPhase::Recovery => {
                let [d1, d2, d3, d4, ..] = self.constants.d;
                d4 + ((ph - d1) / d2).clamp(-ATANH_LIMIT, ATANH_LIMIT).atanh() / d3
            }
        }
    }

    /// Eq 19.
    pub fn force_of_ph(&self, ph: f64) -> f64 {
        let [.., d5, d6, d7] = self.constants.d;
        d5 * (1.0 - (d6 * (ph - d7)).exp())
    }

    /// Eq 20: f^N = f_pH(pH)/f_pH(pH0), clamped to [0, 1].
    pub fn normalized_force(&self, ph: f64) -> f64 {
        let r = self.force_of_ph(ph) / self.force_of_ph(self.constants.resting_ph);
        if r.is_finite() { r.clamp(0.0, 1.0) } else { 0.0 }
    }
}

impl FatigueModel for PhFatigue {
    type State = PhState;

    fn rested(&self) -> PhState {
        let ph = self.constants.resting_ph;
        PhState {
            ph,
            phase: PhPhase::Recovery,
            time_in_phase: self.time_at(PhPhase::Recovery, ph),
        }
    }

    fn advance(&self, state: &mut PhState, activation: f64, dt: f64) {
        if dt.is_nan() || dt <= 0.0 {
            return;
        }
        let phase = if clamp_activation(activation) > self.constants.threshold {
            PhPhase::Fatigue
        } else {
            PhPhase::Recovery
        };
        if phase != state.phase {
            state.phase = phase;
            state.time_in_phase = self.time_at(phase, state.ph);
        }
        state.time_in_phase += dt;
        state.ph = match phase {
            PhPhase::Fatigue => self.fatigue_ph(state.time_in_phase).min(state.ph),
            PhPhase::Recovery => self
                .recovery_ph(state.time_in_phase)
                .max(state.ph)
                .min(self.constants.resting_ph),
        };
    }

    fn factor(&self, state: &PhState) -> f64 {
        self.normalized_force(state.ph)
    }
}
