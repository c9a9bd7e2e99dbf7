//! The musculotendon (eqs 1–7): residual of eq 6 over dense grids, f^max ≥ f^min ≥ 0,
//! velocity dependence of f^max, the inverse (force → activation, force → fibre length), the
//! saturated no-equilibrium case, bad input, forward repetition, edits and PCSA.

use std::path::{Path, PathBuf};

use sinew_core::default_model::default_model;
use sinew_core::osim::load_osim;
use sinew_muscle::curves::{CurveSource, MuscleCurves};
use sinew_muscle::pcsa::{belly_radius, pcsa, rendering_radius};
use sinew_muscle::*;

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data").join(rel)
}

/// Thelen (gait2392 soleus, glut_med1, semimem: pennated, long tendon, short tendon) and Delp
/// (BothLegs GMED1, SOLSTIF) musculotendons.
fn sample_muscles() -> Vec<Musculotendon> {
    let gait = load_osim(&data("opensim/gait2392_thelen2003muscle.osim")).unwrap();
    let delp = load_osim(&data("opensim/BothLegs_delp1990.osim")).unwrap();
    let mut out = Vec::new();
    for n in ["soleus_r", "glut_med1_r", "semimem_r", "rect_fem_r"] {
        out.push(Musculotendon::from_muscle(&gait.muscles[gait.muscle_index(n).unwrap()]).unwrap());
    }
    for n in ["GMED1", "SOLSTIF", "VASINT"] {
        out.push(Musculotendon::from_muscle(&delp.muscles[delp.muscle_index(n).unwrap()]).unwrap());
    }
    out
}

fn grid_lengths(mt: &Musculotendon) -> impl Iterator<Item = f64> + '_ {
    let lo = mt.tendon_slack_length + 0.3 * mt.optimal_fiber_length;
    let hi = mt.tendon_slack_length * 1.06 + 1.8 * mt.optimal_fiber_length;
    (0..=60).map(move |k| lo + (hi - lo) * k as f64 / 60.0)
}

#[test]
fn equilibrium_residual_is_tiny_over_a_dense_grid() {
    let (mut solved, mut clamped, mut worst) = (0, 0, 0.0f64);
    for mt in sample_muscles() {
        let vo = mt.max_fiber_velocity();
        for lmt in grid_lengths(&mt) {
            for kv in -12..=15 {
                let v = kv as f64 * 0.1 * vo;
                for a in [0.0, 0.01, 0.3, 0.7, 1.0] {
                    for vel in [Velocity::Fiber(v), Velocity::Musculotendon(v)] {
                        let s = mt.equilibrium(lmt, a, vel, 1.0).unwrap();
                        assert!(s.fiber_length.is_finite() && s.tendon_force.is_finite());
                        match s.status {
                            Status::Equilibrium => {
                                solved += 1;
                                let r = s.residual.abs() / mt.max_isometric_force;
                                worst = worst.max(r);
                                assert!(r < 1e-8, "{} lmt {lmt} v {v} a {a}: residual {r}", mt.name);
                                // The reported forces satisfy eq 1 and the geometry.
                                let eq1 = s.tendon_force
                                    - (s.active_fiber_force + s.passive_fiber_force) * s.pennation_angle.cos();
                                assert!(eq1.abs() < 1e-8 * mt.max_isometric_force);
                                let lmt2 = s.fiber_length * s.pennation_angle.cos() + s.tendon_length;
                                assert!((lmt2 - lmt).abs() < 1e-12);
                                let h = mt.optimal_fiber_length * mt.pennation_angle_at_optimal.sin();
                                assert!((s.fiber_length * s.pennation_angle.sin() - h).abs() < 1e-12);
                            }
                            Status::FiberAtMinimumLength => clamped += 1,
                        }
                    }
                }
            }
        }
    }
    eprintln!("{solved} equilibria (worst residual {worst:.2e} F0), {clamped} saturated");
    assert!(solved > 20 * clamped);
}

#[test]
fn finite_difference_velocity_is_eq5() {
    for mt in sample_muscles() {
        for lmt in grid_lengths(&mt).step_by(6) {
            let st = mt.equilibrium(lmt, 1.0, Velocity::Static, 1.0).unwrap();
            for dl in [-0.02, -0.005, 0.0, 0.004, 0.03] {
                let prev = st.fiber_length + dl * mt.optimal_fiber_length;
                let dt = 0.01;
                let v = Velocity::FiniteDifference {
                    previous_fiber_length: prev,
                    dt,
                };
                let s = mt.equilibrium(lmt, 1.0, v, 1.0).unwrap();
                if s.status == Status::Equilibrium {
                    assert!(s.residual.abs() < 1e-8 * mt.max_isometric_force);
                    assert!((s.fiber_velocity - (s.fiber_length - prev) / dt).abs() < 1e-9);
                }
                // l_prev at the static solution: v = 0 solves eq 6, the static state.
                if dl == 0.0 {
                    assert!((s.fiber_length - st.fiber_length).abs() < 1e-12);
                    assert!((s.tendon_force - st.tendon_force).abs() < 1e-8 * mt.max_isometric_force);
                }
            }
        }
    }
}

#[test]
fn limits_are_ordered_and_non_negative_everywhere() {
    for mt in sample_muscles() {
        let vo = mt.max_fiber_velocity();
        for lmt in grid_lengths(&mt) {
            for kv in -12..=15 {
                let v = Velocity::Fiber(kv as f64 * 0.1 * vo);
                let (lo, hi) = mt.force_limits(lmt, v, 1.0).unwrap();
                assert!(lo.tendon_force >= 0.0, "{} f^min {}", mt.name, lo.tendon_force);
                assert!(hi.tendon_force >= lo.tendon_force - 1e-9 * mt.max_isometric_force);
                let mid = mt.equilibrium(lmt, 0.5, v, 1.0).unwrap();
                assert!(mid.tendon_force <= hi.tendon_force + 1e-9 * mt.max_isometric_force);
                assert!(mid.tendon_force >= lo.tendon_force - 1e-9 * mt.max_isometric_force);
            }
        }
    }
}

#[test]
fn max_force_falls_with_shortening_and_saturates_with_lengthening() {
    for mt in sample_muscles() {
        // Near the plateau of the force–length curve, tendon taut.
        let lmt = mt.tendon_slack_length * 1.02 + mt.optimal_fiber_length * (mt.pennation_angle_at_optimal.cos());
        let vo = mt.max_fiber_velocity();
        let fmax = |v: f64| {
            mt.equilibrium(lmt, 1.0, Velocity::Fiber(v * vo), 1.0)
                .unwrap()
                .tendon_force
        };
        let f0 = fmax(0.0);
        let mut prev = f0;
        for k in 1..=10 {
            let f = fmax(-0.1 * k as f64);
            assert!(f < prev, "{}: f^max must fall with shortening speed", mt.name);
            prev = f;
        }
        assert!(fmax(-1.0) <= fmax(0.0) * 0.05 + mt.max_isometric_force * 0.05);
        let mut prev = f0;
        let mut prev_gain = f64::INFINITY;
        for k in 1..=20 {
            let f = fmax(0.1 * k as f64);
            assert!(f >= prev, "{}: f^max must rise with lengthening", mt.name);
            let gain = f - prev;
            assert!(
                gain <= prev_gain + 1e-6 * mt.max_isometric_force,
                "{}: gains shrink",
                mt.name
            );
            prev_gain = gain;
            prev = f;
        }
        assert!(fmax(2.0) > 1.3 * f0);
        // Saturation: going from 2 v^o to 20 v^o adds almost nothing.
        assert!(fmax(20.0) - fmax(2.0) < 0.1 * f0, "{}", mt.name);
        // Eq 5 with the same trend: l_prev above the static length is shortening.
        let st = mt.equilibrium(lmt, 1.0, Velocity::Static, 1.0).unwrap();
        let fd = |dl: f64| {
            let v = Velocity::FiniteDifference {
                previous_fiber_length: st.fiber_length + dl,
                dt: 0.01,
            };
            mt.equilibrium(lmt, 1.0, v, 1.0).unwrap().tendon_force
        };
        assert!(fd(0.002) < st.tendon_force && fd(-0.002) > st.tendon_force);
        // f^min does not depend on speed.
        let lo0 = mt.equilibrium(lmt, 0.0, Velocity::Static, 1.0).unwrap().tendon_force;
        let lo1 = mt
            .equilibrium(lmt, 0.0, Velocity::Fiber(-0.5 * vo), 1.0)
            .unwrap()
            .tendon_force;
        assert_eq!(lo0, lo1);
    }
}

#[test]
fn inverse_recovers_activation_and_fibre_length() {
    for mt in sample_muscles() {
        for lmt in grid_lengths(&mt).step_by(5) {
            for vel in [
                Velocity::Static,
                Velocity::Fiber(-0.2 * mt.max_fiber_velocity()),
                Velocity::Musculotendon(0.1),
            ] {
                for a in [0.05, 0.3, 0.8, 1.0] {
                    let s = mt.equilibrium(lmt, a, vel, 0.9).unwrap();
                    let f0 = mt.max_isometric_force;
                    if s.status != Status::Equilibrium || s.tendon_force < 1e-3 * f0 {
                        continue;
                    }
                    if s.active_fiber_force < 1e-3 * f0 {
                        // No (or hardly any) active force: activation is not determined. Where
                        // it is exactly zero (a Delp fibre beyond 1.62 l^m_o) that is an error.
                        if s.active_fiber_force == 0.0 {
                            let e = mt.activation_for_force(lmt, s.tendon_force, vel, 0.9);
                            assert!(matches!(e, Err(HillError::NoActiveForce { .. })));
                        }
                        continue;
                    }
                    let l = mt.fiber_length_for_force(lmt, s.tendon_force).unwrap();
                    assert!(
                        (l - s.fiber_length).abs() < 1e-9,
                        "{} l {l} vs {}",
                        mt.name,
                        s.fiber_length
                    );
                    let ai = mt.activation_for_force(lmt, s.tendon_force, vel, 0.9).unwrap();
                    assert!((ai - a).abs() < 1e-6, "{} lmt {lmt}: a {a} → {ai}", mt.name);
                }
            }
            // Above f^max the inverse says a > 1, below f^min a < 0.
            let (lo, hi) = mt.force_limits(lmt, Velocity::Static, 1.0).unwrap();
            if hi.status == Status::Equilibrium && hi.tendon_force > 0.01 * mt.max_isometric_force {
                let a = mt.activation_for_force(lmt, hi.tendon_force * 1.1, Velocity::Static, 1.0);
                if let Ok(a) = a {
                    assert!(a > 1.0);
                }
            }
            if lo.tendon_force > 0.05 * mt.max_isometric_force {
                // (A Delp fibre beyond 1.62 l^m_o has no active force at all: a typed error.)
                match mt.activation_for_force(lmt, lo.tendon_force * 0.9, Velocity::Static, 1.0) {
                    Ok(a) => assert!(a < 0.0),
                    Err(e) => assert!(matches!(e, HillError::NoActiveForce { .. }), "{e}"),
                }
            }
        }
    }
}

#[test]
fn fatigue_factor_scales_only_the_contractile_force() {
    let mt = &sample_muscles()[1];
    let lmt = mt.tendon_slack_length * 1.02 + mt.optimal_fiber_length;
    let fresh = mt.equilibrium(lmt, 1.0, Velocity::Static, 1.0).unwrap();
    let tired = mt.equilibrium(lmt, 1.0, Velocity::Static, 0.5).unwrap();
    let half = mt.equilibrium(lmt, 0.5, Velocity::Static, 1.0).unwrap();
    assert!(tired.tendon_force < fresh.tendon_force);
    assert!((tired.tendon_force - half.tendon_force).abs() < 1e-9);
    let (lo_fresh, _) = mt.force_limits(lmt, Velocity::Static, 1.0).unwrap();
    let (lo_tired, _) = mt.force_limits(lmt, Velocity::Static, 0.3).unwrap();
    assert_eq!(lo_fresh.tendon_force, lo_tired.tendon_force);
}

fn params(f0: f64, lo: f64, lts: f64, a0: f64, vmax: f64) -> MusculotendonParameters {
    MusculotendonParameters {
        name: "test".into(),
        max_isometric_force: f0,
        optimal_fiber_length: lo,
        tendon_slack_length: lts,
        pennation_angle_at_optimal: a0,
        max_contraction_velocity: vmax,
    }
}

#[test]
fn bad_parameters_and_inputs_are_errors_not_panics() {
    let curves = MuscleCurves::thelen2003(0.033, 0.6, 0.5, 4.0, 0.3, 1.8).unwrap();
    let src = CurveSource::Thelen2003;
    for p in [
        params(0.0, 0.1, 0.2, 0.1, 10.0),
        params(-5.0, 0.1, 0.2, 0.1, 10.0),
        params(100.0, 0.0, 0.2, 0.1, 10.0),
        params(100.0, -0.1, 0.2, 0.1, 10.0),
        params(100.0, 0.1, 0.0, 0.1, 10.0),
        params(100.0, 0.1, -0.2, 0.1, 10.0),
        params(f64::NAN, 0.1, 0.2, 0.1, 10.0),
        params(100.0, f64::NAN, 0.2, 0.1, 10.0),
        params(100.0, 0.1, f64::NAN, 0.1, 10.0),
        params(100.0, 0.1, 0.2, f64::NAN, 10.0),
        params(100.0, 0.1, 0.2, 1.6, 10.0),
        params(100.0, 0.1, 0.2, 0.1, 0.0),
        params(f64::INFINITY, 0.1, 0.2, 0.1, 10.0),
    ] {
        let e = Musculotendon::new(p.clone(), curves.clone(), src);
        assert!(matches!(e, Err(HillError::InvalidParameter { .. })), "{p:?}");
        assert!(!e.unwrap_err().to_string().is_empty());
    }
    // Through the model: a muscle with F0 = 0 in the file is an error naming it.
    let mut model = default_model();
    model.muscles[3].max_isometric_force = 0.0;
    let e = HillModel::new(&model).unwrap_err();
    assert!(e.to_string().contains(&model.muscles[3].name), "{e}");

    let mt = Musculotendon::new(params(1000.0, 0.1, 0.2, 0.2, 10.0), curves, src).unwrap();
    let invalid = |r: Result<FiberState, HillError>| matches!(r, Err(HillError::InvalidInput { .. }));
    assert!(invalid(mt.equilibrium(f64::NAN, 1.0, Velocity::Static, 1.0)));
    assert!(invalid(mt.equilibrium(-0.3, 1.0, Velocity::Static, 1.0)));
    assert!(invalid(mt.equilibrium(f64::INFINITY, 1.0, Velocity::Static, 1.0)));
    assert!(invalid(mt.equilibrium(0.3, f64::NAN, Velocity::Static, 1.0)));
    assert!(invalid(mt.equilibrium(0.3, 1.5, Velocity::Static, 1.0)));
    assert!(invalid(mt.equilibrium(0.3, -0.1, Velocity::Static, 1.0)));
    assert!(invalid(mt.equilibrium(0.3, 1.0, Velocity::Static, f64::NAN)));
    assert!(invalid(mt.equilibrium(0.3, 1.0, Velocity::Fiber(f64::NAN), 1.0)));
    let fd = |p: f64, dt: f64| Velocity::FiniteDifference {
        previous_fiber_length: p,
        dt,
    };
    assert!(invalid(mt.equilibrium(0.3, 1.0, fd(0.1, 0.0), 1.0)));
    assert!(invalid(mt.equilibrium(0.3, 1.0, fd(0.1, f64::NAN), 1.0)));
    assert!(invalid(mt.equilibrium(0.3, 1.0, fd(f64::NAN, 0.01), 1.0)));
    assert!(mt.fiber_length_for_force(0.3, f64::NAN).is_err());
    assert!(mt.fiber_length_for_force(0.3, -1.0).is_err());
    assert!(mt.fiber_length_for_force(f64::NAN, 10.0).is_err());
    assert!(mt.activation_for_force(f64::NAN, 10.0, Velocity::Static, 1.0).is_err());

    // l^mt shorter than the tendon slack length: documented saturation, fibre at its minimum,
    // slack tendon, zero force, nothing NaN.
    for lmt in [0.19, 0.1, 1e-300, 0.2] {
        for a in [0.0, 1.0] {
            let s = mt.equilibrium(lmt, a, Velocity::Static, 1.0).unwrap();
            if a > 0.0 {
                assert_eq!(s.status, Status::FiberAtMinimumLength);
            }
            assert_eq!(s.tendon_force, 0.0);
            assert!((s.fiber_length - mt.min_fiber_length()).abs() < 1e-15 || s.status == Status::Equilibrium);
            assert!(s.fiber_length.is_finite() && s.pennation_angle.is_finite() && s.residual.is_finite());
        }
    }
    // Extreme but finite inputs never panic and give finite numbers.
    for lmt in [1e-12, 0.2000001, 0.25, 10.0, 1e12] {
        for v in [-1e300, -1.0, 0.0, 1.0, 1e300] {
            for vel in [
                Velocity::Fiber(v),
                Velocity::Musculotendon(v),
                fd(0.1, 1e-300),
                fd(1e6, 1e6),
            ] {
                if let Ok(s) = mt.equilibrium(lmt, 1.0, vel, 1.0) {
                    assert!(s.tendon_force.is_finite() && s.fiber_length.is_finite(), "{lmt} {v}");
                }
            }
        }
    }
}

#[test]
fn workspace_limits_forward_repetition_and_edits() {
    let model = default_model();
    let plan = GeometryPlan::new(&model).unwrap();
    let mut geo = MuscleGeometry::new(&model, &plan);
    let hill = HillModel::new(&model).unwrap();
    assert_eq!(hill.len(), 86);
    let mut limits = ForceLimits::new(&hill);
    let edits = MuscleEdits::for_model(&model);
    let mut q = model.default_coordinates();
    geo.update(&model, &plan, &q);
    limits.compute(&hill, &geo.lengths, Some(0.01), &edits).unwrap();
    assert!(!limits.has_previous);
    let static_max = limits.max.clone();
    for m in 0..86 {
        let (lo, hi) = hill.muscles[m]
            .force_limits(geo.lengths[m], Velocity::Static, 1.0)
            .unwrap();
        assert_eq!(limits.min[m], lo.tendon_force);
        assert_eq!(limits.max[m], hi.tendon_force);
        assert!(limits.max[m] >= limits.min[m] && limits.min[m] >= 0.0);
    }
    // Accept f^max as the solved force: l^m_prev is the fibre length at f^max, so at the same
    // pose the next sample's a = 1 solution has v = 0 and equals the static f^max.
    let forces = limits.max.clone();
    limits.accept_forces(&hill, &geo.lengths, &forces, &edits).unwrap();
    assert!(limits.has_previous);
    for m in 0..86 {
        assert!((limits.previous_fiber_length[m] - limits.fiber_length_at_max[m]).abs() < 1e-9);
    }
    limits.compute(&hill, &geo.lengths, Some(0.01), &edits).unwrap();
    for ((f, s), mt) in limits.max.iter().zip(&static_max).zip(&hill.muscles) {
        assert!((f - s).abs() < 1e-6 * mt.max_isometric_force);
    }
    // Move the knee: the vasti lengthen from l^m_prev, so they are lengthening and f^max beats
    // the static value at the new pose.
    let knee = model.coordinate_index("knee_angle_r").unwrap();
    q[knee] -= 0.05;
    model.apply_couplers(&mut q);
    geo.update(&model, &plan, &q);
    limits.compute(&hill, &geo.lengths, Some(0.01), &edits).unwrap();
    let vas = model.muscle_index("vas_int_r").unwrap();
    let (_, st) = hill.muscles[vas]
        .force_limits(geo.lengths[vas], Velocity::Static, 1.0)
        .unwrap();
    assert!(limits.max[vas] > st.tendon_force * 1.01);

    // Edits: remove the right vasti, double gluteus medius 1. Exact zeros, exact doubling,
    // nothing NaN, forward repetition still works.
    let mut edits = MuscleEdits::for_model(&model);
    edits.remove_group(&model, "vasti_r").unwrap();
    let glut = model.muscle_index("glut_med1_r").unwrap();
    edits.scale_muscle(&model, "glut_med1_r", 2.0).unwrap();
    assert!(edits.scale_group(&model, "no_such_group", 2.0).is_err());
    assert!(edits.scale_muscle(&model, "glut_med1_r", f64::NAN).is_err());
    assert!(edits.scale_muscle(&model, "glut_med1_r", -1.0).is_err());
    limits.reset();
    limits.compute(&hill, &geo.lengths, Some(0.01), &edits).unwrap();
    let mut plain = ForceLimits::new(&hill);
    plain
        .compute(&hill, &geo.lengths, None, &MuscleEdits::for_model(&model))
        .unwrap();
    for &m in &model.group("vasti_r").unwrap().muscles {
        assert!(edits.is_removed(m));
        assert_eq!((limits.min[m], limits.max[m]), (0.0, 0.0));
    }
    assert_eq!(limits.max[glut], 2.0 * plain.max[glut]);
    assert_eq!(limits.min[glut], 2.0 * plain.min[glut]);
    let forces = limits.max.clone();
    limits.accept_forces(&hill, &geo.lengths, &forces, &edits).unwrap();
    limits.compute(&hill, &geo.lengths, Some(0.01), &edits).unwrap();
    assert!(
        limits
            .max
            .iter()
            .chain(&limits.min)
            .chain(&limits.previous_fiber_length)
            .all(|v| v.is_finite())
    );
    for &m in &model.group("vasti_r").unwrap().muscles {
        assert_eq!(limits.max[m], 0.0);
    }
    // Wrong lengths: an error, not a panic.
    assert!(limits.compute(&hill, &geo.lengths[..10], None, &edits).is_err());
    assert!(limits.accept_forces(&hill, &geo.lengths, &forces[..3], &edits).is_err());
    let mut nan = geo.lengths.clone();
    nan[5] = f64::NAN;
    assert!(limits.compute(&hill, &nan, None, &edits).is_err());
}

#[test]
fn pcsa_and_rendering_radius() {
    let model = default_model();
    let m = &model.muscles[model.muscle_index("glut_med1_r").unwrap()];
    let a = pcsa(m, 1.0);
    assert!((a - m.max_isometric_force / 25.0e4).abs() < 1e-15);
    assert!((pcsa(m, 0.5) - 0.5 * a).abs() < 1e-15);
    let r = belly_radius(a);
    assert!((std::f64::consts::PI * r * r - a).abs() < 1e-15);
    let lo = m.optimal_fiber_length;
    assert!((rendering_radius(a, lo, lo) - r).abs() < 1e-15);
    assert!(rendering_radius(a, lo, 2.0 * lo) < r);
    assert_eq!(rendering_radius(0.0, lo, lo), 0.0);
    assert_eq!(rendering_radius(a, lo, f64::NAN), 0.0);
}

#[test]
fn warm_start_gives_the_same_equilibrium() {
    for mt in sample_muscles() {
        for lmt in grid_lengths(&mt).step_by(3) {
            for a in [0.0, 0.4, 1.0] {
                let v = Velocity::Fiber(-0.1 * mt.max_fiber_velocity());
                let cold = mt.equilibrium(lmt, a, v, 1.0).unwrap();
                for guess in [
                    cold.fiber_length * 0.97,
                    cold.fiber_length * 1.05,
                    f64::NAN,
                    -1.0,
                    1e9,
                    0.0,
                ] {
                    let warm = mt.equilibrium_from(lmt, a, v, 1.0, guess).unwrap();
                    assert_eq!(warm.status, cold.status);
                    assert!((warm.tendon_force - cold.tendon_force).abs() < 1e-8 * mt.max_isometric_force);
                    assert!(
                        (warm.fiber_length - cold.fiber_length).abs() < 1e-9,
                        "{} {lmt} {a} {guess}",
                        mt.name
                    );
                }
            }
        }
    }
}

/// Every equilibrium meets the solver's tolerance, the predicted stops included (their state
/// evaluates the residual at the point the stop predicted): every default-model muscle (Thelen
/// curves) over lengths, activations and velocity treatments, statically, at given fibre
/// speeds and with eq 5 around the static solution.
#[test]
fn every_equilibrium_meets_the_residual_tolerance() {
    use sinew_muscle::musculotendon::RESIDUAL_TOLERANCE;
    let hill = HillModel::new(&default_model()).unwrap();
    let (mut solved, mut worst) = (0, 0.0f64);
    for mt in &hill.muscles {
        let vo = mt.max_fiber_velocity();
        for lmt in grid_lengths(mt).step_by(2) {
            for a in [0.0, 0.01, 0.3, 0.7, 1.0] {
                let st = mt.equilibrium(lmt, a, Velocity::Static, 1.0).unwrap();
                let mut velocities = vec![Velocity::Static];
                for kv in [-8, -3, -1, 1, 4, 12] {
                    velocities.push(Velocity::Fiber(kv as f64 * 0.1 * vo));
                }
                for dl in [-0.02, -0.003, 0.0, 0.001, 0.01] {
                    velocities.push(Velocity::FiniteDifference {
                        previous_fiber_length: st.fiber_length + dl * mt.optimal_fiber_length,
                        dt: 0.01,
                    });
                }
                for vel in velocities {
                    let s = mt.equilibrium(lmt, a, vel, 1.0).unwrap();
                    if s.status == Status::Equilibrium {
                        solved += 1;
                        let r = s.residual.abs() / mt.max_isometric_force;
                        worst = worst.max(r);
                        assert!(
                            r <= RESIDUAL_TOLERANCE,
                            "{} lmt {lmt} a {a} {vel:?}: residual {r:e}",
                            mt.name
                        );
                    }
                }
            }
        }
    }
    eprintln!("{solved} equilibria, worst residual {worst:.2e} F0");
    assert!(solved > 50_000);
}

/// The batched `ForceLimits::compute` performs each muscle's solves exactly as
/// `Musculotendon::force_limits` does: the same limits, fibre lengths and statuses, bit for bit,
/// statically and with eq 5, fresh and fatigued (a fully fatigued fibre has a passive f^max solve),
/// with strength edits.
#[test]
fn batched_limits_equal_the_per_muscle_solves() {
    let model = default_model();
    let plan = GeometryPlan::new(&model).unwrap();
    let mut geo = MuscleGeometry::new(&model, &plan);
    let hill = HillModel::new(&model).unwrap();
    let mut edits = MuscleEdits::for_model(&model);
    edits.scale_muscle(&model, "glut_med1_r", 1.7).unwrap();
    let mut limits = ForceLimits::new(&hill);
    for (k, f) in limits.fatigue.iter_mut().enumerate() {
        *f = [1.0, 0.6, 0.0][k % 3];
    }
    for pose in 0..4 {
        let mut q = model.default_coordinates();
        for (name, v) in [
            ("hip_flexion_r", 0.3),
            ("knee_angle_r", -0.6),
            ("ankle_angle_r", 0.15),
            ("hip_flexion_l", -0.2),
            ("knee_angle_l", -0.1),
            ("ankle_angle_l", -0.2),
        ] {
            if let Some(i) = model.coordinate_index(name) {
                q[i] = v * (pose as f64 - 1.3);
            }
        }
        model.apply_couplers(&mut q);
        geo.update(&model, &plan, &q);
        for eq5 in [false, true] {
            let dt = 0.01;
            if eq5 {
                let forces: Vec<f64> = limits.max.iter().map(|f| 0.4 * f).collect();
                let earlier: Vec<f64> = geo.lengths.iter().map(|l| l * 1.002).collect();
                limits.accept_forces(&hill, &earlier, &forces, &edits).unwrap();
            } else {
                limits.has_previous = false;
            }
            limits.warm_start = false;
            limits.compute(&hill, &geo.lengths, Some(dt), &edits).unwrap();
            for (m, mt) in hill.muscles.iter().enumerate() {
                let velocity = if eq5 {
                    Velocity::FiniteDifference {
                        previous_fiber_length: limits.previous_fiber_length[m],
                        dt,
                    }
                } else {
                    Velocity::Static
                };
                let (lo, hi) = mt.force_limits(geo.lengths[m], velocity, limits.fatigue[m]).unwrap();
                let k = edits.factor(m);
                assert_eq!(limits.min[m], k * lo.tendon_force, "{} f^min", mt.name);
                assert_eq!(limits.max[m], k * hi.tendon_force, "{} f^max", mt.name);
                assert_eq!(limits.fiber_length_at_min[m], lo.fiber_length);
                assert_eq!(limits.fiber_length_at_max[m], hi.fiber_length);
                assert_eq!((limits.status_min[m], limits.status_max[m]), (lo.status, hi.status));
                if limits.fatigue[m] == 0.0 {
                    assert_eq!(limits.max[m], limits.min[m]);
                }
            }
            // A warm start reaches the same limits.
            let cold = (limits.min.clone(), limits.max.clone());
            limits.compute(&hill, &geo.lengths, Some(dt), &edits).unwrap();
            for (m, mt) in hill.muscles.iter().enumerate() {
                let tol = 1e-8 * mt.max_isometric_force * edits.factor(m).max(1.0);
                assert!((limits.min[m] - cold.0[m]).abs() <= tol && (limits.max[m] - cold.1[m]).abs() <= tol);
            }
        }
    }
}

#[test]
fn the_force_limits_are_an_interval_even_where_the_active_force_vanishes() {
    // Fibres made to shorten at up to 3 v_max (previous fibre lengths longer than the current
    // ones by up to 3 v_max Δt): where the shortening reaches v_max the active force is zero and
    // f^max = f^min, both solved to their own tolerance. The force sharing refuses bounds with
    // f^max < f^min, so the limits must keep the order there too.
    let model = default_model();
    let plan = GeometryPlan::new(&model).unwrap();
    let mut geo = MuscleGeometry::new(&model, &plan);
    let hill = HillModel::new(&model).unwrap();
    let edits = MuscleEdits::for_model(&model);
    let mut limits = ForceLimits::new(&hill);
    let q = model.default_coordinates();
    geo.update(&model, &plan, &q);
    let dt = 0.02;
    limits.compute(&hill, &geo.lengths, Some(dt), &edits).unwrap();
    let at_rest = limits.fiber_length_at_max.clone();
    let mut coinciding = 0;
    for k in 0..=300 {
        for (m, mt) in hill.muscles.iter().enumerate() {
            limits.previous_fiber_length[m] = at_rest[m] + k as f64 * 0.01 * mt.max_fiber_velocity() * dt;
        }
        limits.has_previous = true;
        limits.compute(&hill, &geo.lengths, Some(dt), &edits).unwrap();
        for m in 0..hill.len() {
            assert!(
                limits.max[m] >= limits.min[m],
                "{}: f^max {} < f^min {}",
                model.muscles[m].name,
                limits.max[m],
                limits.min[m]
            );
            if limits.max[m] - limits.min[m] < 1e-9 * hill.muscles[m].max_isometric_force {
                coinciding += 1;
            }
        }
    }
    assert!(
        coinciding > 100,
        "the sweep reached the vanishing active force only {coinciding} times"
    );
}
