//! Balance on the default model: quiet standing puts the ZMP under the centre of mass with
//! s = 0; leaning so the centre of mass leaves the soles makes s > 0 and grow with the lean; the
//! double-support split carries exactly the required wrench, so the floating-base rows vanish.

use glam::{DVec2, DVec3};
use sinew_core::Model;
use sinew_core::default_model::default_model;
use sinew_dynamics::balance::{
    Support, SupportPolygon, balance_term, foot_loads, ground_wrench, inverse_distance_weights, zmp,
};
use sinew_dynamics::center_of_mass::center_of_mass;
use sinew_dynamics::{DynamicsData, MultibodyModel, rnea};

struct Setup {
    model: Model,
    tree: MultibodyModel,
    data: DynamicsData,
    polygon: SupportPolygon,
}

fn setup() -> Setup {
    let model = default_model();
    let tree = MultibodyModel::from_model(&model).unwrap();
    let data = DynamicsData::new(&tree);
    Setup {
        model,
        tree,
        data,
        polygon: SupportPolygon::with_capacity(16),
    }
}

/// s for a static pose on both feet.
fn static_s(s: &mut Setup, q: &[f64]) -> (f64, DVec3, DVec3) {
    let zero = vec![0.0; s.tree.nv];
    rnea(&s.tree, &mut s.data, q, &zero, &zero, &[]);
    let w = ground_wrench(&s.tree, &s.data);
    let soles: Vec<_> = s.model.soles.iter().collect();
    s.polygon.update(&s.data, &soles);
    let com = center_of_mass(&s.tree, &s.data);
    (balance_term(&w, &s.polygon, com, true), zmp(&w).unwrap(), com)
}

#[test]
fn quiet_standing_puts_the_zmp_under_the_com() {
    let mut s = setup();
    let q = s.model.default_coordinates();
    let (balance, p, com) = static_s(&mut s, &q);
    assert!(
        (p.x - com.x).abs() < 1e-9 && (p.z - com.z).abs() < 1e-9,
        "ZMP {p} vs COM {com}"
    );
    assert_eq!(balance, 0.0, "standing still on both feet needs no extra moment");
    // The weight is carried: f_y = m g.
    let zero = vec![0.0; s.tree.nv];
    rnea(&s.tree, &mut s.data, &q, &zero, &zero, &[]);
    let w = ground_wrench(&s.tree, &s.data);
    assert!((w.force.y - s.tree.total_mass() * 9.80665).abs() < 1e-9);
}

#[test]
fn leaning_back_beyond_the_heels_makes_s_grow() {
    let mut s = setup();
    let lumbar = s.model.coordinate_index("lumbar_extension").unwrap();
    let mut previous = 0.0;
    let mut outside = 0;
    for step in 0..=12 {
        let mut q = s.model.default_coordinates();
        q[lumbar] = 0.1 * step as f64; // extension: the trunk leans back
        let (balance, p, com) = static_s(&mut s, &q);
        assert!((p.x - com.x).abs() < 1e-9, "static: ZMP under the COM");
        let dist = s.polygon.distance(DVec2::new(com.x, com.z));
        if dist > 0.0 {
            outside += 1;
            assert!(
                balance > previous,
                "s must grow with the lean: {balance} after {previous}"
            );
            let weight = s.tree.total_mass() * 9.80665;
            assert!((balance - weight * dist).abs() < 1e-9, "s = f_y · distance");
        } else {
            assert_eq!(balance, 0.0);
        }
        previous = balance;
    }
    assert!(
        outside >= 3,
        "the lean should carry the COM behind the heels ({outside} steps outside)"
    );
}

#[test]
fn double_support_split_carries_the_whole_wrench() {
    let mut s = setup();
    let mut q = s.model.default_coordinates();
    // A moving, asymmetric posture.
    for (name, v) in [
        ("hip_flexion_r", 0.3),
        ("knee_angle_r", -0.4),
        ("lumbar_bending", 0.1),
        ("arm_flex_l", 0.8),
    ] {
        q[s.model.coordinate_index(name).unwrap()] = v;
    }
    let v: Vec<f64> = (0..s.tree.nv).map(|k| 0.2 * (k as f64).sin()).collect();
    let a: Vec<f64> = (0..s.tree.nv).map(|k| 0.5 * (k as f64 * 0.7).cos()).collect();
    rnea(&s.tree, &mut s.data, &q, &v, &a, &[]);
    let wrench = ground_wrench(&s.tree, &s.data);
    // The ZMP has no horizontal moment left.
    let p = zmp(&wrench).unwrap();
    let m = wrench.moment_about(p);
    assert!(m.x.abs() < 1e-9 && m.z.abs() < 1e-9, "moment about the ZMP {m}");
    let com = center_of_mass(&s.tree, &s.data);
    let (left, right) = (
        s.model.body_index("foot_l").unwrap(),
        s.model.body_index("foot_r").unwrap(),
    );
    let mut lp = SupportPolygon::with_capacity(8);
    let mut rp = SupportPolygon::with_capacity(8);
    lp.update(
        &s.data,
        &[&s.model.soles[s.model.soles.iter().position(|x| x.body == left).unwrap()]],
    );
    rp.update(
        &s.data,
        &[&s.model.soles[s.model.soles.iter().position(|x| x.body == right).unwrap()]],
    );
    let weights = inverse_distance_weights(com, lp.centroid(), rp.centroid());
    assert!((weights.0 + weights.1 - 1.0).abs() < 1e-15);
    let dl = (lp.centroid() - DVec2::new(com.x, com.z)).length();
    let dr = (rp.centroid() - DVec2::new(com.x, com.z)).length();
    assert!(
        (weights.0 * dl - weights.1 * dr).abs() < 1e-12,
        "shares are inversely proportional to distance"
    );
    let mut loads = Vec::new();
    foot_loads(&wrench, left, right, Support::Both, weights, &mut loads);
    let tau = rnea(&s.tree, &mut s.data, &q, &v, &a, &loads).to_vec();
    for (k, t) in tau.iter().take(6).enumerate() {
        assert!(t.abs() < 1e-9, "pelvis row {k} = {t} with the feet carrying the wrench");
    }
    // Flight: nothing can be supplied.
    let balance = balance_term(&wrench, &lp, com, false);
    assert!(balance > wrench.force.length());
}

/// Re-running only the backward pass with the foot loads gives exactly the generalized forces
/// of a full RNEA with those loads (what the per-sample physics relies on).
#[test]
fn reapplying_the_loads_equals_a_full_rnea_with_them() {
    let mut s = setup();
    let n = s.tree.nv;
    let mut q = s.model.default_coordinates();
    for (i, v) in q.iter_mut().enumerate() {
        *v += 0.05 * ((i as f64) * 0.7).sin();
    }
    let qd: Vec<f64> = (0..n).map(|i| 0.3 * ((i as f64) * 1.3).cos()).collect();
    let qdd: Vec<f64> = (0..n).map(|i| 0.8 * ((i as f64) * 0.4).sin()).collect();
    rnea(&s.tree, &mut s.data, &q, &qd, &qdd, &[]);
    let w = ground_wrench(&s.tree, &s.data);
    let (left, right) = (s.model.soles[0].body, s.model.soles[1].body);
    let mut loads = Vec::new();
    foot_loads(&w, left, right, Support::Both, (0.3, 0.7), &mut loads);
    let reapplied = sinew_dynamics::rnea_with_external(&s.tree, &mut s.data, &loads).to_vec();
    let full = rnea(&s.tree, &mut s.data, &q, &qd, &qdd, &loads).to_vec();
    assert_eq!(reapplied, full);
    // And the loads carry the whole wrench: the floating-base rows vanish.
    assert!(full[..6].iter().all(|t| t.abs() < 1e-9), "{:?}", &full[..6]);
}

/// The quiet-standing ground wrench with its vertical force replaced by `fy` (same moment
/// about the ground origin, a horizontal force added).
fn wrench_with_vertical_force(
    w: &sinew_dynamics::spatial::Force,
    fy: f64,
    horizontal: DVec3,
) -> sinew_dynamics::spatial::Force {
    sinew_dynamics::spatial::Force {
        moment: w.moment,
        force: DVec3::new(horizontal.x, fy, horizontal.z),
    }
}

#[test]
fn s_is_continuous_as_the_vertical_force_vanishes() {
    // Quiet standing's moment about the ground origin (the ZMP under the centre of mass), a
    // 60 N horizontal force, and the vertical force swept through 0: s must not jump where the
    // ZMP stops existing (before, the unsupported formula took over there and added |f| whole).
    let mut s = setup();
    let q = s.model.default_coordinates();
    let (_, _, com) = static_s(&mut s, &q);
    let zero = vec![0.0; s.tree.nv];
    rnea(&s.tree, &mut s.data, &q, &zero, &zero, &[]);
    let w = ground_wrench(&s.tree, &s.data);
    let weight = w.force.y;
    let push = DVec3::new(60.0, 0.0, 0.0);
    let at = |fy: f64| balance_term(&wrench_with_vertical_force(&w, fy, push), &s.polygon, com, true);
    let forces = [1e-3, 1e-5, 2e-6, 5e-7, 0.0, -5e-7, -2e-6, -1e-5, -1e-3];
    let values: Vec<f64> = forces.iter().map(|&fy| at(fy)).collect();
    // Lipschitz in f_y: the force terms change at most ρ + 1 per newton, the moment term by
    // the polygon's size (under 1 m) per newton.
    let slope = sinew_dynamics::balance::HORIZONTAL_FORCE_RATIO + 2.0;
    for (f, v) in forces.windows(2).zip(values.windows(2)) {
        assert!(
            (v[0] - v[1]).abs() <= slope * (f[0] - f[1]).abs() + 1e-9,
            "s jumps: {values:?}"
        );
    }
    // At f_y = 0 nothing presses: the whole horizontal moment and the whole force count.
    let n = w.moment;
    let c = s.polygon.vertices[0];
    let about_c = wrench_with_vertical_force(&w, 0.0, push).moment_about(DVec3::new(c.x, 0.0, c.y));
    assert!(n.length() > 10.0, "quiet standing has a moment about the origin: {n}");
    let expected = (about_c.x.powi(2) + about_c.z.powi(2)).sqrt() + 60.0;
    assert!((values[4] - expected).abs() < 1e-9, "{values:?} vs {expected}");
    // With the body's weight on the feet 60 N is supplied: s = 0, as standing still; beyond
    // the ratio only the excess counts.
    assert_eq!(at(weight), 0.0);
    let mu = sinew_dynamics::balance::HORIZONTAL_FORCE_RATIO;
    let tangential = |f: f64| {
        balance_term(
            &wrench_with_vertical_force(&w, weight, DVec3::new(f, 0.0, 0.0)),
            &s.polygon,
            com,
            true,
        )
    };
    // (The ZMP stays inside: the moment is the one the weight makes about the centre of mass.)
    assert!((tangential(mu * weight + 25.0) - 25.0).abs() < 1e-9);
    // A ground that must pull supplies nothing of the force: the pull and the whole horizontal
    // force count, besides the moment about the polygon's most favourable point.
    let moment_part = 50.0 * s.polygon.distance(DVec2::new(n.z / -50.0, -n.x / -50.0));
    assert!(moment_part > 0.0);
    assert!((at(-50.0) - (moment_part + 60.0 + 50.0)).abs() < 1e-9, "{}", at(-50.0));
}
