//! Musculotendon lengths and moment arms of gait2392 against OpenSim 4.6
//! (`tests/data/reference/muscle_geometry`, 6 poses): lengths within 0.1 mm, moment arms within
//! 0.5 mm, for every muscle and every coordinate it crosses.

mod common;

use common::{Csv, data};
use sinew::core::osim::load_osim;
use sinew::muscle::{GeometryPlan, MuscleGeometry};
use std::collections::{BTreeSet, HashMap};

struct Reference {
    poses: Vec<HashMap<String, f64>>,
    lengths: Vec<(usize, String, f64)>,
    moment_arms: Vec<(usize, String, String, f64)>,
}

fn reference() -> Reference {
    let poses_csv = Csv::read("reference/muscle_geometry/gait2392_poses.csv");
    let first_coordinate = poses_csv.col("source") + 1;
    let poses = (0..poses_csv.rows.len())
        .map(|r| {
            (first_coordinate..poses_csv.header.len())
                .map(|c| (poses_csv.header[c].clone(), poses_csv.f64(r, c)))
                .collect()
        })
        .collect();
    let l = Csv::read("reference/muscle_geometry/gait2392_lengths.csv");
    let lengths = (0..l.rows.len())
        .map(|r| (l.rows[r][0].parse().unwrap(), l.rows[r][1].clone(), l.f64(r, 2)))
        .collect();
    let m = Csv::read("reference/muscle_geometry/gait2392_moment_arms.csv");
    let moment_arms = (0..m.rows.len())
        .map(|r| {
            (
                m.rows[r][0].parse().unwrap(),
                m.rows[r][1].clone(),
                m.rows[r][2].clone(),
                m.f64(r, 3),
            )
        })
        .collect();
    Reference {
        poses,
        lengths,
        moment_arms,
    }
}

#[test]
fn gait2392_lengths_and_moment_arms_match_opensim() {
    let model = load_osim(&data("opensim/gait2392_thelen2003muscle.osim")).expect("gait2392 loads");
    let plan = GeometryPlan::new(&model).unwrap();
    let mut geo = MuscleGeometry::new(&model, &plan);
    let r = reference();
    let mut worst_length: f64 = 0.0;
    let mut worst_arm: f64 = 0.0;
    for (pose_id, pose) in r.poses.iter().enumerate() {
        let mut q = model.default_coordinates();
        for (name, v) in pose {
            q[model
                .coordinate_index(name)
                .unwrap_or_else(|| panic!("coordinate {name}"))] = *v;
        }
        geo.update(&model, &plan, &q);
        for (p, muscle, expected) in r.lengths.iter().filter(|x| x.0 == pose_id) {
            let m = model.muscle_index(muscle).unwrap();
            let err = (geo.lengths[m] - expected).abs();
            worst_length = worst_length.max(err);
            assert!(
                err < 1e-4,
                "pose {p} {muscle}: length {} vs OpenSim {expected}",
                geo.lengths[m]
            );
        }
        // Every reported pair is crossed, and every crossed pair is reported.
        let mut reported = BTreeSet::new();
        for (p, muscle, coordinate, expected) in r.moment_arms.iter().filter(|x| x.0 == pose_id) {
            let m = model.muscle_index(muscle).unwrap();
            let c = model.coordinate_index(coordinate).unwrap();
            let arm = geo.moment_arm(&plan, m, c);
            let err = (arm - expected).abs();
            worst_arm = worst_arm.max(err);
            assert!(
                err < 5e-4,
                "pose {p} {muscle} about {coordinate}: {arm} vs OpenSim {expected}"
            );
            reported.insert((m, c));
        }
        let crossed: BTreeSet<(usize, usize)> = (0..model.muscles.len())
            .flat_map(|m| plan.crossed_coordinates(m).map(move |c| (m, c)))
            .collect();
        assert_eq!(
            crossed, reported,
            "pose {pose_id}: the crossed coordinates differ from OpenSim's"
        );
    }
    eprintln!("worst length error {worst_length:.3e} m, worst moment arm error {worst_arm:.3e} m");
}
