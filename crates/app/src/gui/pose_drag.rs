//! Posing a keyframe by dragging a body point in the viewport (ctrl-drag): the grabbed point
//! follows the pointer in the plane through it facing the camera, and the point IK of
//! `sinew_core::ik` bends the chain from the grabbed segment up to the pelvis (the pelvis itself
//! moves by its translations), within the joint ranges. Every frame starts from the previous
//! frame's answer, so the pose moves continuously.

use glam::{DVec3, Vec3};
use sinew_core::ik::{BodyPoint, PointIkSettings, chain_coordinates, solve_point_ik};
use sinew_core::kinematics::{KinematicsData, update_kinematics};
use sinew_optim::feasibility::FeasibilityProblem;

/// A pose drag in progress.
pub struct PoseDrag {
    /// The keyframe being posed.
    pub index: usize,
    /// The grabbed body and the grabbed point in its frame.
    pub body: usize,
    local: DVec3,
    /// The plane the point moves in: a point on it and its normal (toward the camera).
    plane_point: DVec3,
    plane_normal: DVec3,
    /// Every model coordinate at the current answer.
    q: Vec<f64>,
    /// The motion DOFs' coordinates that the IK may move.
    free: Vec<usize>,
    kin: KinematicsData,
    /// How far the point is from where the pointer asks (m), after the last update.
    pub error: f64,
}

impl PoseDrag {
    /// Starts a drag of keyframe `index` (its `pose`, motion order) at the point `hit` (ground)
    /// of `body` as drawn at the displayed coordinates `display_q`; `toward_camera` is the unit
    /// vector from the scene to the eye.
    pub fn start(
        problem: &FeasibilityProblem,
        display_q: &[f64],
        index: usize,
        pose: &[f64],
        body: usize,
        hit: DVec3,
        toward_camera: DVec3,
    ) -> Result<Self, String> {
        let model = &problem.body.model;
        if body >= model.bodies.len() {
            return Err(format!("there is no body {body}"));
        }
        if pose.len() != problem.dofs.len() || display_q.len() != model.coordinates.len() {
            return Err("the pose does not match the motion".into());
        }
        let mut kin = KinematicsData::new(model);
        update_kinematics(model, &mut kin, display_q);
        // The grabbed point in its body's frame: the same anatomical point in every pose.
        let local = kin.body_pose[body].inverse().transform_point(hit);
        let mut q = model.default_coordinates();
        for (d, &c) in problem.dofs.iter().enumerate() {
            q[c] = pose[d];
        }
        update_kinematics(model, &mut kin, &q);
        let plane_point = kin.point(body, local);
        let free: Vec<usize> = chain_coordinates(model, body)
            .into_iter()
            .filter(|c| problem.dofs.contains(c))
            .collect();
        if free.is_empty() {
            return Err(format!(
                "no degree of freedom of the motion moves {}",
                model.bodies[body].name
            ));
        }
        let plane_normal = toward_camera.try_normalize().ok_or("the camera has no direction")?;
        if !(local.is_finite() && plane_point.is_finite()) {
            return Err("the grabbed point is not finite".into());
        }
        Ok(Self {
            index,
            body,
            local,
            plane_point,
            plane_normal,
            q,
            free,
            kin,
            error: 0.0,
        })
    }

    /// The name of the grabbed body.
    pub fn what<'a>(&self, problem: &'a FeasibilityProblem) -> &'a str {
        &problem.body.model.bodies[self.body].name
    }

    /// Where the pointer's ray (from `origin` along `direction`) meets the drag plane.
    pub fn target(&self, origin: Vec3, direction: Vec3) -> Option<DVec3> {
        let (o, d) = (origin.as_dvec3(), direction.as_dvec3());
        let along = d.dot(self.plane_normal);
        if along.abs() < 1e-6 {
            return None;
        }
        let t = (self.plane_point - o).dot(self.plane_normal) / along;
        (t > 0.0).then(|| o + t * d).filter(|p| p.is_finite())
    }

    /// Moves the grabbed point toward `target`; returns the keyframe's new pose (motion order).
    pub fn update(&mut self, problem: &FeasibilityProblem, target: DVec3) -> Vec<f64> {
        let model = &problem.body.model;
        let result = solve_point_ik(
            model,
            &mut self.kin,
            &mut self.q,
            BodyPoint {
                body: self.body,
                local: self.local,
            },
            target,
            &self.free,
            PointIkSettings::default(),
        );
        self.error = result.error;
        problem.dofs.iter().map(|&c| self.q[c]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gui::app::AppState;

    /// The kick's problem and its last keyframe's pose (motion order).
    fn kick() -> (std::sync::Arc<FeasibilityProblem>, Vec<f64>) {
        let state = AppState::kick().expect("the kick");
        let last = &state.project.keyframes.last().expect("keyframes").values;
        let pose = state
            .project
            .dofs
            .iter()
            .map(|name| *last.get(name).expect("a value per DOF"))
            .collect();
        (state.problem, pose)
    }

    #[test]
    fn dragging_the_right_foot_moves_it_with_the_pointer_and_only_the_right_leg_bends() {
        let (problem, pose) = kick();
        let model = &problem.body.model;
        let foot = model.bodies.iter().position(|b| b.name == "foot_r").expect("foot_r");
        let mut q = model.default_coordinates();
        for (d, &c) in problem.dofs.iter().enumerate() {
            q[c] = pose[d];
        }
        let mut kin = KinematicsData::new(model);
        update_kinematics(model, &mut kin, &q);
        let hit = kin.point(foot, DVec3::new(0.05, 0.0, 0.0));
        // Seen from the right side (+z toward the camera).
        let mut drag = PoseDrag::start(&problem, &q, 1, &pose, foot, hit, DVec3::Z).expect("a drag");
        // The pointer 15 cm lower on the screen: the ray from the camera in front of the point.
        let eye = hit + DVec3::new(0.0, -0.15, 2.0);
        let target = drag
            .target(eye.as_vec3(), (-DVec3::Z).as_vec3())
            .expect("the ray meets the plane");
        assert!(
            (target - (hit + DVec3::new(0.0, -0.15, 0.0))).length() < 1e-5,
            "{target}"
        );
        let new_pose = drag.update(&problem, target);
        assert!(drag.error < 1e-3, "the foot follows: {}", drag.error);
        let mut q2 = model.default_coordinates();
        for (d, &c) in problem.dofs.iter().enumerate() {
            q2[c] = new_pose[d];
        }
        update_kinematics(model, &mut kin, &q2);
        let moved = kin.point(foot, DVec3::new(0.05, 0.0, 0.0));
        assert!((moved - target).length() < 1e-3, "{moved} vs {target}");
        for (d, &c) in problem.dofs.iter().enumerate() {
            let name = &model.coordinates[c].name;
            if !name.ends_with("_r")
                || name.starts_with("arm")
                || name.starts_with("elbow")
                || name.starts_with("wrist")
            {
                assert_eq!(new_pose[d], pose[d], "{name} stays");
            }
        }
        assert_ne!(new_pose, pose);
    }
}
