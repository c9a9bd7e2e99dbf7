//! A motion as the paper parameterizes it (eq 25, DESIGN §3): per degree of freedom a clamped
//! uniform cubic B-spline over normalized time u = t/t_f, plus the end time t_f. So
//! `q = Σ cⱼBⱼ(u)`, `q̇ = q′(u)/t_f`, `q̈ = q″(u)/t_f²`. Keyframes (postures at given u) are
//! interpolated by the smoothest spline: per DOF, `min ∫₀¹ q″(u)² du` subject to passing through
//! every keyframe (a small `∫ q′²` term picks the constant when a DOF has one keyframe).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::at_rest::AtRest;
use crate::bspline::CubicBasis;

/// A posture at a normalized time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Keyframe {
    /// Normalized time in [0, 1].
    pub u: f64,
    /// Value of every degree of freedom of the motion, in the motion's DOF order.
    pub pose: Vec<f64>,
}

/// The spline motion: `control[d * m + j]` is control point j of DOF d.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplineMotion {
    /// Control points per DOF.
    pub control_points: usize,
    /// Number of degrees of freedom.
    pub dofs: usize,
    /// Control points, DOF-major.
    pub control: Vec<f64>,
    /// End time (s).
    pub t_f: f64,
}

/// Weight of the ∫q′² term that makes single-keyframe fits constant.
const SLOPE_REGULARIZATION: f64 = 1e-3;

/// `∫₀¹ Bᵢ⁽ᵏ⁾ Bⱼ⁽ᵏ⁾ du` for k = 1 and 2, by 3-point Gauss quadrature per span (exact: the
/// integrands are polynomials of degree ≤ 4 on each span).
fn gram_matrices(basis: &CubicBasis) -> (DMatrix<f64>, DMatrix<f64>) {
    let m = basis.len();
    let spans = m - 3;
    let mut g1 = DMatrix::zeros(m, m);
    let mut g2 = DMatrix::zeros(m, m);
    let nodes = [-(0.6f64).sqrt(), 0.0, (0.6f64).sqrt()];
    let weights = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
    let h = 1.0 / spans as f64;
    for s in 0..spans {
        for (x, w) in nodes.iter().zip(weights) {
            let u = (s as f64 + 0.5 + 0.5 * x) * h;
            let at = basis.evaluate(u);
            for a in 0..4 {
                for b in 0..4 {
                    let (i, j) = (at.first + a, at.first + b);
                    g1[(i, j)] += 0.5 * h * w * at.d1[a] * at.d1[b];
                    g2[(i, j)] += 0.5 * h * w * at.d2[a] * at.d2[b];
                }
            }
        }
    }
    (g1, g2)
}

impl SplineMotion {
    /// A motion holding `pose` still for `t_f` seconds.
    pub fn constant(pose: &[f64], control_points: usize, t_f: f64) -> Result<Self, String> {
        CubicBasis::new(control_points)?;
        let mut control = Vec::with_capacity(pose.len() * control_points);
        for &v in pose {
            control.extend(std::iter::repeat_n(v, control_points));
        }
        Ok(Self {
            control_points,
            dofs: pose.len(),
            control,
            t_f,
        })
    }

    /// The smoothest spline through `keyframes` (see the module doc). Needs at least one
    /// keyframe, no more keyframes than control points, distinct u in [0, 1], poses of equal
    /// length and finite values, and a positive t_f.
    pub fn from_keyframes(keyframes: &[Keyframe], control_points: usize, t_f: f64) -> Result<Self, String> {
        Self::from_keyframes_at_rest(keyframes, control_points, t_f, AtRest::default())
    }

    /// [`Self::from_keyframes`] with the rest conditions `rest` as further equalities of the fit
    /// (c₁ = c₀ and/or c_{m−2} = c_{m−1} per DOF): the smoothest spline through the keyframes
    /// that starts and/or ends at rest. Keyframes plus rest conditions may not outnumber the
    /// control points.
    pub fn from_keyframes_at_rest(
        keyframes: &[Keyframe],
        control_points: usize,
        t_f: f64,
        rest: AtRest,
    ) -> Result<Self, String> {
        let basis = CubicBasis::new(control_points)?;
        let m = control_points;
        if keyframes.is_empty() {
            return Err("a motion needs at least one keyframe".into());
        }
        if keyframes.len() > m {
            return Err(format!(
                "{} keyframes but only {m} control points per DOF: raise the control points",
                keyframes.len()
            ));
        }
        if !(t_f.is_finite() && t_f > 0.0) {
            return Err(format!("t_f must be a positive number of seconds, got {t_f}"));
        }
        let dofs = keyframes[0].pose.len();
        for (k, kf) in keyframes.iter().enumerate() {
            if kf.pose.len() != dofs {
                return Err(format!(
                    "keyframe {k} has {} values, keyframe 0 has {dofs}",
                    kf.pose.len()
                ));
            }
            if !(0.0..=1.0).contains(&kf.u) {
                return Err(format!("keyframe {k}: u = {} is outside [0, 1]", kf.u));
            }
            if kf.pose.iter().any(|v| !v.is_finite()) {
                return Err(format!("keyframe {k} has a non-finite value"));
            }
            if keyframes[..k].iter().any(|o| (o.u - kf.u).abs() < 1e-9) {
                return Err(format!("two keyframes at u = {}", kf.u));
            }
        }
        let pairs = rest.pairs(m);
        rest.check_room(keyframes.len(), m)?;
        let (g1, g2) = gram_matrices(&basis);
        let n_k = keyframes.len();
        let n_c = n_k + pairs.len();
        // KKT system [2(G2 + εG1) Aᵀ; A 0] [c; λ] = [0; y], A the basis rows at the keyframes
        // and the rest rows cᵢ − cⱼ = 0.
        let mut kkt = DMatrix::zeros(m + n_c, m + n_c);
        kkt.view_mut((0, 0), (m, m))
            .copy_from(&((&g2 + &g1 * SLOPE_REGULARIZATION) * 2.0));
        for (k, kf) in keyframes.iter().enumerate() {
            let at = basis.evaluate(kf.u);
            for a in 0..4 {
                kkt[(m + k, at.first + a)] = at.value[a];
                kkt[(at.first + a, m + k)] = at.value[a];
            }
        }
        for (r, &(i, j)) in pairs.iter().enumerate() {
            let row = m + n_k + r;
            for (col, v) in [(i, 1.0), (j, -1.0)] {
                kkt[(row, col)] = v;
                kkt[(col, row)] = v;
            }
        }
        let lu = kkt.lu();
        let mut control = vec![0.0; dofs * m];
        for d in 0..dofs {
            let mut rhs = DVector::zeros(m + n_c);
            for (k, kf) in keyframes.iter().enumerate() {
                rhs[m + k] = kf.pose[d];
            }
            let sol = lu.solve(&rhs).ok_or("the keyframe fit is singular")?;
            control[d * m..(d + 1) * m].copy_from_slice(&sol.as_slice()[..m]);
        }
        let mut motion = Self {
            control_points: m,
            dofs,
            control,
            t_f,
        };
        // The tied pairs equal bit for bit (the solve leaves them a rounding apart).
        rest.apply(&mut motion);
        Ok(motion)
    }

    /// The basis of this motion.
    pub fn basis(&self) -> CubicBasis {
        CubicBasis::new(self.control_points).expect("a SplineMotion always has ≥ 4 control points")
    }

    /// q, q̇, q̈ of every DOF at normalized time u (written into the three slices).
    pub fn evaluate(&self, basis: &CubicBasis, u: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let at = basis.evaluate(u);
        let m = self.control_points;
        let (inv, inv2) = (1.0 / self.t_f, 1.0 / (self.t_f * self.t_f));
        for d in 0..self.dofs {
            let (v, d1, d2) = at.apply(&self.control[d * m..(d + 1) * m]);
            q[d] = v;
            qd[d] = d1 * inv;
            qdd[d] = d2 * inv2;
        }
    }

    /// The optimization vector x = (control points, t_f) (paper eq 25).
    pub fn to_vector(&self) -> Vec<f64> {
        let mut x = self.control.clone();
        x.push(self.t_f);
        x
    }

    /// Sets the motion from an optimization vector.
    pub fn set_from_vector(&mut self, x: &[f64]) {
        let n = self.control.len();
        self.control.copy_from_slice(&x[..n]);
        self.t_f = x[n];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_passes_through_keyframes() {
        let kfs = vec![
            Keyframe {
                u: 0.0,
                pose: vec![0.0, 1.0],
            },
            Keyframe {
                u: 0.4,
                pose: vec![0.5, -0.2],
            },
            Keyframe {
                u: 1.0,
                pose: vec![-0.3, 0.7],
            },
        ];
        let motion = SplineMotion::from_keyframes(&kfs, 6, 1.0).unwrap();
        let basis = motion.basis();
        let (mut q, mut qd, mut qdd) = (vec![0.0; 2], vec![0.0; 2], vec![0.0; 2]);
        for kf in &kfs {
            motion.evaluate(&basis, kf.u, &mut q, &mut qd, &mut qdd);
            for (d, (v, want)) in q.iter().zip(&kf.pose).enumerate() {
                assert!((v - want).abs() < 1e-10, "u {} dof {d}", kf.u);
            }
        }
    }

    #[test]
    fn two_keyframes_give_a_straight_line_and_time_scaling_is_right() {
        let kfs = vec![
            Keyframe {
                u: 0.0,
                pose: vec![0.2],
            },
            Keyframe {
                u: 1.0,
                pose: vec![1.2],
            },
        ];
        let motion = SplineMotion::from_keyframes(&kfs, 6, 0.5).unwrap();
        let basis = motion.basis();
        let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
        for i in 0..=20 {
            let u = i as f64 / 20.0;
            motion.evaluate(&basis, u, &mut q, &mut qd, &mut qdd);
            assert!((q[0] - (0.2 + u)).abs() < 1e-6, "q at {u}: {}", q[0]);
            // dq/dt = (dq/du) / t_f = 1 / 0.5.
            assert!((qd[0] - 2.0).abs() < 1e-5, "q̇ at {u}: {}", qd[0]);
            assert!(qdd[0].abs() < 1e-3);
        }
        let x = motion.to_vector();
        assert_eq!(x.len(), 7);
        assert_eq!(x[6], 0.5);
    }

    #[test]
    fn a_fit_at_rest_passes_through_the_keyframes_with_zero_end_velocities() {
        let kfs = vec![
            Keyframe {
                u: 0.0,
                pose: vec![0.0, 1.0],
            },
            Keyframe {
                u: 1.0,
                pose: vec![1.5, -0.5],
            },
        ];
        let rest = AtRest { start: true, end: true };
        let motion = SplineMotion::from_keyframes_at_rest(&kfs, 6, 0.8, rest).unwrap();
        assert!(rest.holds(&motion, 1e-9));
        let basis = motion.basis();
        let (mut q, mut qd, mut qdd) = (vec![0.0; 2], vec![0.0; 2], vec![0.0; 2]);
        for kf in &kfs {
            motion.evaluate(&basis, kf.u, &mut q, &mut qd, &mut qdd);
            for d in 0..2 {
                assert!((q[d] - kf.pose[d]).abs() < 1e-10, "u {} dof {d}", kf.u);
                assert!(qd[d].abs() < 1e-9, "velocity at u {}: {}", kf.u, qd[d]);
            }
        }
        // Monotone in between (the smoothest such spline is an S-curve, not a wiggle), and the
        // same as the free fit's straight line at the middle.
        let mut last = f64::NEG_INFINITY;
        for i in 0..=20 {
            motion.evaluate(&basis, i as f64 / 20.0, &mut q, &mut qd, &mut qdd);
            assert!(q[0] >= last - 1e-12, "not monotone at step {i}");
            last = q[0];
        }
        motion.evaluate(&basis, 0.5, &mut q, &mut qd, &mut qdd);
        assert!((q[0] - 0.75).abs() < 1e-9, "middle {}", q[0]);
        // Too many conditions for the control points.
        let three: Vec<Keyframe> = (0..3)
            .map(|i| Keyframe {
                u: i as f64 / 2.0,
                pose: vec![0.0],
            })
            .collect();
        assert!(SplineMotion::from_keyframes_at_rest(&three, 4, 1.0, rest).is_err());
        assert!(SplineMotion::from_keyframes_at_rest(&three, 5, 1.0, rest).is_ok());
    }

    #[test]
    fn bad_keyframes_are_errors() {
        let k = |u: f64, v: f64| Keyframe { u, pose: vec![v] };
        assert!(SplineMotion::from_keyframes(&[], 6, 1.0).is_err());
        assert!(SplineMotion::from_keyframes(&[k(0.0, 0.0), k(0.0, 1.0)], 6, 1.0).is_err());
        assert!(SplineMotion::from_keyframes(&[k(1.5, 0.0)], 6, 1.0).is_err());
        assert!(SplineMotion::from_keyframes(&[k(0.0, f64::NAN)], 6, 1.0).is_err());
        assert!(SplineMotion::from_keyframes(&[k(0.0, 0.0)], 6, -1.0).is_err());
        let many: Vec<Keyframe> = (0..7).map(|i| k(i as f64 / 6.0, 0.0)).collect();
        assert!(SplineMotion::from_keyframes(&many, 6, 1.0).is_err());
        // One keyframe: a constant.
        let m = SplineMotion::from_keyframes(&[k(0.3, 0.7)], 6, 1.0).unwrap();
        assert!(m.control.iter().all(|c| (c - 0.7).abs() < 1e-6), "{:?}", m.control);
    }
}
