//! Where a sketch's supporting feet are planted when the project stores no `planted` entry: a
//! foot is planted where the motion has it when it comes down, dropped onto the floor, and stays
//! there while its stance lasts, across phase boundaries; a foot that was up comes down anew.

use sinew_core::default_model::default_model;
use sinew_core::kinematics::{KinematicsData, update_kinematics};
use sinew_muscle::edits::MuscleEdits;
use sinew_optim::contact::{ContactPhase, ContactSchedule, Stance};
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::kick::{kick_dofs, kick_motion};
use sinew_optim::sample::BodySetup;

#[test]
fn a_continuing_stance_keeps_its_footprint_and_a_new_one_is_taken_at_touchdown() {
    let model = default_model();
    let dofs = kick_dofs(&model);
    let mut motion = kick_motion(&model).unwrap();
    // The whole body slides forward 0.4 m (pelvis_tx from 0 to 0.4): every foot moves with it.
    let tx = dofs
        .iter()
        .position(|&c| model.coordinates[c].name == "pelvis_tx")
        .unwrap();
    let m = motion.control_points;
    for k in 0..m {
        motion.control[tx * m + k] = 0.4 * k as f64 / (m - 1) as f64;
    }
    let phase = |start: f64, end: f64, stance: Stance| ContactPhase { start, end, stance };
    // left → both → right → none → both: the left foot is down in the first two phases and
    // comes down again in the last; the right foot is down from 0.3 to 0.6 and again at 0.8.
    let schedule = ContactSchedule {
        phases: vec![
            phase(0.0, 0.3, Stance::Left),
            phase(0.3, 0.5, Stance::Both),
            phase(0.5, 0.6, Stance::Right),
            phase(0.6, 0.8, Stance::None),
            phase(0.8, 1.0, Stance::Both),
        ],
    };
    let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    let (left, right) = body.soles;
    let problem = FeasibilityProblem::new(body, dofs.clone(), &motion, schedule, 20, (0.3, 3.0)).unwrap();
    // The soles' vertices dropped onto the floor where the motion has them at u.
    let basis = motion.basis();
    let footprint = |u: f64, sole: usize| -> Vec<glam::DVec3> {
        let n = dofs.len();
        let (mut mq, mut mqd, mut mqdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        motion.evaluate(&basis, u, &mut mq, &mut mqd, &mut mqdd);
        let mut q = model.default_coordinates();
        for (d, &c) in dofs.iter().enumerate() {
            q[c] = mq[d];
        }
        let mut kin = KinematicsData::new(&model);
        update_kinematics(&model, &mut kin, &q);
        let s = &model.soles[sole];
        s.polygon
            .iter()
            .map(|v| {
                let p = kin.point(s.body, *v);
                glam::DVec3::new(p.x, 0.0, p.z)
            })
            .collect()
    };
    let p = &problem.planted;
    assert_eq!(p.len(), 5);
    let close = |a: &[glam::DVec3], b: &[glam::DVec3]| a.iter().zip(b).all(|(x, y)| (*x - *y).length() < 1e-12);
    // The left foot: down at 0, kept through the double support, down anew at 0.8.
    assert!(close(&p[0].left, &footprint(0.0, left)));
    assert_eq!(p[1].left, p[0].left, "the continuing left stance keeps its footprint");
    assert!(
        close(&p[4].left, &footprint(0.8, left)),
        "a new contact is planted at touchdown"
    );
    // The right foot: down at 0.3, kept in the right stance, down anew at 0.8.
    assert!(close(&p[1].right, &footprint(0.3, right)));
    assert_eq!(
        p[2].right, p[1].right,
        "the continuing right stance keeps its footprint"
    );
    assert!(close(&p[4].right, &footprint(0.8, right)));
    // The slide moved the feet: re-planting at each phase start would have put them elsewhere.
    let moved = (footprint(0.3, left)[0] - p[1].left[0]).length();
    assert!(moved > 0.05, "the left foot slid {moved} m between 0 and 0.3");
}
