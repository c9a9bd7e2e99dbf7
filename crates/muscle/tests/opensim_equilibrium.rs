//! Static musculotendon equilibrium (eq 6, v = 0) against OpenSim 4.6's `equilibrateMuscles` on
//! gait2392's Thelen2003 muscles at 6 poses and activations 0.01 and 1
//! (tests/data/reference/muscle_equilibrium/gait2392_equilibrium.csv).
//!
//! Rows where OpenSim clamps a fibre at its minimum length are excluded: OpenSim's minimum is
//! `max(0.01 l^m_o, l^m_o sin α_o / sin α_max)` with cos α_max = 0.1, so a clamped row has
//! `cos α ≤ 0.1` or `l_m/l_opt ≤ 0.01` (to 1e-9). The test counts them (none in this file).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use sinew_core::osim::load_osim;
use sinew_muscle::{GeometryPlan, HillModel, MuscleGeometry, Status, Velocity};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data").join(rel)
}

fn csv(rel: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(data(rel)).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

#[test]
fn static_equilibrium_matches_opensim_thelen2003() {
    let model = load_osim(&data("opensim/gait2392_thelen2003muscle.osim")).unwrap();
    let plan = GeometryPlan::new(&model).unwrap();
    let mut geo = MuscleGeometry::new(&model, &plan);
    let hill = HillModel::new(&model).unwrap();

    let (ph, prow) = csv("reference/muscle_geometry/gait2392_poses.csv");
    let mut poses = Vec::new();
    for r in &prow {
        let mut q = model.default_coordinates();
        for (k, name) in ph.iter().enumerate().skip(3) {
            let c = model
                .coordinate_index(name)
                .unwrap_or_else(|| panic!("no coordinate {name}"));
            q[c] = r[k].parse().unwrap();
        }
        model.apply_couplers(&mut q);
        poses.push(q);
    }

    let (eh, erows) = csv("reference/muscle_equilibrium/gait2392_equilibrium.csv");
    let col: HashMap<&str, usize> = eh.iter().enumerate().map(|(i, h)| (h.as_str(), i)).collect();
    let get = |r: &Vec<String>, name: &str| -> f64 { r[col[name]].parse().unwrap() };
    let (mut worst_l, mut worst_f, mut worst_lmt) = (0.0f64, 0.0f64, 0.0f64);
    let (mut compared, mut clamped) = (0, 0);
    let mut worst_where = String::new();
    for r in &erows {
        let pose: usize = r[col["pose_id"]].parse().unwrap();
        let a = get(r, "activation");
        let name = &r[col["muscle"]];
        if get(r, "alpha").cos() <= 0.1 + 1e-9 || get(r, "lm_norm") <= 0.01 + 1e-9 {
            clamped += 1;
            continue;
        }
        let m = model.muscle_index(name).unwrap();
        geo.update(&model, &plan, &poses[pose]);
        let lmt = geo.lengths[m];
        worst_lmt = worst_lmt.max((lmt - get(r, "l_mt")).abs());
        let mt = &hill.muscles[m];
        let s = mt.equilibrium(get(r, "l_mt"), a, Velocity::Static, 1.0).unwrap();
        assert_eq!(s.status, Status::Equilibrium, "{name} pose {pose} a {a}");
        let el = (s.fiber_length - get(r, "l_m")).abs();
        let ef = (s.tendon_force - get(r, "f_tendon")).abs() / mt.max_isometric_force;
        assert!((s.pennation_angle - get(r, "alpha")).abs() < 1e-3, "{name}: alpha");
        assert!((s.tendon_length - get(r, "l_t")).abs() < 1e-4, "{name}: l_t");
        assert!((s.active_fiber_force - get(r, "f_active")).abs() < 0.01 * mt.max_isometric_force);
        assert!((s.passive_fiber_force - get(r, "f_passive")).abs() < 0.01 * mt.max_isometric_force);
        if el > worst_l {
            worst_l = el;
            worst_where = format!("{name} pose {pose} a {a}");
        }
        worst_f = worst_f.max(ef);
        // Through the geometry's own l^mt as well (Sinew's path vs OpenSim's, 1e-9 m apart).
        let s2 = mt.equilibrium(lmt, a, Velocity::Static, 1.0).unwrap();
        assert!((s2.fiber_length - get(r, "l_m")).abs() < 1e-4, "{name}: geometry l^mt");
        assert!((s2.tendon_force - get(r, "f_tendon")).abs() < 0.01 * mt.max_isometric_force);
        compared += 1;
    }
    eprintln!(
        "compared {compared} rows ({clamped} clamped rows left out): worst fibre length error {worst_l:.3e} m \
         ({worst_where}), worst tendon force error {worst_f:.3e} F0, worst l^mt difference {worst_lmt:.3e} m"
    );
    assert_eq!(compared + clamped, 1104);
    assert!(compared > 1000);
    assert!(worst_l < 1e-4, "fibre length error {worst_l} m");
    assert!(worst_f < 0.01, "tendon force error {worst_f} F0");
}
