//! Inverse kinematics for dragging one body point: damped least squares (Levenberg's damping on
//! the 3 × n point Jacobian) over a chosen set of coordinates, each kept within its range.
//!
//! Per iteration, with e = target − p(q) and J the point's Jacobian over the free coordinates
//! (column c is `v₀ + ω × p` from the coordinate's twist, see [`KinematicsData`]):
//! Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e, scaled down to at most [`PointIkSettings::max_step`] rad (or m) per
//! coordinate, then clamped into the coordinate ranges. A step that does not reduce |e| is
//! retried with a larger λ. When the descent stalls short of the target (a singular pose such as
//! a straight knee, where the leg cannot shorten to first order, or a knee driven against its
//! hyperextension limit), it is restarted from each free coordinate nudged by ±0.1 … ±1 and the
//! best end is kept if it is closer. The iteration stops at |e| ≤ tolerance, after `max_iterations`, or
//! when nothing helps (the target is out of reach: the point ends as close as the ranges let it).

use glam::{DMat3, DVec3};

use crate::Model;
use crate::kinematics::{KinematicsData, update_kinematics};

/// The escape nudges from a stalled pose (rad or m): small ones for a singular pose, large ones
/// to cross from a wrong branch (a knee bent backward against its limit) to the other.
const NUDGES: [f64; 4] = [0.1, 0.3, 0.6, 1.0];

/// How the point IK iterates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointIkSettings {
    /// λ (m): the damping that keeps steps bounded near singular poses.
    pub damping: f64,
    /// Stop when the point is this close to the target (m).
    pub tolerance: f64,
    /// Iterations at most.
    pub max_iterations: usize,
    /// Largest change of one coordinate per iteration (rad or m).
    pub max_step: f64,
}

impl Default for PointIkSettings {
    fn default() -> Self {
        Self {
            damping: 0.02,
            tolerance: 1e-4,
            max_iterations: 60,
            max_step: 0.25,
        }
    }
}

/// A point fixed in a body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPoint {
    /// The body.
    pub body: usize,
    /// The point in the body's frame (m).
    pub local: DVec3,
}

/// How the IK ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointIkResult {
    /// |target − p| at the end (m).
    pub error: f64,
    /// Iterations taken.
    pub iterations: usize,
}

/// Moves the free coordinates of `q` (every model coordinate) so that `point` comes to `target`
/// (ground), within the coordinates' ranges; the others
/// stay. `kin` is a workspace for `model`; it ends at the returned pose. Locked coordinates and
/// indices out of range in `free` are left alone.
pub fn solve_point_ik(
    model: &Model,
    kin: &mut KinematicsData,
    q: &mut [f64],
    point: BodyPoint,
    target: DVec3,
    free: &[usize],
    settings: PointIkSettings,
) -> PointIkResult {
    let BodyPoint { body, local } = point;
    let n = model.coordinates.len();
    let free: Vec<usize> = free
        .iter()
        .copied()
        .filter(|&c| c < n && c < q.len() && !model.coordinates[c].locked)
        .collect();
    update_kinematics(model, kin, q);
    if body >= model.bodies.len() || !target.is_finite() {
        return PointIkResult {
            error: f64::NAN,
            iterations: 0,
        };
    }
    let task = Task {
        model,
        body,
        local,
        target,
        free: &free,
        settings,
    };
    let (mut error, mut iterations) = task.descend(kin, q, settings.max_iterations);
    if error > settings.tolerance && !free.is_empty() {
        // Stalled short of the target: a singular pose (a straight knee cannot shorten the leg to
        // first order) or a wrong branch (a knee bent backward against its limit). Restart from
        // each coordinate nudged either way and keep the best end, if it is better.
        let mut best: Option<(Vec<f64>, f64)> = None;
        let mut trial = q.to_vec();
        for &c in &free {
            let range = model.coordinates[c].range;
            let (lo, hi) = (range[0].min(range[1]), range[0].max(range[1]));
            for nudge in NUDGES.iter().flat_map(|n| [*n, -*n]) {
                trial.copy_from_slice(q);
                trial[c] = (q[c] + nudge).clamp(lo, hi);
                let (e, k) = task.descend(kin, &mut trial, settings.max_iterations / 2);
                iterations += k;
                if e < best.as_ref().map_or(error, |b| b.1) {
                    best = Some((trial.clone(), e));
                }
            }
        }
        if let Some((pose, e)) = best {
            q.copy_from_slice(&pose);
            error = e;
            let (e, k) = task.descend(kin, q, settings.max_iterations);
            error = error.min(e);
            iterations += k;
        }
        update_kinematics(model, kin, q);
    }
    PointIkResult { error, iterations }
}

/// One point IK problem.
struct Task<'a> {
    model: &'a Model,
    body: usize,
    local: DVec3,
    target: DVec3,
    free: &'a [usize],
    settings: PointIkSettings,
}

impl Task<'_> {
    fn error(&self, kin: &mut KinematicsData, q: &[f64]) -> f64 {
        update_kinematics(self.model, kin, q);
        (self.target - kin.point(self.body, self.local)).length()
    }

    /// Damped least-squares steps from `q` (improving it in place) until the tolerance, no
    /// progress or `max_iterations`; returns the error and the iterations taken. `kin` ends at
    /// `q`.
    fn descend(&self, kin: &mut KinematicsData, q: &mut [f64], max_iterations: usize) -> (f64, usize) {
        let (model, free, settings) = (self.model, self.free, self.settings);
        let mut error = self.error(kin, q);
        let mut lambda = settings.damping.max(1e-6);
        let mut trial = q.to_vec();
        let mut columns = vec![DVec3::ZERO; free.len()];
        let mut active = vec![true; free.len()];
        let mut iterations = 0;
        while iterations < max_iterations && error > settings.tolerance && !free.is_empty() {
            iterations += 1;
            let p = kin.point(self.body, self.local);
            let e = self.target - p;
            for (col, &c) in columns.iter_mut().zip(free) {
                let (w, v) = kin.coordinate_twist[c];
                *col = v + w.cross(p);
            }
            active.fill(true);
            let mut improved = false;
            for _ in 0..8 {
                // Coordinates at a bound that the step would push outward leave the step (a few
                // passes: freeing one can change the others' direction).
                let mut y = DVec3::ZERO;
                for _ in 0..4 {
                    let mut jjt = DMat3::from_diagonal(DVec3::splat(lambda * lambda));
                    for (col, _) in columns.iter().zip(&active).filter(|(_, a)| **a) {
                        jjt += outer(*col, *col);
                    }
                    if jjt.determinant().abs() < 1e-300 {
                        break;
                    }
                    y = jjt.inverse() * e;
                    let mut changed = false;
                    for ((col, &c), a) in columns.iter().zip(free).zip(active.iter_mut()) {
                        let (lo, hi) = range(model, c);
                        let d = col.dot(y);
                        if *a && ((q[c] <= lo && d < 0.0) || (q[c] >= hi && d > 0.0)) {
                            *a = false;
                            changed = true;
                        }
                    }
                    if !changed {
                        break;
                    }
                }
                let step = |k: usize| if active[k] { columns[k].dot(y) } else { 0.0 };
                let largest = (0..free.len()).map(|k| step(k).abs()).fold(0.0, f64::max);
                let scale = if largest > settings.max_step {
                    settings.max_step / largest
                } else {
                    1.0
                };
                trial.copy_from_slice(q);
                for (k, &c) in free.iter().enumerate() {
                    let (lo, hi) = range(model, c);
                    trial[c] = (q[c] + scale * step(k)).clamp(lo, hi);
                }
                let trial_error = self.error(kin, &trial);
                if trial_error < error {
                    q.copy_from_slice(&trial);
                    error = trial_error;
                    lambda = (lambda * 0.5).max(settings.damping.max(1e-6));
                    improved = true;
                    break;
                }
                lambda *= 4.0;
            }
            if !improved {
                break;
            }
        }
        update_kinematics(model, kin, q);
        (error, iterations)
    }
}

/// A coordinate's range as (low, high).
fn range(model: &Model, c: usize) -> (f64, f64) {
    let r = model.coordinates[c].range;
    (r[0].min(r[1]), r[0].max(r[1]))
}

/// The coordinates that move `body` relative to the root segment: those of the joints on the
/// path from it up to (not including) the joint of the root body, so that dragging a foot bends
/// the leg without moving the pelvis. For the root body itself, the root joint's translations.
pub fn chain_coordinates(model: &Model, body: usize) -> Vec<usize> {
    let joint_of = |b: usize| model.joints.iter().position(|j| j.child == b);
    let mut joints = Vec::new();
    let mut b = body;
    while let Some(j) = joint_of(b) {
        match model.joints[j].parent {
            Some(parent) => {
                joints.push(j);
                b = parent;
            }
            None => {
                if joints.is_empty() {
                    // The root itself: its translations.
                    return model
                        .coordinates
                        .iter()
                        .enumerate()
                        .filter(|(_, c)| c.joint == j && c.motion_type == crate::model::MotionType::Translational)
                        .map(|(i, _)| i)
                        .collect();
                }
                break;
            }
        }
        if joints.len() > model.joints.len() {
            break;
        }
    }
    model
        .coordinates
        .iter()
        .enumerate()
        .filter(|(_, c)| joints.contains(&c.joint))
        .map(|(i, _)| i)
        .collect()
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::default_model::default_model;

    fn index(model: &Model, name: &str) -> usize {
        model
            .coordinates
            .iter()
            .position(|c| c.name == name)
            .unwrap_or_else(|| panic!("no coordinate {name}"))
    }

    fn body(model: &Model, name: &str) -> usize {
        model
            .bodies
            .iter()
            .position(|b| b.name == name)
            .unwrap_or_else(|| panic!("no body {name}"))
    }

    /// Moves the origin of `body` toward `target` with the default settings.
    fn drag_origin(
        model: &Model,
        kin: &mut KinematicsData,
        q: &mut [f64],
        body: usize,
        target: DVec3,
        free: &[usize],
    ) -> PointIkResult {
        let point = BodyPoint {
            body,
            local: DVec3::ZERO,
        };
        solve_point_ik(model, kin, q, point, target, free, PointIkSettings::default())
    }

    /// Whether coordinate `c`'s value lies in its range.
    fn in_range(model: &Model, q: &[f64], c: usize) -> bool {
        let (lo, hi) = range(model, c);
        q[c] >= lo - 1e-12 && q[c] <= hi + 1e-12
    }

    #[test]
    fn a_reachable_foot_target_is_reached_by_the_leg_alone() {
        let model = default_model();
        let mut kin = KinematicsData::new(&model);
        let foot = body(&model, "foot_r");
        let free = chain_coordinates(&model, foot);
        for name in ["hip_flexion_r", "knee_angle_r", "ankle_angle_r"] {
            assert!(free.contains(&index(&model, name)), "{name} moves the right foot");
        }
        assert!(!free.contains(&index(&model, "pelvis_tx")), "the pelvis stays");
        assert!(!free.contains(&index(&model, "hip_flexion_l")));

        // A target made by a known pose: hip flexed 40°, knee bent 50°.
        let mut posed = model.default_coordinates();
        posed[index(&model, "hip_flexion_r")] = 40f64.to_radians();
        posed[index(&model, "knee_angle_r")] = -50f64.to_radians();
        update_kinematics(&model, &mut kin, &posed);
        let target = kin.point(foot, DVec3::ZERO);

        let start = model.default_coordinates();
        let mut q = start.clone();
        let result = drag_origin(&model, &mut kin, &mut q, foot, target, &free);
        assert!(result.error <= 1e-4, "{result:?}");
        update_kinematics(&model, &mut kin, &q);
        assert!((kin.point(foot, DVec3::ZERO) - target).length() <= 1e-4);
        for (c, (a, b)) in q.iter().zip(&start).enumerate() {
            if !free.contains(&c) {
                assert_eq!(a, b, "{} is not in the chain and stays", model.coordinates[c].name);
            }
            assert!(in_range(&model, &q, c), "{} in range", model.coordinates[c].name);
        }
    }

    #[test]
    fn an_unreachable_target_ends_as_close_as_the_ranges_allow() {
        let model = default_model();
        let mut kin = KinematicsData::new(&model);
        let foot = body(&model, "foot_r");
        let free = chain_coordinates(&model, foot);
        let q0 = model.default_coordinates();
        update_kinematics(&model, &mut kin, &q0);
        let start = kin.point(foot, DVec3::ZERO);
        let initial = 3.0;
        // Three metres in front of the foot: the leg cannot reach it.
        let target = start + DVec3::new(initial, 0.0, 0.0);
        let mut q = q0.clone();
        let result = drag_origin(&model, &mut kin, &mut q, foot, target, &free);
        assert!(result.error < initial - 0.3, "moved toward it: {result:?}");
        assert!(result.error > 2.0, "but cannot get there: {result:?}");
        // Every coordinate within its range, the hip flexed forward (toward +x).
        for &c in &free {
            assert!(in_range(&model, &q, c), "{} in range", model.coordinates[c].name);
        }
        assert!(
            q[index(&model, "hip_flexion_r")] > 0.5,
            "the hip flexes toward the target"
        );
    }

    #[test]
    fn dragging_the_pelvis_moves_its_translations_only() {
        let model = default_model();
        let pelvis = body(&model, "pelvis");
        let free = chain_coordinates(&model, pelvis);
        let names: Vec<&str> = free.iter().map(|&c| model.coordinates[c].name.as_str()).collect();
        assert_eq!(names, ["pelvis_tx", "pelvis_ty", "pelvis_tz"]);
        let mut kin = KinematicsData::new(&model);
        let mut q = model.default_coordinates();
        update_kinematics(&model, &mut kin, &q);
        let target = kin.point(pelvis, DVec3::ZERO) + DVec3::new(0.1, -0.05, 0.02);
        let result = drag_origin(&model, &mut kin, &mut q, pelvis, target, &free);
        assert!(result.error <= 1e-4, "{result:?}");
    }
}
