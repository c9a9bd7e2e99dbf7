//! The paper's kick (§9.1, Fig. 7): two keyframes on the default model, standing on the left
//! foot; the final posture has the right hip greatly flexed with the knee fully extended — not
//! feasible for most people (the hamstrings are overstretched) — and neither posture is
//! balanced on the left foot. Six control points per DOF, t_f = 1 s at the start.
//!
//! The kick starts at rest ([`KICK_AT_REST`]): the body stands still in Fig. 7a when it begins.
//! Without that condition the velocities at t = 0 are free, and the height optimization (eq 39)
//! can use them: momentum no muscle paid for, since K judges each sample's torques and the body
//! never had to reach that speed. With the planted foot's slip counted in K whole, its kick
//! began with the right knee already extending at about 120°/s and the hip flexing at 90°/s and
//! took the ankle to 1.244 m against 1.014 m from rest; with the planted-foot tolerance and the
//! optimizer's planted-foot rows as they are now it begins with the hip flexing at 73°/s and
//! reaches 1.230 m (187 iterations, stopped by a failed line search) against 1.580 m from rest
//! (200 iterations; both before the gradients carried the fibre lengths from sample to sample,
//! which took the kick from rest to 1.601 m, and the QPs were solved by active-set methods:
//! 1.695 m; 1.709 m now that each sample's feasibility QP starts from the working set of the
//! sample before). Neither optimization converges, so which is higher says where each stopped
//! (`cargo run --release -p sinew-optim --example kick_rest_conditions -- [start] [end]`
//! compares the conditions). The end is left free, as the paper leaves it.

use sinew_core::Model;

use crate::at_rest::AtRest;
use crate::contact::{ContactSchedule, Stance};
use crate::motion::{Keyframe, SplineMotion};

/// Right hip flexion of the final keyframe (rad): 85°.
pub const KICK_HIP_FLEXION: f64 = 85.0 * std::f64::consts::PI / 180.0;

/// The motion's degrees of freedom: every independent coordinate of the model, in model order.
pub fn kick_dofs(model: &Model) -> Vec<usize> {
    model.independent_coordinates()
}

/// The two keyframes of the kick, as full values of `kick_dofs(model)`.
pub fn kick_keyframes(model: &Model) -> Result<Vec<Keyframe>, String> {
    let dofs = kick_dofs(model);
    let defaults = model.default_coordinates();
    let start: Vec<f64> = dofs.iter().map(|&c| defaults[c]).collect();
    let mut end = start.clone();
    let set = |pose: &mut Vec<f64>, name: &str, value: f64| -> Result<(), String> {
        let c = model
            .coordinate_index(name)
            .ok_or_else(|| format!("the model has no coordinate '{name}'"))?;
        let d = dofs
            .iter()
            .position(|&x| x == c)
            .ok_or_else(|| format!("'{name}' is not a free coordinate"))?;
        pose[d] = value;
        Ok(())
    };
    set(&mut end, "hip_flexion_r", KICK_HIP_FLEXION)?;
    set(&mut end, "knee_angle_r", 0.0)?;
    set(&mut end, "ankle_angle_r", 0.2)?;
    // The arms swing for balance in the sketch, as a user would draw it.
    set(&mut end, "arm_flex_l", 0.6)?;
    set(&mut end, "arm_flex_r", -0.3)?;
    let mut start_pose = start;
    // Start: weight on both legs, right knee slightly bent, ready to kick.
    set(&mut start_pose, "knee_angle_r", -0.3)?;
    set(&mut start_pose, "hip_flexion_r", -0.1)?;
    Ok(vec![
        Keyframe {
            u: 0.0,
            pose: start_pose,
        },
        Keyframe { u: 1.0, pose: end },
    ])
}

/// The kick's rest conditions: it starts at rest (see the module documentation).
pub const KICK_AT_REST: AtRest = AtRest {
    start: true,
    end: false,
};

/// The kick as a spline motion (6 control points per DOF, t_f = 1 s, at rest at the start).
pub fn kick_motion(model: &Model) -> Result<SplineMotion, String> {
    SplineMotion::from_keyframes_at_rest(&kick_keyframes(model)?, 6, 1.0, KICK_AT_REST)
}

/// Standing on the left foot throughout.
pub fn kick_schedule() -> ContactSchedule {
    ContactSchedule::constant(Stance::Left)
}
