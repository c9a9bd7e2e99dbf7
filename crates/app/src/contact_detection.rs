//! A contact schedule read off a motion's frames (`sinew import --stance auto`): which feet are
//! on the ground when, for captured motions such as walks.
//!
//! A foot is on the ground in a frame when its sole (the model's sole polygon) is both **low**,
//! its lowest vertex less than [`CONTACT_HEIGHT`] (3 cm) above the floor (y = 0, where
//! `sinew_core::pose_fit` stands the feet; below it counts too), and **still**, the horizontal speed of the sole's centre below [`CONTACT_SPEED`] (0.5 m/s, a
//! central difference; a walking stance foot rolls at a few cm/s, a swinging one moves at several
//! m/s). Each foot's down/up signal is then cleaned: its shortest run, while shorter than
//! [`MIN_PHASE_SECONDS`] (60 ms), is flipped into its neighbours, so that a flicker at a
//! threshold does not split a phase; the two feet's signals make the stances. Phase boundaries fall halfway between the frames where the stance changes, in
//! normalized time u = t / t_f.
//!
//! **Planted feet.** The feasibility problem penalizes a supporting sole's vertices for leaving
//! where the phase plants them, and without a `planted` entry it plants each foot where the
//! motion has it when its stance begins, dropped onto the floor. A captured foot at heel strike is
//! pitched: its dropped vertices are a foreshortened footprint no flat foot can cover, which
//! would leave K at hundreds of N²·m² whatever the repair does. So each contact (a run of frames
//! with the foot down) is planted at a *flat* footprint: the sole turned from the default pose
//! only about the vertical, as the foot is turned at the contact's first frame, its centre where
//! the sole's centre is then; every phase of that contact plants the foot there. A foot that is
//! up in a phase gets its flat footprint at the phase start (unused). On one stride of the CMU
//! walk (`--from 0.95 --to 2.2`, 16 control points) the repair of its time reached max K
//! 7.6 N²·m² from 31 000 with these footprints, 1 058 with the dropped ones and 2 746 with flat
//! footprints at each contact's stillest frame (where the rolling foot has moved on from the
//! contact's start). Today's repair stalls on that stride at 589 (from 37 155): the captured
//! soles slide 3–5 cm in mid-stance and the rear heel is 7–10 cm up in double support, which a
//! flat rigid foot planted at one footprint cannot follow.

use glam::{DMat3, DVec3};
use sinew_core::Model;
use sinew_core::kinematics::{KinematicsData, update_kinematics};
use sinew_optim::contact::{ContactPhase, ContactSchedule, Stance};
use sinew_optim::project::PlantedSpec;

/// A sole whose lowest point is lower than this above the floor can bear weight (m).
pub const CONTACT_HEIGHT: f64 = 0.03;
/// A sole whose centre moves faster than this horizontally is not planted (m/s).
pub const CONTACT_SPEED: f64 = 0.5;
/// The shortest run of one stance kept as a phase (s).
pub const MIN_PHASE_SECONDS: f64 = 0.06;

/// A detected contact schedule and where each phase's feet are planted.
#[derive(Clone, Debug, PartialEq)]
pub struct Contacts {
    /// The phases.
    pub schedule: ContactSchedule,
    /// Per phase, both soles' planted vertices (see the module doc).
    pub planted: Vec<PlantedSpec>,
}

/// The contact schedule of the motion `frames` (full model coordinates) at `times` (s,
/// increasing, at least 2), with flat footprints. Errors when the model has no left and right
/// soles.
pub fn detect_contacts(model: &Model, times: &[f64], frames: &[Vec<f64>]) -> Result<Contacts, String> {
    let n = frames.len();
    if n < 2 || times.len() != n {
        return Err("contact detection needs at least 2 frames".into());
    }
    let sole_of = |suffix: &str| {
        model
            .soles
            .iter()
            .find(|s| model.bodies.get(s.body).is_some_and(|b| b.name.ends_with(suffix)))
    };
    let (Some(left), Some(right)) = (sole_of("_l"), sole_of("_r")) else {
        return Err("--stance auto: the model needs a left and a right sole (bodies ending in _l and _r)".into());
    };
    let soles = [left, right];
    let mut data = KinematicsData::new(model);
    let default_rotation = soles.map(|s| data.body_pose[s.body].rotation);
    // Per frame and foot (left, right): lowest vertex height, centre (x, z), foot rotation.
    let mut low = vec![[0.0f64; 2]; n];
    let mut centre = vec![[(0.0f64, 0.0f64); 2]; n];
    let mut rotation = vec![[DMat3::IDENTITY; 2]; n];
    for (f, q) in frames.iter().enumerate() {
        update_kinematics(model, &mut data, q);
        for (k, sole) in soles.iter().enumerate() {
            let points: Vec<_> = sole.polygon.iter().map(|v| data.point(sole.body, *v)).collect();
            low[f][k] = points.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
            let m = points.len().max(1) as f64;
            centre[f][k] = (
                points.iter().map(|p| p.x).sum::<f64>() / m,
                points.iter().map(|p| p.z).sum::<f64>() / m,
            );
            rotation[f][k] = data.body_pose[sole.body].rotation;
        }
    }
    let speed = |f: usize, k: usize| -> f64 {
        let (a, b) = (f.saturating_sub(1), (f + 1).min(n - 1));
        let dt = times[b] - times[a];
        let (dx, dz) = (centre[b][k].0 - centre[a][k].0, centre[b][k].1 - centre[a][k].1);
        if dt > 0.0 { (dx * dx + dz * dz).sqrt() / dt } else { 0.0 }
    };
    // The flat footprint of foot k as it is in frame f: the sole turned only about the vertical
    // from the default pose, its centre where the sole's centre is, on the floor.
    let footprint = |f: usize, k: usize| -> Vec<[f64; 3]> {
        let turn = rotation[f][k] * default_rotation[k].transpose();
        let forward = turn * DVec3::X;
        let yaw = (-forward.z).atan2(forward.x);
        let flat = DMat3::from_rotation_y(yaw) * default_rotation[k];
        let polygon = &soles[k].polygon;
        let local = polygon.iter().copied().sum::<DVec3>() / polygon.len().max(1) as f64;
        let c = flat * local;
        polygon
            .iter()
            .map(|v| {
                let p = flat * *v;
                [p.x - c.x + centre[f][k].0, 0.0, p.z - c.z + centre[f][k].1]
            })
            .collect()
    };
    let on = |f: usize, k: usize| -> bool { low[f][k] < CONTACT_HEIGHT && speed(f, k) < CONTACT_SPEED };
    // A run spans from the midpoint before its first frame to the one after its last.
    let mid = |f: usize| -> f64 {
        if f == 0 {
            times[0]
        } else if f >= n {
            times[n - 1]
        } else {
            0.5 * (times[f - 1] + times[f])
        }
    };
    // Each foot's signal, its short runs flipped (shortest first) until none is left.
    let mut down: [Vec<bool>; 2] = [(0..n).map(|f| on(f, 0)).collect(), (0..n).map(|f| on(f, 1)).collect()];
    for signal in &mut down {
        loop {
            let runs = runs_of(signal);
            if runs.len() < 2 {
                break;
            }
            let shortest = runs
                .iter()
                .map(|&(a, b, _)| (mid(b) - mid(a), a, b))
                .min_by(|x, y| x.0.total_cmp(&y.0));
            match shortest {
                Some((d, a, b)) if d < MIN_PHASE_SECONDS => {
                    for v in &mut signal[a..b] {
                        *v = !*v;
                    }
                }
                _ => break,
            }
        }
    }
    let stance: Vec<Stance> = (0..n)
        .map(|f| match (down[0][f], down[1][f]) {
            (true, true) => Stance::Both,
            (true, false) => Stance::Left,
            (false, true) => Stance::Right,
            (false, false) => Stance::None,
        })
        .collect();
    let runs = runs_of(&stance);
    let t0 = times[0];
    let t_f = times[n - 1] - t0;
    let u_at = |f: usize| (0.5 * (times[f - 1] + times[f]) - t0) / t_f;
    let count = runs.len();
    let phases = runs
        .iter()
        .enumerate()
        .map(|(i, &(a, _, s))| ContactPhase {
            start: if i == 0 { 0.0 } else { u_at(a) },
            end: if i + 1 == count { 1.0 } else { u_at(runs[i + 1].0) },
            stance: s,
        })
        .collect();
    let schedule = ContactSchedule { phases };
    schedule.validate()?;
    // Each foot's contacts (runs of down frames), planted at the flat footprint of their first frame.
    let prints: Vec<Vec<Contact>> = (0..2)
        .map(|k| {
            runs_of(&down[k])
                .into_iter()
                .filter(|r| r.2)
                .map(|(a, b, _)| (a, b, footprint(a, k)))
                .collect()
        })
        .collect();
    let planted_at = |f: usize, k: usize| -> Vec<[f64; 3]> {
        prints[k]
            .iter()
            .find(|(a, b, _)| (*a..*b).contains(&f))
            .map_or_else(|| footprint(f, k), |(_, _, p)| p.clone())
    };
    let planted = runs
        .iter()
        .map(|&(a, _, _)| PlantedSpec {
            left: planted_at(a, 0),
            right: planted_at(a, 1),
        })
        .collect();
    Ok(Contacts { schedule, planted })
}

/// One foot's contact: its first frame, one past its last, and its planted footprint.
type Contact = (usize, usize, Vec<[f64; 3]>);

/// The runs of equal values: (first index, one past the last, value).
fn runs_of<T: Copy + PartialEq>(values: &[T]) -> Vec<(usize, usize, T)> {
    let mut runs: Vec<(usize, usize, T)> = Vec::new();
    for (i, &v) in values.iter().enumerate() {
        match runs.last_mut() {
            Some((_, end, last)) if *last == v => *end = i + 1,
            _ => runs.push((i, i + 1, v)),
        }
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::*;
    use sinew_core::default_model::default_model;

    #[test]
    fn standing_still_is_one_double_support_and_a_lifted_foot_is_seen() {
        let model = default_model();
        let times: Vec<f64> = (0..30).map(|i| i as f64 / 30.0).collect();
        let still = vec![model.default_coordinates(); 30];
        let c = detect_contacts(&model, &times, &still).unwrap();
        let s = &c.schedule;
        assert_eq!(s.phases.len(), 1);
        // Standing: the footprint is the sole where it is.
        let data = KinematicsData::new(&model);
        let sole = model
            .soles
            .iter()
            .find(|s| model.bodies[s.body].name == "foot_l")
            .unwrap();
        for (v, p) in sole.polygon.iter().zip(&c.planted[0].left) {
            let w = data.point(sole.body, *v);
            assert!(
                (w.x - p[0]).abs() < 1e-9 && (w.z - p[2]).abs() < 1e-9 && w.y.abs() < 1e-3,
                "{w} {p:?}"
            );
        }
        assert_eq!(s.phases[0].stance, Stance::Both);
        // The right hip flexes (foot up) in frames 10–19.
        let hip = model.coordinate_index("hip_flexion_r").unwrap();
        let knee = model.coordinate_index("knee_angle_r").unwrap();
        let mut lifted = still.clone();
        for q in &mut lifted[10..20] {
            q[hip] = 0.6;
            q[knee] = -0.6;
        }
        let c = detect_contacts(&model, &times, &lifted).unwrap();
        let s = &c.schedule;
        assert_eq!(c.planted.len(), 3, "{s:?}");
        assert_eq!(c.planted[0].left, c.planted[2].left);
        let stances: Vec<Stance> = s.phases.iter().map(|p| p.stance).collect();
        assert_eq!(stances, vec![Stance::Both, Stance::Left, Stance::Both], "{s:?}");
        // Boundaries halfway between frames (the moving frames around the lift also count as off).
        assert!(
            s.phases[1].start > 8.0 / 29.0 && s.phases[1].start < 10.0 / 29.0,
            "{s:?}"
        );
        assert!(detect_contacts(&model, &times[..1], &still[..1]).is_err());
    }
}
