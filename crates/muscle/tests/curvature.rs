//! The curves' second derivatives (`evaluate2`, used by the equilibrium solver's Halley steps):
//! value and slope equal `evaluate`'s, curvature matches finite differences of the slope, and the
//! tendon's compliance is the inverse of its slope.

use sinew_muscle::curves::*;

fn curves() -> [MuscleCurves; 2] {
    [
        MuscleCurves::thelen2003(0.033, 0.6, 0.5, 4.0, 0.3, 1.8).unwrap(),
        MuscleCurves::delp1990(),
    ]
}

fn check(f: &dyn Fn(f64) -> (f64, f64), f2: &dyn Fn(f64) -> (f64, f64, f64), x: f64, what: &str) {
    let (v, d) = f(x);
    let (v2, d2, c) = f2(x);
    assert!(
        (v - v2).abs() <= 1e-14 * (1.0 + v.abs()),
        "{what} value at {x}: {v} vs {v2}"
    );
    assert!(
        (d - d2).abs() <= 1e-12 * (1.0 + d.abs()),
        "{what} slope at {x}: {d} vs {d2}"
    );
    let h = 1e-6;
    let fd = (f(x + h).1 - f(x - h).1) / (2.0 * h);
    assert!(
        (fd - c).abs() < 1e-4 * (1.0 + c.abs()),
        "{what} curvature at {x}: {c} vs {fd}"
    );
}

#[test]
fn curvature_matches_finite_differences_of_the_slope() {
    for c in curves() {
        for k in 1..40 {
            let s = k as f64 * 0.001 + 0.00037;
            check(&|x| c.tendon.evaluate(x), &|x| c.tendon.evaluate2(x), s, "tendon");
        }
        for k in 0..60 {
            let l = 0.45 + k as f64 * 0.02 + 0.0013;
            check(&|x| c.active.evaluate(x), &|x| c.active.evaluate2(x), l, "active");
            check(&|x| c.passive.evaluate(x), &|x| c.passive.evaluate2(x), l, "passive");
        }
        for k in 0..38 {
            let v = -0.93 + k as f64 * 0.05 + 0.0017;
            check(&|x| c.velocity.evaluate(x), &|x| c.velocity.evaluate2(x), v, "velocity");
        }
        // Clamped and saturated regions have no slope and no curvature.
        assert_eq!(c.tendon.evaluate2(-0.01), (0.0, 0.0, 0.0));
        assert_eq!(c.velocity.evaluate2(-3.0), (0.0, 0.0, 0.0));
    }
}

#[test]
fn tendon_compliance_is_the_inverse_slope() {
    let [thelen, delp] = curves();
    for k in 0..=50 {
        let f = k as f64 * 0.03;
        let (e, compliance) = thelen.tendon.closed_form_strain_and_compliance(f).unwrap();
        assert_eq!(Some(e), thelen.tendon.closed_form_strain(f));
        let slope = thelen.tendon.evaluate(e).1;
        if f > 0.0 {
            assert!(
                (compliance * slope - 1.0).abs() < 1e-12,
                "f {f}: {compliance} vs 1/{slope}"
            );
        }
    }
    assert_eq!(thelen.tendon.closed_form_strain_and_compliance(-1.0), None);
    assert_eq!(delp.tendon.closed_form_strain_and_compliance(0.5), None);
}

/// `evaluate3`'s first three values are `evaluate2`'s, and its third derivative matches finite
/// differences of the curvature (NaN for the Delp tables, whose third derivative the solver does
/// not use).
fn check3(f2: &dyn Fn(f64) -> (f64, f64, f64), f3: &dyn Fn(f64) -> [f64; 4], x: f64, what: &str, table: bool) {
    let (v, d, c) = f2(x);
    let [v3, d3, c3, t] = f3(x);
    assert_eq!((v, d, c), (v3, d3, c3), "{what} at {x}");
    if table {
        assert!(t.is_nan(), "{what} at {x}: {t}");
        return;
    }
    let h = 1e-6;
    let fd = (f2(x + h).2 - f2(x - h).2) / (2.0 * h);
    assert!(
        (fd - t).abs() < 1e-4 * (1.0 + t.abs()),
        "{what} third derivative at {x}: {t} vs {fd}"
    );
}

#[test]
fn third_derivatives_match_finite_differences_of_the_curvature() {
    for (c, table) in curves().into_iter().zip([false, true]) {
        for k in 1..40 {
            let s = k as f64 * 0.001 + 0.00037;
            check3(
                &|x| c.tendon.evaluate2(x),
                &|x| c.tendon.evaluate3(x),
                s,
                "tendon",
                table,
            );
        }
        for k in 0..60 {
            let l = 0.45 + k as f64 * 0.02 + 0.0013;
            check3(
                &|x| c.active.evaluate2(x),
                &|x| c.active.evaluate3(x),
                l,
                "active",
                table,
            );
            check3(
                &|x| c.passive.evaluate2(x),
                &|x| c.passive.evaluate3(x),
                l,
                "passive",
                table,
            );
        }
        for k in 0..38 {
            let v = -0.93 + k as f64 * 0.05 + 0.0017;
            check3(
                &|x| c.velocity.evaluate2(x),
                &|x| c.velocity.evaluate3(x),
                v,
                "velocity",
                table,
            );
        }
    }
}

#[test]
fn pieces_rates_and_derivative_maxima() {
    let [thelen, delp] = curves();
    // Thelen pieces: slack, toe, linear tendon; slack, taut passive fibre; stalled, shortening,
    // lengthening fibre.
    let TendonForceLength::Thelen { toe_strain, .. } = thelen.tendon else {
        panic!("Thelen tendon");
    };
    let t = &thelen.tendon;
    assert_eq!(
        [t.piece(-0.01), t.piece(0.5 * toe_strain), t.piece(2.0 * toe_strain)],
        [0, 1, 2]
    );
    assert_ne!(thelen.passive.piece(0.9), thelen.passive.piece(1.1));
    let v = &thelen.velocity;
    assert_eq!([v.piece(-1.5), v.piece(-0.5), v.piece(0.5)], [0, 1, 2]);
    for (rate, finite) in [
        (thelen.tendon.rate(), true),
        (thelen.active.rate(), true),
        (thelen.passive.rate(), true),
        (thelen.velocity.rate(), true),
        (delp.tendon.rate(), false),
        (delp.active.rate(), false),
        (delp.passive.rate(), false),
        (delp.velocity.rate(), false),
    ] {
        assert_eq!(rate.is_finite(), finite, "{rate}");
    }
    // Within a piece each derivative of the exponentials and of g^ce changes relative to itself
    // at most at the curve's rate.
    let h = 1e-7;
    for k in 1..40 {
        let s = k as f64 * 0.0009 + 0.0001;
        let [_, d1, d2, d3] = t.evaluate3(s);
        let [_, e1, e2, e3] = t.evaluate3(s + h);
        for (a, b) in [(d1, e1), (d2, e2), (d3, e3)] {
            if a != 0.0 && t.piece(s) == t.piece(s + h) {
                assert!(((b / a).ln() / h).abs() <= t.rate() * (1.0 + 1e-6), "tendon at {s}");
            }
        }
    }
    for k in 0..38 {
        let x = -0.93 + k as f64 * 0.05 + 0.0017;
        let [_, d1, d2, d3] = v.evaluate3(x);
        let [_, e1, e2, e3] = v.evaluate3(x + h);
        for (a, b) in [(d1, e1), (d2, e2), (d3, e3)] {
            assert!(((b / a).ln() / h).abs() <= v.rate() * (1.0 + 1e-6), "velocity at {x}");
        }
    }
    // The active curve's derivatives stay within their maxima over every length.
    let m = thelen.active.derivative_maxima();
    let mut worst = [0.0f64; 3];
    for k in 0..=40_000 {
        let l = -1.0 + k as f64 * 1e-4;
        let [_, d1, d2, d3] = thelen.active.evaluate3(l);
        for (w, d) in worst.iter_mut().zip([d1, d2, d3]) {
            *w = w.max(d.abs());
        }
    }
    for i in 0..3 {
        assert!(
            worst[i] <= m[i] && worst[i] > 0.99 * m[i],
            "{i}: {} vs {}",
            worst[i],
            m[i]
        );
    }
    assert!(delp.active.derivative_maxima().iter().all(|v| v.is_infinite()));
}
