//! Muscle fatigue (paper §6): a per-muscle state advanced by the muscle's activation history,
//! whose output factor multiplies f^ce (eq 21: `f^ce = f^ce(l, v, a) · f^N`).
//!
//! Two models: the paper's intracellular-pH model ([`ph::PhFatigue`], eqs 17–21, with a default
//! constant set chosen to match documented physiology — Giat et al.'s fitted values are not
//! available) and Xia & Frey-Law's three-compartment model with rest recovery
//! ([`three_compartment::ThreeCompartment`], published constants). The factor feeds
//! [`crate::limits::ForceLimits::fatigue`] or the `fatigue` argument of
//! [`crate::musculotendon::Musculotendon::equilibrium`].

pub mod ph;
pub mod three_compartment;

pub use ph::{PhConstants, PhFatigue, PhPhase, PhState};
pub use three_compartment::{ThreeCompartment, ThreeCompartmentConstants, ThreeCompartmentState};

/// A fatigue model: the state of one muscle, advanced over `dt` seconds at a constant activation.
pub trait FatigueModel {
    /// One muscle's state.
    type State: Clone + std::fmt::Debug;

    /// The state of a rested muscle.
    fn rested(&self) -> Self::State;

    /// Advances `state` by `dt` seconds (≥ 0) at `activation` ∈ [0, 1] (values outside are
    /// clamped, a NaN counts as 0; a non-positive or NaN `dt` does nothing).
    fn advance(&self, state: &mut Self::State, activation: f64, dt: f64);

    /// The factor f^N ∈ [0, 1] multiplying f^ce.
    fn factor(&self, state: &Self::State) -> f64;
}

/// The fatigue states of every muscle of a model under one fatigue model.
#[derive(Clone, Debug)]
pub struct MuscleFatigue<M: FatigueModel> {
    /// The model.
    pub model: M,
    /// One state per muscle.
    pub states: Vec<M::State>,
}

impl<M: FatigueModel> MuscleFatigue<M> {
    /// `n_muscles` rested muscles.
    pub fn new(model: M, n_muscles: usize) -> Self {
        let states = vec![model.rested(); n_muscles];
        Self { model, states }
    }

    /// Advances every muscle by `dt` at its activation (`activations` pairs with the muscles;
    /// extra values are ignored, missing muscles rest at activation 0). Allocates nothing.
    pub fn advance(&mut self, activations: &[f64], dt: f64) {
        for (m, s) in self.states.iter_mut().enumerate() {
            let a = activations.get(m).copied().unwrap_or(0.0);
            self.model.advance(s, a, dt);
        }
    }

    /// Writes each muscle's factor into `out` (as many as both have).
    pub fn write_factors(&self, out: &mut [f64]) {
        for (o, s) in out.iter_mut().zip(&self.states) {
            *o = self.model.factor(s);
        }
    }
}

/// Clamps an activation into [0, 1]; NaN is 0.
#[inline]
pub(crate) fn clamp_activation(a: f64) -> f64 {
    if a.is_nan() { 0.0 } else { a.clamp(0.0, 1.0) }
}
