//! Integration tests of the storage reader and writer on real OpenSim files
//! (the gait2392 subject01 walking data in `tests/data/opensim`) and on
//! damaged copies of them written to disk.

use std::fs;
use std::path::{Path, PathBuf};

use sinew_core::atomic_write::write_atomic;
use sinew_core::storage::*;

const IK: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../tests/data/opensim/subject01_walk1_ik.mot"
);
const GRF: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../tests/data/opensim/subject01_walk1_grf.mot"
);
const RRA: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../tests/data/opensim/subject01_walk1_RRA_Kinematics_q.sto"
);

/// The gait2392 coordinates, in file order (IK and RRA files).
const COORDINATES: [&str; 23] = [
    "pelvis_tilt",
    "pelvis_list",
    "pelvis_rotation",
    "pelvis_tx",
    "pelvis_ty",
    "pelvis_tz",
    "hip_flexion_r",
    "hip_adduction_r",
    "hip_rotation_r",
    "knee_angle_r",
    "ankle_angle_r",
    "subtalar_angle_r",
    "mtp_angle_r",
    "hip_flexion_l",
    "hip_adduction_l",
    "hip_rotation_l",
    "knee_angle_l",
    "ankle_angle_l",
    "subtalar_angle_l",
    "mtp_angle_l",
    "lumbar_extension",
    "lumbar_bending",
    "lumbar_rotation",
];

fn read_ok(path: &str) -> (Storage, Vec<StorageWarning>) {
    match Storage::read_with_warnings(Path::new(path)) {
        Ok(read) => read,
        Err(e) => panic!("cannot read {path}: {e}"),
    }
}

fn col<'a>(s: &'a Storage, label: &str) -> &'a [f64] {
    match s.column_by_label(label) {
        Some(values) => values,
        None => panic!("no column {label:?} in {:?}", s.labels),
    }
}

/// A fresh scratch file path under Cargo's per-target temporary directory.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("storage_files");
    fs::create_dir_all(&dir).expect("create scratch dir");
    let path = dir.join(format!("{}-{name}", std::process::id()));
    let _ = fs::remove_file(&path);
    path
}

/// Asserts that every time step is `dt` to within `tol`.
fn assert_uniform(time: &[f64], dt: f64, tol: f64) {
    for (i, pair) in time.windows(2).enumerate() {
        let step = pair[1] - pair[0];
        assert!((step - dt).abs() <= tol, "step {i}: {step} is not {dt}");
    }
}

fn assert_same_table(a: &Storage, b: &Storage) {
    assert_eq!(a.name, b.name);
    assert_eq!(a.in_degrees, b.in_degrees);
    assert_eq!(a.metadata, b.metadata);
    assert_eq!(a.labels, b.labels);
    assert_eq!(a.n_rows(), b.n_rows());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.time), bits(&b.time), "time");
    for (c, label) in a.labels.iter().enumerate() {
        assert_eq!(bits(a.column(c)), bits(b.column(c)), "column {label}");
    }
}

#[test]
fn ik_motion_shape_header_and_values() {
    let (s, warnings) = read_ok(IK);
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(s.name, "Coordinates");
    assert_eq!(s.in_degrees, Some(true));
    assert_eq!(
        s.metadata,
        vec![
            (
                String::new(),
                "Units are S.I. units (second, meters, Newtons, ...)".to_owned()
            ),
            (String::new(), "Angles are in degrees.".to_owned()),
        ]
    );
    assert_eq!(s.labels, COORDINATES);
    assert_eq!(s.n_rows(), 211);
    assert_eq!(s.time.len(), 211);
    assert_eq!(s.time[0], 0.5);
    assert_eq!(s.time[210], 4.0);
    assert_uniform(&s.time, 1.0 / 60.0, 2e-8);

    // Row 0 is line 12; row 88 is line 100:
    // "1.96666667  5.20421127 ... -21.59926866 (knee_angle_r) ..."
    assert_eq!(s.source_line_of_row(0), Some(12));
    assert_eq!(s.source_line_of_row(88), Some(100));
    assert_eq!(s.source_line_of_row(210), Some(222));
    assert_eq!(s.time[88], 1.96666667);
    let knee = s.column_index("knee_angle_r").expect("knee_angle_r");
    assert_eq!(knee, 9);
    assert_eq!(s.value(88, knee), -21.59926866);
    assert_eq!(col(&s, "pelvis_tilt")[88], 5.20421127);
    assert_eq!(s.row(0)[0], 4.76281529);
    assert_eq!(s.row(210)[22], -3.73915510);
    assert_eq!(col(&s, "knee_angle_r")[210], -69.16987050);
    // Every column is complete and finite.
    for c in 0..s.labels.len() {
        assert_eq!(s.column(c).len(), 211);
        assert!(s.column(c).iter().all(|v| v.is_finite()));
    }
}

#[test]
fn grf_motion_shape_labels_and_values() {
    let (s, warnings) = read_ok(GRF);
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(s.name, "subject01_walk1_grf.mot");
    assert_eq!(s.in_degrees, Some(true));
    assert!(s.metadata.is_empty(), "{:?}", s.metadata);
    let expected: Vec<String> = ["", "1_"]
        .iter()
        .flat_map(|p| ["vx", "vy", "vz", "px", "py", "pz"].map(|q| format!("{p}ground_force_{q}")))
        .chain(
            ["", "1_"]
                .iter()
                .flat_map(|p| ["x", "y", "z"].map(|q| format!("{p}ground_torque_{q}"))),
        )
        .collect();
    assert_eq!(s.labels, expected);
    assert_eq!(s.labels.len(), 18);
    assert_eq!(s.n_rows(), 1501);
    assert_eq!(s.time[0], 0.0);
    assert_eq!(s.time[1500], 2.5);
    // Times are printed with 4 decimals at 600 Hz.
    assert_uniform(&s.time, 1.0 / 600.0, 1e-4);

    assert_eq!(col(&s, "ground_force_vx")[0], 101.5119767);
    assert_eq!(col(&s, "ground_force_py")[0], -0.0075);
    assert_eq!(col(&s, "1_ground_torque_z")[1500], 0.99444594);
    // Line 1001 (row 993): right foot in swing, left foot loaded.
    assert_eq!(s.source_line_of_row(993), Some(1001));
    assert_eq!(s.time[993], 1.655);
    assert_eq!(col(&s, "ground_force_vy")[993], 0.0);
    assert_eq!(col(&s, "1_ground_force_vy")[993], 602.1918718);
}

#[test]
fn rra_kinematics_says_radians_but_holds_degrees() {
    let (s, warnings) = read_ok(RRA);
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(s.name, "Coordinates");
    assert_eq!(s.in_degrees, Some(false));
    assert_eq!(s.labels, COORDINATES);
    assert_eq!(s.n_rows(), 1500);
    assert_eq!(s.time[0], 0.5);
    assert_eq!(s.time[1499], 1.999);
    assert_uniform(&s.time, 0.001, 1e-9);
    assert_eq!(col(&s, "pelvis_tilt")[0], 4.52639516);
    assert_eq!(col(&s, "hip_flexion_r")[1499], 17.75116512);
    // Hip flexion of ~19 "radians" would be absurd: the values are degrees.
    let hip = col(&s, "hip_flexion_r");
    assert!(hip.iter().any(|v| v.abs() > 2.0 * std::f64::consts::PI));
}

#[test]
fn read_records_warnings_in_the_table() {
    let path = scratch("warn.sto");
    let text = "t\nnRows=9\nendheader\ntime\ta\n0\t1\n0.5\t2\n0.25\t3\n";
    write_atomic(&path, text.as_bytes()).expect("write test file");
    let s = Storage::read(&path).expect("readable despite warnings");
    let lines: Vec<_> = s.warnings().iter().map(|w| w.line).collect();
    assert_eq!(lines, [Some(7), Some(2)], "{:?}", s.warnings());
    assert!(s.warnings()[0].message.contains("does not increase"));
    assert!(
        s.warnings()[0]
            .to_string()
            .starts_with(&format!("{}:7: ", path.display()))
    );
    let _ = fs::remove_file(&path);
}

#[test]
fn real_files_round_trip_through_write() {
    for source in [IK, GRF, RRA] {
        let (original, _) = read_ok(source);
        let name = Path::new(source).file_name().expect("file name");
        let path = scratch(&name.to_string_lossy());
        original.write(&path).expect("write");
        let (back, warnings) = Storage::read_with_warnings(&path).expect("read back");
        assert!(warnings.is_empty(), "{source}: {warnings:?}");
        assert_same_table(&original, &back);
        assert_eq!(back.source(), path.display().to_string());
        // The written header is regenerated from the data.
        let text = fs::read_to_string(&path).expect("read text");
        let header: Vec<&str> = text.lines().take(5).collect();
        assert_eq!(header[1], "version=1");
        assert_eq!(header[2], format!("nRows={}", original.n_rows()));
        assert_eq!(header[3], format!("nColumns={}", original.labels.len() + 1));
        let _ = fs::remove_file(&path);
    }
}

#[test]
fn truncated_file_is_an_error_naming_the_last_line() {
    let text = fs::read_to_string(IK).expect("read IK text");
    // Cut in the middle of the last row (line 222), leaving ~half its values.
    let last_start = text.trim_end().rfind('\n').expect("several lines") + 1;
    let cut = last_start + (text.len() - last_start) / 2;
    let path = scratch("truncated.mot");
    write_atomic(&path, &text.as_bytes()[..cut]).expect("write truncated copy");
    let e = Storage::read(&path).expect_err("truncated file must not parse");
    assert_eq!(e.line, Some(222), "{e}");
    assert!(e.message.contains("expected 24 values"), "{e}");
    assert!(e.message.contains("got "), "{e}");
    assert!(e.message.contains("truncated"), "{e}");
    assert!(e.to_string().starts_with(&format!("{}:222: ", path.display())), "{e}");
    let _ = fs::remove_file(&path);
}

#[test]
fn damaged_value_is_reported_with_file_line_and_label() {
    let text = fs::read_to_string(GRF).expect("read GRF text");
    let damaged = text.replacen("602.1918718", "602.19l8718", 1);
    assert_ne!(damaged, text);
    let path = scratch("damaged.mot");
    write_atomic(&path, damaged.as_bytes()).expect("write damaged copy");
    let e = Storage::read(&path).expect_err("damaged value");
    assert_eq!(e.line, Some(1001));
    assert!(e.message.contains("'1_ground_force_vy'"), "{e}");
    assert!(e.message.contains("'602.19l8718'"), "{e}");
    let _ = fs::remove_file(&path);
}

#[test]
fn binary_and_missing_files_are_errors() {
    let path = scratch("garbage.bin");
    let garbage: Vec<u8> = (0u32..4096)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    write_atomic(&path, &garbage).expect("write garbage");
    let e = Storage::read(&path).expect_err("binary file");
    assert!(e.message.contains("UTF-8"), "{e}");
    assert!(e.line.is_some());

    // Valid UTF-8 that is not a storage file either.
    write_atomic(&path, b"\0\0\0PK\x03\x04\0\0\x7f\n\n\x01").expect("write");
    let e = Storage::read(&path).expect_err("not a storage file");
    assert!(e.message.contains("endheader"), "{e}");

    write_atomic(&path, b"").expect("write empty");
    let e = Storage::read(&path).expect_err("empty file");
    assert!(e.message.contains("empty"), "{e}");
    let _ = fs::remove_file(&path);

    let missing = scratch("does_not_exist.mot");
    let e = Storage::read(&missing).expect_err("missing file");
    assert_eq!(e.source, missing.display().to_string());
    assert_eq!(e.line, None);
    assert!(e.message.starts_with("cannot read file: "), "{e}");
    assert!(e.to_string().contains("does_not_exist.mot"), "{e}");
}

#[test]
fn write_to_a_missing_directory_is_an_error_naming_the_path() {
    let (s, _) = read_ok(IK);
    let path = scratch("no_such_dir").join("out.mot");
    let e = s.write(&path).expect_err("missing directory");
    assert_eq!(e.source, path.display().to_string());
    assert!(e.message.starts_with("cannot write file: "), "{e}");
    assert!(!path.exists());
}
