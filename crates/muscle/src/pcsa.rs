//! Physiological cross-sectional area and the radius muscles are drawn with (paper §3: PCSA from
//! the peak isometric force at 25 N/cm², Friedrich & Brand 1990; the generalized cylinders'
//! radii from the muscle's length and PCSA).

use sinew_core::model::Muscle;

/// Specific tension used for PCSA (N/m²): 25 N/cm² (Friedrich & Brand 1990).
pub const SPECIFIC_TENSION: f64 = 25.0e4;

/// PCSA (m²) = F0 / 25 N·cm⁻², scaled by a strength factor (edits scale F0, hence PCSA).
pub fn pcsa(muscle: &Muscle, strength_factor: f64) -> f64 {
    muscle.pcsa() * strength_factor
}

/// The radius (m) of a circular belly of area `pcsa`: √(PCSA/π).
pub fn belly_radius(pcsa: f64) -> f64 {
    if pcsa > 0.0 {
        (pcsa / std::f64::consts::PI).sqrt()
    } else {
        0.0
    }
}

/// Rendering radius (m) of a cylinder drawn along `drawn_length` (m): the fibre volume
/// PCSA·l^m_o spread over the drawn length, r = √(PCSA l^m_o / (π L)), so a muscle drawn longer
/// is thinner and one drawn at its optimal fibre length has the belly radius. Zero for a removed
/// muscle or a non-positive length.
pub fn rendering_radius(pcsa: f64, optimal_fiber_length: f64, drawn_length: f64) -> f64 {
    if pcsa > 0.0 && optimal_fiber_length > 0.0 && drawn_length > 0.0 && drawn_length.is_finite() {
        (pcsa * optimal_fiber_length / (std::f64::consts::PI * drawn_length)).sqrt()
    } else {
        0.0
    }
}
