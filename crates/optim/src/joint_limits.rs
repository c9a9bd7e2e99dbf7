//! Which joint limits bound the solvers' control points (the paper's x_min and x_max, eq 30:
//! "the minimum and maximum values of the joint angles"): the model's coordinate ranges, or
//! those narrowed to a healthy adult's anatomical range of motion.
//!
//! The default model's coordinate ranges say where its geometry is defined, not how far a joint
//! moves: the hip flexes and extends, abducts and rotates ±120°, the ankle moves ±90°, the
//! lumbar joint ±90° (`sinew model info`).
//! Optimizations use that room. The kick's height optimization tilts the pelvis back ~60° over
//! a stance hip extended to −47°, and with both ends at rest to −68° with the lumbar at its −90°
//! end. No one's hip extends past ~30°. [`JointLimits::Anatomical`] intersects each bound with
//! the range of motion below; the model itself, its geometry and the GUI's sliders keep their
//! ranges.
//!
//! The ranges (degrees, in gait2392's sign conventions) are the American Academy of Orthopaedic
//! Surgeons' average normal ranges of motion (AAOS, *Joint Motion: Method of Measuring and
//! Recording*, 1965; as tabulated in Greene & Heckman, *The Clinical Measurement of Joint
//! Motion*, AAOS 1994):
//! hip flexion 120, extension 30, abduction 45, adduction 30, internal and external rotation
//! 45 each; knee flexion 135, extension 0; ankle dorsiflexion 20, plantarflexion 50;
//! thoracolumbar flexion 80, extension 25, lateral bending 35, rotation 45.

use serde::{Deserialize, Serialize};

use crate::feasibility::FeasibilityProblem;

/// Which limits bound the control points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointLimits {
    /// The model's coordinate ranges.
    #[default]
    Model,
    /// The model's ranges narrowed to [`ANATOMICAL_RANGES`].
    Anatomical,
}

/// A coordinate's anatomical range of motion: `coordinate` is a model coordinate name, without
/// its side suffix where the joint is paired (`hip_flexion` bounds `hip_flexion_r` and
/// `hip_flexion_l`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeOfMotion {
    /// The coordinate (see above).
    pub coordinate: &'static str,
    /// Lower end (degrees).
    pub min_deg: f64,
    /// Upper end (degrees).
    pub max_deg: f64,
}

const fn rom(coordinate: &'static str, min_deg: f64, max_deg: f64) -> RangeOfMotion {
    RangeOfMotion {
        coordinate,
        min_deg,
        max_deg,
    }
}

/// The anatomical ranges of motion (see the module documentation for the source), in
/// gait2392's conventions: hip flexion, adduction and internal rotation positive, knee
/// extension positive (flexion negative), ankle dorsiflexion positive, lumbar extension,
/// bending and rotation positive.
pub const ANATOMICAL_RANGES: [RangeOfMotion; 8] = [
    rom("hip_flexion", -30.0, 120.0),
    rom("hip_adduction", -45.0, 30.0),
    rom("hip_rotation", -45.0, 45.0),
    rom("knee_angle", -135.0, 0.0),
    rom("ankle_angle", -50.0, 20.0),
    rom("lumbar_extension", -80.0, 25.0),
    rom("lumbar_bending", -35.0, 35.0),
    rom("lumbar_rotation", -45.0, 45.0),
];

impl JointLimits {
    /// Whether these are the model's ranges (the default, left out of project files).
    pub fn is_model(&self) -> bool {
        *self == JointLimits::Model
    }

    /// Narrows `problem`'s bounds on the control points of each DOF with an anatomical range
    /// (nothing for [`JointLimits::Model`]); the names of the coordinates narrowed. A range that
    /// does not overlap the model's (a model in other conventions) is left out.
    pub fn apply(self, problem: &mut FeasibilityProblem) -> Vec<String> {
        let mut narrowed = Vec::new();
        if self == JointLimits::Model {
            return narrowed;
        }
        let m = problem.control_points;
        for (d, &c) in problem.dofs.iter().enumerate() {
            let name = &problem.body.model.coordinates[c].name;
            let base = name
                .strip_suffix("_r")
                .or_else(|| name.strip_suffix("_l"))
                .unwrap_or(name);
            let Some(r) = ANATOMICAL_RANGES.iter().find(|r| r.coordinate == base) else {
                continue;
            };
            let (lo, hi) = (r.min_deg.to_radians(), r.max_deg.to_radians());
            let range = d * m..(d + 1) * m;
            let new_lo = problem.lower[range.start].max(lo);
            let new_hi = problem.upper[range.start].min(hi);
            if new_lo >= new_hi {
                continue;
            }
            if new_lo > problem.lower[range.start] || new_hi < problem.upper[range.start] {
                narrowed.push(name.clone());
            }
            for i in range {
                problem.lower[i] = problem.lower[i].max(new_lo);
                problem.upper[i] = problem.upper[i].min(new_hi);
            }
        }
        narrowed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use sinew_core::default_model::default_model;
    use sinew_muscle::edits::MuscleEdits;

    use crate::kick::{kick_dofs, kick_motion, kick_schedule};
    use crate::sample::BodySetup;

    fn kick_problem() -> FeasibilityProblem {
        let model = default_model();
        let motion = kick_motion(&model).unwrap();
        let body = BodySetup::new(model.clone(), MuscleEdits::for_model(&model)).unwrap();
        FeasibilityProblem::new(body, kick_dofs(&model), &motion, kick_schedule(), 6, (0.3, 3.0)).unwrap()
    }

    /// The bounds of the control points of the DOF moving `name`.
    fn bounds(problem: &FeasibilityProblem, name: &str) -> (f64, f64) {
        let c = problem.body.model.coordinate_index(name).unwrap();
        let d = problem.dofs.iter().position(|&x| x == c).unwrap();
        let m = problem.control_points;
        let (lo, hi) = (problem.lower[d * m], problem.upper[d * m]);
        for i in d * m..(d + 1) * m {
            assert_eq!(
                (problem.lower[i], problem.upper[i]),
                (lo, hi),
                "{name}: control point {i}"
            );
        }
        (lo.to_degrees(), hi.to_degrees())
    }

    fn close(a: (f64, f64), b: (f64, f64)) -> bool {
        (a.0 - b.0).abs() < 1e-5 && (a.1 - b.1).abs() < 1e-5
    }

    #[test]
    fn anatomical_limits_narrow_the_joints_of_both_sides_and_leave_the_rest() {
        let model_limits = kick_problem();
        let mut problem = kick_problem();
        assert!(JointLimits::Model.apply(&mut problem).is_empty());
        assert_eq!(
            (&problem.lower, &problem.upper),
            (&model_limits.lower, &model_limits.upper)
        );
        let narrowed = JointLimits::Anatomical.apply(&mut problem);
        // The default model: hip flexion and adduction ±120°, knee −120…10°, ankle ±90°,
        // lumbar ±90°.
        for side in ["_r", "_l"] {
            assert!(close(bounds(&problem, &format!("hip_flexion{side}")), (-30.0, 120.0)));
            assert!(close(bounds(&problem, &format!("knee_angle{side}")), (-120.0, 0.0)));
            assert!(close(bounds(&problem, &format!("ankle_angle{side}")), (-50.0, 20.0)));
            assert!(close(bounds(&problem, &format!("hip_adduction{side}")), (-45.0, 30.0)));
            assert!(narrowed.contains(&format!("hip_flexion{side}")));
        }
        assert!(close(bounds(&problem, "lumbar_extension"), (-80.0, 25.0)));
        // The root and the arms (the paper's ranges already) keep the model's bounds, as does t_f.
        for name in ["pelvis_tilt", "pelvis_tx", "arm_flex_r", "elbow_flex_l"] {
            assert_eq!(bounds(&problem, name), bounds(&model_limits, name), "{name}");
            assert!(!narrowed.iter().any(|n| n == name));
        }
        assert_eq!(problem.lower.last(), model_limits.lower.last());
        assert_eq!(problem.upper.last(), model_limits.upper.last());
        // Applying them twice changes nothing more.
        let once = (problem.lower.clone(), problem.upper.clone());
        assert!(JointLimits::Anatomical.apply(&mut problem).is_empty());
        assert_eq!((problem.lower, problem.upper), once);
    }

    #[test]
    fn a_range_that_misses_the_models_is_left_out() {
        let mut problem = kick_problem();
        let c = problem.body.model.coordinate_index("hip_flexion_r").unwrap();
        let d = problem.dofs.iter().position(|&x| x == c).unwrap();
        let m = problem.control_points;
        // A model whose hip flexion is counted in other units or directions: 3–4 rad.
        for i in d * m..(d + 1) * m {
            problem.lower[i] = 3.0;
            problem.upper[i] = 4.0;
        }
        let narrowed = JointLimits::Anatomical.apply(&mut problem);
        assert!(!narrowed.contains(&"hip_flexion_r".to_string()));
        assert_eq!((problem.lower[d * m], problem.upper[d * m]), (3.0, 4.0));
        assert!(narrowed.contains(&"hip_flexion_l".to_string()));
    }
}
