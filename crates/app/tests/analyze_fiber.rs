//! `sinew analyze fiber` end to end: static equilibrium of gait2392's Thelen muscles against
//! OpenSim's `equilibrateMuscles` (fibre length within 0.1 mm, tendon force within 1% of F0),
//! f^min ≤ f^max, the `--speeds` treatment, the default model and bad input.
//!
//! Rows where OpenSim clamps a fibre at its minimum length (cos α ≤ 0.1 or l_m/l_opt ≤ 0.01,
//! OpenSim's Thelen minimum) are left out of the comparison; this file has none.

mod common;
use common::{csv, data, scratch, sinew_ok as sinew};

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use sinew_core::storage::Storage;

/// The reference poses as a motion file (radians), frame i at t = 0.01 i.
fn poses_mot(dir: &Path) -> PathBuf {
    let (header, rows) = csv("reference/muscle_geometry/gait2392_poses.csv");
    let first = header.iter().position(|h| h == "source").unwrap() + 1;
    let mut motion = Storage::new("poses", header[first..].to_vec());
    motion.in_degrees = Some(false);
    for (i, r) in rows.iter().enumerate() {
        let v: Vec<f64> = r[first..].iter().map(|s| s.parse().unwrap()).collect();
        motion.push_row(i as f64 * 0.01, &v).unwrap();
    }
    let mot = dir.join("poses.mot");
    motion.write(&mot).unwrap();
    mot
}

fn run_fiber(model: Option<&Path>, mot: &Path, out: &Path, extra: &[&str]) {
    let mut args = vec![
        "analyze",
        "fiber",
        "--motion",
        mot.to_str().unwrap(),
        "--out-dir",
        out.to_str().unwrap(),
    ];
    if let Some(m) = model {
        args.extend(["--model", m.to_str().unwrap()]);
    }
    args.extend(extra);
    let (ok, _, err) = sinew(&args);
    assert!(ok, "{err}");
}

fn read(dir: &Path, name: &str) -> Storage {
    Storage::read(&dir.join(format!("{name}.sto"))).unwrap_or_else(|e| panic!("{name}.sto: {e}"))
}

#[test]
fn analyze_fiber_matches_opensim_equilibrium() {
    let dir = scratch("analyze_fiber_opensim");
    let mot = poses_mot(&dir);
    let model = data("opensim/gait2392_thelen2003muscle.osim");
    let (eh, erows) = csv("reference/muscle_equilibrium/gait2392_equilibrium.csv");
    let col: HashMap<&str, usize> = eh.iter().enumerate().map(|(i, h)| (h.as_str(), i)).collect();
    let f0: HashMap<String, f64> = {
        let m = sinew_core::osim::load_osim(&model).unwrap();
        m.muscles
            .iter()
            .map(|m| (m.name.clone(), m.max_isometric_force))
            .collect()
    };
    let (mut worst_l, mut worst_f, mut compared) = (0.0f64, 0.0f64, 0);
    for (label, a) in [("a001", 0.01), ("a1", 1.0)] {
        let out = dir.join(label);
        run_fiber(Some(&model), &mot, &out, &["--activation", &a.to_string()]);
        let fl = read(&out, "FiberLength");
        let ft = read(&out, "TendonForce");
        let alpha = read(&out, "PennationAngle");
        let lt = read(&out, "TendonLength");
        let (fmin, fmax) = (read(&out, "MinForce"), read(&out, "MaxForce"));
        let (fa, fp) = (read(&out, "ActiveFiberForce"), read(&out, "PassiveFiberForce"));
        assert_eq!(fl.n_rows(), 6);
        assert_eq!(fl.labels.len(), 92);
        for r in erows
            .iter()
            .filter(|r| r[col["activation"]].parse::<f64>().unwrap() == a)
        {
            let get = |name: &str| -> f64 { r[col[name]].parse().unwrap() };
            if get("alpha").cos() <= 0.1 + 1e-9 || get("lm_norm") <= 0.01 + 1e-9 {
                continue;
            }
            let pose: usize = r[col["pose_id"]].parse().unwrap();
            let name = &r[col["muscle"]];
            let c = fl.column_index(name).unwrap();
            let el = (fl.value(pose, c) - get("l_m")).abs();
            let ef = (ft.value(pose, c) - get("f_tendon")).abs() / f0[name];
            worst_l = worst_l.max(el);
            worst_f = worst_f.max(ef);
            assert!(el < 1e-4, "{name} pose {pose} a {a}: fibre length error {el}");
            assert!(ef < 0.01, "{name} pose {pose} a {a}: tendon force error {ef} F0");
            assert!((alpha.value(pose, c) - get("alpha")).abs() < 1e-3);
            assert!((lt.value(pose, c) - get("l_t")).abs() < 1e-4);
            assert!((fa.value(pose, c) - get("f_active")).abs() < 0.01 * f0[name]);
            assert!((fp.value(pose, c) - get("f_passive")).abs() < 0.01 * f0[name]);
            let (lo, hi) = (fmin.value(pose, c), fmax.value(pose, c));
            assert!(0.0 <= lo && lo <= ft.value(pose, c) + 1e-9 && ft.value(pose, c) <= hi + 1e-9);
            if a == 1.0 {
                assert!(
                    (hi - ft.value(pose, c)).abs() < 1e-9,
                    "{name}: MaxForce is TendonForce at a = 1"
                );
            }
            compared += 1;
        }
    }
    eprintln!("compared {compared} rows: worst fibre length error {worst_l:.3e} m, tendon force {worst_f:.3e} F0");
    assert_eq!(compared, 1104);
}

#[test]
fn analyze_fiber_speeds_set_the_fibre_velocity() {
    let dir = scratch("analyze_fiber_speeds");
    let mot = poses_mot(&dir);
    let model = data("opensim/gait2392_thelen2003muscle.osim");
    let static_out = dir.join("static");
    run_fiber(Some(&model), &mot, &static_out, &[]);

    // Zero speeds: the static result exactly.
    let write_speeds = |name: &str, knee: f64| {
        let mut s = Storage::new(
            "speeds",
            vec!["knee_angle_r".into(), "/jointset/hip_r/hip_flexion_r/speed".into()],
        );
        s.in_degrees = Some(false);
        for i in 0..6 {
            s.push_row(i as f64 * 0.01, &[knee, 0.0]).unwrap();
        }
        let p = dir.join(name);
        s.write(&p).unwrap();
        p
    };
    let zero = write_speeds("zero.sto", 0.0);
    let zero_out = dir.join("zero");
    run_fiber(Some(&model), &mot, &zero_out, &["--speeds", zero.to_str().unwrap()]);
    let (a, b) = (read(&static_out, "MaxForce"), read(&zero_out, "MaxForce"));
    for c in 0..a.labels.len() {
        for r in 0..6 {
            assert_eq!(a.value(r, c), b.value(r, c));
        }
    }
    // Knee flexing (gait2392: knee_angle_r decreasing): the vasti lengthen, the biceps femoris short head
    // shortens. Lengthening raises f^max, shortening lowers it; a muscle that does not cross the
    // knee keeps its static value.
    let flex = write_speeds("flex.sto", -3.0);
    let flex_out = dir.join("flex");
    run_fiber(Some(&model), &mot, &flex_out, &["--speeds", flex.to_str().unwrap()]);
    let f = read(&flex_out, "MaxForce");
    for r in 0..6 {
        let v = |t: &Storage, m: &str| t.value(r, t.column_index(m).unwrap());
        assert!(v(&f, "vas_int_r") > v(&a, "vas_int_r") * 1.05, "vasti lengthening");
        assert!(v(&f, "bifemsh_r") < v(&a, "bifemsh_r") * 0.95, "short head shortening");
        assert_eq!(v(&f, "glut_med1_r"), v(&a, "glut_med1_r"));
        assert_eq!(v(&f, "vas_int_l"), v(&a, "vas_int_l"));
    }
}

#[test]
fn analyze_fiber_default_model_and_bad_input() {
    let dir = scratch("analyze_fiber_bad");
    let mot = poses_mot(&dir);
    let out = dir.join("default");
    run_fiber(None, &mot, &out, &[]);
    let fmax = read(&out, "MaxForce");
    let fmin = read(&out, "MinForce");
    assert_eq!(fmax.labels.len(), 86);
    for c in 0..86 {
        for r in 0..fmax.n_rows() {
            assert!(fmax.value(r, c).is_finite() && fmax.value(r, c) >= fmin.value(r, c) && fmin.value(r, c) >= 0.0);
        }
    }
    let m = mot.to_str().unwrap();
    let o = out.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["analyze", "fiber", "--motion", m, "--out-dir", o, "--activation", "1.5"],
            "--activation",
        ),
        (
            vec!["analyze", "fiber", "--motion", m, "--out-dir", o, "--activation", "NaN"],
            "--activation",
        ),
        (
            vec![
                "analyze",
                "fiber",
                "--motion",
                m,
                "--out-dir",
                o,
                "--speeds",
                "/nonexistent/u.sto",
            ],
            "u.sto",
        ),
    ] {
        let (ok, _, err) = sinew(&args);
        assert!(!ok, "{args:?} should fail");
        assert!(err.contains(needle), "{err}");
        let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(errors.len(), 1, "one-line error: {err}");
        assert!(errors[0].contains(needle), "{err}");
    }
    // Speeds at other frames than the motion's.
    let mut s = Storage::new("speeds", vec!["knee_angle_r".into()]);
    s.push_row(0.0, &[1.0]).unwrap();
    let short = dir.join("short.sto");
    s.write(&short).unwrap();
    let (ok, _, err) = sinew(&[
        "analyze",
        "fiber",
        "--motion",
        m,
        "--out-dir",
        o,
        "--speeds",
        short.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("rows"), "{err}");
    let (ok, out, _) = sinew(&["analyze", "fiber", "--help"]);
    assert!(ok && out.contains("--speeds") && out.contains("--activation"));
}
