//! Signal processing for coordinate trajectories, as OpenSim's InverseDynamicsTool does it: a
//! zero-phase Butterworth low-pass filter and differentiation through an interpolating natural
//! quintic spline.
//!
//! # Filter
//!
//! [`ButterworthLowpass`] is a digital Butterworth low-pass of any order `N ≥ 1`, made from the
//! analog prototype `1/B_N(s)` by the bilinear transform with the cutoff prewarped
//! (`w_a = tan(π f_c T)`):
//!
//! `H(z) = w_a^N (1+z⁻¹)^N / Σ_k c_k w_a^(N−k) (1−z⁻¹)^k (1+z⁻¹)^(N−k)`, with `B_N(s) = Σ c_k s^k`,
//!
//! run as one direct-form difference equation. One pass has `|H| = 1/√(1 + r^(2N))` with
//! `r = tan(π f T)/tan(π f_c T)`; forward then backward ([`ButterworthLowpass::filtfilt`]) the
//! gain is squared (`1/(1 + r^(2N))`, so −6 dB at the cutoff) and the phase is zero. Like
//! OpenSim's `Signal::LowpassIIR`, each pass copies the first `N` samples to the output and runs
//! the difference equation from sample `N` on (no other initial conditions).
//!
//! [`lowpass_padded`] is what OpenSim's tool does to each coordinate (`Storage::pad(size/2)` then
//! `Storage::lowpassIIR`, order 3 = [`OPENSIM_FILTER_ORDER`]): the signal is extended at each end
//! by `n/2` samples reflected through the end point (`2·x₀ − x_k`, OpenSim's `Signal::Pad`,
//! which keeps the end value and slope), filtered forward and backward, and the padding kept.
//! For order 3 the coefficients are those of `Signal::LowpassIIR` to rounding (a unit test
//! compares them), so the results are close to OpenSim's but not bit-identical: the
//! coefficients are computed by a different sequence of operations, and OpenSim samples at the
//! storage's smallest time step where this uses the mean step (uniform sampling is required,
//! see [`uniform_step`]).
//!
//! # Differentiation
//!
//! [`NaturalQuinticSpline`] is the interpolating natural spline of degree 5 (C⁴, third and fourth
//! derivatives zero at both ends, quadratic beyond them) — what OpenSim's `GCVSplineSet(5, …)`
//! computes with zero error variance. Its first and second derivatives at the knots come
//! straight out of the linear system (a banded solve in `O(n)`). With fewer than 3 samples
//! there is no unique quintic: 1 sample gives a constant, 2 a straight line.
//!
//! [`smooth_and_differentiate`] chains both: optional padded low-pass, spline through the
//! (padded) filtered samples, values and first and second derivatives at the original sample
//! times.

use crate::error::{ModelError, ModelResult};

/// The filter order OpenSim's tools use (`Signal::LowpassIIR` is a 3rd-order Butterworth).
pub const OPENSIM_FILTER_ORDER: usize = 3;

/// Relative deviation of a time step from the mean step that still counts as uniform sampling.
pub const UNIFORM_STEP_TOLERANCE: f64 = 0.01;

/// A digital Butterworth low-pass filter (bilinear transform, prewarped cutoff).
#[derive(Clone, Debug, PartialEq)]
pub struct ButterworthLowpass {
    order: usize,
    cutoff_hz: f64,
    sample_interval: f64,
    /// Numerator coefficients of `z⁻⁰ … z⁻ᴺ`.
    b: Vec<f64>,
    /// Denominator coefficients of `z⁻⁰ … z⁻ᴺ`, `a[0] = 1`.
    a: Vec<f64>,
}

/// Product of two polynomials given by their coefficients (lowest power first).
fn poly_mul(p: &[f64], q: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; p.len() + q.len() - 1];
    for (i, &x) in p.iter().enumerate() {
        for (j, &y) in q.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

fn poly_pow(p: &[f64], n: usize) -> Vec<f64> {
    (0..n).fold(vec![1.0], |acc, _| poly_mul(&acc, p))
}

/// Coefficients `c_0 … c_N` (lowest power first) of the normalized Butterworth polynomial
/// `B_N(s) = Π (s − p_k)`, `p_k = exp(iπ(2k+N−1)/(2N))`, `k = 1…N`.
fn butterworth_polynomial(n: usize) -> Vec<f64> {
    // Complex coefficients, highest power last.
    let mut re = vec![1.0];
    let mut im = vec![0.0];
    for k in 1..=n {
        let angle = std::f64::consts::PI * (2 * k + n - 1) as f64 / (2 * n) as f64;
        let (pr, pi) = (angle.cos(), angle.sin());
        // Multiply by (s − p): new[j] = old[j−1] − p·old[j].
        let mut nre = vec![0.0; re.len() + 1];
        let mut nim = vec![0.0; im.len() + 1];
        for j in 0..re.len() {
            nre[j + 1] += re[j];
            nim[j + 1] += im[j];
            nre[j] -= pr * re[j] - pi * im[j];
            nim[j] -= pr * im[j] + pi * re[j];
        }
        re = nre;
        im = nim;
    }
    re
}

impl ButterworthLowpass {
    /// A low-pass of `order` (≥ 1) with cutoff `cutoff_hz` for samples `sample_interval` seconds
    /// apart.
    ///
    /// # Errors
    ///
    /// If the order is 0 or above 12, the interval or cutoff is not a positive finite number, or
    /// the cutoff is not below the Nyquist frequency `1/(2T)`. (OpenSim lowers such a cutoff to
    /// 0.49/T with a warning; this refuses it.)
    pub fn new(order: usize, cutoff_hz: f64, sample_interval: f64) -> ModelResult<Self> {
        if order == 0 || order > 12 {
            return Err(ModelError::new(format!(
                "low-pass filter order {order}: must be between 1 and 12"
            )));
        }
        if !(sample_interval.is_finite() && sample_interval > 0.0) {
            return Err(ModelError::new(format!(
                "low-pass filter: sample interval {sample_interval} s is not a positive number"
            )));
        }
        let nyquist = 0.5 / sample_interval;
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0) {
            return Err(ModelError::new(format!(
                "low-pass cutoff {cutoff_hz} Hz is not a positive number"
            )));
        }
        if cutoff_hz >= nyquist {
            return Err(ModelError::new(format!(
                "low-pass cutoff {cutoff_hz} Hz is not below the Nyquist frequency {nyquist} Hz of samples {sample_interval} s apart"
            )));
        }
        let wa = (std::f64::consts::PI * cutoff_hz * sample_interval).tan();
        let c = butterworth_polynomial(order);
        let plus = [1.0, 1.0]; // 1 + z⁻¹
        let minus = [1.0, -1.0]; // 1 − z⁻¹
        let mut den = vec![0.0; order + 1];
        for (k, &ck) in c.iter().enumerate() {
            let term = poly_mul(&poly_pow(&minus, k), &poly_pow(&plus, order - k));
            let scale = ck * wa.powi((order - k) as i32);
            for (d, t) in den.iter_mut().zip(term) {
                *d += scale * t;
            }
        }
        let num: Vec<f64> = poly_pow(&plus, order)
            .into_iter()
            .map(|v| v * wa.powi(order as i32))
            .collect();
        let d0 = den[0];
        Ok(Self {
            order,
            cutoff_hz,
            sample_interval,
            b: num.into_iter().map(|v| v / d0).collect(),
            a: den.into_iter().map(|v| v / d0).collect(),
        })
    }

    /// The filter order.
    pub fn order(&self) -> usize {
        self.order
    }

    /// The cutoff frequency (Hz): one pass has gain `1/√2` there.
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// The sample interval (s).
    pub fn sample_interval(&self) -> f64 {
        self.sample_interval
    }

    /// Numerator coefficients of `z⁻⁰ … z⁻ᴺ`.
    pub fn numerator(&self) -> &[f64] {
        &self.b
    }

    /// Denominator coefficients of `z⁻⁰ … z⁻ᴺ` (the first is 1).
    pub fn denominator(&self) -> &[f64] {
        &self.a
    }

    /// The gain `|H(e^{iωT})|` of one pass at `frequency_hz`, from the coefficients.
    pub fn gain(&self, frequency_hz: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * frequency_hz * self.sample_interval;
        let eval = |p: &[f64]| {
            p.iter().enumerate().fold((0.0, 0.0), |(re, im), (k, &c)| {
                let phase = -(k as f64) * w;
                (re + c * phase.cos(), im + c * phase.sin())
            })
        };
        let (nr, ni) = eval(&self.b);
        let (dr, di) = eval(&self.a);
        (nr.hypot(ni)) / (dr.hypot(di))
    }

    /// One forward pass. The first `N` outputs are the inputs (OpenSim's start); a signal of at
    /// most `N` samples comes back unchanged.
    pub fn filter(&self, x: &[f64]) -> Vec<f64> {
        let n = self.order;
        let mut y = x.to_vec();
        for i in n..x.len() {
            let mut acc = 0.0;
            for j in 0..=n {
                acc += self.b[j] * x[i - j];
            }
            for j in 1..=n {
                acc -= self.a[j] * y[i - j];
            }
            y[i] = acc;
        }
        y
    }

    /// Forward, then backward: zero phase, gain squared.
    pub fn filtfilt(&self, x: &[f64]) -> Vec<f64> {
        let mut y = self.filter(x);
        y.reverse();
        let mut z = self.filter(&y);
        z.reverse();
        z
    }
}

/// The signal extended by `pad` samples at each end, reflected through the end points
/// (`2·x₀ − x_k` before, `2·x_{n−1} − x_{n−1−k}` after: OpenSim's `Signal::Pad`). `pad` is
/// limited to `n − 1` (there is nothing more to reflect); an empty signal stays empty.
pub fn reflect_pad(x: &[f64], pad: usize) -> Vec<f64> {
    let n = x.len();
    if n == 0 {
        return Vec::new();
    }
    let pad = pad.min(n - 1);
    let mut out = Vec::with_capacity(n + 2 * pad);
    for k in (1..=pad).rev() {
        out.push(2.0 * x[0] - x[k]);
    }
    out.extend_from_slice(x);
    for k in 1..=pad {
        out.push(2.0 * x[n - 1] - x[n - 1 - k]);
    }
    out
}

/// OpenSim's coordinate filtering: pads `x` by `n/2` samples at each end ([`reflect_pad`]) and
/// filters forward and backward. Returns the filtered padded signal and the pad length (the
/// original samples are `out[pad..pad + n]`).
pub fn lowpass_padded(filter: &ButterworthLowpass, x: &[f64]) -> (Vec<f64>, usize) {
    let pad = (x.len() / 2).min(x.len().saturating_sub(1));
    (filter.filtfilt(&reflect_pad(x, pad)), pad)
}

/// The step of uniformly sampled times: `(t_last − t_0)/(n − 1)`.
///
/// # Errors
///
/// With fewer than 2 samples, or when a step (between rows `row` and `row + 1`) differs from the
/// mean step by more than [`UNIFORM_STEP_TOLERANCE`] of it: `Err((row, step, mean))`
/// (`row = 0`, `step = mean = 0` when there are too few samples).
pub fn uniform_step(time: &[f64]) -> Result<f64, (usize, f64, f64)> {
    let n = time.len();
    if n < 2 {
        return Err((0, 0.0, 0.0));
    }
    let mean = (time[n - 1] - time[0]) / (n - 1) as f64;
    for (row, pair) in time.windows(2).enumerate() {
        let step = pair[1] - pair[0];
        if mean.is_nan() || mean <= 0.0 || !step.is_finite() || (step - mean).abs() > UNIFORM_STEP_TOLERANCE * mean {
            return Err((row, step, mean));
        }
    }
    Ok(mean)
}

/// A band matrix with `kl` sub- and `ku` super-diagonals, with room for the fill of partial
/// pivoting; solved in place.
struct BandSystem {
    n: usize,
    kl: usize,
    ku: usize,
    width: usize,
    data: Vec<f64>,
    rhs: Vec<f64>,
}

impl BandSystem {
    fn new(n: usize, kl: usize, ku: usize) -> Self {
        let width = 2 * kl + ku + 1;
        Self {
            n,
            kl,
            ku,
            width,
            data: vec![0.0; n * width],
            rhs: vec![0.0; n],
        }
    }

    /// Index of `(i, j)`, which must lie within the band (with fill).
    fn idx(&self, i: usize, j: usize) -> usize {
        i * self.width + (j + self.kl - i)
    }

    fn add(&mut self, i: usize, j: usize, v: f64) {
        let k = self.idx(i, j);
        self.data[k] += v;
    }

    fn get(&self, i: usize, j: usize) -> f64 {
        self.data[self.idx(i, j)]
    }

    /// Gaussian elimination with partial pivoting; `None` if singular.
    fn solve(mut self) -> Option<Vec<f64>> {
        let n = self.n;
        let reach = self.kl + self.ku;
        for k in 0..n {
            let last = (k + self.kl).min(n - 1);
            let mut p = k;
            for r in k + 1..=last {
                if self.get(r, k).abs() > self.get(p, k).abs() {
                    p = r;
                }
            }
            let pivot = self.get(p, k);
            if pivot == 0.0 || !pivot.is_finite() {
                return None;
            }
            let end = (k + reach).min(n - 1);
            if p != k {
                for c in k..=end {
                    let (a, b) = (self.idx(k, c), self.idx(p, c));
                    self.data.swap(a, b);
                }
                self.rhs.swap(k, p);
            }
            for r in k + 1..=last {
                let f = self.get(r, k) / pivot;
                if f == 0.0 {
                    continue;
                }
                for c in k..=end {
                    let v = self.get(k, c);
                    self.add(r, c, -f * v);
                }
                self.rhs[r] -= f * self.rhs[k];
            }
        }
        let mut x = vec![0.0; n];
        for k in (0..n).rev() {
            let end = (k + reach).min(n - 1);
            let mut s = self.rhs[k];
            for (c, xc) in x.iter().enumerate().take(end + 1).skip(k + 1) {
                s -= self.get(k, c) * xc;
            }
            x[k] = s / self.get(k, k);
        }
        x.iter().all(|v| v.is_finite()).then_some(x)
    }
}

/// The quintic Hermite coefficients `c3, c4, c5` of an interval of length `h` as linear forms in
/// `(y0, d0, s0, y1, d1, s1)` (value, slope and second derivative at both ends).
fn hermite_forms(h: f64) -> [[f64; 6]; 3] {
    let (h2, h3, h4, h5) = (h * h, h * h * h, h.powi(4), h.powi(5));
    [
        [-20.0, -12.0 * h, -3.0 * h2, 20.0, -8.0 * h, h2].map(|v| v / (2.0 * h3)),
        [30.0, 16.0 * h, 3.0 * h2, -30.0, 14.0 * h, -2.0 * h2].map(|v| v / (2.0 * h4)),
        [-12.0, -6.0 * h, -h2, 12.0, -6.0 * h, h2].map(|v| v / (2.0 * h5)),
    ]
}

/// The third and fourth derivatives at the start and end of an interval, as linear forms in
/// `(y0, d0, s0, y1, d1, s1)`: `[f'''(0), f''''(0), f'''(h), f''''(h)]`.
fn end_derivative_forms(h: f64) -> [[f64; 6]; 4] {
    let [c3, c4, c5] = hermite_forms(h);
    let mut out = [[0.0; 6]; 4];
    for k in 0..6 {
        out[0][k] = 6.0 * c3[k];
        out[1][k] = 24.0 * c4[k];
        out[2][k] = 6.0 * c3[k] + 24.0 * c4[k] * h + 60.0 * c5[k] * h * h;
        out[3][k] = 24.0 * c4[k] + 120.0 * c5[k] * h;
    }
    out
}

/// The interpolating natural quintic spline through `(x_i, y_i)`: C⁴, third and fourth
/// derivatives zero at both end knots, and the quadratic through the end's value, slope and
/// curvature beyond them. Stored as value, slope and second derivative at each knot.
#[derive(Clone, Debug, PartialEq)]
pub struct NaturalQuinticSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    d1: Vec<f64>,
    d2: Vec<f64>,
}

impl NaturalQuinticSpline {
    /// Fits the spline. With 1 knot it is a constant, with 2 a straight line.
    ///
    /// # Errors
    ///
    /// If there are no knots, the lengths differ, a value is not finite, or the abscissae are
    /// not strictly increasing.
    pub fn new(x: &[f64], y: &[f64]) -> ModelResult<Self> {
        let n = x.len();
        if n == 0 || y.len() != n {
            return Err(ModelError::new(format!(
                "spline: needs at least one knot and as many values as abscissae ({} and {})",
                n,
                y.len()
            )));
        }
        if let Some(i) = (0..n).find(|&i| !x[i].is_finite() || !y[i].is_finite()) {
            return Err(ModelError::new(format!(
                "spline: knot {i} ({}, {}) is not finite",
                x[i], y[i]
            )));
        }
        if let Some(i) = (1..n).find(|&i| x[i] <= x[i - 1]) {
            return Err(ModelError::new(format!(
                "spline: abscissae must increase, but knot {i} has {} after {}",
                x[i],
                x[i - 1]
            )));
        }
        let (d1, d2) = match n {
            1 => (vec![0.0], vec![0.0]),
            2 => {
                let slope = (y[1] - y[0]) / (x[1] - x[0]);
                (vec![slope; 2], vec![0.0; 2])
            }
            _ => Self::solve(x, y)?,
        };
        Ok(Self {
            x: x.to_vec(),
            y: y.to_vec(),
            d1,
            d2,
        })
    }

    /// Knot slopes and second derivatives for `n ≥ 3` knots.
    fn solve(x: &[f64], y: &[f64]) -> ModelResult<(Vec<f64>, Vec<f64>)> {
        let n = x.len();
        // Normalized abscissa τ = (x − x₀)/scale keeps the system well scaled.
        let scale = (x[n - 1] - x[0]) / (n - 1) as f64;
        let tau: Vec<f64> = x.iter().map(|&v| (v - x[0]) / scale).collect();
        let mut sys = BandSystem::new(2 * n, 3, 3);
        // Adds `sign · form` of interval `i` (knots i, i+1) to equation `row`.
        let add_form = |sys: &mut BandSystem, row: usize, i: usize, form: &[f64; 6], sign: f64| {
            let ys = [y[i], y[i + 1]];
            for (slot, &coef) in form.iter().enumerate() {
                let knot = i + slot / 3;
                match slot % 3 {
                    0 => sys.rhs[row] -= sign * coef * ys[slot / 3],
                    kind => sys.add(row, 2 * knot + kind - 1, sign * coef),
                }
            }
        };
        let forms: Vec<[[f64; 6]; 4]> = (0..n - 1).map(|i| end_derivative_forms(tau[i + 1] - tau[i])).collect();
        add_form(&mut sys, 0, 0, &forms[0][0], 1.0);
        add_form(&mut sys, 1, 0, &forms[0][1], 1.0);
        for k in 1..n - 1 {
            add_form(&mut sys, 2 * k, k - 1, &forms[k - 1][2], 1.0);
            add_form(&mut sys, 2 * k, k, &forms[k][0], -1.0);
            add_form(&mut sys, 2 * k + 1, k - 1, &forms[k - 1][3], 1.0);
            add_form(&mut sys, 2 * k + 1, k, &forms[k][1], -1.0);
        }
        add_form(&mut sys, 2 * n - 2, n - 2, &forms[n - 2][2], 1.0);
        add_form(&mut sys, 2 * n - 1, n - 2, &forms[n - 2][3], 1.0);
        let u = sys
            .solve()
            .ok_or_else(|| ModelError::new("spline: the interpolation system is singular"))?;
        let d1 = (0..n).map(|k| u[2 * k] / scale).collect();
        let d2 = (0..n).map(|k| u[2 * k + 1] / (scale * scale)).collect();
        Ok((d1, d2))
    }

    /// The knots' abscissae.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// The value at each knot (the data).
    pub fn values(&self) -> &[f64] {
        &self.y
    }

    /// The first derivative at each knot.
    pub fn first_derivatives(&self) -> &[f64] {
        &self.d1
    }

    /// The second derivative at each knot.
    pub fn second_derivatives(&self) -> &[f64] {
        &self.d2
    }

    /// Value, first and second derivative at `t` (beyond the ends: the quadratic continuation).
    pub fn evaluate(&self, t: f64) -> (f64, f64, f64) {
        let n = self.x.len();
        let end = |k: usize| {
            let dt = t - self.x[k];
            (
                self.y[k] + self.d1[k] * dt + 0.5 * self.d2[k] * dt * dt,
                self.d1[k] + self.d2[k] * dt,
                self.d2[k],
            )
        };
        if n == 1 || t.is_nan() || t <= self.x[0] {
            return end(0);
        }
        if t >= self.x[n - 1] {
            return end(n - 1);
        }
        let i = self.x.partition_point(|&v| v <= t) - 1;
        let h = self.x[i + 1] - self.x[i];
        let v = [
            self.y[i],
            self.d1[i],
            self.d2[i],
            self.y[i + 1],
            self.d1[i + 1],
            self.d2[i + 1],
        ];
        let dot = |f: &[f64; 6]| f.iter().zip(&v).map(|(a, b)| a * b).sum::<f64>();
        let [f3, f4, f5] = hermite_forms(h);
        let (c3, c4, c5) = (dot(&f3), dot(&f4), dot(&f5));
        let s = t - self.x[i];
        let (y0, d0, s0) = (v[0], v[1], v[2]);
        let value = y0 + s * (d0 + s * (0.5 * s0 + s * (c3 + s * (c4 + s * c5))));
        let slope = d0 + s * (s0 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)));
        let curvature = s0 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5));
        (value, slope, curvature)
    }
}

/// A trajectory with its first and second time derivatives at its sample times.
#[derive(Clone, Debug, PartialEq)]
pub struct Differentiated {
    /// The (filtered) values.
    pub value: Vec<f64>,
    /// First derivatives.
    pub first: Vec<f64>,
    /// Second derivatives.
    pub second: Vec<f64>,
}

/// OpenSim's InverseDynamicsTool treatment of one coordinate: with `filter`, pad by half the
/// length, low-pass forward and backward ([`lowpass_padded`]); then the natural quintic spline
/// through the (padded, filtered) samples; values and derivatives at the original `time`s.
/// Without a filter the spline goes through the samples themselves. The padded samples get
/// times continuing the mean step outward.
///
/// # Errors
///
/// If `time` and `values` differ in length, a value is not finite, or time does not increase.
/// (Uniform sampling is the caller's to check with [`uniform_step`]; the filter is built for the
/// step the caller found.)
pub fn smooth_and_differentiate(
    time: &[f64],
    values: &[f64],
    filter: Option<&ButterworthLowpass>,
) -> ModelResult<Differentiated> {
    let n = time.len();
    if values.len() != n {
        return Err(ModelError::new(format!("{} times but {} values", n, values.len())));
    }
    if n == 0 {
        return Ok(Differentiated {
            value: Vec::new(),
            first: Vec::new(),
            second: Vec::new(),
        });
    }
    let (samples, pad) = match filter {
        Some(f) => lowpass_padded(f, values),
        None => (values.to_vec(), 0),
    };
    let step = if n > 1 {
        (time[n - 1] - time[0]) / (n - 1) as f64
    } else {
        0.0
    };
    let mut knots = Vec::with_capacity(samples.len());
    knots.extend((1..=pad).rev().map(|k| time[0] - k as f64 * step));
    knots.extend_from_slice(time);
    knots.extend((1..=pad).map(|k| time[n - 1] + k as f64 * step));
    let spline = NaturalQuinticSpline::new(&knots, &samples)?;
    let range = pad..pad + n;
    Ok(Differentiated {
        value: samples[range.clone()].to_vec(),
        first: spline.first_derivatives()[range.clone()].to_vec(),
        second: spline.second_derivatives()[range].to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// OpenSim's `Signal::LowpassIIR` coefficients, written out as it computes them.
    fn opensim_coefficients(fc: f64, t: f64) -> ([f64; 4], [f64; 4]) {
        let wa = (2.0 * std::f64::consts::PI * fc * t / 2.0).tan();
        let (wa2, wa3) = (wa * wa, wa * wa * wa);
        let denom = (wa + 1.0) * (wa * wa + wa + 1.0);
        (
            [wa3 / denom, 3.0 * wa3 / denom, 3.0 * wa3 / denom, wa3 / denom],
            [
                1.0,
                (3.0 * wa3 + 2.0 * wa2 - 2.0 * wa - 3.0) / denom,
                (3.0 * wa3 - 2.0 * wa2 - 2.0 * wa + 3.0) / denom,
                (wa - 1.0) * (wa2 - wa + 1.0) / denom,
            ],
        )
    }

    #[test]
    fn third_order_matches_opensim_coefficients() {
        for (fc, t) in [(6.0, 1.0 / 60.0), (6.0, 1.0 / 600.0), (20.0, 0.01), (0.5, 0.001)] {
            let f = ButterworthLowpass::new(3, fc, t).unwrap();
            let (b, a) = opensim_coefficients(fc, t);
            for k in 0..4 {
                assert!((f.numerator()[k] - b[k]).abs() < 1e-14, "b{k} {fc} {t}");
                assert!((f.denominator()[k] - a[k]).abs() < 1e-13, "a{k} {fc} {t}");
            }
        }
    }

    #[test]
    fn gain_is_butterworth() {
        for order in 1..=6 {
            let t = 0.01;
            let f = ButterworthLowpass::new(order, 8.0, t).unwrap();
            for freq in [0.0, 2.0, 8.0, 20.0, 40.0] {
                let r = (std::f64::consts::PI * freq * t).tan() / (std::f64::consts::PI * 8.0 * t).tan();
                let expected = 1.0 / (1.0 + r.powi(2 * order as i32)).sqrt();
                assert!((f.gain(freq) - expected).abs() < 1e-9, "order {order} f {freq}");
            }
        }
    }

    #[test]
    fn bad_parameters_are_errors() {
        assert!(ButterworthLowpass::new(0, 6.0, 0.01).is_err());
        assert!(ButterworthLowpass::new(3, 50.0, 0.01).is_err());
        assert!(ButterworthLowpass::new(3, f64::NAN, 0.01).is_err());
        assert!(ButterworthLowpass::new(3, 6.0, 0.0).is_err());
        assert!(ButterworthLowpass::new(3, -1.0, 0.01).is_err());
    }

    #[test]
    fn reflect_pad_is_opensims() {
        assert_eq!(
            reflect_pad(&[1.0, 2.0, 4.0, 7.0], 2),
            [-2.0, 0.0, 1.0, 2.0, 4.0, 7.0, 10.0, 12.0]
        );
        assert_eq!(reflect_pad(&[3.0], 5), [3.0]);
        assert!(reflect_pad(&[], 5).is_empty());
    }

    #[test]
    fn band_solver_solves_a_pivoting_system() {
        // A tridiagonal system with a zero on the diagonal needs pivoting.
        let mut s = BandSystem::new(3, 1, 1);
        let a = [[0.0, 1.0, 0.0], [2.0, 1.0, 1.0], [0.0, 3.0, 1.0]];
        for (i, row) in a.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                if i.abs_diff(j) <= 1 {
                    s.add(i, j, v);
                }
            }
        }
        s.rhs = vec![1.0, 11.0, 9.0]; // x = (2, 1, 6)
        let x = s.solve().unwrap();
        for (got, want) in x.iter().zip([2.0, 1.0, 6.0]) {
            assert!((got - want).abs() < 1e-12, "{x:?}");
        }
    }
}
