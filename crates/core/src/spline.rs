//! The SIMM interpolating cubic spline used by OpenSim's `SimmSpline` and `NaturalCubicSpline`.
//!
//! The algorithm is the classic one of Forsythe, Malcolm & Moler, *Computer Methods for
//! Mathematical Computations* (1977), routine SPLINE: a C² cubic through every knot whose end
//! conditions match the third derivative of the cubic through the first (last) four knots.
//! Outside the knots the function continues along the tangent at the end knot, which is what
//! SIMM and OpenSim do with out-of-range coordinates. Two knots give a straight line; three give
//! the spline with zero-third-derivative ends.

use serde::{Deserialize, Serialize};

use crate::error::{ModelError, ModelResult};

/// Smallest knot spacing the coefficient computation divides by.
const TINY_SPACING: f64 = 1.0e-5;
/// Abscissae this close to an end knot evaluate as the end knot.
const END_TOLERANCE: f64 = 1.0e-7;

/// An interpolating cubic spline `y(x)` through knots `(x_i, y_i)`, stored with its
/// polynomial coefficients: on `[x_i, x_{i+1}]`, `y = y_i + b_i dx + c_i dx² + d_i dx³`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SplineKnots", into = "SplineKnots")]
pub struct CubicSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

/// The serialized form of a spline: its knots only (coefficients are recomputed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplineKnots {
    /// Knot abscissae, non-decreasing.
    pub x: Vec<f64>,
    /// Knot ordinates.
    pub y: Vec<f64>,
}

impl TryFrom<SplineKnots> for CubicSpline {
    type Error = ModelError;
    fn try_from(k: SplineKnots) -> ModelResult<Self> {
        CubicSpline::new(k.x, k.y)
    }
}

impl From<CubicSpline> for SplineKnots {
    fn from(s: CubicSpline) -> Self {
        SplineKnots { x: s.x, y: s.y }
    }
}

impl CubicSpline {
    /// Builds the spline; needs at least two finite knots with non-decreasing abscissae.
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> ModelResult<Self> {
        if x.len() != y.len() {
            return Err(ModelError::new(format!(
                "spline has {} x values but {} y values",
                x.len(),
                y.len()
            )));
        }
        if x.len() < 2 {
            return Err(ModelError::new(format!(
                "spline needs at least 2 points, has {}",
                x.len()
            )));
        }
        if let Some(i) = x.iter().chain(y.iter()).position(|v| !v.is_finite()) {
            let (which, k) = if i < x.len() { ("x", i) } else { ("y", i - x.len()) };
            return Err(ModelError::new(format!("spline {which} value {} is not finite", k + 1)));
        }
        if let Some(i) = x.windows(2).position(|w| w[1] < w[0]) {
            return Err(ModelError::new(format!(
                "spline x values must not decrease: x[{}] = {} > x[{}] = {}",
                i + 1,
                x[i],
                i + 2,
                x[i + 1]
            )));
        }
        let n = x.len();
        let mut s = CubicSpline {
            b: vec![0.0; n],
            c: vec![0.0; n],
            d: vec![0.0; n],
            x,
            y,
        };
        s.compute_coefficients();
        Ok(s)
    }

    fn compute_coefficients(&mut self) {
        let (x, y) = (&self.x, &self.y);
        let n = x.len();
        let (b, c, d) = (&mut self.b, &mut self.c, &mut self.d);
        if n == 2 {
            let slope = (y[1] - y[0]) / (x[1] - x[0]).max(TINY_SPACING);
            b.fill(slope);
            return;
        }
        let last = n - 1;
        // Tridiagonal system for sigma_i (a third of the second derivative): d holds the knot
        // spacings (off-diagonal), b the diagonal, c first the divided differences, then the
        // right-hand side.
        d[0] = (x[1] - x[0]).max(TINY_SPACING);
        c[1] = (y[1] - y[0]) / d[0];
        for i in 1..last {
            d[i] = (x[i + 1] - x[i]).max(TINY_SPACING);
            b[i] = 2.0 * (d[i - 1] + d[i]);
            c[i + 1] = (y[i + 1] - y[i]) / d[i];
            c[i] = c[i + 1] - c[i];
        }
        // End conditions: third derivatives at the ends from divided differences of the four
        // end knots (zero when there are only three knots).
        b[0] = -d[0];
        b[last] = -d[last - 1];
        c[0] = 0.0;
        c[last] = 0.0;
        if n > 3 {
            let span = |i: usize, j: usize| (x[j] - x[i]).max(TINY_SPACING);
            let third_start = c[2] / span(1, 3) - c[1] / span(0, 2);
            let third_end = c[last - 1] / span(n - 3, last) - c[n - 3] / span(n - 4, last - 1);
            c[0] = third_start * d[0] * d[0] / span(0, 3);
            c[last] = -third_end * d[last - 1] * d[last - 1] / span(n - 4, last);
        }
        // Forward elimination and back substitution.
        for i in 1..n {
            let t = d[i - 1] / b[i - 1];
            b[i] -= t * d[i - 1];
            c[i] -= t * c[i - 1];
        }
        c[last] /= b[last];
        for i in (0..last).rev() {
            c[i] = (c[i] - d[i] * c[i + 1]) / b[i];
        }
        // Polynomial coefficients.
        b[last] = (y[last] - y[last - 1]) / d[last - 1] + d[last - 1] * (c[last - 1] + 2.0 * c[last]);
        for i in 0..last {
            b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i]);
            d[i] = (c[i + 1] - c[i]) / d[i];
            c[i] *= 3.0;
        }
        c[last] *= 3.0;
        d[last] = d[last - 1];
    }

    /// Knot abscissae.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// Knot ordinates.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// Value, first and second derivative at `x`.
    #[inline]
    pub fn evaluate(&self, x: f64) -> (f64, f64, f64) {
        let n = self.x.len();
        let last = n - 1;
        if x < self.x[0] {
            return (self.y[0] + (x - self.x[0]) * self.b[0], self.b[0], 0.0);
        }
        if x > self.x[last] {
            return (self.y[last] + (x - self.x[last]) * self.b[last], self.b[last], 0.0);
        }
        if (x - self.x[0]).abs() < END_TOLERANCE {
            return (self.y[0], self.b[0], 2.0 * self.c[0]);
        }
        if (x - self.x[last]).abs() < END_TOLERANCE {
            return (self.y[last], self.b[last], 2.0 * self.c[last]);
        }
        // Interval k with x[k] <= x <= x[k+1] (NaN falls through to the first interval).
        let k = if n < 3 {
            0
        } else {
            self.x[1..last].partition_point(|&xi| xi < x)
        };
        let dx = x - self.x[k];
        let (b, c, d) = (self.b[k], self.c[k], self.d[k]);
        (
            self.y[k] + dx * (b + dx * (c + dx * d)),
            b + dx * (2.0 * c + 3.0 * dx * d),
            2.0 * c + 6.0 * dx * d,
        )
    }

    /// Value at `x`.
    #[inline]
    pub fn value(&self, x: f64) -> f64 {
        self.evaluate(x).0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(clippy::approx_constant)] // knot values copied from gait2392, not π/3
    fn interpolates_every_knot() {
        let x = vec![
            -2.0944, -1.74533, -1.39626, -1.0472, -0.698132, -0.349066, -0.174533, 0.197344, 0.337395, 0.490178,
            1.52146, 2.0944,
        ];
        let y = vec![
            -0.0032, 0.00179, 0.00411, 0.0041, 0.00212, -0.001, -0.0031, -0.005227, -0.005435, -0.005574, -0.005435,
            -0.00525,
        ];
        let s = CubicSpline::new(x.clone(), y.clone()).unwrap();
        for (xi, yi) in x.iter().zip(&y) {
            assert!((s.value(*xi) - yi).abs() < 1e-12, "at {xi}");
        }
    }

    #[test]
    fn reproduces_a_cubic_exactly() {
        // The FMM end conditions are exact for cubics: any cubic is reproduced everywhere.
        let f = |x: f64| 0.3 * x * x * x - 0.5 * x * x + 2.0 * x - 1.0;
        let x: Vec<f64> = vec![-1.0, -0.4, 0.1, 0.5, 1.2, 2.0, 2.2];
        let y: Vec<f64> = x.iter().map(|&v| f(v)).collect();
        let s = CubicSpline::new(x, y).unwrap();
        for i in 0..=60 {
            let v = -1.0 + 3.2 * i as f64 / 60.0;
            let (val, d1, d2) = s.evaluate(v);
            assert!((val - f(v)).abs() < 1e-12, "value at {v}");
            assert!((d1 - (0.9 * v * v - v + 2.0)).abs() < 1e-10, "slope at {v}");
            assert!((d2 - (1.8 * v - 1.0)).abs() < 1e-9, "curvature at {v}");
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let x = vec![-5.0, 0.998, 0.999, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.601, 1.602, 5.0];
        let y = vec![0.0, 0.0, 0.0, 0.0, 0.035, 0.12, 0.26, 0.55, 1.17, 2.0, 2.0, 2.0, 2.0];
        let s = CubicSpline::new(x, y).unwrap();
        let h = 1e-6;
        for i in 0..200 {
            let v = 0.9 + 0.8 * (i as f64 + 0.37) / 200.0;
            let fd = (s.value(v + h) - s.value(v - h)) / (2.0 * h);
            assert!((s.evaluate(v).1 - fd).abs() < 1e-5 * (1.0 + fd.abs()), "at {v}");
        }
    }

    #[test]
    fn extrapolates_along_end_tangents_and_two_points_are_a_line() {
        let s = CubicSpline::new(vec![0.0, 1.0], vec![1.0, 3.0]).unwrap();
        assert!((s.value(0.25) - 1.5).abs() < 1e-15);
        assert!((s.value(-1.0) + 1.0).abs() < 1e-15);
        assert!((s.value(2.0) - 5.0).abs() < 1e-15);
        let s = CubicSpline::new(vec![0.0, 1.0, 2.0, 3.0], vec![0.0, 1.0, 0.0, 1.0]).unwrap();
        let (y3, b3, _) = s.evaluate(3.0);
        assert!((s.value(3.5) - (y3 + 0.5 * b3)).abs() < 1e-14);
    }

    #[test]
    fn rejects_bad_knots() {
        assert!(CubicSpline::new(vec![0.0], vec![0.0]).is_err());
        assert!(CubicSpline::new(vec![0.0, 1.0], vec![0.0]).is_err());
        assert!(CubicSpline::new(vec![0.0, f64::NAN], vec![0.0, 1.0]).is_err());
        assert!(CubicSpline::new(vec![1.0, 0.0], vec![0.0, 1.0]).is_err());
    }

    #[test]
    fn serde_round_trip_recomputes_coefficients() {
        let s = CubicSpline::new(vec![0.0, 0.5, 1.5, 2.0], vec![1.0, 0.2, 0.7, 0.1]).unwrap();
        let json = serde_json::to_string(&s).unwrap();
        let back: CubicSpline = serde_json::from_str(&json).unwrap();
        assert_eq!(s, back);
    }
}
