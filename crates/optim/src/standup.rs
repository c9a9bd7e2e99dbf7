//! The paper's standing-up motion (§9.2, Fig. 10): two keyframes on the default model, from a
//! crouch (hips and knees well flexed, the trunk leaning forward, the arms reaching forward) to
//! standing upright, both feet on the ground throughout. Six control points per DOF,
//! t_f = 1.5 s at the start.
//!
//! The user draws the joint angles; the coordinates nobody draws by hand are fitted
//! ([`crate::keyframe_fit`]): in the standing keyframe the pelvis height that puts both soles
//! on the floor; in the crouch the pelvis translation and both hips (flexion, and the few
//! degrees of adduction and rotation that the oblique ankle axis of gait2392 asks for) that put
//! each sole where it stands (flat, not slid), and the pelvis tilt (the trunk's forward lean)
//! that puts the centre of mass above the middle of the feet — so that each keyframe alone is
//! a posture a person can hold, and the motion between them is what the repair has to make
//! feasible.

use sinew_core::Model;
use sinew_core::kinematics::{KinematicsData, center_of_mass, update_kinematics};

use crate::contact::{ContactSchedule, Stance};
use crate::keyframe_fit::{coordinate, fit_coordinates, push_sole_at, push_sole_on_floor, sole_index, sole_points};
use crate::motion::{Keyframe, SplineMotion};

/// Knee angle of the crouch (rad; negative is flexion): −80°.
pub const STANDUP_KNEE_ANGLE: f64 = -80.0 * std::f64::consts::PI / 180.0;
/// Ankle dorsiflexion of the crouch (rad): 25°, the shanks leaning forward over the feet.
pub const STANDUP_ANKLE_ANGLE: f64 = 25.0 * std::f64::consts::PI / 180.0;
/// Shoulder flexion of the crouch (rad): 45°, the arms reaching forward.
pub const STANDUP_ARM_FLEXION: f64 = 45.0 * std::f64::consts::PI / 180.0;
/// Control points per DOF.
pub const STANDUP_CONTROL_POINTS: usize = 6;
/// t_f at the start (s).
pub const STANDUP_T_F: f64 = 1.5;
/// The largest RMS residual (m, or m of centre-of-mass offset) a fitted keyframe may keep. The
/// crouch keeps about 1.3 mm: with the knees and ankles as drawn, the soles' places fix where
/// both hip centres must be, and the pelvis' hip width matches them only to about a millimetre
/// (gait2392's oblique ankle axis turns the feet as they dorsiflex). The repair absorbs it with
/// the rest of the planted-foot error of the sketch.
const FIT_TOLERANCE: f64 = 2e-3;

/// The motion's degrees of freedom: every independent coordinate of the model, in model order.
pub fn standup_dofs(model: &Model) -> Vec<usize> {
    model.independent_coordinates()
}

/// Writes `value` into coordinate `name` of `q`.
fn set(model: &Model, q: &mut [f64], name: &str, value: f64) -> Result<(), String> {
    q[coordinate(model, name)?] = value;
    Ok(())
}

/// The two keyframes of the stand-up, as full values of `standup_dofs(model)`: the crouch at
/// u = 0 and standing at u = 1.
pub fn standup_keyframes(model: &Model) -> Result<Vec<Keyframe>, String> {
    let (left, right) = (sole_index(model, "_l")?, sole_index(model, "_r")?);
    // Standing: the default posture, the pelvis height fitted so that both soles are on the floor.
    let mut stand = model.default_coordinates();
    let ty = coordinate(model, "pelvis_ty")?;
    let rms = fit_coordinates(model, &mut stand, &[ty], |m, kin, out| {
        push_sole_on_floor(m, kin, left, out);
        push_sole_on_floor(m, kin, right, out);
    })?;
    if rms > FIT_TOLERANCE {
        return Err(format!(
            "the standing posture cannot put both soles flat on the floor ({rms} m)"
        ));
    }
    let mut kin = KinematicsData::new(model);
    update_kinematics(model, &mut kin, &stand);
    let (left_at, right_at) = (sole_points(model, &kin, left), sole_points(model, &kin, right));
    let mid_x = left_at.iter().chain(&right_at).map(|p| p.x).sum::<f64>() / (left_at.len() + right_at.len()) as f64;

    // The crouch: drawn knees, ankles and arms; fitted pelvis and hips (flexion 1.2 rad to start).
    let mut crouch = stand.clone();
    for side in ["r", "l"] {
        set(model, &mut crouch, &format!("knee_angle_{side}"), STANDUP_KNEE_ANGLE)?;
        set(model, &mut crouch, &format!("ankle_angle_{side}"), STANDUP_ANKLE_ANGLE)?;
        set(model, &mut crouch, &format!("arm_flex_{side}"), STANDUP_ARM_FLEXION)?;
        set(model, &mut crouch, &format!("hip_flexion_{side}"), 1.2)?;
    }
    let free = [
        coordinate(model, "pelvis_tx")?,
        ty,
        coordinate(model, "pelvis_tilt")?,
        coordinate(model, "hip_flexion_r")?,
        coordinate(model, "hip_flexion_l")?,
        coordinate(model, "hip_adduction_r")?,
        coordinate(model, "hip_adduction_l")?,
        coordinate(model, "hip_rotation_r")?,
        coordinate(model, "hip_rotation_l")?,
    ];
    let rms = fit_coordinates(model, &mut crouch, &free, |m, kin, out| {
        push_sole_at(m, kin, left, &left_at, out);
        push_sole_at(m, kin, right, &right_at, out);
        out.push(center_of_mass(m, kin).x - mid_x);
    })?;
    if rms > FIT_TOLERANCE {
        let show: Vec<String> = free
            .iter()
            .map(|&c| format!("{} = {:.4}", model.coordinates[c].name, crouch[c]))
            .collect();
        return Err(format!(
            "the crouch cannot keep the feet planted and balanced ({rms} m; {})",
            show.join(", ")
        ));
    }
    let dofs = standup_dofs(model);
    let pose = |q: &[f64]| dofs.iter().map(|&c| q[c]).collect::<Vec<f64>>();
    Ok(vec![
        Keyframe {
            u: 0.0,
            pose: pose(&crouch),
        },
        Keyframe {
            u: 1.0,
            pose: pose(&stand),
        },
    ])
}

/// The stand-up as a spline motion (6 control points per DOF, t_f = 1.5 s).
pub fn standup_motion(model: &Model) -> Result<SplineMotion, String> {
    SplineMotion::from_keyframes(&standup_keyframes(model)?, STANDUP_CONTROL_POINTS, STANDUP_T_F)
}

/// Standing on both feet throughout.
pub fn standup_schedule() -> ContactSchedule {
    ContactSchedule::constant(Stance::Both)
}
