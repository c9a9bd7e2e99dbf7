//! Muscle edits: per-muscle strength factors applied to F0 in every force computation
//! (training or weakness scales F0; removal — injury, paralysis, the paper's removed vasti and
//! gluteus medius, §9.2–9.3 — sets the factor to 0). The core `Model` is not changed.
//!
//! The fibre length at equilibrium does not depend on F0 (eq 6 divides by it), so a factor only
//! scales the forces: a removed muscle has exactly zero f^ce, f^pe, f^t, f^min and f^max, and
//! finite fibre lengths, so nothing downstream sees a NaN.

use sinew_core::Model;

/// Strength factors, one per model muscle (1 = as in the model, 0 = removed).
#[derive(Clone, Debug, PartialEq)]
pub struct MuscleEdits {
    factors: Vec<f64>,
}

/// An edit that names something the model lacks, or a bad factor.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct EditError(pub String);

impl MuscleEdits {
    /// No edits for a model with `n_muscles` muscles.
    pub fn new(n_muscles: usize) -> Self {
        Self {
            factors: vec![1.0; n_muscles],
        }
    }

    /// No edits for `model`.
    pub fn for_model(model: &Model) -> Self {
        Self::new(model.muscles.len())
    }

    fn check(factor: f64) -> Result<(), EditError> {
        if factor.is_finite() && factor >= 0.0 {
            Ok(())
        } else {
            Err(EditError(format!(
                "strength factor {factor} must be a finite number ≥ 0"
            )))
        }
    }

    /// Multiplies muscle `m`'s F0 by `factor` (cumulative).
    pub fn scale(&mut self, m: usize, factor: f64) -> Result<(), EditError> {
        Self::check(factor)?;
        let n = self.factors.len();
        let f = self
            .factors
            .get_mut(m)
            .ok_or_else(|| EditError(format!("muscle index {m} is out of range (model has {n} muscles)")))?;
        *f *= factor;
        Ok(())
    }

    /// Multiplies the named muscle's F0 by `factor`.
    pub fn scale_muscle(&mut self, model: &Model, name: &str, factor: f64) -> Result<(), EditError> {
        let m = model
            .muscle_index(name)
            .ok_or_else(|| EditError(format!("the model has no muscle '{name}'")))?;
        self.scale(m, factor)
    }

    /// Multiplies F0 of every muscle of the named group (`model.groups`) by `factor`.
    pub fn scale_group(&mut self, model: &Model, group: &str, factor: f64) -> Result<(), EditError> {
        Self::check(factor)?;
        let g = model
            .group(group)
            .ok_or_else(|| EditError(format!("the model has no muscle group '{group}'")))?;
        for &m in &g.muscles {
            self.scale(m, factor)?;
        }
        Ok(())
    }

    /// Removes the named muscle (factor 0).
    pub fn remove_muscle(&mut self, model: &Model, name: &str) -> Result<(), EditError> {
        self.scale_muscle(model, name, 0.0)
    }

    /// Removes every muscle of the named group.
    pub fn remove_group(&mut self, model: &Model, group: &str) -> Result<(), EditError> {
        self.scale_group(model, group, 0.0)
    }

    /// Muscle `m`'s factor (1 for an index out of range).
    #[inline]
    pub fn factor(&self, m: usize) -> f64 {
        self.factors.get(m).copied().unwrap_or(1.0)
    }

    /// Whether muscle `m` is removed.
    pub fn is_removed(&self, m: usize) -> bool {
        self.factor(m) == 0.0
    }

    /// All factors.
    pub fn factors(&self) -> &[f64] {
        &self.factors
    }
}
