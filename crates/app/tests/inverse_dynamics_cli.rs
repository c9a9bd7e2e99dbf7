//! `sinew id` end to end against OpenSim 4.6's InverseDynamicsTool on subject01's walk: given
//! OpenSim's q, u, u̇ and foot loads (every generalized force within 0.01), and from the raw IK
//! motion and ground reactions with the default 6 Hz filtering; plus bad input and `--help`.

mod common;
use common::{data, s, scratch, sinew_ok as sinew};

use std::path::{Path, PathBuf};

use sinew_core::model::MotionType;
use sinew_core::osim::load_osim;
use sinew_core::storage::Storage;

struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn read(rel: &str) -> Csv {
        let text = std::fs::read_to_string(data(rel)).unwrap();
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header = lines.next().unwrap().split(',').map(str::to_string).collect();
        let rows = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        Csv { header, rows }
    }

    fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    }
}

fn model_path() -> PathBuf {
    data("opensim/subject01_simbody.osim")
}

/// The output labels the model's coordinates should get, in model order.
fn expected_labels() -> Vec<String> {
    let model = load_osim(&model_path()).unwrap();
    model
        .coordinates
        .iter()
        .map(|c| match c.motion_type {
            MotionType::Translational => format!("{}_force", c.name),
            _ => format!("{}_moment", c.name),
        })
        .collect()
}

/// One storage per prefix (`q`, `u`, `udot`) holding the reference frames, columns named like
/// the coordinates, radians.
fn write_reference_states(dir: &Path) -> [PathBuf; 3] {
    let model = load_osim(&model_path()).unwrap();
    let inputs = Csv::read("reference/inverse_dynamics/subject01_id_inputs.csv");
    let names: Vec<String> = model.coordinates.iter().map(|c| c.name.clone()).collect();
    ["q", "u", "udot"].map(|prefix| {
        let mut table = Storage::new(prefix, names.clone());
        table.in_degrees = Some(false);
        for row in &inputs.rows {
            let values: Vec<f64> = names
                .iter()
                .map(|n| row[inputs.col(&format!("{prefix}_{n}"))])
                .collect();
            table.push_row(row[0], &values).unwrap();
        }
        let path = dir.join(format!("{}.sto", prefix.to_uppercase()));
        table.write(&path).unwrap();
        path
    })
}

/// Writes the reference foot loads as a GRF `.mot` with rows at exactly the reference frame
/// times, and an ExternalLoads `.xml` naming it; `right_body` is where the right foot's force
/// goes. Returns the `.xml`.
fn write_reference_loads(dir: &Path, right_body: &str) -> PathBuf {
    let inputs = Csv::read("reference/inverse_dynamics/subject01_id_inputs.csv");
    let mut labels = Vec::new();
    for side in ["r", "l"] {
        for what in ["force_v", "force_p", "torque_"] {
            for axis in ["x", "y", "z"] {
                labels.push(format!("{side}_{what}{axis}"));
            }
        }
    }
    let mut grf = Storage::new("reference foot loads", labels);
    for row in &inputs.rows {
        let mut values = Vec::new();
        for side in ["r", "l"] {
            for kind in ["F", "P", "T"] {
                for axis in ["x", "y", "z"] {
                    values.push(row[inputs.col(&format!("calcn_{side}_{kind}{axis}"))]);
                }
            }
        }
        grf.push_row(row[0], &values).unwrap();
    }
    grf.write(&dir.join("ref_grf.mot")).unwrap();
    let force = |name: &str, body: &str, side: &str| {
        format!(
            "      <ExternalForce name=\"{name}\">\n        <applied_to_body>{body}</applied_to_body>\n        <force_expressed_in_body>ground</force_expressed_in_body>\n        <point_expressed_in_body>ground</point_expressed_in_body>\n        <force_identifier>{side}_force_v</force_identifier>\n        <point_identifier>{side}_force_p</point_identifier>\n        <torque_identifier>{side}_torque_</torque_identifier>\n      </ExternalForce>\n"
        )
    };
    let xml = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<OpenSimDocument Version=\"40000\">\n  <ExternalLoads name=\"reference\">\n    <objects>\n{}{}    </objects>\n    <datafile>ref_grf.mot</datafile>\n  </ExternalLoads>\n</OpenSimDocument>\n",
        force("right", right_body, "r"),
        force("left", "calcn_l", "l")
    );
    let path = dir.join("LOADS.xml");
    std::fs::write(&path, xml).unwrap();
    path
}

fn read_output(path: &Path) -> Storage {
    Storage::read(path).unwrap()
}

#[test]
fn given_opensims_states_and_loads_every_generalized_force_matches() {
    let dir = scratch("id_reference_states");
    let [q, u, udot] = write_reference_states(&dir);
    let loads = write_reference_loads(&dir, "calcn_r");
    let out = dir.join("ID.sto");
    let (ok, _, err) = sinew(&[
        "id",
        "--model",
        s(&model_path()),
        "--motion",
        s(&q),
        "--speeds",
        s(&u),
        "--accelerations",
        s(&udot),
        "--external-loads",
        s(&loads),
        "--out",
        s(&out),
    ]);
    assert!(ok, "{err}");
    let id = read_output(&out);
    assert_eq!(id.name, "Inverse Dynamics");
    assert_eq!(id.in_degrees, Some(false));
    assert_eq!(id.labels, expected_labels());
    let tau = Csv::read("reference/inverse_dynamics/subject01_id_tau.csv");
    assert_eq!(id.n_rows(), tau.rows.len());
    let mut worst: f64 = 0.0;
    for (row, expected) in tau.rows.iter().enumerate() {
        assert_eq!(id.time[row], expected[0]);
        for (col, label) in id.labels.iter().enumerate() {
            let e = (id.value(row, col) - expected[tau.col(label)]).abs();
            worst = worst.max(e);
            assert!(
                e < 0.01,
                "frame {row} {label}: {} vs OpenSim {}",
                id.value(row, col),
                expected[tau.col(label)]
            );
        }
    }
    eprintln!("sinew id with OpenSim's q, u, u̇ and loads: worst difference {worst:.3e} N·m (or N)");

    // Without the loads the answer changes by far more than the tolerance: the loads matter.
    let bare = dir.join("ID_noloads.sto");
    let (ok, _, err) = sinew(&[
        "id",
        "--model",
        s(&model_path()),
        "--motion",
        s(&q),
        "--speeds",
        s(&u),
        "--accelerations",
        s(&udot),
        "--out",
        s(&bare),
    ]);
    assert!(ok, "{err}");
    let bare = read_output(&bare);
    let ty = bare.column_index("pelvis_ty_force").unwrap();
    assert!((bare.value(0, ty) - id.value(0, ty)).abs() > 100.0);
}

#[test]
fn the_walk_with_default_filtering_is_close_to_opensims_tool() {
    let dir = scratch("id_walk");
    let out = dir.join("walk_id.sto");
    let (ok, _, err) = sinew(&[
        "id",
        "--model",
        s(&model_path()),
        "--motion",
        s(&data("opensim/subject01_walk1_ik.mot")),
        "--external-loads",
        s(&data("opensim/subject01_walk1_grf.xml")),
        "--out",
        s(&out),
    ]);
    assert!(ok, "{err}");
    // The GRF data end at 2.5 s, the motion at 4 s: said, not hidden.
    assert!(err.contains("outside the load data's time range"), "{err}");
    let id = read_output(&out);
    assert_eq!(id.n_rows(), 211);
    assert_eq!(id.labels, expected_labels());
    let motion = Storage::read(&data("opensim/subject01_walk1_ik.mot")).unwrap();
    assert_eq!(id.time, motion.time);
    // OpenSim's tool output at its frames (times 0.4999993 … vs the file's 0.5 …: the nearest
    // frame is < 1e-6 s away). The filter and spline reproduce OpenSim's q, u, u̇ to 5e-6, 6e-5,
    // 2e-3 (crates/core/tests/signal.rs), but OpenSim interpolates the 600 Hz loads with cubic
    // splines where Sinew interpolates linearly, and evaluates at times 1e-6 s earlier; the
    // worst difference measured is 0.008. 0.05 N·m (N) leaves room for those, while a change of
    // filter (no filtering, or 3 Hz) moves these values by whole N·m — checked below.
    let tau = Csv::read("reference/inverse_dynamics/subject01_id_tau.csv");
    let nearest = |id: &Storage, t: f64| {
        (0..id.n_rows())
            .min_by(|&a, &b| (id.time[a] - t).abs().total_cmp(&(id.time[b] - t).abs()))
            .unwrap()
    };
    let mut worst: f64 = 0.0;
    for expected in &tau.rows {
        let row = nearest(&id, expected[0]);
        assert!((id.time[row] - expected[0]).abs() < 1e-5);
        for (col, label) in id.labels.iter().enumerate() {
            let e = (id.value(row, col) - expected[tau.col(label)]).abs();
            worst = worst.max(e);
            assert!(
                e < 0.05,
                "t {} {label}: {} vs OpenSim {}",
                expected[0],
                id.value(row, col),
                expected[tau.col(label)]
            );
        }
    }
    eprintln!("sinew id on the walk (6 Hz): worst difference from OpenSim {worst:.3e} N·m (or N)");

    // The filter is really applied: unfiltered differentiation changes the answer.
    let raw = dir.join("walk_raw.sto");
    let (ok, _, err) = sinew(&[
        "id",
        "--model",
        s(&model_path()),
        "--motion",
        s(&data("opensim/subject01_walk1_ik.mot")),
        "--external-loads",
        s(&data("opensim/subject01_walk1_grf.xml")),
        "--lowpass",
        "-1",
        "--out",
        s(&raw),
    ]);
    assert!(ok, "{err}");
    let raw = read_output(&raw);
    let mut moved: f64 = 0.0;
    for expected in &tau.rows {
        let row = nearest(&raw, expected[0]);
        for col in 0..raw.labels.len() {
            moved = moved.max((raw.value(row, col) - id.value(row, col)).abs());
        }
    }
    assert!(moved > 1.0, "unfiltered differs from filtered by only {moved}");
}

#[test]
fn bad_input_gives_one_line_errors() {
    let dir = scratch("id_bad_input");
    let [q, u, udot] = write_reference_states(&dir);
    let model = model_path();
    let out = dir.join("ID.sto");
    let check = |args: &[&str], needles: &[&str]| {
        let (ok, stdout, err) = sinew(args);
        assert!(!ok, "{args:?} succeeded: {stdout}");
        assert!(!err.contains("panicked"), "{err}");
        let line = err
            .lines()
            .find(|l| l.starts_with("error: "))
            .unwrap_or_else(|| panic!("{err}"));
        for n in needles {
            assert!(line.contains(n), "{n}: {line}");
        }
        assert!(!out.exists(), "output written despite the error");
    };

    // Loads naming an unknown body: the .xml, the line of <applied_to_body>, the body.
    let loads = write_reference_loads(&dir, "calcn_x");
    check(
        &[
            "id",
            "--model",
            s(&model),
            "--motion",
            s(&q),
            "--speeds",
            s(&u),
            "--accelerations",
            s(&udot),
            "--external-loads",
            s(&loads),
            "--out",
            s(&out),
        ],
        &[&format!("{}:6:", loads.display()), "'calcn_x'", "not a body"],
    );

    // Speeds without accelerations, and the reverse.
    check(
        &[
            "id",
            "--model",
            s(&model),
            "--motion",
            s(&q),
            "--speeds",
            s(&u),
            "--out",
            s(&out),
        ],
        &["--speeds needs --accelerations"],
    );
    check(
        &[
            "id",
            "--model",
            s(&model),
            "--motion",
            s(&q),
            "--accelerations",
            s(&udot),
            "--out",
            s(&out),
        ],
        &["--accelerations needs --speeds"],
    );

    // NaN in the motion: file, line, column.
    let mut motion = Storage::read(&q).unwrap();
    let knee = motion.column_index("knee_angle_r").unwrap();
    let mut bad = Storage::new("q", motion.labels.clone());
    bad.in_degrees = Some(false);
    for row in 0..motion.n_rows() {
        let mut v = motion.row(row);
        if row == 2 {
            v[knee] = f64::NAN;
        }
        bad.push_row(motion.time[row], &v).unwrap();
    }
    let nan = dir.join("nan.sto");
    bad.write(&nan).unwrap();
    // Header: title, version, nRows, nColumns, inDegrees, endheader; labels on 7; row 2 on 10.
    check(
        &["id", "--model", s(&model), "--motion", s(&nan), "--out", s(&out)],
        &[&format!("{}:10:", nan.display()), "'knee_angle_r'", "not a finite"],
    );

    // Speeds in degrees/s labelled radians: the 57× mismatch with the motion is caught.
    let mut deg = Storage::read(&u).unwrap();
    let mut scaled = Storage::new("u", deg.labels.clone());
    scaled.in_degrees = Some(false);
    let model_loaded = load_osim(&model).unwrap();
    for row in 0..deg.n_rows() {
        let v: Vec<f64> = deg
            .row(row)
            .iter()
            .zip(&deg.labels)
            .map(|(x, l)| {
                let c = model_loaded.coordinate_index(l).unwrap();
                if model_loaded.coordinates[c].motion_type == MotionType::Rotational {
                    x.to_degrees()
                } else {
                    *x
                }
            })
            .collect();
        scaled.push_row(deg.time[row], &v).unwrap();
    }
    deg = scaled;
    let deg_path = dir.join("U_degrees.sto");
    deg.write(&deg_path).unwrap();
    check(
        &[
            "id",
            "--model",
            s(&model),
            "--motion",
            s(&q),
            "--speeds",
            s(&deg_path),
            "--accelerations",
            s(&udot),
            "--out",
            s(&out),
        ],
        &[s(&deg_path), "look like degrees", "--angles degrees"],
    );

    // Speeds at other frames than the motion's.
    let mut short = Storage::new("u", motion.labels.clone());
    short.in_degrees = Some(false);
    short.push_row(motion.time[0], &motion.row(0)).unwrap();
    let short_path = dir.join("U_short.sto");
    short.write(&short_path).unwrap();
    check(
        &[
            "id",
            "--model",
            s(&model),
            "--motion",
            s(&q),
            "--speeds",
            s(&short_path),
            "--accelerations",
            s(&udot),
            "--out",
            s(&out),
        ],
        &[s(&short_path), "1 rows", "has 5"],
    );

    // Non-uniform frames cannot be filtered (the reference frames are 0.1 s and 0.117 s apart).
    check(
        &["id", "--model", s(&model), "--motion", s(&q), "--out", s(&out)],
        &[&format!("{}:", q.display()), "uniformly sampled", "--lowpass -1"],
    );
    // A cutoff above the Nyquist frequency.
    motion.time = (0..motion.n_rows()).map(|i| i as f64 * 0.1).collect();
    let uniform = dir.join("uniform.sto");
    motion.write(&uniform).unwrap();
    check(
        &[
            "id",
            "--model",
            s(&model),
            "--motion",
            s(&uniform),
            "--lowpass",
            "8",
            "--out",
            s(&out),
        ],
        &["Nyquist"],
    );
    // A missing loads file.
    check(
        &[
            "id",
            "--model",
            s(&model),
            "--motion",
            s(&uniform),
            "--external-loads",
            s(&dir.join("none.xml")),
            "--out",
            s(&out),
        ],
        &["none.xml", "cannot read"],
    );
}

#[test]
fn help_works() {
    let (ok, out, _) = sinew(&["id", "--help"]);
    assert!(ok);
    for needle in [
        "Usage",
        "--motion",
        "--speeds",
        "--accelerations",
        "--external-loads",
        "--lowpass",
        "--out",
    ] {
        assert!(out.contains(needle), "{needle}: {out}");
    }
    let (ok, out, _) = sinew(&["--help"]);
    assert!(ok && out.contains("id"), "{out}");
}
