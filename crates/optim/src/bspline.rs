//! Clamped uniform cubic B-splines over normalized time u ∈ [0, 1] (DESIGN §3, paper eq 22):
//! `θ(u) = Σⱼ cⱼ Bⱼ(u)` with `m` control points and knots `0,0,0,0, 1/(m−3), …, 1,1,1,1`. The
//! clamped ends make θ(0) = c₀ and θ(1) = c_{m−1}. Each u touches only 4 control points (local
//! support), which keeps the gradients of the feasibility problem block-sparse.

/// Basis values and derivatives at one u: the 4 non-zero functions `B_{first..first+4}`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BasisAt {
    /// Index of the first control point with a non-zero basis function.
    pub first: usize,
    /// `B(u)` of the four.
    pub value: [f64; 4],
    /// `dB/du`.
    pub d1: [f64; 4],
    /// `d²B/du²`.
    pub d2: [f64; 4],
}

/// A clamped uniform cubic B-spline basis with `m ≥ 4` control points.
#[derive(Clone, Debug, PartialEq)]
pub struct CubicBasis {
    m: usize,
    knots: Vec<f64>,
}

impl CubicBasis {
    /// The basis with `m` control points (at least 4).
    pub fn new(m: usize) -> Result<Self, String> {
        if m < 4 {
            return Err(format!("a cubic B-spline needs at least 4 control points, got {m}"));
        }
        let spans = m - 3;
        let mut knots = vec![0.0; 4];
        for k in 1..spans {
            knots.push(k as f64 / spans as f64);
        }
        knots.extend([1.0; 4]);
        Ok(Self { m, knots })
    }

    /// Number of knot spans (polynomial pieces), m − 3.
    pub fn spans(&self) -> usize {
        self.m - 3
    }

    /// The smallest uniform sample count `n ≥ at_least` (and ≥ 2) whose samples `u = i/(n−1)`
    /// include every inner knot: n − 1 a multiple of the span count. θ̈ of a cubic B-spline is
    /// piecewise linear in u with its kinks at the knots, and joint torques are affine in θ̈ at
    /// a given θ, θ̇; so the torques, the ZMP and K tend to peak at knots, and samples that miss
    /// a knot can call a motion feasible whose K rises far above ε between them.
    pub fn knot_aligned_samples(&self, at_least: usize) -> usize {
        let spans = self.spans();
        let intervals = at_least.max(2) - 1;
        intervals.div_ceil(spans) * spans + 1
    }

    /// Number of control points.
    pub fn len(&self) -> usize {
        self.m
    }

    /// Always false (a basis has at least 4 functions).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The Greville abscissa of control point j (where it "sits" in u): a spline whose control
    /// points are a linear function of these is that linear function.
    pub fn greville(&self, j: usize) -> f64 {
        (self.knots[j + 1] + self.knots[j + 2] + self.knots[j + 3]) / 3.0
    }

    /// Basis functions and their first two derivatives at `u` (clamped into [0, 1]).
    pub fn evaluate(&self, u: f64) -> BasisAt {
        let u = if u.is_nan() { 0.0 } else { u.clamp(0.0, 1.0) };
        let spans = self.m - 3;
        // Span index s: u in [knots[s+3], knots[s+4]).
        let s = ((u * spans as f64).floor() as usize).min(spans - 1);
        let i = s + 3; // knot index with knots[i] <= u < knots[i+1]
        let t = &self.knots;
        // Cox–de Boor recursion with the knot differences kept for the derivatives (the
        // algorithm of Piegl & Tiller, The NURBS Book, A2.2–A2.3).
        let mut left = [0.0; 4];
        let mut right = [0.0; 4];
        let mut ndu = [[0.0f64; 4]; 4];
        ndu[0][0] = 1.0;
        for j in 1..=3 {
            left[j] = u - t[i + 1 - j];
            right[j] = t[i + j] - u;
            let mut saved = 0.0;
            for r in 0..j {
                ndu[j][r] = right[r + 1] + left[j - r];
                let temp = if ndu[j][r] != 0.0 {
                    ndu[r][j - 1] / ndu[j][r]
                } else {
                    0.0
                };
                ndu[r][j] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            ndu[j][j] = saved;
        }
        let mut value = [0.0; 4];
        for (r, v) in value.iter_mut().enumerate() {
            *v = ndu[r][3];
        }
        // Derivatives up to order 2.
        let mut ders = [[0.0f64; 4]; 3];
        ders[0] = value;
        for r in 0..=3usize {
            let (mut s1, mut s2) = (0usize, 1usize);
            let mut a = [[0.0f64; 4]; 2];
            a[0][0] = 1.0;
            for k in 1..=2usize {
                let mut d = 0.0;
                let rk = r as isize - k as isize;
                let pk = 3 - k;
                if r >= k {
                    let rk = rk as usize;
                    a[s2][0] = a[s1][0] / ndu[pk + 1][rk];
                    d = a[s2][0] * ndu[rk][pk];
                }
                let j1 = if rk >= -1 { 1 } else { (-rk) as usize };
                let j2 = if r as isize - 1 <= pk as isize { k - 1 } else { 3 - r };
                for j in j1..=j2 {
                    let idx = (rk + j as isize) as usize;
                    a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][idx];
                    d += a[s2][j] * ndu[idx][pk];
                }
                if r <= pk {
                    a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
                    d += a[s2][k] * ndu[r][pk];
                }
                ders[k][r] = d;
                std::mem::swap(&mut s1, &mut s2);
            }
        }
        ders[1].iter_mut().for_each(|v| *v *= 3.0);
        ders[2].iter_mut().for_each(|v| *v *= 6.0);
        BasisAt {
            first: i - 3,
            value: ders[0],
            d1: ders[1],
            d2: ders[2],
        }
    }
}

impl BasisAt {
    /// `(θ, dθ/du, d²θ/du²)` of the spline with control points `c`.
    #[inline]
    pub fn apply(&self, c: &[f64]) -> (f64, f64, f64) {
        let mut out = (0.0, 0.0, 0.0);
        for k in 0..4 {
            let cj = c[self.first + k];
            out.0 += self.value[k] * cj;
            out.1 += self.d1[k] * cj;
            out.2 += self.d2[k] * cj;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn knot_aligned_sample_counts_put_a_sample_on_every_knot() {
        for m in 4..12 {
            let b = CubicBasis::new(m).unwrap();
            for want in 0..80 {
                let n = b.knot_aligned_samples(want);
                assert!(n >= want.max(2) && n < want.max(2) + b.spans(), "m {m}: {want} → {n}");
                let hit = |knot: f64| (0..n).any(|i| ((i as f64 / (n - 1) as f64) - knot).abs() < 1e-12);
                assert!(
                    b.knots[4..4 + b.spans() - 1].iter().all(|&k| hit(k)),
                    "m {m}: {want} → {n}"
                );
            }
        }
        let b = CubicBasis::new(6).unwrap();
        assert_eq!((b.knot_aligned_samples(19), b.knot_aligned_samples(20)), (19, 22));
    }

    #[test]
    fn partition_of_unity_and_clamped_ends() {
        for m in [4, 5, 6, 9] {
            let b = CubicBasis::new(m).unwrap();
            for i in 0..=100 {
                let at = b.evaluate(i as f64 / 100.0);
                let sum: f64 = at.value.iter().sum();
                assert!((sum - 1.0).abs() < 1e-14, "m {m} u {i}");
                assert!(at.d1.iter().sum::<f64>().abs() < 1e-11);
                assert!(at.d2.iter().sum::<f64>().abs() < 1e-9);
                assert!(at.value.iter().all(|v| *v >= -1e-15));
            }
            let c: Vec<f64> = (0..m).map(|j| (j as f64 * 1.3).sin()).collect();
            assert!((b.evaluate(0.0).apply(&c).0 - c[0]).abs() < 1e-15);
            assert!((b.evaluate(1.0).apply(&c).0 - c[m - 1]).abs() < 1e-15);
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let b = CubicBasis::new(7).unwrap();
        let c = [0.3, -0.2, 0.9, 1.4, -0.5, 0.2, 0.7];
        let h = 1e-6;
        for i in 1..200 {
            let u = i as f64 / 200.0 + 0.001;
            if u + h > 1.0 {
                continue;
            }
            let (_, d1, d2) = b.evaluate(u).apply(&c);
            let (fp, dp, _) = b.evaluate(u + h).apply(&c);
            let (fm, dm, _) = b.evaluate(u - h).apply(&c);
            assert!((d1 - (fp - fm) / (2.0 * h)).abs() < 1e-6, "d1 at {u}");
            assert!((d2 - (dp - dm) / (2.0 * h)).abs() < 1e-4, "d2 at {u}");
        }
    }

    #[test]
    fn greville_abscissae_reproduce_lines() {
        let b = CubicBasis::new(6).unwrap();
        let c: Vec<f64> = (0..6).map(|j| 2.0 - 3.0 * b.greville(j)).collect();
        for i in 0..=50 {
            let u = i as f64 / 50.0;
            let (v, d1, d2) = b.evaluate(u).apply(&c);
            assert!((v - (2.0 - 3.0 * u)).abs() < 1e-13);
            assert!((d1 + 3.0).abs() < 1e-11);
            assert!(d2.abs() < 1e-9);
        }
    }

    #[test]
    fn too_few_points_is_an_error() {
        assert!(CubicBasis::new(3).is_err());
    }
}
