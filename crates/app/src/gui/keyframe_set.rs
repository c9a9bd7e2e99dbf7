//! The keyframe edits themselves, without any UI: add, retime, delete and set a value, each
//! checked (every refusal is an error message for the status bar, never a panic), and the refit
//! of the motion from the keyframes: the smoothest spline through them
//! ([`SplineMotion::from_keyframes_at_rest`], the fit the shipped projects were built with), with
//! the project's number of control points, its rest conditions and the motion's current t_f,
//! checked to pass through every keyframe.
//!
//! Keyframes are kept sorted by u. A keyframe at u = 0 or u = 1 is pinned there (it is the
//! motion's first or last posture); the others move between their neighbours, at least
//! [`MIN_GAP`] from them.

use sinew_optim::at_rest::AtRest;
use sinew_optim::motion::{Keyframe, SplineMotion};

/// Smallest distance between two keyframes, as a fraction of t_f (10 ms on the 1 s kick).
/// Closer keyframes with different postures ask for accelerations no body gives.
pub const MIN_GAP: f64 = 0.01;

/// Largest deviation of the refitted motion from a keyframe value, relative to 1 + |value|
/// (rad or m). The fit interpolates exactly up to rounding (about 1e-13 on the kick); a larger
/// miss means the keyframes cannot be interpolated with these control points (more keyframes
/// in a span than a cubic can pass through).
pub const FIT_TOLERANCE: f64 = 1e-8;

/// Whether keyframe `i` is pinned (at u = 0 or u = 1).
pub fn is_pinned(keyframes: &[Keyframe], i: usize) -> bool {
    keyframes.get(i).is_some_and(|k| k.u == 0.0 || k.u == 1.0)
}

/// The u range keyframe `i` may be moved to: `None` when it is pinned or does not exist.
pub fn retime_range(keyframes: &[Keyframe], i: usize) -> Option<(f64, f64)> {
    if i >= keyframes.len() || is_pinned(keyframes, i) {
        return None;
    }
    let lo = if i == 0 { 0.0 } else { keyframes[i - 1].u + MIN_GAP };
    let hi = if i + 1 == keyframes.len() {
        1.0
    } else {
        keyframes[i + 1].u - MIN_GAP
    };
    (lo <= hi).then_some((lo, hi))
}

/// The motion's pose at normalized time `u` (DOF order).
pub fn pose_at(motion: &SplineMotion, u: f64) -> Vec<f64> {
    let basis = motion.basis();
    let n = motion.dofs;
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    motion.evaluate(&basis, u, &mut q, &mut qd, &mut qdd);
    q
}

/// The smoothest spline through `keyframes` with `control_points` per DOF over `t_f` seconds, at
/// rest where `rest` asks, checked to pass through every keyframe within [`FIT_TOLERANCE`].
pub fn refit(keyframes: &[Keyframe], control_points: usize, t_f: f64, rest: AtRest) -> Result<SplineMotion, String> {
    let motion = SplineMotion::from_keyframes_at_rest(keyframes, control_points, t_f, rest)?;
    if motion.control.iter().any(|c| !c.is_finite()) {
        return Err("the keyframe fit gave a non-finite control point".into());
    }
    for kf in keyframes {
        let q = pose_at(&motion, kf.u);
        let miss = q
            .iter()
            .zip(&kf.pose)
            .map(|(v, want)| {
                let e = (v - want).abs() / (1.0 + want.abs());
                if e.is_nan() { f64::INFINITY } else { e }
            })
            .fold(0.0, f64::max);
        if miss > FIT_TOLERANCE {
            return Err(format!(
                "a spline of {control_points} control points cannot pass through these keyframes (too many \
                 close together): missed by {miss:.1e}"
            ));
        }
    }
    Ok(motion)
}

/// Inserts a keyframe at `u` with `pose`; returns its index. Refused outside [0, 1], within
/// [`MIN_GAP`] of another keyframe, or when there would be more keyframes than control points.
pub fn add(keyframes: &mut Vec<Keyframe>, u: f64, pose: Vec<f64>, control_points: usize) -> Result<usize, String> {
    if !(u.is_finite() && (0.0..=1.0).contains(&u)) {
        return Err(format!("no keyframe at u = {u}: outside the motion"));
    }
    if keyframes.len() >= control_points {
        return Err(format!(
            "at most {control_points} keyframes: the spline has {control_points} control points per DOF"
        ));
    }
    if pose.iter().any(|v| !v.is_finite()) {
        return Err("the motion's pose there is not finite".into());
    }
    if let Some(k) = keyframes.iter().position(|k| (k.u - u).abs() < MIN_GAP) {
        return Err(format!(
            "keyframe {} is at u = {:.3}, closer than {MIN_GAP} to u = {u:.3}",
            k + 1,
            keyframes[k].u
        ));
    }
    let index = keyframes.partition_point(|k| k.u < u);
    keyframes.insert(index, Keyframe { u, pose });
    Ok(index)
}

/// Moves keyframe `i` to `u`. Refused when it is pinned, or when `u` is not between its
/// neighbours (at least [`MIN_GAP`] from them).
pub fn retime(keyframes: &mut [Keyframe], i: usize, u: f64) -> Result<(), String> {
    if i >= keyframes.len() {
        return Err(format!("there is no keyframe {}", i.saturating_add(1)));
    }
    if !u.is_finite() {
        return Err("the new time is not a number".into());
    }
    let Some((lo, hi)) = retime_range(keyframes, i) else {
        return Err(format!(
            "keyframe {} is pinned at u = {} (the motion's {} posture)",
            i + 1,
            keyframes[i].u,
            if keyframes[i].u == 0.0 { "first" } else { "last" }
        ));
    };
    if !(lo..=hi).contains(&u) {
        return Err(format!(
            "keyframe {} can move only between u = {lo:.3} and {hi:.3} (at least {MIN_GAP} from its \
             neighbours), not to {u:.3}",
            i + 1
        ));
    }
    keyframes[i].u = u;
    Ok(())
}

/// Deletes keyframe `i`; refused when only two are left.
pub fn delete(keyframes: &mut Vec<Keyframe>, i: usize) -> Result<(), String> {
    if i >= keyframes.len() {
        return Err(format!("there is no keyframe {}", i.saturating_add(1)));
    }
    if keyframes.len() <= 2 {
        return Err("a motion keeps at least two keyframes".into());
    }
    keyframes.remove(i);
    Ok(())
}

/// Sets DOF `dof` of keyframe `i` to `value`.
pub fn set_value(keyframes: &mut [Keyframe], i: usize, dof: usize, value: f64) -> Result<(), String> {
    let Some(kf) = keyframes.get_mut(i) else {
        return Err(format!("there is no keyframe {}", i.saturating_add(1)));
    };
    let Some(v) = kf.pose.get_mut(dof) else {
        return Err(format!("the motion has no DOF {dof}"));
    };
    if !value.is_finite() {
        return Err("the value is not a number".into());
    }
    *v = value;
    Ok(())
}

/// Sets every DOF of keyframe `i` to `pose` (motion order).
pub fn set_pose(keyframes: &mut [Keyframe], i: usize, pose: &[f64]) -> Result<(), String> {
    let Some(kf) = keyframes.get_mut(i) else {
        return Err(format!("there is no keyframe {}", i.saturating_add(1)));
    };
    if pose.len() != kf.pose.len() {
        return Err(format!(
            "the pose has {} values, the motion {} DOFs",
            pose.len(),
            kf.pose.len()
        ));
    }
    if let Some(d) = pose.iter().position(|v| !v.is_finite()) {
        return Err(format!("DOF {d} of the pose is not a number"));
    }
    kf.pose.copy_from_slice(pose);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k(u: f64, v: f64) -> Keyframe {
        Keyframe { u, pose: vec![v, -v] }
    }

    #[test]
    fn set_pose_replaces_one_keyframe_and_refuses_bad_poses() {
        let mut kfs = vec![k(0.0, 0.0), k(1.0, 1.0)];
        assert_eq!(set_pose(&mut kfs, 1, &[0.5, 0.25]), Ok(()));
        assert_eq!(kfs[1].pose, vec![0.5, 0.25]);
        assert_eq!(kfs[0].pose, vec![0.0, -0.0]);
        assert!(set_pose(&mut kfs, 1, &[0.5]).is_err());
        assert!(set_pose(&mut kfs, 1, &[f64::NAN, 0.0]).is_err());
        assert!(set_pose(&mut kfs, 2, &[0.0, 0.0]).is_err());
        assert_eq!(kfs[1].pose, vec![0.5, 0.25], "a refused pose changes nothing");
    }

    #[test]
    fn add_keeps_the_order_and_refuses_crowding_and_overflow() {
        let mut kfs = vec![k(0.0, 0.0), k(1.0, 1.0)];
        assert_eq!(add(&mut kfs, 0.5, vec![0.3, 0.1], 4), Ok(1));
        assert_eq!(add(&mut kfs, 0.25, vec![0.3, 0.1], 4), Ok(1));
        let us: Vec<f64> = kfs.iter().map(|k| k.u).collect();
        assert_eq!(us, [0.0, 0.25, 0.5, 1.0]);
        assert!(
            add(&mut kfs, 0.75, vec![0.0, 0.0], 4).is_err(),
            "a fifth keyframe on 4 control points"
        );
        let mut kfs = vec![k(0.0, 0.0), k(1.0, 1.0)];
        assert!(add(&mut kfs, 0.995, vec![0.0, 0.0], 6).is_err());
        assert!(add(&mut kfs, f64::NAN, vec![0.0, 0.0], 6).is_err());
        assert!(add(&mut kfs, 1.5, vec![0.0, 0.0], 6).is_err());
        assert!(add(&mut kfs, 0.5, vec![f64::INFINITY, 0.0], 6).is_err());
        assert_eq!(kfs.len(), 2);
    }

    #[test]
    fn retime_stays_between_the_neighbours_and_the_ends_are_pinned() {
        let mut kfs = vec![k(0.0, 0.0), k(0.4, 0.5), k(1.0, 1.0)];
        assert!(retime(&mut kfs, 0, 0.1).is_err(), "u = 0 is pinned");
        assert!(retime(&mut kfs, 2, 0.9).is_err(), "u = 1 is pinned");
        assert!(retime(&mut kfs, 1, 1.0).is_err(), "onto its neighbour");
        assert!(retime(&mut kfs, 1, 0.0).is_err(), "onto its neighbour");
        assert!(retime(&mut kfs, 1, 0.995).is_err(), "closer than MIN_GAP");
        assert!(retime(&mut kfs, 1, f64::NAN).is_err());
        assert!(retime(&mut kfs, 7, 0.5).is_err());
        assert_eq!(kfs[1].u, 0.4);
        retime(&mut kfs, 1, 0.7).unwrap();
        assert_eq!(kfs[1].u, 0.7);
        assert_eq!(retime_range(&kfs, 1), Some((MIN_GAP, 1.0 - MIN_GAP)));
        // Not at an end: free up to the end.
        let kfs = vec![k(0.2, 0.0), k(0.6, 1.0)];
        assert_eq!(retime_range(&kfs, 0), Some((0.0, 0.6 - MIN_GAP)));
        assert_eq!(retime_range(&kfs, 1), Some((0.2 + MIN_GAP, 1.0)));
    }

    #[test]
    fn delete_keeps_two() {
        let mut kfs = vec![k(0.0, 0.0), k(0.5, 0.5), k(1.0, 1.0)];
        delete(&mut kfs, 1).unwrap();
        assert!(delete(&mut kfs, 0).is_err());
        assert!(delete(&mut kfs, 5).is_err());
        assert_eq!(kfs.len(), 2);
    }

    #[test]
    fn refit_passes_through_the_keyframes_and_refuses_what_a_cubic_cannot_do() {
        let kfs = vec![k(0.0, 0.0), k(0.3, 0.9), k(0.7, -0.4), k(1.0, 1.0)];
        let m = refit(&kfs, 6, 1.3, AtRest::default()).unwrap();
        assert_eq!((m.control_points, m.dofs, m.t_f), (6, 2, 1.3));
        for kf in &kfs {
            let q = pose_at(&m, kf.u);
            for (v, want) in q.iter().zip(&kf.pose) {
                assert!((v - want).abs() < 1e-10, "at u {}: {v} vs {want}", kf.u);
            }
        }
        // Five keyframes inside the first of the three spans of a 6-control-point spline: a
        // cubic has only 4 degrees of freedom there.
        let mut five: Vec<Keyframe> = (0..5).map(|i| k(0.02 + 0.06 * i as f64, (i % 2) as f64)).collect();
        assert!(refit(&five, 6, 1.0, AtRest::default()).is_err());
        five.pop();
        refit(&five, 6, 1.0, AtRest::default()).unwrap();
        assert!(set_value(&mut five, 0, 9, 0.0).is_err());
        assert!(set_value(&mut five, 0, 0, f64::NAN).is_err());
        set_value(&mut five, 0, 1, 0.25).unwrap();
        assert_eq!(five[0].pose[1], 0.25);
    }
}
