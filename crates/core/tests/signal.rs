//! The zero-phase Butterworth low-pass and the natural quintic spline of `sinew_core::signal`:
//! pass band, stop band, phase, derivatives, constants, short signals, and OpenSim's own
//! filtered and differentiated coordinates for subject01's walk.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use sinew_core::coordinate_table::{AngleUnits, coordinates_from_storage};
use sinew_core::osim::load_osim;
use sinew_core::signal::{
    ButterworthLowpass, NaturalQuinticSpline, OPENSIM_FILTER_ORDER, lowpass_padded, smooth_and_differentiate,
    uniform_step,
};
use sinew_core::storage::Storage;

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data").join(rel)
}

fn sine(freq: f64, dt: f64, n: usize, phase: f64) -> (Vec<f64>, Vec<f64>) {
    let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    let x = t.iter().map(|&t| (2.0 * PI * freq * t + phase).sin()).collect();
    (t, x)
}

/// Amplitude and phase of `x` at `freq` by least squares on samples `range` (x ≈ a·sin + b·cos).
fn amplitude_phase(t: &[f64], x: &[f64], freq: f64, range: std::ops::Range<usize>) -> (f64, f64) {
    let (mut ss, mut sc, mut cc, mut xs, mut xc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in range {
        let (s, c) = (2.0 * PI * freq * t[i]).sin_cos();
        ss += s * s;
        sc += s * c;
        cc += c * c;
        xs += x[i] * s;
        xc += x[i] * c;
    }
    let det = ss * cc - sc * sc;
    let a = (xs * cc - xc * sc) / det;
    let b = (xc * ss - xs * sc) / det;
    (a.hypot(b), b.atan2(a))
}

/// The theoretical forward-backward gain of an order-`n` Butterworth (bilinear, prewarped).
fn filtfilt_gain(order: usize, freq: f64, cutoff: f64, dt: f64) -> f64 {
    let r = (PI * freq * dt).tan() / (PI * cutoff * dt).tan();
    1.0 / (1.0 + r.powi(2 * order as i32))
}

#[test]
fn a_sinusoid_below_the_cutoff_passes_without_phase_lag() {
    let dt = 1.0 / 60.0;
    let (t, x) = sine(1.5, dt, 600, 0.3);
    let f = ButterworthLowpass::new(OPENSIM_FILTER_ORDER, 6.0, dt).unwrap();
    let (padded, pad) = lowpass_padded(&f, &x);
    let y = &padded[pad..pad + x.len()];
    let (amp, phase) = amplitude_phase(&t, y, 1.5, 60..540);
    let expected = filtfilt_gain(3, 1.5, 6.0, dt);
    assert!((amp - 1.0).abs() < 0.01, "amplitude {amp}");
    assert!((amp - expected).abs() < 1e-4, "amplitude {amp} vs theory {expected}");
    // The input's phase at t = 0 is 0.3 rad; a causal 3rd-order filter would lag ~0.5 rad here.
    assert!((phase - 0.3).abs() < 1e-4, "phase {phase}");
    // Pointwise too, over the whole signal (padding keeps the ends in place).
    let worst = y.iter().zip(&x).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(worst < 0.01, "worst pointwise difference {worst}");
}

#[test]
fn a_sinusoid_above_the_cutoff_is_attenuated_as_the_order_says() {
    let dt = 1.0 / 100.0;
    for order in [2, 3, 4] {
        for freq in [12.0, 20.0] {
            let (t, x) = sine(freq, dt, 2000, 0.0);
            let f = ButterworthLowpass::new(order, 6.0, dt).unwrap();
            let y = f.filtfilt(&x);
            let (amp, _) = amplitude_phase(&t, &y, freq, 500..1500);
            let expected = filtfilt_gain(order, freq, 6.0, dt);
            assert!(
                (amp / expected - 1.0).abs() < 0.02,
                "order {order}, {freq} Hz: gain {amp:.3e} vs theory {expected:.3e}"
            );
            assert!(amp < 0.1, "order {order} {freq} Hz not attenuated: {amp}");
        }
    }
    // At the cutoff the forward-backward gain is one half (−6 dB).
    let (t, x) = sine(6.0, dt, 2000, 0.0);
    let y = ButterworthLowpass::new(3, 6.0, dt).unwrap().filtfilt(&x);
    let (amp, _) = amplitude_phase(&t, &y, 6.0, 500..1500);
    assert!((amp - 0.5).abs() < 0.005, "gain at cutoff {amp}");
}

#[test]
fn a_constant_stays_constant() {
    let x = vec![2.75; 101];
    let f = ButterworthLowpass::new(3, 6.0, 0.01).unwrap();
    let (y, pad) = lowpass_padded(&f, &x);
    assert_eq!(pad, 50);
    assert!(y.iter().all(|v| (v - 2.75).abs() < 1e-12), "{y:?}");
    let t: Vec<f64> = (0..101).map(|i| i as f64 * 0.01).collect();
    let d = smooth_and_differentiate(&t, &x, Some(&f)).unwrap();
    assert!(d.value.iter().all(|v| (v - 2.75).abs() < 1e-12));
    assert!(d.first.iter().all(|v| v.abs() < 1e-9), "{:?}", d.first);
    assert!(d.second.iter().all(|v| v.abs() < 1e-7), "{:?}", d.second);
}

#[test]
fn the_spline_is_exact_for_quadratics_and_interpolates() {
    // A natural quintic reproduces any polynomial of degree ≤ 2 (its 3rd and 4th derivatives
    // vanish), on uneven knots too.
    let x: Vec<f64> = (0..40).map(|i| i as f64 * 0.1 + 0.013 * ((i * 7) % 5) as f64).collect();
    let y: Vec<f64> = x.iter().map(|&t| 1.5 - 2.0 * t + 0.75 * t * t).collect();
    let s = NaturalQuinticSpline::new(&x, &y).unwrap();
    for (i, &t) in x.iter().enumerate() {
        assert!((s.first_derivatives()[i] - (-2.0 + 1.5 * t)).abs() < 1e-9);
        assert!((s.second_derivatives()[i] - 1.5).abs() < 1e-8);
    }
    for k in 0..200 {
        let t = -0.5 + k as f64 * 0.025; // inside and beyond the knots
        let (v, d, dd) = s.evaluate(t);
        assert!((v - (1.5 - 2.0 * t + 0.75 * t * t)).abs() < 1e-9, "t {t}");
        assert!((d - (-2.0 + 1.5 * t)).abs() < 1e-8);
        assert!((dd - 1.5).abs() < 1e-7);
    }
    // Interpolation of rough data: through every knot, C² across knots.
    let rough: Vec<f64> = (0..40).map(|i| ((i * 37) % 11) as f64).collect();
    let s = NaturalQuinticSpline::new(&x, &rough).unwrap();
    for (i, &t) in x.iter().enumerate() {
        let (v, d, dd) = s.evaluate(t);
        assert!((v - rough[i]).abs() < 1e-9);
        assert!((d - s.first_derivatives()[i]).abs() < 1e-7);
        assert!((dd - s.second_derivatives()[i]).abs() < 1e-5);
        if i > 0 && i + 1 < x.len() {
            let (a, b) = (s.evaluate(t - 1e-9), s.evaluate(t + 1e-9));
            assert!(
                (a.2 - b.2).abs() < 1e-3 * (1.0 + dd.abs()),
                "curvature jumps at knot {i}"
            );
        }
    }
    // End conditions: third derivative zero at the ends (finite difference of the curvature).
    let n = x.len();
    let h = 1e-4;
    let d3_start = (s.evaluate(x[0] + h).2 - s.evaluate(x[0]).2) / h;
    let d3_end = (s.evaluate(x[n - 1]).2 - s.evaluate(x[n - 1] - h).2) / h;
    assert!(d3_start.abs() < 0.05 && d3_end.abs() < 0.05, "{d3_start} {d3_end}");
}

#[test]
fn derivatives_of_a_sinusoid_are_accurate() {
    // 1 Hz sampled at 60 Hz, as gait coordinates are: away from the natural ends the quintic's
    // slope is within 1e-6 and its curvature within 1e-4 of the truth (relative to the
    // amplitude of each); near the ends the natural conditions cost more.
    let dt = 1.0 / 60.0;
    let (t, x) = sine(1.0, dt, 181, 0.4);
    let s = NaturalQuinticSpline::new(&t, &x).unwrap();
    let w = 2.0 * PI;
    let (mut e1, mut e2) = (0.0f64, 0.0f64);
    let knots = t.iter().zip(s.first_derivatives().iter().zip(s.second_derivatives()));
    for (&ti, (&d1, &d2)) in knots.skip(30).take(121) {
        let arg = w * ti + 0.4;
        e1 = e1.max((d1 - w * arg.cos()).abs() / w);
        e2 = e2.max((d2 + w * w * arg.sin()).abs() / (w * w));
    }
    assert!(e1 < 1e-6, "slope error {e1:e}");
    assert!(e2 < 1e-4, "curvature error {e2:e}");
    // Through the filter (6 Hz passes 1 Hz at gain 0.99998) and the padded spline: a third of a
    // second (20 samples) in from the ends, within 2e-4 (slope) and 1e-3 (curvature). At the
    // ends OpenSim's point-reflection padding (value and slope kept, curvature mirrored) costs
    // more — up to ~5% of the slope and ~40% of the curvature at the very first sample; OpenSim
    // has the same end effect (see the subject01 test, whose first frame is the file's first).
    let f = ButterworthLowpass::new(3, 6.0, dt).unwrap();
    let d = smooth_and_differentiate(&t, &x, Some(&f)).unwrap();
    let error = |i: usize| {
        let arg = w * t[i] + 0.4;
        (
            (d.first[i] - w * arg.cos()).abs() / w,
            (d.second[i] + w * w * arg.sin()).abs() / (w * w),
        )
    };
    let (mut e1, mut e2) = (0.0f64, 0.0f64);
    for i in 20..t.len() - 20 {
        let (a, b) = error(i);
        e1 = e1.max(a);
        e2 = e2.max(b);
    }
    assert!(e1 < 2e-4, "filtered slope error {e1:e}");
    assert!(e2 < 1e-3, "filtered curvature error {e2:e}");
    let (mut e1, mut e2) = (0.0f64, 0.0f64);
    for i in (0..20).chain(t.len() - 20..t.len()) {
        let (a, b) = error(i);
        e1 = e1.max(a);
        e2 = e2.max(b);
    }
    assert!(e1 < 0.06, "filtered slope error at the ends {e1:e}");
    assert!(e2 < 0.5, "filtered curvature error at the ends {e2:e}");
}

#[test]
fn short_signals_do_not_panic() {
    let f = ButterworthLowpass::new(3, 6.0, 0.01).unwrap();
    for n in 0..=5 {
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let x: Vec<f64> = (0..n).map(|i| (i * i) as f64).collect();
        let _ = f.filtfilt(&x);
        let _ = lowpass_padded(&f, &x);
        let d = smooth_and_differentiate(&t, &x, Some(&f)).unwrap();
        assert_eq!(d.value.len(), n);
        assert!(d.first.iter().chain(&d.second).all(|v| v.is_finite()));
        let d = smooth_and_differentiate(&t, &x, None).unwrap();
        assert_eq!(d.value, x);
    }
    let one = NaturalQuinticSpline::new(&[1.0], &[4.0]).unwrap();
    assert_eq!(one.evaluate(7.0), (4.0, 0.0, 0.0));
    let two = NaturalQuinticSpline::new(&[0.0, 2.0], &[1.0, 5.0]).unwrap();
    assert_eq!(two.evaluate(1.0), (3.0, 2.0, 0.0));
    let three = NaturalQuinticSpline::new(&[0.0, 1.0, 2.0], &[0.0, 1.0, 4.0]).unwrap();
    assert!((three.evaluate(1.5).0 - 2.25).abs() < 1e-12); // a parabola is reproduced
    // Bad input is an error, not a panic.
    assert!(NaturalQuinticSpline::new(&[], &[]).is_err());
    assert!(NaturalQuinticSpline::new(&[0.0, 0.0, 1.0], &[1.0, 2.0, 3.0]).is_err());
    assert!(NaturalQuinticSpline::new(&[0.0, 1.0], &[1.0, f64::NAN]).is_err());
    assert!(smooth_and_differentiate(&[0.0, 1.0], &[1.0], None).is_err());
    assert_eq!(uniform_step(&[0.0]), Err((0, 0.0, 0.0)));
    assert!(uniform_step(&[0.0, 0.1, 0.3]).is_err());
    assert!((uniform_step(&[0.0, 0.1, 0.2]).unwrap() - 0.1).abs() < 1e-15);
}

/// OpenSim's InverseDynamicsTool filtered subject01's IK coordinates at 6 Hz and differentiated
/// them with its quintic GCV spline; the reference holds the q, u, u̇ it used at 5 frames.
#[test]
fn subject01_coordinates_match_opensims_filtering_and_differentiation() {
    let model = load_osim(&data("opensim/subject01_simbody.osim")).unwrap();
    let table = Storage::read(&data("opensim/subject01_walk1_ik.mot")).unwrap();
    let motion = coordinates_from_storage(&model, &table, AngleUnits::FromHeader).unwrap();
    let step = uniform_step(&motion.time).unwrap();
    let f = ButterworthLowpass::new(OPENSIM_FILTER_ORDER, 6.0, step).unwrap();
    let text = std::fs::read_to_string(data("reference/inverse_dynamics/subject01_id_inputs.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let (mut wq, mut wu, mut wa) = (0.0f64, 0.0f64, 0.0f64);
    for (c, coord) in model.coordinates.iter().enumerate() {
        let column: Vec<f64> = motion.frames.iter().map(|q| q[c]).collect();
        let d = smooth_and_differentiate(&motion.time, &column, Some(&f)).unwrap();
        let col = |p: &str| header.iter().position(|h| *h == format!("{p}_{}", coord.name)).unwrap();
        for row in &rows {
            let i = motion
                .time
                .iter()
                .enumerate()
                .min_by(|a, b| (a.1 - row[0]).abs().total_cmp(&(b.1 - row[0]).abs()))
                .unwrap()
                .0;
            wq = wq.max((d.value[i] - row[col("q")]).abs());
            wu = wu.max((d.first[i] - row[col("u")]).abs());
            wa = wa.max((d.second[i] - row[col("udot")]).abs());
        }
    }
    eprintln!("worst vs OpenSim: q {wq:.2e}, u {wu:.2e}, udot {wa:.2e} (rad or m, per s, per s²)");
    // OpenSim's frame times are 1e-6 s off the file's (0.4999993 vs 0.5), which alone moves u̇
    // by ~1e-5 and u by ~1e-6; the rest is the arithmetic of two implementations.
    // Measured: q 4.5e-6, u 6.3e-5, u̇ 1.7e-3.
    assert!(wq < 2e-5, "q {wq:e}");
    assert!(wu < 5e-4, "u {wu:e}");
    assert!(wa < 1e-2, "udot {wa:e}");
}
