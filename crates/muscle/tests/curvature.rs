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
