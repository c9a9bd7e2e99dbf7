//! Scalar functions of one variable as OpenSim models use them (joint transform axes, moving
//! path points, coordinate couplers, muscle curves), with first and second derivatives.

use serde::{Deserialize, Serialize};

use crate::error::{ModelError, ModelResult};
use crate::spline::CubicSpline;

/// A function `y = f(x)` of one variable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Function {
    /// `y = value`.
    Constant {
        /// The constant.
        value: f64,
    },
    /// `y = slope x + intercept` (OpenSim `LinearFunction`, coefficients `slope intercept`).
    Linear {
        /// dy/dx.
        slope: f64,
        /// y at x = 0.
        intercept: f64,
    },
    /// An interpolating cubic spline (OpenSim `SimmSpline` and `NaturalCubicSpline`).
    Spline(CubicSpline),
    /// Straight segments between knots, continued along the end segments outside them.
    PiecewiseLinear {
        /// Knot abscissae, increasing.
        x: Vec<f64>,
        /// Knot ordinates.
        y: Vec<f64>,
    },
    /// `y = Σ c_k x^(n-k)` (OpenSim `PolynomialFunction`: highest order first).
    Polynomial {
        /// Coefficients, highest power first.
        coefficients: Vec<f64>,
    },
    /// `y = scale · f(x)` (OpenSim `MultiplierFunction`).
    Multiplier {
        /// The factor.
        scale: f64,
        /// The function scaled.
        function: Box<Function>,
    },
}

impl Function {
    /// The identity `y = x`.
    pub fn identity() -> Self {
        Function::Linear {
            slope: 1.0,
            intercept: 0.0,
        }
    }

    /// A piecewise-linear function, checked.
    pub fn piecewise_linear(x: Vec<f64>, y: Vec<f64>) -> ModelResult<Self> {
        if x.len() != y.len() || x.len() < 2 {
            return Err(ModelError::new(format!(
                "piecewise linear function needs matching x and y with at least 2 points (has {} and {})",
                x.len(),
                y.len()
            )));
        }
        if x.iter().chain(y.iter()).any(|v| !v.is_finite()) {
            return Err(ModelError::new("piecewise linear function has a non-finite point"));
        }
        if x.windows(2).any(|w| w[1] <= w[0]) {
            return Err(ModelError::new("piecewise linear function x values must increase"));
        }
        Ok(Function::PiecewiseLinear { x, y })
    }

    /// True when `f` is the same value everywhere.
    pub fn is_constant(&self) -> bool {
        match self {
            Function::Constant { .. } => true,
            Function::Linear { slope, .. } => *slope == 0.0,
            Function::Polynomial { coefficients } => coefficients.len() <= 1,
            Function::Multiplier { scale, function } => *scale == 0.0 || function.is_constant(),
            Function::Spline(s) => s.y().windows(2).all(|w| w[0] == w[1]),
            Function::PiecewiseLinear { y, .. } => y.windows(2).all(|w| w[0] == w[1]),
        }
    }

    /// Value, first and second derivative at `x`.
    pub fn evaluate(&self, x: f64) -> (f64, f64, f64) {
        match self {
            Function::Constant { value } => (*value, 0.0, 0.0),
            Function::Linear { slope, intercept } => (slope * x + intercept, *slope, 0.0),
            Function::Spline(s) => s.evaluate(x),
            Function::PiecewiseLinear { x: xs, y: ys } => {
                let n = xs.len();
                let k = xs[1..n - 1].partition_point(|&xi| xi < x);
                let slope = (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k]);
                (ys[k] + slope * (x - xs[k]), slope, 0.0)
            }
            Function::Polynomial { coefficients } => {
                let (mut v, mut d1, mut d2) = (0.0, 0.0, 0.0);
                for &c in coefficients {
                    d2 = d2 * x + 2.0 * d1;
                    d1 = d1 * x + v;
                    v = v * x + c;
                }
                (v, d1, d2)
            }
            Function::Multiplier { scale, function } => {
                let (v, d1, d2) = function.evaluate(x);
                (scale * v, scale * d1, scale * d2)
            }
        }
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
    fn each_kind_evaluates_with_derivatives() {
        let lin = Function::Linear {
            slope: 2.0,
            intercept: -1.0,
        };
        assert_eq!(lin.evaluate(3.0), (5.0, 2.0, 0.0));
        let poly = Function::Polynomial {
            coefficients: vec![1.0, -2.0, 0.5, 3.0],
        };
        // x³ - 2x² + 0.5x + 3 at x = 2: 8 - 8 + 1 + 3 = 4; slope 3x² - 4x + 0.5 = 4.5; 6x - 4 = 8
        assert_eq!(poly.evaluate(2.0), (4.0, 4.5, 8.0));
        let pl = Function::piecewise_linear(vec![0.0, 1.0, 3.0], vec![0.0, 2.0, 3.0]).unwrap();
        assert_eq!(pl.evaluate(0.5), (1.0, 2.0, 0.0));
        assert_eq!(pl.evaluate(2.0), (2.5, 0.5, 0.0));
        assert_eq!(pl.evaluate(5.0), (4.0, 0.5, 0.0));
        assert_eq!(pl.evaluate(-1.0), (-2.0, 2.0, 0.0));
        let m = Function::Multiplier {
            scale: -3.0,
            function: Box::new(lin.clone()),
        };
        assert_eq!(m.evaluate(1.0), (-3.0, -6.0, 0.0));
        assert!(Function::Constant { value: 2.0 }.is_constant());
        assert!(!lin.is_constant());
    }

    #[test]
    fn serde_round_trip() {
        let f = Function::Multiplier {
            scale: 0.5,
            function: Box::new(Function::Spline(
                CubicSpline::new(vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 0.5]).unwrap(),
            )),
        };
        let s = serde_json::to_string(&f).unwrap();
        let back: Function = serde_json::from_str(&s).unwrap();
        assert_eq!(f, back);
    }
}
