//! The paper's gait (§9.3, Fig. 11): four keyframes of a half gait cycle on the default model,
//! with the contact schedule double support → single support on the right foot → double
//! support. Eight control points per DOF; t_f = 0.633 s, the half cycle's duration in the
//! recording.
//!
//! The joint angles are those of OpenSim's example walking trial, subject01 (gait2392), file
//! `subject01_walk1_ik.mot` of opensim-models (`Pipelines/Gait2392_Simbody`, commit
//! 20a888b9655e73fb84963d6e03eee3752cf6074b; CC BY 3.0, the OpenSim project), at four of its
//! 60 Hz frames: t = 0.700 s (the middle of the double support after right heel strike),
//! 0.917 s (left mid-swing), 1.117 s (left terminal swing) and 1.333 s (the middle of the next
//! double support). The contact events come from the trial's force plates
//! (`subject01_walk1_grf.mot`, vertical force above 20 N): left toe-off at 0.7883 s, left
//! heel strike at 1.2467 s. The half cycle runs from 0.700 s to 1.333 s.
//!
//! The recorded subject is not the default model (other segment lengths, a subtalar joint the
//! model lacks), so its angles put the feet a little off the floor and let the stance foot
//! slide; and the model's soles are flat, where the recorded trailing foot is on its toes in
//! double support. The coordinates that plant the feet are therefore fitted
//! ([`crate::keyframe_fit`]), the rest kept as recorded: in every keyframe the pelvis
//! translation (only its height in the first, which sets where the right foot is) and the
//! right (stance) leg's ankle, hip adduction and hip rotation put the right sole flat where it
//! is in the first keyframe; in the two double-support keyframes the left ankle and hip
//! adduction and the trailing leg's knee (the left at the start, the right at the end) lay the
//! left sole flat on the floor. The planted feet are stored with the project
//! ([`gait_planted`]). The subject's subtalar and toe angles are dropped; the arms, which
//! gait2392 lacks, hang at their defaults.

use glam::DVec3;
use sinew_core::Model;
use sinew_core::kinematics::{KinematicsData, update_kinematics};

use crate::bspline::CubicBasis;
use crate::contact::{ContactPhase, ContactSchedule, Stance};
use crate::keyframe_fit::{coordinate, fit_coordinates, push_sole_at, push_sole_on_floor, sole_index, sole_points};
use crate::motion::{Keyframe, SplineMotion};
use crate::sample::PlantedFeet;

/// The recorded coordinates taken over (gait2392 names, which the default model shares).
const RECORDED: [&str; 15] = [
    "pelvis_tilt",
    "pelvis_list",
    "pelvis_rotation",
    "hip_flexion_r",
    "hip_adduction_r",
    "hip_rotation_r",
    "knee_angle_r",
    "ankle_angle_r",
    "hip_flexion_l",
    "hip_adduction_l",
    "hip_rotation_l",
    "knee_angle_l",
    "ankle_angle_l",
    "lumbar_extension",
    "lumbar_bending",
];

/// The recorded frames (time in s, then the [`RECORDED`] coordinates in degrees), from
/// `subject01_walk1_ik.mot` (see the module doc), rounded to 0.001°.
const FRAMES: [(f64, [f64; 15]); 4] = [
    (
        0.5 + 12.0 / 60.0,
        [
            4.051, 1.898, 3.207, 21.691, -4.548, -9.182, -16.676, -1.019, -21.023, 0.737, -1.906, -16.190, 13.246,
            -18.885, -0.400,
        ],
    ),
    (
        0.5 + 25.0 / 60.0,
        [
            5.606, -2.240, 2.850, 4.041, 3.311, -9.025, -16.305, 6.979, 10.396, -10.799, -7.998, -69.229, 0.832,
            -19.012, 4.337,
        ],
    ),
    (
        0.5 + 37.0 / 60.0,
        [
            5.005, -2.755, -0.999, -13.226, 4.873, -4.406, -6.047, 11.029, 19.360, -7.364, -17.655, -20.474, 0.177,
            -19.738, 2.993,
        ],
    ),
    (
        0.5 + 50.0 / 60.0,
        [
            4.785, -3.541, -4.806, -19.676, 2.082, 0.590, -23.441, 12.312, 19.719, -5.381, -11.606, -16.010, -2.742,
            -18.489, -0.597,
        ],
    ),
];

/// Left toe-off in the recording (s).
pub const GAIT_LEFT_TOE_OFF: f64 = 0.7883;
/// Left heel strike in the recording (s).
pub const GAIT_LEFT_HEEL_STRIKE: f64 = 1.2467;
/// Control points per DOF.
pub const GAIT_CONTROL_POINTS: usize = 8;
/// The largest RMS residual (m) a fitted keyframe may keep.
const FIT_TOLERANCE: f64 = 1e-6;

/// The half cycle's duration (s): t_f at the start.
pub fn gait_t_f() -> f64 {
    FRAMES[3].0 - FRAMES[0].0
}

/// Normalized time of a recorded instant.
fn normalized(t: f64) -> f64 {
    (t - FRAMES[0].0) / gait_t_f()
}

/// The motion's degrees of freedom: every independent coordinate of the model, in model order.
pub fn gait_dofs(model: &Model) -> Vec<usize> {
    model.independent_coordinates()
}

/// The four keyframes of the half cycle, as full values of `gait_dofs(model)`.
pub fn gait_keyframes(model: &Model) -> Result<Vec<Keyframe>, String> {
    let dofs = gait_dofs(model);
    Ok(gait_postures(model)?
        .into_iter()
        .map(|(u, q)| Keyframe {
            u,
            pose: dofs.iter().map(|&d| q[d]).collect(),
        })
        .collect())
}

/// Where each contact phase's feet are planted. The right foot never leaves the ground: it
/// stays where the first keyframe has it in all three phases (planted anew where the spline has
/// it at each phase start, it would sit a few millimetres apart in each phase, and no
/// continuous motion could meet all three; a project without `planted` now keeps a continuing
/// stance's footprint too, see `FeasibilityProblem::new`). The left
/// foot is planted where the spline has it at each phase start, dropped onto the floor: flat
/// where the first keyframe has it, and, after heel strike, where the swing has brought it.
pub fn gait_planted(model: &Model) -> Result<Vec<PlantedFeet>, String> {
    let (left, right) = (sole_index(model, "_l")?, sole_index(model, "_r")?);
    let dofs = gait_dofs(model);
    let motion = gait_motion(model)?;
    let basis = CubicBasis::new(motion.control_points)?;
    let n = dofs.len();
    let (mut mq, mut mqd, mut mqdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut q = model.default_coordinates();
    let mut kin = KinematicsData::new(model);
    let mut on_floor = |u: f64, sole: usize| {
        motion.evaluate(&basis, u, &mut mq, &mut mqd, &mut mqdd);
        for (&c, &v) in dofs.iter().zip(&mq) {
            q[c] = v;
        }
        update_kinematics(model, &mut kin, &q);
        sole_points(model, &kin, sole)
            .into_iter()
            .map(|p| DVec3::new(p.x, 0.0, p.z))
            .collect::<Vec<DVec3>>()
    };
    let right_at = on_floor(0.0, right);
    Ok(gait_schedule()
        .phases
        .iter()
        .map(|phase| PlantedFeet {
            left: on_floor(phase.start, left),
            right: right_at.clone(),
        })
        .collect())
}

/// The keyframes' normalized times and full coordinate vectors (fitted as the module doc says).
fn gait_postures(model: &Model) -> Result<Vec<(f64, Vec<f64>)>, String> {
    let (left, right) = (sole_index(model, "_l")?, sole_index(model, "_r")?);
    let c = |name: &str| coordinate(model, name);
    let recorded: Vec<usize> = RECORDED.iter().map(|n| c(n)).collect::<Result<_, _>>()?;
    let (tx, ty, tz) = (c("pelvis_tx")?, c("pelvis_ty")?, c("pelvis_tz")?);
    let right_foot = [c("ankle_angle_r")?, c("hip_adduction_r")?, c("hip_rotation_r")?];
    let (ankle_l, adduction_l, knee_l, knee_r) = (
        c("ankle_angle_l")?,
        c("hip_adduction_l")?,
        c("knee_angle_l")?,
        c("knee_angle_r")?,
    );
    let mut kin = KinematicsData::new(model);
    // Where the right sole is in the first keyframe, and stays.
    let mut right_at: Vec<DVec3> = Vec::new();
    let mut postures = Vec::with_capacity(FRAMES.len());
    let last = FRAMES.len() - 1;
    for (k, (t, degrees)) in FRAMES.iter().enumerate() {
        let mut q = model.default_coordinates();
        for (&coord, &deg) in recorded.iter().zip(degrees) {
            q[coord] = deg.to_radians();
        }
        let double_support = k == 0 || k == last;
        let free: Vec<usize> = if k == 0 {
            vec![ty, right_foot[0], right_foot[1], ankle_l, adduction_l, knee_l]
        } else if k == last {
            [tx, ty, tz]
                .into_iter()
                .chain(right_foot)
                .chain([ankle_l, adduction_l, knee_r])
                .collect()
        } else {
            [tx, ty, tz].into_iter().chain(right_foot).collect()
        };
        let rms = fit_coordinates(model, &mut q, &free, |m, kin, out| {
            if k == 0 {
                push_sole_on_floor(m, kin, right, out);
            } else {
                push_sole_at(m, kin, right, &right_at, out);
            }
            if double_support {
                push_sole_on_floor(m, kin, left, out);
            }
        })?;
        if rms > FIT_TOLERANCE {
            let show: Vec<String> = free
                .iter()
                .map(|&c| format!("{} = {:.4}", model.coordinates[c].name, q[c]))
                .collect();
            return Err(format!(
                "gait keyframe {k} (t = {t} s) cannot plant its feet flat ({rms} m; {})",
                show.join(", ")
            ));
        }
        if k == 0 {
            update_kinematics(model, &mut kin, &q);
            right_at = sole_points(model, &kin, right);
        }
        postures.push((normalized(*t), q));
    }
    Ok(postures)
}

/// The half cycle as a spline motion (8 control points per DOF, t_f = the recorded duration).
pub fn gait_motion(model: &Model) -> Result<SplineMotion, String> {
    SplineMotion::from_keyframes(&gait_keyframes(model)?, GAIT_CONTROL_POINTS, gait_t_f())
}

/// Double support until left toe-off, the right foot alone until left heel strike, then double
/// support again (the recording's events, see the module doc).
pub fn gait_schedule() -> ContactSchedule {
    let (off, strike) = (normalized(GAIT_LEFT_TOE_OFF), normalized(GAIT_LEFT_HEEL_STRIKE));
    ContactSchedule {
        phases: vec![
            ContactPhase {
                start: 0.0,
                end: off,
                stance: Stance::Both,
            },
            ContactPhase {
                start: off,
                end: strike,
                stance: Stance::Right,
            },
            ContactPhase {
                start: strike,
                end: 1.0,
                stance: Stance::Both,
            },
        ],
    }
}
