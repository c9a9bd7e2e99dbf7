//! Fatigue models: 3CC-r endurance times against the closed form (general constants) and the
//! published figures; the pH model's monotone fall under maximal effort, recovery at rest,
//! continuity across phase switches, the 0.5 threshold, and the factor's range.

use sinew_muscle::fatigue::*;

/// Time until the available force (M_A + M_R) drops below a sustained target load.
fn simulated_endurance(model: &ThreeCompartment, tl: f64) -> f64 {
    let mut s = model.rested();
    let dt = 0.005;
    let mut t = 0.0;
    while model.factor(&s) >= tl {
        model.advance(&mut s, tl, dt);
        t += dt;
        assert!((s.active + s.resting + s.fatigued - 1.0).abs() < 1e-12);
        assert!(t < 1e5);
    }
    t
}

#[test]
fn three_compartment_endurance_times_match_the_closed_form() {
    let model = ThreeCompartment::new(ThreeCompartmentConstants::GENERAL);
    for (tl, published) in [(0.1, 2045.0), (0.3, 272.0), (0.5, 108.0), (0.7, 45.1), (0.9, 11.5)] {
        let closed = model.constants.endurance_time(tl);
        let sim = simulated_endurance(&model, tl);
        let err = (sim - closed).abs() / closed;
        eprintln!(
            "TL {tl}: simulated {sim:.2} s, closed form {closed:.2} s ({:.2}%)",
            100.0 * err
        );
        assert!(err < 0.02, "TL {tl}: {sim} vs {closed}");
        assert!(
            (closed - published).abs() / published < 0.01,
            "closed form {closed} vs published {published}"
        );
    }
    // A load the recovery can sustain forever.
    assert_eq!(model.constants.endurance_time(0.08), f64::INFINITY);
}

#[test]
fn three_compartment_rest_recovery_is_faster_with_r() {
    let with_r = ThreeCompartment::new(ThreeCompartmentConstants::GENERAL);
    let mut no_r = with_r;
    no_r.constants.rest_multiplier = 1.0;
    let (mut a, mut b) = (with_r.rested(), no_r.rested());
    for _ in 0..6000 {
        with_r.advance(&mut a, 0.8, 0.1);
        no_r.advance(&mut b, 0.8, 0.1);
    }
    assert_eq!(a, b);
    let tired = with_r.factor(&a);
    assert!(tired < 0.5);
    for _ in 0..3000 {
        with_r.advance(&mut a, 0.0, 0.1);
        no_r.advance(&mut b, 0.0, 0.1);
    }
    assert!(with_r.factor(&a) > no_r.factor(&b) && no_r.factor(&b) > tired);
    assert!(with_r.factor(&a) > 0.95);
    // Junk input does nothing or is clamped.
    let before = a;
    with_r.advance(&mut a, 0.5, f64::NAN);
    with_r.advance(&mut a, 0.5, -1.0);
    assert_eq!(a, before);
    with_r.advance(&mut a, f64::NAN, 1.0);
    assert!(with_r.factor(&a).is_finite());
}

#[test]
fn ph_falls_monotonically_under_maximal_effort() {
    let model = PhFatigue::default();
    let mut s = model.rested();
    assert_eq!(model.factor(&s), 1.0);
    assert!((7.0..=7.1).contains(&s.ph));
    let dt = 0.1;
    let mut prev = s.ph;
    for k in 1..=3000 {
        model.advance(&mut s, 1.0, dt);
        assert_eq!(s.phase, PhPhase::Fatigue);
        assert!(s.ph < prev, "pH must fall (step {k})");
        let f = model.factor(&s);
        assert!(f > 0.0 && f <= 1.0, "{f}");
        prev = s.ph;
        if k == 1200 {
            // A couple of minutes of maximal effort: pH ≈ 6.5–6.6.
            assert!((6.5..=6.6).contains(&s.ph), "pH after 2 min {}", s.ph);
        }
    }
    let f = model.factor(&s);
    assert!((0.4..=0.5).contains(&f), "f^N bottoms out at {f}");
}

#[test]
fn ph_recovers_towards_rest_and_is_continuous_across_switches() {
    let model = PhFatigue::default();
    let mut s = model.rested();
    for _ in 0..1500 {
        model.advance(&mut s, 0.9, 0.1);
    }
    let tired = model.factor(&s);
    let mut prev = s.ph;
    let mut after_5min = 0.0;
    for k in 1..=6000 {
        model.advance(&mut s, 0.2, 0.1);
        assert_eq!(s.phase, PhPhase::Recovery);
        assert!(s.ph >= prev && s.ph <= model.constants.resting_ph);
        prev = s.ph;
        if k == 3000 {
            after_5min = model.factor(&s);
        }
    }
    assert!(
        after_5min > tired + 0.3,
        "recovery over minutes: {tired} → {after_5min}"
    );
    assert!(model.factor(&s) > 0.99, "recovers towards 1: {}", model.factor(&s));

    // Alternate phases; the pH after a tiny step is within the curves' slope of the pH before.
    let mut s = model.rested();
    let mut t = 0.0;
    for k in 0..400 {
        let a = if (k / 37) % 2 == 0 { 1.0 } else { 0.0 };
        let before = s.ph;
        let phase_before = s.phase;
        model.advance(&mut s, a, 1e-6);
        assert!(
            (s.ph - before).abs() < 1e-7,
            "jump at a switch ({phase_before:?} → {:?})",
            s.phase
        );
        model.advance(&mut s, a, 0.5);
        t += 0.5;
        assert!(s.ph > 6.5 && s.ph <= 7.05 && model.factor(&s) > 0.0);
    }
    assert!(t > 100.0);
    // The threshold is 0.5: at 0.5 a muscle recovers, above it it fatigues.
    let mut s = model.rested();
    model.advance(&mut s, 0.5, 1.0);
    assert_eq!(s.phase, PhPhase::Recovery);
    model.advance(&mut s, 0.51, 1.0);
    assert_eq!(s.phase, PhPhase::Fatigue);
    // The tanh inverses are inverses.
    for ph in [6.6, 6.8, 7.0] {
        assert!((model.fatigue_ph(model.time_at(PhPhase::Fatigue, ph)) - ph).abs() < 1e-12);
        assert!((model.recovery_ph(model.time_at(PhPhase::Recovery, ph)) - ph).abs() < 1e-12);
    }
}

#[test]
fn per_muscle_states_feed_the_factors() {
    let mut f = MuscleFatigue::new(PhFatigue::default(), 3);
    let mut out = [0.0; 3];
    for _ in 0..600 {
        f.advance(&[1.0, 0.0], 0.1);
    }
    f.write_factors(&mut out);
    assert!(out[0] < 0.9 && out[1] == 1.0 && out[2] == 1.0);
    let mut g = MuscleFatigue::new(ThreeCompartment::default(), 2);
    g.advance(&[0.6, 0.0], 60.0);
    let mut out = [0.0; 2];
    g.write_factors(&mut out);
    assert!(out[0] < 1.0 && out[1] == 1.0);
}
