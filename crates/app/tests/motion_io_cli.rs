//! `sinew export` and `sinew import` end to end: the kick out to `.mot` and back, the printed
//! values exact, degrees, the OpenSim walk imported and accepted by `sinew repair`, bad input as
//! one-line errors.

mod common;
use common::{s, scratch, sinew};

use std::path::Path;

use sinew_core::coordinate_table::{AngleUnits, coordinates_from_storage};
use sinew_core::default_model::default_model;
use sinew_core::model::MotionType;
use sinew_core::storage::Storage;
use sinew_optim::motion::SplineMotion;
use sinew_optim::motion_io::trajectory_storage;
use sinew_optim::project::Project;

const KICK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/motions/kick.sinew.json");
const WALK: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../tests/data/opensim/subject01_walk1_ik.mot"
);

/// Asserts a failure with exactly one line on stderr, starting `error:` and containing `want`.
fn assert_one_line_error(args: &[&str], want: &str) {
    let (code, _, err) = sinew(args);
    assert_eq!(code, Some(1), "{args:?}: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: {err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    assert!(lines[0].contains(want), "{args:?}: want {want:?} in {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn help_lists_the_options() {
    let (code, out, _) = sinew(&["export", "--help"]);
    assert_eq!(code, Some(0));
    for opt in ["Usage", "--out", "--fps", "--degrees"] {
        assert!(out.contains(opt), "{opt}: {out}");
    }
    let (code, out, _) = sinew(&["import", "--help"]);
    assert_eq!(code, Some(0));
    for opt in [
        "Usage",
        "--out",
        "--model",
        "--angles",
        "--keyframes",
        "--control-points",
        "--stance",
    ] {
        assert!(out.contains(opt), "{opt}: {out}");
    }
    let (_, top, _) = sinew(&["--help"]);
    assert!(top.contains("import") && top.contains("export"), "{top}");
}

#[test]
fn the_kick_goes_out_and_back() {
    let dir = scratch("motion_io_kick");
    let (mot, back, mot2) = (dir.join("kick.mot"), dir.join("back.sinew.json"), dir.join("back.mot"));
    let (code, _, err) = sinew(&["export", KICK, "--out", s(&mot)]);
    assert_eq!(code, Some(0), "{err}");
    let table = Storage::read(&mot).unwrap();
    let model = default_model();
    assert_eq!(table.name, "Coordinates");
    assert_eq!(table.in_degrees, Some(false));
    let names: Vec<&str> = model.coordinates.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(table.labels, names);
    assert_eq!(table.n_rows(), 61);
    assert_eq!(table.time[0], 0.0);
    assert_eq!(table.time[60], 1.0);
    let text = std::fs::read_to_string(&mot).unwrap();
    for line in ["version=1", "nRows=61", "nColumns=35", "inDegrees=no", "endheader"] {
        assert!(text.lines().any(|l| l == line), "{line}");
    }

    // Re-import with the kick's keyframe count: the keyframes are the kick's (its keyframes are
    // at the spline's ends, where the values are control points; those differ from the
    // keyframes the kick was fitted to only by the fit's rounding).
    let kick = Project::load(Path::new(KICK)).unwrap();
    let n_k = kick.keyframes.len().to_string();
    let import = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "import",
            s(&mot),
            "--keyframes",
            &n_k,
            "--stance",
            "left",
            "--out",
            s(out),
        ];
        args.extend_from_slice(extra);
        let (code, _, err) = sinew(&args);
        assert_eq!(code, Some(0), "{err}");
    };
    import(&back, &[]);
    let p = Project::load(&back).unwrap();
    assert_eq!(p.dofs, kick.dofs);
    assert_eq!(p.spline.t_f, kick.spline.t_f);
    assert_eq!(p.contact, kick.contact);
    assert_eq!(p.keyframes.len(), kick.keyframes.len());
    let mut worst = 0.0f64;
    for (a, b) in p.keyframes.iter().zip(&kick.keyframes) {
        assert_eq!(a.u, b.u);
        for (name, v) in &b.values.0 {
            worst = worst.max((a.values.get(name).unwrap() - v).abs());
        }
    }
    assert!(worst < 1e-12, "keyframes differ by {worst}");
    // The printed values at u = 0 and 1 are the imported keyframes bit for bit.
    for (kf, row) in p.keyframes.iter().zip([0, table.n_rows() - 1]) {
        for (name, v) in &kf.values.0 {
            let col = table.column_index(name).unwrap();
            assert_eq!(table.value(row, col), *v, "{name}");
        }
    }

    // The sampled trajectory read back and written again is the same file, bit for bit.
    let traj = coordinates_from_storage(&model, &table, AngleUnits::FromHeader).unwrap();
    let again = trajectory_storage(&model, &traj.time, &traj.frames, false).unwrap();
    assert_eq!(again.to_sto_string(), text);
    for c in 0..table.labels.len() {
        for r in 0..table.n_rows() {
            assert_eq!(again.value(r, c).to_bits(), table.value(r, c).to_bits());
        }
    }

    // The re-imported project's spline is the free fit through those keyframes: a table carries
    // no rest conditions, so the kick's start at rest is not recovered (its `at_rest` is absent).
    assert!(p.at_rest.is_free() && kick.at_rest.start);
    let free = SplineMotion::from_keyframes(&kick.keyframe_poses().unwrap(), 6, kick.spline.t_f).unwrap();
    for (a, b) in p.motion().unwrap().control.iter().zip(&free.control) {
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
    // Asked for (`--at-rest start`), it is: the same spline as the kick's, up to the fit, and it
    // exports the same motion.
    let rested = dir.join("rested.sinew.json");
    import(&rested, &["--at-rest", "start"]);
    let p = Project::load(&rested).unwrap();
    assert_eq!(p.at_rest, kick.at_rest);
    for (a, b) in p.motion().unwrap().control.iter().zip(&kick.motion().unwrap().control) {
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
    let (code, _, err) = sinew(&["export", s(&rested), "--out", s(&mot2)]);
    assert_eq!(code, Some(0), "{err}");
    let table2 = Storage::read(&mot2).unwrap();
    assert_eq!(table2.n_rows(), table.n_rows());
    for c in 0..table.labels.len() {
        for r in 0..table.n_rows() {
            assert!((table2.value(r, c) - table.value(r, c)).abs() < 1e-9);
        }
    }
}

#[test]
fn degrees_convert_rotations_only() {
    let dir = scratch("motion_io_degrees");
    let (rad, deg) = (dir.join("rad.mot"), dir.join("deg.sto"));
    assert_eq!(sinew(&["export", KICK, "--out", s(&rad), "--fps", "30"]).0, Some(0));
    let (code, _, err) = sinew(&["export", KICK, "--out", s(&deg), "--fps", "30", "--degrees"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(std::fs::read_to_string(&deg).unwrap().contains("\ninDegrees=yes\n"));
    let (r, d) = (Storage::read(&rad).unwrap(), Storage::read(&deg).unwrap());
    assert_eq!(d.in_degrees, Some(true));
    assert_eq!(r.n_rows(), 31);
    let model = default_model();
    let mut rotations = 0;
    for (c, coord) in model.coordinates.iter().enumerate() {
        let rotational = coord.motion_type == MotionType::Rotational;
        rotations += usize::from(rotational);
        for row in 0..r.n_rows() {
            let (vr, vd) = (r.value(row, c), d.value(row, c));
            if rotational {
                assert_eq!(vd, vr * (180.0 / std::f64::consts::PI), "{}", coord.name);
            } else {
                assert_eq!(vd, vr, "{}", coord.name);
            }
        }
    }
    assert!(rotations > 20);
    // Read back as degrees it is the radian file to rounding.
    let traj = coordinates_from_storage(&model, &d, AngleUnits::FromHeader).unwrap();
    for row in 0..r.n_rows() {
        for c in 0..r.labels.len() {
            assert!((traj.frames[row][c] - r.value(row, c)).abs() < 1e-14);
        }
    }
}

#[test]
fn the_opensim_walk_imports_and_repair_accepts_it() {
    let dir = scratch("motion_io_walk");
    let (project, repaired) = (dir.join("walk.sinew.json"), dir.join("walk_repaired.sinew.json"));
    let (code, _, err) = sinew(&["import", WALK, "--keyframes", "5", "--out", s(&project)]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("subtalar_angle_r"), "{err}");
    let p = Project::load(&project).unwrap();
    assert_eq!(p.spline.t_f, 3.5);
    assert_eq!(p.keyframes.len(), 5);
    assert_eq!(p.spline.control_points, 6);
    assert!(p.solver.t_f_range[0] <= 3.5 && 3.5 <= p.solver.t_f_range[1]);
    // Degrees in the file: the first keyframe's right hip is 19.18693645°.
    let hip = p.keyframes[0].values.get("hip_flexion_r").unwrap();
    assert!((hip - 19.18693645f64.to_radians()).abs() < 1e-15, "{hip}");
    assert_eq!(p.keyframes[4].u, 1.0);
    let (code, _, err) = sinew(&[
        "repair",
        s(&project),
        "--out",
        s(&repaired),
        "--samples",
        "8",
        "--max-iterations",
        "2",
    ]);
    assert!(matches!(code, Some(0) | Some(2)), "{code:?}: {err}");
    assert!(repaired.is_file());
}

#[test]
fn a_model_path_is_rebased_onto_the_project() {
    let dir = scratch("motion_io_model");
    let out_dir = dir.join("sub");
    std::fs::create_dir_all(&out_dir).unwrap();
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/data/opensim/gait2354_simbody.osim"
    );
    let project = out_dir.join("walk.sinew.json");
    let (code, _, err) = sinew(&["import", WALK, "--model", model, "--out", s(&project)]);
    assert_eq!(code, Some(0), "{err}");
    let (p, m) = Project::load_with_model(&project).unwrap();
    assert_eq!(p.dofs.len(), m.independent_coordinates().len());
}

#[test]
fn bad_input_is_a_one_line_error() {
    let dir = scratch("motion_io_bad");
    let out = dir.join("out.sinew.json");
    let mot = dir.join("out.mot");
    assert_one_line_error(
        &["import", s(&dir.join("missing.mot")), "--out", s(&out)],
        "cannot read",
    );
    let bvh = dir.join("walk.bvh");
    std::fs::write(&bvh, "HIERARCHY\n").unwrap();
    assert_one_line_error(&["import", s(&bvh), "--out", s(&out)], "walk.bvh:1: file ends");
    for ext in ["gltf", "glb", "vrm"] {
        let f = dir.join(format!("a.{ext}"));
        std::fs::write(&f, "{}").unwrap();
        assert_one_line_error(&["import", s(&f), "--out", s(&out)], "invalid glTF JSON");
    }
    let nan = dir.join("nan.mot");
    std::fs::write(
        &nan,
        "nan\nversion=1\ninDegrees=no\nendheader\ntime\tknee_angle_r\n0\t0.1\n0.5\tNaN\n1\t0.2\n",
    )
    .unwrap();
    assert_one_line_error(&["import", s(&nan), "--out", s(&out)], "not a finite number");
    assert_one_line_error(&["import", WALK, "--keyframes", "1", "--out", s(&out)], "at least 2");
    assert_one_line_error(
        &["import", WALK, "--keyframes", "7", "--out", s(&out)],
        "--control-points",
    );
    assert_one_line_error(
        &["import", WALK, "--control-points", "3", "--out", s(&out)],
        "at least 4",
    );
    assert_one_line_error(&["import", WALK, "--angles", "radians", "--out", s(&out)], "degrees");
    assert!(!out.exists());
    assert_one_line_error(&["export", KICK, "--out", s(&mot), "--fps", "0"], "--fps");
    assert_one_line_error(&["export", KICK, "--out", s(&mot), "--fps", "NaN"], "--fps");
    assert_one_line_error(
        &["export", KICK, "--out", s(&dir.join("out.gltf")), "--degrees"],
        "--degrees",
    );
    assert_one_line_error(&["export", KICK, "--out", s(&mot), "--no-body"], "for glTF");
    assert!(!dir.join("out.gltf").exists());
    assert_one_line_error(
        &["export", KICK, "--out", s(&dir.join("a.csv"))],
        "unknown motion format",
    );
    assert_one_line_error(
        &["export", s(&dir.join("none.sinew.json")), "--out", s(&mot)],
        "cannot read",
    );
    assert!(!mot.exists());
}
