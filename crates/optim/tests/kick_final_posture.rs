//! The paper's reason the kick's final keyframe (Fig. 7b) cannot be performed as drawn (§9.1):
//! "the right knee is completely extended while the right hip is greatly flexed. In such a
//! posture, the hamstring muscle is stretched excessively." With the default model's Hill
//! muscles: at that posture the right hip's muscles cannot produce the flexion torque that holds
//! the leg against gravity — their passive force alone outweighs what the hip flexors can add —
//! while with the knee flexed (the paper's retargetted kick flexes it more at the highest point)
//! or without the hamstrings they can.

use sinew_core::default_model::default_model;
use sinew_dynamics::{DynamicsData, rnea};
use sinew_muscle::MuscleEdits;
use sinew_optim::kick::{kick_dofs, kick_keyframes};
use sinew_optim::sample::{BodySetup, SampleWorkspace, prepare_muscles};

/// What the right hip's muscles can do at a static posture (fibres at rest, v = 0).
struct HipAt {
    /// The torque range (N·m, flexion positive): Σ over the muscles of min and max of r·f over
    /// f ∈ [f^min, f^max].
    lo: f64,
    hi: f64,
    /// The hamstrings' passive force (N): their f^min, at activation 0.
    hamstrings_passive: f64,
}

fn hip_at(setup: &BodySetup, ws: &mut SampleWorkspace, q: &[f64], hip: usize) -> HipAt {
    prepare_muscles(setup, ws, q, None).unwrap();
    let (mut lo, mut hi) = (0.0, 0.0);
    for m in 0..setup.model.muscles.len() {
        let r = ws.geometry.moment_arm(&setup.plan, m, hip);
        let (a, b) = (r * ws.limits.min[m], r * ws.limits.max[m]);
        lo += a.min(b);
        hi += a.max(b);
    }
    let group = setup
        .model
        .group("hamstrings_r")
        .expect("the model's hamstrings_r group");
    let hamstrings_passive = group.muscles.iter().map(|&m| ws.limits.min[m]).sum();
    HipAt {
        lo,
        hi,
        hamstrings_passive,
    }
}

#[test]
fn the_sketched_kick_end_cannot_be_held_because_of_the_hamstrings() {
    let model = default_model();
    let dofs = kick_dofs(&model);
    let end = &kick_keyframes(&model).unwrap()[1].pose;
    let mut q = model.default_coordinates();
    for (d, &c) in dofs.iter().enumerate() {
        q[c] = end[d];
    }
    let hip = model.coordinate_index("hip_flexion_r").unwrap();
    let knee = model.coordinate_index("knee_angle_r").unwrap();
    assert!(
        q[hip] > 80f64.to_radians() && q[knee].abs() < 1e-12,
        "Fig. 7b: hip flexed, knee straight"
    );

    let setup = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
    let mut ws = SampleWorkspace::new(&setup);
    // The flexion torque that holds the right leg still there against gravity (inverse dynamics
    // at rest; the leg is in the air, so only its own weight loads the hip).
    let mut data = DynamicsData::new(&setup.tree);
    let zeros = vec![0.0; q.len()];
    let needed = |q: &[f64], data: &mut DynamicsData| rnea(&setup.tree, data, q, &zeros, &zeros, &[])[hip];
    let hold = needed(&q, &mut data);
    assert!(hold > 20.0, "the raised leg's weight needs {hold} N·m of hip flexion");

    let HipAt {
        lo,
        hi,
        hamstrings_passive: passive,
    } = hip_at(&setup, &mut ws, &q, hip);
    eprintln!(
        "Fig. 7b: hip torque range [{lo:.0}, {hi:.0}] N·m, holding needs {hold:.0}; \
         hamstrings' passive force {passive:.0} N"
    );
    assert!(hi < hold, "the muscles reach {hi} N·m of flexion, holding needs {hold}");
    assert!(
        hi < 0.0,
        "not even a net flexion torque: the stretched hamstrings outweigh the flexors"
    );

    // Standing (the kick's start): the hamstrings are slack.
    let standing = model.default_coordinates();
    let slack = hip_at(&setup, &mut ws, &standing, hip).hamstrings_passive;
    assert!(
        passive > 10.0 * slack.max(1.0),
        "passive {passive} N at Fig. 7b against {slack} N standing"
    );

    // The same hip flexion with the knee flexed 40°: the hamstrings shorten and the leg can be held.
    let mut bent = q.clone();
    bent[knee] = -40f64.to_radians();
    let hold_bent = needed(&bent, &mut data);
    let at_bent = hip_at(&setup, &mut ws, &bent, hip);
    let (hi_bent, passive_bent) = (at_bent.hi, at_bent.hamstrings_passive);
    eprintln!(
        "knee flexed 40°: up to {hi_bent:.0} N·m of flexion, holding needs {hold_bent:.0}; \
         hamstrings' passive force {passive_bent:.0} N"
    );
    assert!(hi_bent > hold_bent, "with the knee flexed the leg can be held");
    assert!(passive_bent < 0.5 * passive);

    // The cause is the hamstrings: without them the straight-knee posture can be held too.
    let mut edits = MuscleEdits::for_model(&model);
    edits.remove_group(&model, "hamstrings_r").unwrap();
    let without = BodySetup::new(model.clone(), edits).unwrap();
    let mut ws_without = SampleWorkspace::new(&without);
    let hi_without = hip_at(&without, &mut ws_without, &q, hip).hi;
    eprintln!("without the hamstrings: up to {hi_without:.0} N·m of flexion");
    assert!(
        hi_without > hold,
        "without the hamstrings {hi_without} N·m against {hold}"
    );
}
