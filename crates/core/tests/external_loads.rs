//! OpenSim ExternalLoads files: subject01's ground reactions (two forces, on calcn_r and calcn_l,
//! expressed in ground), linear interpolation between the 600 Hz rows, body-frame loads, and
//! errors that name the file, the line and the column.

use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};
use sinew_core::Model;
use sinew_core::external_loads::{BodyPose, ExternalLoads, LoadFrame};
use sinew_core::osim::load_osim;
use sinew_core::storage::Storage;

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data").join(rel)
}

fn model() -> Model {
    load_osim(&data("opensim/subject01_simbody.osim")).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ground_pose(_: usize) -> BodyPose {
    BodyPose {
        rotation: DMat3::IDENTITY,
        origin: DVec3::ZERO,
    }
}

/// An ExternalLoads file with one force; `force` is the inside of `<ExternalForce>`. The
/// `<ExternalForce>` element is on line 4, its contents from line 5; `<datafile>` comes three
/// lines after the contents' last line.
fn one_force_xml(force: &str, datafile: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<OpenSimDocument Version=\"20302\">\n<ExternalLoads name=\"t\"><objects>\n<ExternalForce name=\"F\">\n{force}\n</ExternalForce>\n</objects>\n<datafile>{datafile}</datafile>\n</ExternalLoads>\n</OpenSimDocument>\n"
    )
}

fn grf_mot() -> String {
    data("opensim/subject01_walk1_grf.mot").display().to_string()
}

#[test]
fn subject01_ground_reactions_are_two_forces_on_the_calcanei() {
    let model = model();
    let loads = ExternalLoads::load(&data("opensim/subject01_walk1_grf.xml"), &model).unwrap();
    assert_eq!(loads.name, "Ex2");
    assert_eq!(loads.forces.len(), 2);
    let names: Vec<&str> = loads
        .forces
        .iter()
        .map(|f| model.bodies[f.body].name.as_str())
        .collect();
    assert_eq!(names, ["calcn_r", "calcn_l"]);
    for f in &loads.forces {
        assert_eq!(f.force_frame, LoadFrame::Ground);
        assert_eq!(f.point_frame, LoadFrame::Ground);
    }
    let label = |cols: Option<[usize; 3]>| cols.unwrap().map(|c| loads.data.labels[c].clone());
    assert_eq!(
        label(loads.forces[0].force_columns),
        ["ground_force_vx", "ground_force_vy", "ground_force_vz"]
    );
    assert_eq!(
        label(loads.forces[1].point_columns),
        ["1_ground_force_px", "1_ground_force_py", "1_ground_force_pz"]
    );
    assert_eq!(
        label(loads.forces[1].torque_columns),
        ["1_ground_torque_x", "1_ground_torque_y", "1_ground_torque_z"]
    );
    assert_eq!(loads.data.n_rows(), 1501);
    assert_eq!(loads.time_range(), (0.0, 2.5));
    assert!(loads.data_file.ends_with("subject01_walk1_grf.mot"));
    assert!(!loads.needs_poses());
}

#[test]
fn values_between_rows_are_the_linear_interpolation_of_the_file() {
    let model = model();
    let loads = ExternalLoads::load(&data("opensim/subject01_walk1_grf.xml"), &model).unwrap();
    // Read the rows independently.
    let table = Storage::read(&data("opensim/subject01_walk1_grf.mot")).unwrap();
    let k = table.time.iter().position(|&t| t >= 0.7).unwrap();
    let (t0, t1) = (table.time[k], table.time[k + 1]);
    let col = |name: &str, row: usize| table.column_by_label(name).unwrap()[row];
    for w in [0.0, 0.3, 0.77] {
        let t = t0 + w * (t1 - t0);
        let at = loads.loads_at(t, ground_pose);
        let lerp = |name: &str| col(name, k) + w * (col(name, k + 1) - col(name, k));
        let v3 = |p: &str| DVec3::new(lerp(&format!("{p}x")), lerp(&format!("{p}y")), lerp(&format!("{p}z")));
        let pairs = [
            (at[0].force, v3("ground_force_v")),
            (at[0].point, v3("ground_force_p")),
            (at[0].torque, v3("ground_torque_")),
            (at[1].force, v3("1_ground_force_v")),
            (at[1].point, v3("1_ground_force_p")),
            (at[1].torque, v3("1_ground_torque_")),
        ];
        for (i, (got, want)) in pairs.iter().enumerate() {
            assert!((*got - *want).abs().max_element() < 1e-9, "w {w} #{i}: {got} vs {want}");
        }
        if w == 0.0 {
            // At a row the values are the row's, bit for bit.
            assert_eq!(at[0].force.y, col("ground_force_vy", k));
        }
    }
    // The right foot is loaded here (heel strike at ~0.6 s) and the row values differ, so the
    // interpolation is not trivially constant.
    assert!((col("ground_force_vy", k + 1) - col("ground_force_vy", k)).abs() > 0.1);
    // Outside the data the end rows hold.
    let before = loads.loads_at(-1.0, ground_pose);
    assert_eq!(before[0].force.x, col("ground_force_vx", 0));
    let after = loads.loads_at(10.0, ground_pose);
    assert_eq!(after[1].force.y, col("1_ground_force_vy", table.n_rows() - 1));
}

#[test]
fn loads_expressed_in_a_body_are_moved_to_ground_with_its_pose() {
    let model = model();
    let dir = scratch("external_loads_body_frame");
    let xml = dir.join("loads.xml");
    let force = "<applied_to_body>/bodyset/calcn_r</applied_to_body>\n<force_expressed_in_body>tibia_r</force_expressed_in_body>\n<point_expressed_in_body>tibia_r</point_expressed_in_body>\n<force_identifier>ground_force_v</force_identifier>\n<point_identifier>ground_force_p</point_identifier>\n<torque_identifier>ground_torque_</torque_identifier>";
    std::fs::write(&xml, one_force_xml(force, &grf_mot())).unwrap();
    let loads = ExternalLoads::load(&xml, &model).unwrap();
    let tibia = model.body_index("tibia_r").unwrap();
    assert_eq!(loads.forces[0].body, model.body_index("calcn_r").unwrap());
    assert_eq!(loads.forces[0].force_frame, LoadFrame::Body(tibia));
    assert!(loads.needs_poses());
    let rotation = DMat3::from_rotation_z(std::f64::consts::FRAC_PI_2);
    let origin = DVec3::new(1.0, 2.0, 3.0);
    let mut asked = Vec::new();
    let at = loads.loads_at(0.0, |b| {
        asked.push(b);
        BodyPose { rotation, origin }
    });
    assert!(asked.iter().all(|&b| b == tibia), "{asked:?}");
    let raw = loads.loads_at(0.0, ground_pose)[0];
    assert!((at[0].force - rotation * raw.force).length() < 1e-12);
    assert!((at[0].torque - rotation * raw.torque).length() < 1e-12);
    assert!((at[0].point - (rotation * raw.point + origin)).length() < 1e-12);
    // Rotating 90° about z maps x to y: a check that does not reuse the code's own product.
    assert!((at[0].force.y - raw.force.x).abs() < 1e-9 && (at[0].force.x + raw.force.y).abs() < 1e-9);

    // Without a point identifier the force acts at the applied body's origin.
    let force = "<applied_to_body>calcn_l</applied_to_body>\n<force_identifier>ground_force_v</force_identifier>\n<point_identifier></point_identifier>";
    std::fs::write(&xml, one_force_xml(force, &grf_mot())).unwrap();
    let loads = ExternalLoads::load(&xml, &model).unwrap();
    let calcn_l = model.body_index("calcn_l").unwrap();
    let at = loads.loads_at(0.0, |b| {
        assert_eq!(b, calcn_l);
        BodyPose { rotation, origin }
    });
    assert_eq!(at[0].point, origin);
    assert_eq!(at[0].torque, DVec3::ZERO);
}

#[test]
fn disabled_forces_are_skipped() {
    let model = model();
    let dir = scratch("external_loads_disabled");
    let xml = dir.join("loads.xml");
    let force = "<isDisabled> true </isDisabled>\n<applied_to_body>calcn_r</applied_to_body>\n<force_identifier>ground_force_v</force_identifier>";
    std::fs::write(&xml, one_force_xml(force, &grf_mot())).unwrap();
    assert!(ExternalLoads::load(&xml, &model).unwrap().forces.is_empty());
}

#[test]
fn an_unknown_body_is_an_error_naming_file_line_and_body() {
    let model = model();
    let dir = scratch("external_loads_unknown_body");
    let xml = dir.join("loads.xml");
    // <applied_to_body> is on line 6.
    let force = "<force_identifier>ground_force_v</force_identifier>\n<applied_to_body> calcn_x </applied_to_body>";
    std::fs::write(&xml, one_force_xml(force, &grf_mot())).unwrap();
    let e = ExternalLoads::load(&xml, &model).unwrap_err();
    let text = e.to_string();
    assert_eq!(e.line, Some(6), "{text}");
    assert!(text.starts_with(&format!("{}:6: ", xml.display())), "{text}");
    assert!(text.contains("'calcn_x'") && text.contains("not a body"), "{text}");
    // The same for a frame.
    let force = "<applied_to_body>calcn_r</applied_to_body>\n<force_expressed_in_body>shank</force_expressed_in_body>";
    std::fs::write(&xml, one_force_xml(force, &grf_mot())).unwrap();
    let e = ExternalLoads::load(&xml, &model).unwrap_err();
    assert_eq!(e.line, Some(6));
    assert!(e.message.contains("force_expressed_in_body 'shank'"), "{e}");
}

#[test]
fn a_missing_column_is_an_error_naming_the_columns() {
    let model = model();
    let dir = scratch("external_loads_missing_column");
    let xml = dir.join("loads.xml");
    // <point_identifier> is on line 7.
    let force = "<applied_to_body>calcn_r</applied_to_body>\n<force_identifier>ground_force_v</force_identifier>\n<point_identifier>left_cop_</point_identifier>";
    std::fs::write(&xml, one_force_xml(force, &grf_mot())).unwrap();
    let e = ExternalLoads::load(&xml, &model).unwrap_err();
    assert_eq!(e.line, Some(7), "{e}");
    assert!(e.source.ends_with("loads.xml"));
    for needed in [
        "'left_cop_x'",
        "'left_cop_y'",
        "'left_cop_z'",
        "subject01_walk1_grf.mot",
        "found none",
    ] {
        assert!(e.message.contains(needed), "{needed}: {e}");
    }
    // A prefix that matches too many columns is ambiguous, and says which.
    let force = "<applied_to_body>calcn_r</applied_to_body>\n<force_identifier>ground_force_</force_identifier>";
    std::fs::write(&xml, one_force_xml(force, &grf_mot())).unwrap();
    let e = ExternalLoads::load(&xml, &model).unwrap_err();
    assert_eq!(e.line, Some(6));
    assert!(
        e.message.contains("'ground_force_vx'") && e.message.contains("'ground_force_pz'"),
        "{e}"
    );
}

#[test]
fn a_missing_or_bad_data_file_is_an_error_at_the_datafile_line() {
    let model = model();
    let dir = scratch("external_loads_missing_data");
    let xml = dir.join("loads.xml");
    let force = "<applied_to_body>calcn_r</applied_to_body>";
    // <datafile> is on line 8; the name is relative to the .xml's directory.
    std::fs::write(&xml, one_force_xml(force, "no_such_grf.mot")).unwrap();
    let e = ExternalLoads::load(&xml, &model).unwrap_err();
    assert_eq!(e.line, Some(8), "{e}");
    assert!(e.source.ends_with("loads.xml"));
    assert!(
        e.message.contains(&dir.join("no_such_grf.mot").display().to_string()),
        "{e}"
    );
    assert!(e.message.contains("cannot read"), "{e}");

    // A data file with NaN in a used column: its own file, line and column.
    let mut table = Storage::new("grf", vec!["fx".into(), "fy".into(), "fz".into()]);
    table.push_row(0.0, &[1.0, 2.0, 3.0]).unwrap();
    table.push_row(0.1, &[1.0, f64::NAN, 3.0]).unwrap();
    table.write(&dir.join("nan.mot")).unwrap();
    let force = "<applied_to_body>calcn_r</applied_to_body>\n<force_identifier>f</force_identifier>";
    std::fs::write(&xml, one_force_xml(force, "nan.mot")).unwrap();
    let e = ExternalLoads::load(&xml, &model).unwrap_err();
    assert!(e.source.ends_with("nan.mot"), "{e}");
    assert_eq!(e.line, Some(9), "{e}"); // 6 header lines, the labels, then the rows
    assert!(e.message.contains("column 'fy'") && e.message.contains("NaN"), "{e}");

    // A data file that is not a storage file.
    std::fs::write(dir.join("junk.mot"), "hello\n").unwrap();
    std::fs::write(&xml, one_force_xml(force, "junk.mot")).unwrap();
    let e = ExternalLoads::load(&xml, &model).unwrap_err();
    assert_eq!(e.line, Some(9));
    assert!(e.message.contains("endheader"), "{e}");
}

#[test]
fn bad_xml_is_an_error_with_its_line() {
    let model = model();
    let dir = scratch("external_loads_bad_xml");
    let xml = dir.join("loads.xml");
    std::fs::write(
        &xml,
        "<OpenSimDocument>\n<ExternalLoads>\n<objects>\n</ExternalLoads>\n",
    )
    .unwrap();
    let e = ExternalLoads::load(&xml, &model).unwrap_err();
    assert_eq!(e.line, Some(4), "{e}");
    assert!(e.message.contains("not well formed"), "{e}");
    std::fs::write(&xml, "<OpenSimDocument>\n<Model/>\n</OpenSimDocument>\n").unwrap();
    let e = ExternalLoads::load(&xml, &model).unwrap_err();
    assert!(e.message.contains("no <ExternalLoads>"), "{e}");
    let e = ExternalLoads::load(&dir.join("absent.xml"), &model).unwrap_err();
    assert!(
        e.to_string().contains("absent.xml") && e.message.contains("cannot read"),
        "{e}"
    );
    // Mangled prefixes of a real file never panic.
    let text = std::fs::read_to_string(data("opensim/subject01_walk1_grf.xml")).unwrap();
    for cut in (0..text.len()).step_by(97) {
        if text.is_char_boundary(cut) {
            let _ = ExternalLoads::parse(&text[..cut], "cut.xml", &model, |_| {
                Storage::parse("endheader\ntime\tground_force_vx\n0\t1\n", "d.mot")
                    .map(|(s, _)| (s, PathBuf::from("d.mot")))
                    .map_err(|e| e.to_string())
            });
        }
    }
}
