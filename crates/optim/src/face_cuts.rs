//! Face cuts: linear-in-torque lower bounds on a sample's torque excess, for the spacetime SQP.
//!
//! At a sample the muscles can produce the torques C = {R f : f^min ≤ f ≤ f^max} (a polytope),
//! and the feasibility QP's τ_ext = τ − R f* has |τ_ext| ≥ dist(τ, C). For any unit direction n,
//! the support function h_C(n) = max_{f} nᵀR f = Σ_m max(a_m f^max_m, a_m f^min_m), with
//! a = Rᵀn, gives the cut
//!
//! `c_n(x) = nᵀτ(x) − h_C(n; x) ≤ dist(τ(x), C) ≤ |τ_ext(x)| ≤ √Kᵢ(x)`,
//!
//! valid at every motion x, and equal to |τ_ext| at a motion where n is τ_ext's direction (the
//! QP's nearest point then maximizes nᵀ(·) over C). So `c_n ≤ √(K bound)` is implied by the
//! constraint Kᵢ ≤ bound: adding it changes no feasible set. What it changes is what the SQP's
//! linearization sees. √K = dist(τ, C) bends sharply where τ passes a corner of C (its curvature
//! is 1/dist, ~1 (N·m)⁻¹ at the bound, while a step moves τ by tens of N·m), so a step that the
//! linearized √K allows can end a hundred times over ε at a sample that was inside; each cut is
//! one face of C, linear in τ, and as smooth in x as τ, R and the force limits. The spacetime
//! SQP keeps the faces it meets (the directions of τ_ext at samples over the bound, at trial
//! points too) and poses each as one more row.

use crate::feasibility::SampleBase;

/// The cut `nᵀτ − h_C(n)` (N·m) for the QP rows' torques `tau_rows`, moment arms `arms`
/// (`arms[row][k]` of muscle `muscles_of_dof[row][k]`) and force limits `min`, `max` (N).
/// `a` is scratch for Rᵀn, one entry per muscle.
pub fn cut_value(
    muscles_of_dof: &[Vec<usize>],
    normal: &[f64],
    tau_rows: &[f64],
    arms: &[Vec<f64>],
    min: &[f64],
    max: &[f64],
    a: &mut Vec<f64>,
) -> f64 {
    normal_on_muscles(muscles_of_dof, normal, arms, min.len(), a);
    let mut c = torque_part(normal, tau_rows);
    for (m, &am) in a.iter().enumerate() {
        c -= support_term(am, min[m], max[m]);
    }
    c
}

/// The terms of the support function h_C(n) = Σ_m t_m of [`cut_value`] for the moment arms
/// `arms` and force limits `min`, `max`, into `terms` (one per muscle, in muscle order): with
/// them, [`cut_value_from_terms`] gives the cut for any torques at those arms and limits
/// without forming Rᵀn again. `a` is scratch for Rᵀn.
pub fn support_terms(
    muscles_of_dof: &[Vec<usize>],
    normal: &[f64],
    arms: &[Vec<f64>],
    min: &[f64],
    max: &[f64],
    a: &mut Vec<f64>,
    terms: &mut [f64],
) {
    normal_on_muscles(muscles_of_dof, normal, arms, min.len(), a);
    for (m, (t, &am)) in terms.iter_mut().zip(a.iter()).enumerate() {
        *t = support_term(am, min[m], max[m]);
    }
}

/// [`cut_value`] from the support terms of [`support_terms`]: the same operations in the same
/// order, so the same value to the last bit (tested).
pub fn cut_value_from_terms(normal: &[f64], tau_rows: &[f64], terms: &[f64]) -> f64 {
    let mut c = torque_part(normal, tau_rows);
    for t in terms {
        c -= t;
    }
    c
}

/// a = Rᵀn, one entry per muscle (`n_muscles`).
fn normal_on_muscles(
    muscles_of_dof: &[Vec<usize>],
    normal: &[f64],
    arms: &[Vec<f64>],
    n_muscles: usize,
    a: &mut Vec<f64>,
) {
    a.clear();
    a.resize(n_muscles, 0.0);
    for (row, muscles) in muscles_of_dof.iter().enumerate() {
        let n = normal[row];
        for (k, &m) in muscles.iter().enumerate() {
            a[m] += n * arms[row][k];
        }
    }
}

/// nᵀτ over the torque rows.
fn torque_part(normal: &[f64], tau_rows: &[f64]) -> f64 {
    debug_assert_eq!(normal.len(), tau_rows.len(), "one normal entry per torque row");
    normal.iter().zip(tau_rows).fold(0.0, |c, (n, t)| c + n * t)
}

/// A muscle's term of h_C(n): its force limit on the side its coefficient (Rᵀn)_m favours.
fn support_term(am: f64, min: f64, max: f64) -> f64 {
    if am > 0.0 { am * max } else { am * min }
}

/// The faces kept per sample, in the order they were added (rows stay where they are, so a
/// solver's multipliers keep their meaning from one iteration to the next).
#[derive(Clone, Debug, Default)]
pub struct FaceCuts {
    /// Per sample, the unit normals of its faces.
    pub normals: Vec<Vec<Vec<f64>>>,
    /// Every face as (sample, index into `normals[sample]`), in the order added.
    pub order: Vec<(usize, usize)>,
    /// Faces met but not yet posed, as (sample, normal).
    pending: Vec<(usize, Vec<f64>)>,
}

/// Faces kept per sample at most.
pub const MAX_FACES_PER_SAMPLE: usize = 6;
/// Two faces whose normals' cosine exceeds this count as the same.
const SAME_FACE_COSINE: f64 = 0.98;

impl FaceCuts {
    /// No faces, for `n_samples` samples.
    pub fn new(n_samples: usize) -> Self {
        Self {
            normals: vec![Vec::new(); n_samples],
            order: Vec::new(),
            pending: Vec::new(),
        }
    }

    /// Notes the face of each sample of an evaluation whose |τ_ext| is at least `threshold`
    /// (N·m): the direction of its τ_ext. Returns how many new faces were noted.
    pub fn note(&mut self, bases: &[SampleBase], threshold: f64) -> usize {
        let mut added = 0;
        for (i, base) in bases.iter().enumerate().take(self.normals.len()) {
            let t = base.tau_ext_rows();
            let norm = t.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !(norm >= threshold && norm.is_finite()) {
                continue;
            }
            let n: Vec<f64> = t.iter().map(|v| v / norm).collect();
            let known = self.normals[i]
                .iter()
                .chain(self.pending.iter().filter(|(s, _)| *s == i).map(|(_, n)| n))
                .any(|m| m.iter().zip(&n).map(|(a, b)| a * b).sum::<f64>() > SAME_FACE_COSINE);
            let room = self.normals[i].len() + self.pending.iter().filter(|(s, _)| *s == i).count();
            if !known && room < MAX_FACES_PER_SAMPLE {
                self.pending.push((i, n));
                added += 1;
            }
        }
        added
    }

    /// Whether faces were noted that are not posed yet.
    pub fn has_pending(&self) -> bool {
        !self.pending.is_empty()
    }

    /// Poses the noted faces (appended after the others).
    pub fn activate(&mut self) {
        for (i, n) in self.pending.drain(..) {
            self.order.push((i, self.normals[i].len()));
            self.normals[i].push(n);
        }
    }

    /// How many faces are posed.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// Whether none is.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::Rng;

    #[test]
    fn the_cut_from_support_terms_is_bitwise_the_cut() {
        let mut rng = Rng(0x00c0_ffee_1234);
        let (rows, muscles) = (7, 12);
        // Each row crossed by a random subset of the muscles.
        let pattern: Vec<Vec<usize>> = (0..rows)
            .map(|_| (0..muscles).filter(|_| rng.unit() < 0.5).collect())
            .collect();
        let arms: Vec<Vec<f64>> = pattern
            .iter()
            .map(|ms| ms.iter().map(|_| 0.05 * rng.symmetric()).collect())
            .collect();
        let min: Vec<f64> = (0..muscles).map(|_| 30.0 * rng.unit()).collect();
        let max: Vec<f64> = min.iter().map(|lo| lo + 1500.0 * rng.unit()).collect();
        let (mut a, mut terms) = (Vec::new(), vec![0.0; muscles]);
        for _ in 0..20 {
            let normal: Vec<f64> = (0..rows).map(|_| rng.symmetric()).collect();
            support_terms(&pattern, &normal, &arms, &min, &max, &mut a, &mut terms);
            for _ in 0..5 {
                let tau: Vec<f64> = (0..rows).map(|_| 100.0 * rng.symmetric()).collect();
                let want = cut_value(&pattern, &normal, &tau, &arms, &min, &max, &mut a);
                let got = cut_value_from_terms(&normal, &tau, &terms);
                assert_eq!(got.to_bits(), want.to_bits(), "{got} vs {want}");
            }
        }
    }
}
