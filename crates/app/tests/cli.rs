//! The `sinew` command line, end to end: `model info`, `model convert`, `analyze muscles`
//! against OpenSim's figures, `--help` everywhere, and clear one-line errors on bad input.

mod common;
use common::{csv, data, scratch, sinew_ok as sinew};

use std::path::Path;

use sinew_core::storage::Storage;

#[test]
fn every_command_has_help() {
    for args in [
        vec!["--help"],
        vec!["model", "--help"],
        vec!["model", "info", "--help"],
        vec!["model", "convert", "--help"],
        vec!["analyze", "--help"],
        vec!["analyze", "muscles", "--help"],
    ] {
        let (ok, out, _) = sinew(&args);
        assert!(ok, "{args:?}");
        assert!(out.contains("Usage"), "{args:?}: {out}");
    }
}

#[test]
fn analyze_muscles_matches_opensim_muscle_analysis() {
    let dir = scratch("analyze_muscles");
    // The reference poses as a motion file (radians, like OpenSim's own coordinate output).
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
    let out_dir = dir.join("out");
    let model = data("opensim/gait2392_thelen2003muscle.osim");
    let (ok, _, err) = sinew(&[
        "analyze",
        "muscles",
        "--model",
        model.to_str().unwrap(),
        "--motion",
        mot.to_str().unwrap(),
        "--out-dir",
        out_dir.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");

    let lengths = Storage::read(&out_dir.join("Length.sto")).unwrap();
    let (_, ref_lengths) = csv("reference/muscle_geometry/gait2392_lengths.csv");
    for r in &ref_lengths {
        let pose: usize = r[0].parse().unwrap();
        let col = lengths
            .column_index(&r[1])
            .unwrap_or_else(|| panic!("Length.sto lacks {}", r[1]));
        let expected: f64 = r[2].parse().unwrap();
        assert!(
            (lengths.value(pose, col) - expected).abs() < 1e-4,
            "pose {pose} {}",
            r[1]
        );
    }
    let (_, ref_arms) = csv("reference/muscle_geometry/gait2392_moment_arms.csv");
    let mut files = std::collections::HashMap::new();
    for r in &ref_arms {
        let pose: usize = r[0].parse().unwrap();
        let table = files
            .entry(r[2].clone())
            .or_insert_with(|| Storage::read(&out_dir.join(format!("MomentArm_{}.sto", r[2]))).unwrap());
        let col = table.column_index(&r[1]).unwrap();
        let expected: f64 = r[3].parse().unwrap();
        assert!(
            (table.value(pose, col) - expected).abs() < 5e-4,
            "pose {pose} {} about {}",
            r[1],
            r[2]
        );
    }
    // A muscle that does not cross a coordinate has a zero column there.
    let knee = Storage::read(&out_dir.join("MomentArm_knee_angle_r.sto")).unwrap();
    let glut = knee.column_index("glut_med1_r").unwrap();
    assert!((0..knee.n_rows()).all(|r| knee.value(r, glut) == 0.0));
    let vas = knee.column_index("vas_int_r").unwrap();
    assert!((0..knee.n_rows()).all(|r| knee.value(r, vas).abs() > 0.01));
}

#[test]
fn analyze_muscles_reads_degrees_and_catches_a_lying_header() {
    let dir = scratch("degrees");
    let model = data("opensim/gait2392_thelen2003muscle.osim");
    // The IK file says inDegrees=yes and is in degrees.
    let ik = data("opensim/subject01_walk1_ik.mot");
    let out = dir.join("ik");
    let (ok, _, err) = sinew(&[
        "analyze",
        "muscles",
        "--model",
        model.to_str().unwrap(),
        "--motion",
        ik.to_str().unwrap(),
        "--out-dir",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let lengths = Storage::read(&out.join("Length.sto")).unwrap();
    assert_eq!(lengths.n_rows(), 211);
    // The RRA file says inDegrees=no but holds degrees: an error naming file, line and column.
    let rra = data("opensim/subject01_walk1_RRA_Kinematics_q.sto");
    let (ok, _, err) = sinew(&[
        "analyze",
        "muscles",
        "--model",
        model.to_str().unwrap(),
        "--motion",
        rra.to_str().unwrap(),
        "--out-dir",
        dir.join("rra").to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(
        err.contains("subject01_walk1_RRA_Kinematics_q.sto:")
            && err.contains("inDegrees=no")
            && err.contains("--angles degrees"),
        "{err}"
    );
    let (ok, _, err) = sinew(&[
        "analyze",
        "muscles",
        "--model",
        model.to_str().unwrap(),
        "--motion",
        rra.to_str().unwrap(),
        "--out-dir",
        dir.join("rra").to_str().unwrap(),
        "--angles",
        "degrees",
    ]);
    assert!(ok, "{err}");
}

#[test]
fn bad_motion_files_give_one_line_errors_with_file_and_line() {
    let dir = scratch("bad_motion");
    let model = data("opensim/gait2392_thelen2003muscle.osim");
    let cases = [
        (
            "missing_value.mot",
            "poses\nversion=1\ninDegrees=no\nendheader\ntime\tknee_angle_r\thip_flexion_r\n0\t0.1\t0.2\n0.1\t0.2\n",
            ":7:",
        ),
        (
            "duplicate.mot",
            "poses\ninDegrees=no\nendheader\ntime\tknee_angle_r\tknee_angle_r\n0\t0.1\t0.2\n",
            "knee_angle_r",
        ),
        (
            "nan.mot",
            "poses\ninDegrees=no\nendheader\ntime\tknee_angle_r\n0\t0.1\n0.1\tnan\n",
            ":6:",
        ),
    ];
    for (name, text, expect) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let (ok, _, err) = sinew(&[
            "analyze",
            "muscles",
            "--model",
            model.to_str().unwrap(),
            "--motion",
            path.to_str().unwrap(),
            "--out-dir",
            dir.join("o").to_str().unwrap(),
        ]);
        assert!(!ok, "{name} should fail");
        assert!(err.contains(name) && err.contains(expect), "{name}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn model_info_and_convert() {
    let dir = scratch("convert");
    let osim = data("opensim/gait2392_thelen2003muscle.osim");
    let (ok, out, err) = sinew(&["model", "info", "--model", osim.to_str().unwrap(), "--json"]);
    assert!(ok, "{err}");
    let info: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(info["segments"].as_array().unwrap().len(), 12);
    assert_eq!(info["muscles"].as_array().unwrap().len(), 92);
    assert_eq!(info["dofs"].as_array().unwrap().len(), 23);
    let vas = info["muscles"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == "vas_int_r")
        .unwrap();
    assert_eq!(vas["max_isometric_force"], 1365.0);
    assert_eq!(vas["crosses"], serde_json::json!(["knee_angle_r"]));

    // Converted as is, the model gives the same info.
    let json = dir.join("gait2392.json");
    let (ok, _, err) = sinew(&[
        "model",
        "convert",
        osim.to_str().unwrap(),
        "--out",
        json.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (ok, out2, _) = sinew(&["model", "info", "--model", json.to_str().unwrap(), "--json"]);
    assert!(ok);
    let info2: serde_json::Value = serde_json::from_str(&out2).unwrap();
    assert_eq!(info["muscles"], info2["muscles"]);
    assert_eq!(info["dofs"], info2["dofs"]);

    // The paper body conversion reproduces the shipped default model byte for byte.
    let paper = dir.join("paper.json");
    let (ok, _, err) = sinew(&[
        "model",
        "convert",
        osim.to_str().unwrap(),
        "--paper-body",
        "--out",
        paper.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let shipped =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/models/sinew_default.json"))
            .unwrap();
    assert!(
        std::fs::read_to_string(&paper).unwrap() == shipped,
        "assets/models/sinew_default.json is stale: regenerate it with the README's command"
    );

    // The default model: 17 segments.
    let (ok, out, _) = sinew(&["model", "info", "--json"]);
    assert!(ok);
    let info: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(info["segments"].as_array().unwrap().len(), 17);
    let (ok, text, _) = sinew(&["model", "info"]);
    assert!(ok && text.contains("17 segments"), "{text}");
}

#[test]
fn bad_model_paths_are_clear_errors() {
    let dir = scratch("bad_model");
    let (ok, _, err) = sinew(&["model", "info", "--model", "/nonexistent/x.osim"]);
    assert!(
        !ok && err.contains("/nonexistent/x.osim") && err.contains("cannot read"),
        "{err}"
    );
    let bad = dir.join("bad.osim");
    std::fs::write(
        &bad,
        "<OpenSimDocument><Model name=\"m\"><BodySet><objects><Body name=\"b\">",
    )
    .unwrap();
    let (ok, _, err) = sinew(&["model", "info", "--model", bad.to_str().unwrap()]);
    assert!(!ok && err.contains("bad.osim:1:"), "{err}");
    let (ok, _, err) = sinew(&["model", "info", "--model", dir.join("m.txt").to_str().unwrap()]);
    assert!(!ok && err.contains("unknown model format"), "{err}");
    let (ok, _, err) = sinew(&[
        "model",
        "convert",
        data("opensim/gait2392_thelen2003muscle.osim").to_str().unwrap(),
        "--out",
        dir.join("x.osim").to_str().unwrap(),
    ]);
    assert!(!ok && err.contains(".json"), "{err}");
}
