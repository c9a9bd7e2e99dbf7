//! The paper's kick (§9.1, Fig. 7): two keyframes on the default model, standing on the left
//! foot; the final posture has the right hip greatly flexed with the knee fully extended — not
//! feasible for most people (the hamstrings are overstretched) — and neither posture is
//! balanced on the left foot. Six control points per DOF, t_f = 1 s at the start.

use sinew_core::Model;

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

/// The kick as a spline motion (6 control points per DOF, t_f = 1 s).
pub fn kick_motion(model: &Model) -> Result<SplineMotion, String> {
    SplineMotion::from_keyframes(&kick_keyframes(model)?, 6, 1.0)
}

/// Standing on the left foot throughout.
pub fn kick_schedule() -> ContactSchedule {
    ContactSchedule::constant(Stance::Left)
}
