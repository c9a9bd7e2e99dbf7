//! `sinew so` end to end: OpenSim 4.6's StaticOptimization frames (tests/data/reference/
//! static_optimization) run through the CLI from the same inputs (their torques as ID.sto, their
//! moment arms as MomentArm_<coordinate>.sto): objective within 0.1% of OpenSim's (or lower),
//! every force within 4 N; the weak pelvis residuals; the real walk from the IK motion and the
//! ground reactions; bad input and `--help`.

mod common;
use common::{data, s, scratch, sinew_ok as sinew};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use sinew_core::Model;
use sinew_core::model::MotionType;
use sinew_core::osim::load_osim;
use sinew_core::storage::Storage;

fn model_path() -> PathBuf {
    data("opensim/subject01_simbody_adjusted.osim")
}

/// One reference row.
struct Row {
    coordinate: String,
    tau: f64,
    muscle: String,
    arm: f64,
    f0: f64,
    force: f64,
}

/// Reference rows per frame time.
fn reference() -> BTreeMap<String, Vec<Row>> {
    let text =
        std::fs::read_to_string(data("reference/static_optimization/subject01_so_komura_pointwise.csv")).unwrap();
    let mut frames: BTreeMap<String, Vec<Row>> = BTreeMap::new();
    for l in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let v: Vec<&str> = l.split(',').collect();
        frames.entry(v[0].to_string()).or_default().push(Row {
            coordinate: v[1].to_string(),
            tau: v[2].parse().unwrap(),
            muscle: v[3].to_string(),
            arm: v[4].parse().unwrap(),
            f0: v[5].parse().unwrap(),
            force: v[6].parse().unwrap(),
        });
    }
    frames
}

fn force_label(model: &Model, c: usize) -> String {
    let coordinate = &model.coordinates[c];
    match coordinate.motion_type {
        MotionType::Translational => format!("{}_force", coordinate.name),
        _ => format!("{}_moment", coordinate.name),
    }
}

/// Writes the reference frames as the CLI's precomputed inputs: motion.sto (the IK motion's rows
/// at the frames' times), ID.sto (the reference torques; the pelvis rows, which the reference
/// lacks, from `pelvis`) and arms/MomentArm_<coordinate>.sto. Returns (motion, ID, arms dir).
fn write_reference_inputs(dir: &Path, model: &Model, pelvis: &[(&str, f64)]) -> (PathBuf, PathBuf, PathBuf) {
    let frames = reference();
    let times: Vec<f64> = frames.keys().map(|t| t.parse().unwrap()).collect();
    // Motion: the IK rows at these times.
    let ik = Storage::read(&data("opensim/subject01_walk1_ik.mot")).unwrap();
    let mut motion = Storage::new("motion", ik.labels.clone());
    motion.in_degrees = ik.in_degrees;
    for &t in &times {
        let row = (0..ik.n_rows())
            .min_by(|&a, &b| (ik.time[a] - t).abs().total_cmp(&(ik.time[b] - t).abs()))
            .unwrap();
        motion.push_row(t, &ik.row(row)).unwrap();
    }
    let motion_path = dir.join("motion.sto");
    motion.write(&motion_path).unwrap();
    // Generalized forces.
    let labels: Vec<String> = (0..model.coordinates.len()).map(|c| force_label(model, c)).collect();
    let mut id = Storage::new("Inverse Dynamics", labels);
    id.in_degrees = Some(false);
    for (t, rows) in times.iter().zip(frames.values()) {
        let mut tau = vec![0.0; model.coordinates.len()];
        for r in rows {
            tau[model.coordinate_index(&r.coordinate).unwrap()] = r.tau;
        }
        for &(name, v) in pelvis {
            tau[model.coordinate_index(name).unwrap()] = v;
        }
        id.push_row(*t, &tau).unwrap();
    }
    let id_path = dir.join("ID.sto");
    id.write(&id_path).unwrap();
    // Moment arms: a file per coordinate of the reference, a column per muscle (0 where the
    // reference lists no moment arm).
    let arms_dir = dir.join("arms");
    std::fs::create_dir_all(&arms_dir).unwrap();
    let muscles: Vec<String> = model.muscles.iter().map(|m| m.name.clone()).collect();
    let mut coordinates: Vec<String> = Vec::new();
    for rows in frames.values() {
        for r in rows {
            if !coordinates.contains(&r.coordinate) {
                coordinates.push(r.coordinate.clone());
            }
        }
    }
    for c in &coordinates {
        let mut table = Storage::new(format!("MomentArm_{c}"), muscles.clone());
        table.in_degrees = Some(false);
        for (t, rows) in times.iter().zip(frames.values()) {
            let row: Vec<f64> = muscles
                .iter()
                .map(|m| {
                    rows.iter()
                        .find(|r| r.coordinate == *c && r.muscle == *m)
                        .map_or(0.0, |r| r.arm)
                })
                .collect();
            table.push_row(*t, &row).unwrap();
        }
        table.write(&arms_dir.join(format!("MomentArm_{c}.sto"))).unwrap();
    }
    (motion_path, id_path, arms_dir)
}

fn read(path: &Path) -> Storage {
    Storage::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_reference_frames_through_the_cli_match_opensim() {
    let model = load_osim(&model_path()).unwrap();
    let dir = scratch("so_reference");
    let pelvis = [("pelvis_ty", 700.0), ("pelvis_tilt", 15.0), ("pelvis_list", -4.0)];
    let (motion, id, arms) = write_reference_inputs(&dir, &model, &pelvis);
    let out = dir.join("out");
    let (ok, _, err) = sinew(&[
        "so",
        "--model",
        s(&model_path()),
        "--motion",
        s(&motion),
        "--generalized-forces",
        s(&id),
        "--moment-arms",
        s(&arms),
        "--activation-min",
        "0.01",
        "--residuals",
        "weak",
        "--out-dir",
        s(&out),
    ]);
    assert!(ok, "{err}");
    let force = read(&out.join("force.sto"));
    let activation = read(&out.join("activation.sto"));
    let frames = reference();
    assert_eq!(force.n_rows(), frames.len(), "{err}");
    assert_eq!(activation.n_rows(), frames.len());
    // Columns: the muscles in model order, then the residuals.
    let mut expected: Vec<String> = model.muscles.iter().map(|m| m.name.clone()).collect();
    expected.extend(["FX", "FY", "FZ", "MX", "MY", "MZ"].map(String::from));
    assert_eq!(force.labels, expected);
    assert_eq!(activation.labels, expected);
    let (mut worst_force, mut worst_rel, mut worst_eq) = (0.0f64, f64::NEG_INFINITY, 0.0f64);
    for (row, (time, rows)) in frames.iter().enumerate() {
        assert!((force.time[row] - time.parse::<f64>().unwrap()).abs() < 1e-9);
        let mut muscles: Vec<(&str, f64, f64)> = Vec::new(); // (name, F0, OpenSim's force)
        for r in rows {
            if !muscles.iter().any(|(m, _, _)| *m == r.muscle) {
                muscles.push((&r.muscle, r.f0, r.force));
            }
        }
        let f = |m: &str| force.value(row, force.column_index(m).unwrap());
        let opensim: f64 = muscles.iter().map(|(_, f0, fo)| (fo / f0).powi(2)).sum();
        let sinew_objective: f64 = muscles.iter().map(|(m, f0, _)| (f(m) / f0).powi(2)).sum();
        let rel = (sinew_objective - opensim) / opensim;
        assert!(
            rel < 1e-3,
            "t = {time}: objective {sinew_objective} vs OpenSim's {opensim} ({:+.4}%)",
            100.0 * rel
        );
        worst_rel = worst_rel.max(rel);
        for (m, f0, fo) in &muscles {
            let e = (f(m) - fo).abs();
            assert!(e < 4.0, "t = {time}, {m}: {} N vs OpenSim's {fo} N", f(m));
            worst_force = worst_force.max(e);
            let a = activation.value(row, activation.column_index(m).unwrap());
            assert!((a * f0 - f(m)).abs() < 1e-9 * f0, "{m}: activation × F0 = force");
        }
        // R F = τ per coordinate (the written forces have ~17 significant digits).
        let mut by_coordinate: BTreeMap<&str, (f64, f64)> = BTreeMap::new();
        for r in rows {
            let e = by_coordinate.entry(&r.coordinate).or_insert((r.tau, 0.0));
            e.1 += r.arm * f(&r.muscle);
        }
        for (c, (tau, rf)) in by_coordinate {
            assert!((rf - tau).abs() < 1e-6, "t = {time}, {c}: R F − τ = {}", rf - tau);
            worst_eq = worst_eq.max((rf - tau).abs());
        }
        // Weak residuals: pelvis_ty is a translation along ground y, on which only FY (along
        // −y) acts: FY = −700, and FX = FZ = 0.
        let r = |name: &str| force.value(row, force.column_index(name).unwrap());
        assert!((r("FY") + 700.0).abs() < 1e-9, "FY = {}", r("FY"));
        assert!(r("FX").abs() < 1e-9 && r("FZ").abs() < 1e-9);
        assert!(
            r("MX").abs() + r("MY").abs() + r("MZ").abs() > 1.0,
            "the moments take the rest"
        );
        for name in ["FX", "FY", "FZ", "MX", "MY", "MZ"] {
            let a = activation.value(row, activation.column_index(name).unwrap());
            assert!((a - r(name)).abs() < 1e-12, "optimal force 1: activation = force");
        }
    }
    eprintln!(
        "CLI vs OpenSim: objective at most {:+.4}%, |ΔF| ≤ {worst_force:.3} N, |R F − τ| ≤ {worst_eq:.2e}",
        100.0 * worst_rel
    );
}

#[test]
fn the_walk_end_to_end_gives_bounded_activations_and_residuals() {
    let dir = scratch("so_walk");
    let out = dir.join("out");
    let (ok, _, err) = sinew(&[
        "so",
        "--model",
        s(&model_path()),
        "--motion",
        s(&data("opensim/subject01_walk1_ik.mot")),
        "--external-loads",
        s(&data("opensim/subject01_walk1_grf.xml")),
        "--out-dir",
        s(&out),
    ]);
    assert!(ok, "{err}");
    let activation = read(&out.join("activation.sto"));
    let force = read(&out.join("force.sto"));
    let motion = read(&data("opensim/subject01_walk1_ik.mot"));
    // Every frame within the ground reactions' time range (0–2.5 s) solves; after it the loads
    // hold their last values and some frames are impossible (reported, left out).
    let in_range = motion.time.iter().filter(|&&t| t <= 2.5).count();
    let solved_in_range = activation.time.iter().filter(|&&t| t <= 2.5).count();
    assert_eq!(solved_in_range, in_range, "{err}");
    let model = load_osim(&model_path()).unwrap();
    let nm = model.muscles.len();
    assert_eq!(&activation.labels[nm..], &["FX", "FY", "FZ", "MX", "MY", "MZ"]);
    assert_eq!(force.labels, activation.labels);
    for row in 0..activation.n_rows() {
        for m in 0..nm {
            let a = activation.value(row, m);
            assert!(
                a.is_finite() && (0.01 - 1e-7..=1.0 + 1e-7).contains(&a),
                "t = {}, {}: activation {a}",
                activation.time[row],
                activation.labels[m]
            );
        }
        for k in nm..nm + 6 {
            assert!(force.value(row, k).is_finite());
        }
    }
    // The pelvis carries the body: FY (along −y) is large at mid-stance.
    let fy = force.column_by_label("FY").unwrap();
    assert!(fy.iter().any(|v| v.abs() > 10.0), "residual FY: {:?}", &fy[..5]);
}

#[test]
fn bad_input_gives_clear_messages() {
    let model = load_osim(&model_path()).unwrap();
    let dir = scratch("so_bad");
    let (motion, id, arms) = write_reference_inputs(&dir, &model, &[]);
    let m = model_path();
    let run = |extra: &[&str]| {
        let mut args = vec!["so", "--model", s(&m)];
        args.extend_from_slice(extra);
        sinew(&args)
    };
    let out = dir.join("out");
    let base = |motion: &Path, id: &Path, arms: &Path| {
        vec![
            "--motion".to_string(),
            s(motion).to_string(),
            "--generalized-forces".to_string(),
            s(id).to_string(),
            "--moment-arms".to_string(),
            s(arms).to_string(),
            "--out-dir".to_string(),
            s(&out).to_string(),
        ]
    };
    let check = |args: Vec<String>, needle: &str| {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let (ok, _, err) = run(&refs);
        assert!(!ok, "should fail ({needle}): {err}");
        assert!(err.contains(needle), "expected '{needle}' in: {err}");
        assert!(!err.contains("panicked"), "{err}");
    };
    // Missing files.
    check(base(&dir.join("nope.mot"), &id, &arms), "nope.mot");
    check(base(&motion, &dir.join("nope.sto"), &arms), "nope.sto");
    check(base(&motion, &id, &dir.join("nowhere")), "not a directory");
    let partial = dir.join("arms_partial");
    std::fs::create_dir_all(&partial).unwrap();
    for e in std::fs::read_dir(&arms).unwrap() {
        let e = e.unwrap();
        if e.file_name() != "MomentArm_knee_angle_r.sto" {
            std::fs::copy(e.path(), partial.join(e.file_name())).unwrap();
        }
    }
    check(base(&motion, &id, &partial), "MomentArm_knee_angle_r.sto: missing");
    // Mismatched rows: ID.sto with one frame fewer.
    let mut short = read(&id);
    let mut shorter = Storage::new(short.name.clone(), short.labels.clone());
    for r in 0..short.n_rows() - 1 {
        shorter.push_row(short.time[r], &short.row(r)).unwrap();
    }
    shorter.in_degrees = Some(false);
    let short_path = dir.join("ID_short.sto");
    shorter.write(&short_path).unwrap();
    check(base(&motion, &short_path, &arms), "4 rows, but the motion");
    // A missing column the muscles need.
    let k = short.column_index("knee_angle_l_moment").unwrap();
    short.labels[k] = "something_else".to_string();
    let renamed = dir.join("ID_renamed.sto");
    short.write(&renamed).unwrap();
    check(base(&motion, &renamed, &arms), "knee_angle_l_moment");
    // Bad bound.
    let mut args = base(&motion, &id, &arms);
    args.extend(["--activation-min".to_string(), "1.5".to_string()]);
    check(args, "--activation-min");
    // A torque no muscle can make: 1e5 N·m at the right knee in frame 2 — that frame is
    // reported and left out, the others are written.
    let strong = read(&id);
    let knee = strong.column_index("knee_angle_r_moment").unwrap();
    let mut with_strong = Storage::new("Inverse Dynamics", strong.labels.clone());
    with_strong.in_degrees = Some(false);
    for r in 0..strong.n_rows() {
        let mut row = strong.row(r);
        if r == 1 {
            row[knee] = 1e5;
        }
        with_strong.push_row(strong.time[r], &row).unwrap();
    }
    let strong_path = dir.join("ID_strong.sto");
    with_strong.write(&strong_path).unwrap();
    let args = base(&motion, &strong_path, &arms);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let (ok, _, err) = run(&refs);
    assert!(ok, "{err}");
    assert!(
        err.contains("frame 2 (time 0.58): the muscles cannot make the torques of") && err.contains("knee_angle_r"),
        "{err}"
    );
    assert_eq!(read(&out.join("force.sto")).n_rows(), 4);
    // Every frame impossible: an error.
    let mut all_strong = Storage::new("Inverse Dynamics", strong.labels.clone());
    all_strong.in_degrees = Some(false);
    for r in 0..strong.n_rows() {
        let mut row = strong.row(r);
        row[knee] = 1e5;
        all_strong.push_row(strong.time[r], &row).unwrap();
    }
    all_strong.write(&strong_path).unwrap();
    check(base(&motion, &strong_path, &arms), "no frame could be solved");
    // Without residuals the pelvis rows are reported as unmet.
    let (pelvis_id, mut args) = (read(&id), base(&motion, &id, &arms));
    let ty = pelvis_id.column_index("pelvis_ty_force").unwrap();
    let mut with_pelvis = Storage::new("Inverse Dynamics", pelvis_id.labels.clone());
    with_pelvis.in_degrees = Some(false);
    for r in 0..pelvis_id.n_rows() {
        let mut row = pelvis_id.row(r);
        row[ty] = 650.0;
        with_pelvis.push_row(pelvis_id.time[r], &row).unwrap();
    }
    let pelvis_path = dir.join("ID_pelvis.sto");
    with_pelvis.write(&pelvis_path).unwrap();
    args[3] = s(&pelvis_path).to_string();
    args.extend(["--residuals".to_string(), "none".to_string()]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let (ok, _, err) = run(&refs);
    assert!(ok, "{err}");
    assert!(
        err.contains("left unmet") && err.contains("pelvis_ty (up to 650"),
        "{err}"
    );
    let force = read(&out.join("force.sto"));
    assert_eq!(force.labels.len(), model.muscles.len(), "no residual columns");
}

#[test]
fn help_works() {
    let (ok, out, _) = sinew(&["so", "--help"]);
    assert!(ok);
    for needle in [
        "--motion",
        "--generalized-forces",
        "--moment-arms",
        "--activation-min",
        "--residuals",
        "--out-dir",
        "--external-loads",
    ] {
        assert!(out.contains(needle), "{needle} in: {out}");
    }
    let (ok, out, _) = sinew(&["--help"]);
    assert!(ok && out.contains(" so "), "{out}");
}
