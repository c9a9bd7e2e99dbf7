//! The normalized curves: Delp 1990 tables at their knots (and the model file's splines equal
//! them), the force–velocity shortening branch (1 − |x|)/(1 + 4|x|), the Thelen 2003 curves'
//! defining points, C¹ tendon junction, derivatives against finite differences, and the tendon
//! inverse.

use std::path::{Path, PathBuf};

use sinew_core::model::MuscleClass;
use sinew_core::osim::load_osim;
use sinew_muscle::curves::*;

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data").join(rel)
}

fn thelen_gait2392() -> MuscleCurves {
    MuscleCurves::thelen2003(0.033, 0.6, 0.5, 4.0, 0.3, 1.8).unwrap()
}

#[test]
fn delp_tables_pass_through_their_points() {
    let c = MuscleCurves::delp1990();
    for (x, y) in DELP_TENDON_X.iter().zip(DELP_TENDON_Y) {
        assert!((c.tendon.evaluate(*x).0 - y).abs() < 1e-9, "tendon at {x}");
    }
    for (x, y) in DELP_ACTIVE_X.iter().zip(DELP_ACTIVE_Y) {
        assert!((c.active.evaluate(*x).0 - y).abs() < 1e-9, "active at {x}");
    }
    for (x, y) in DELP_PASSIVE_X.iter().zip(DELP_PASSIVE_Y) {
        assert!((c.passive.evaluate(*x).0 - y).abs() < 1e-9, "passive at {x}");
    }
    for (x, y) in delp_force_velocity_x().iter().zip(DELP_FORCE_VELOCITY_Y) {
        assert!((c.velocity.evaluate(*x).0 - y).abs() < 1e-9, "fv at {x}");
    }
    // Peak of the active curve is near optimal length, the tendon reaches F0 near 3.3% strain.
    assert!((c.active.evaluate(1.0).0 - 1.0).abs() < 0.02);
    let e1 = c.tendon.strain_for_force(1.0).unwrap();
    assert!((0.03..0.04).contains(&e1), "{e1}");
}

#[test]
fn force_velocity_shortening_branch_is_hill_hyperbola() {
    let c = MuscleCurves::delp1990();
    let x = delp_force_velocity_x();
    for &xi in &x[1..=21] {
        let hill = (1.0 - xi.abs()) / (1.0 + 4.0 * xi.abs());
        assert!((c.velocity.evaluate(xi).0 - hill).abs() < 1e-6, "table at {xi}");
    }
    // Between knots the spline stays close to the hyperbola (away from the kink at 0, where the
    // spline joins the much steeper lengthening branch).
    for k in 0..180 {
        let xi = -0.995 + k as f64 * 0.005;
        let hill = (1.0 - xi.abs()) / (1.0 + 4.0 * xi.abs());
        assert!((c.velocity.evaluate(xi).0 - hill).abs() < 2e-3, "spline at {xi}");
    }
    // Thelen's curve with A_f = 0.25 is exactly the hyperbola.
    let t = ForceVelocity::Thelen {
        shape: 0.25,
        max_lengthening_force: 1.4,
    };
    for k in 0..=1000 {
        let xi = -(k as f64) / 1000.0;
        let hill = (1.0 - xi.abs()) / (1.0 + 4.0 * xi.abs());
        assert!((t.evaluate(xi).0 - hill).abs() < 1e-14);
    }
    // Saturation: beyond the table's end the value holds; Thelen's tends to F_len.
    assert_eq!(c.velocity.evaluate(5.0).0, c.velocity.evaluate(1.0).0);
    assert_eq!(c.velocity.evaluate(-3.0).0, 0.0);
    assert!((t.evaluate(1e6).0 - 1.4).abs() < 1e-4);
}

#[test]
fn thelen_curves_hit_their_defining_points() {
    let c = thelen_gait2392();
    let TendonForceLength::Thelen { toe_strain, .. } = c.tendon else {
        panic!()
    };
    assert!((c.tendon.evaluate(0.033).0 - 1.0).abs() < 1e-12, "F0 at ε0ᵀ");
    assert!((c.tendon.evaluate(toe_strain).0 - THELEN_TOE_FORCE).abs() < 1e-12);
    assert!((toe_strain / 0.033 - 0.6086).abs() < 1e-3);
    // C¹ at the toe junction: slopes from both sides agree.
    let left = c.tendon.evaluate(toe_strain * (1.0 - 1e-12)).1;
    let right = c.tendon.evaluate(toe_strain * (1.0 + 1e-12)).1;
    assert!((left - right).abs() < 1e-6 * right, "{left} vs {right}");
    assert_eq!(c.tendon.evaluate(-0.01), (0.0, 0.0));
    assert!((c.active.evaluate(1.0).0 - 1.0).abs() < 1e-15);
    assert!((c.active.evaluate(1.5).0 - (-0.25f64 / 0.5).exp()).abs() < 1e-15);
    assert!((c.passive.evaluate(1.6).0 - 1.0).abs() < 1e-12, "F0 at 1 + ε0ᴹ");
    assert_eq!(c.passive.evaluate(0.9).0, 0.0);
    assert!((c.velocity.evaluate(0.0).0 - 1.0).abs() < 1e-15);
    assert_eq!(c.velocity.evaluate(-1.0).0, 0.0);
    // Lengthening slope is 2(1 + A_f)/A_f at 0+, shortening (1 + A_f)/A_f at 0−.
    assert!((c.velocity.evaluate(1e-12).1 - 2.0 * 1.3 / 0.3).abs() < 1e-6);
    assert!((c.velocity.evaluate(-1e-12).1 - 1.3 / 0.3).abs() < 1e-6);
}

#[test]
fn derivatives_match_finite_differences() {
    for c in [thelen_gait2392(), MuscleCurves::delp1990()] {
        let h = 1e-7;
        let check = |f: &dyn Fn(f64) -> (f64, f64), x: f64, what: &str| {
            let fd = (f(x + h).0 - f(x - h).0) / (2.0 * h);
            let d = f(x).1;
            assert!((fd - d).abs() < 1e-4 * (1.0 + d.abs()), "{what} at {x}: {d} vs {fd}");
        };
        for k in 1..40 {
            let s = k as f64 * 0.001 + 0.00037;
            check(&|x| c.tendon.evaluate(x), s, "tendon");
        }
        for k in 0..60 {
            let l = 0.45 + k as f64 * 0.02 + 0.0013;
            check(&|x| c.active.evaluate(x), l, "active");
            check(&|x| c.passive.evaluate(x), l, "passive");
        }
        for k in 0..38 {
            let v = -0.93 + k as f64 * 0.05 + 0.0017;
            check(&|x| c.velocity.evaluate(x), v, "velocity");
        }
    }
}

#[test]
fn tendon_inverse_round_trips() {
    for c in [thelen_gait2392(), MuscleCurves::delp1990()] {
        for k in 1..200 {
            let f = k as f64 * 0.01;
            let e = c.tendon.strain_for_force(f).unwrap();
            assert!((c.tendon.evaluate(e).0 - f).abs() < 1e-10, "f {f}");
        }
        assert_eq!(c.tendon.strain_for_force(0.0), Some(0.0));
        assert_eq!(c.tendon.strain_for_force(-1.0), None);
        assert_eq!(c.tendon.strain_for_force(f64::NAN), None);
    }
}

#[test]
fn curves_follow_the_muscle_class() {
    let delp = load_osim(&data("opensim/BothLegs_delp1990.osim")).unwrap();
    let tables = MuscleCurves::delp1990();
    let m = delp.muscles.iter().find(|m| m.name == "GMED1").unwrap();
    assert_eq!(m.class, MuscleClass::Schutte1993);
    let (c, src) = MuscleCurves::from_muscle(m).unwrap();
    assert_eq!(src, CurveSource::Delp1990 { fallbacks: 0 });
    // The file's own splines are the tabulated Delp curves.
    for x in [0.005, 0.011, 0.5, 0.8, 1.0, 1.3, 1.5] {
        assert!((c.tendon.evaluate(x / 20.0).0 - tables.tendon.evaluate(x / 20.0).0).abs() < 1e-9);
        assert!((c.active.evaluate(x).0 - tables.active.evaluate(x).0).abs() < 1e-9);
        assert!((c.passive.evaluate(x).0 - tables.passive.evaluate(x).0).abs() < 1e-9);
    }
    // SOLSTIF's tendon is much stiffer: read from the file, not the table.
    let sol = delp.muscles.iter().find(|m| m.name == "SOLSTIF").unwrap();
    let (cs, _) = MuscleCurves::from_muscle(sol).unwrap();
    assert!(cs.tendon.evaluate(0.005).0 > 10.0 * tables.tendon.evaluate(0.005).0);
    // A Schutte muscle without curves falls back to the tables.
    let mut bare = m.clone();
    bare.curves.clear();
    assert_eq!(
        MuscleCurves::from_muscle(&bare).unwrap().1,
        CurveSource::Delp1990 { fallbacks: 3 }
    );

    let gait = load_osim(&data("opensim/gait2392_thelen2003muscle.osim")).unwrap();
    let (c, src) = MuscleCurves::from_muscle(&gait.muscles[0]).unwrap();
    assert_eq!(src, CurveSource::Thelen2003);
    assert_eq!(c, thelen_gait2392());

    let millard = load_osim(&data("opensim/gait2392_millard2012muscle.osim")).unwrap();
    let (c, src) = MuscleCurves::from_muscle(&millard.muscles[0]).unwrap();
    assert_eq!(src, CurveSource::ThelenForMillard);
    use thelen_defaults as d;
    let expect = MuscleCurves::thelen2003(
        d::FMAX_TENDON_STRAIN,
        d::FMAX_MUSCLE_STRAIN,
        d::KSHAPE_ACTIVE,
        d::KSHAPE_PASSIVE,
        d::AF,
        d::FLEN,
    )
    .unwrap();
    assert_eq!(c, expect);

    // A bad Thelen parameter is an error, not a panic.
    let mut bad = gait.muscles[0].clone();
    bad.parameters.insert("FmaxTendonStrain".into(), -0.1);
    assert!(MuscleCurves::from_muscle(&bad).is_err());
    bad.parameters.insert("FmaxTendonStrain".into(), f64::NAN);
    assert!(MuscleCurves::from_muscle(&bad).is_err());
    assert!(MuscleCurves::thelen2003(0.033, 0.6, 0.5, 4.0, 0.3, 1.0).is_err());
}
