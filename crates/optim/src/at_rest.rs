//! AtRest conditions: a motion that starts or ends at rest, every DOF's velocity zero there.
//!
//! On the clamped cubic B-spline (DESIGN §3) θ′(0) ∝ c₁ − c₀ and θ′(1) ∝ c_{m−1} −
//! c_{m−2}, so "at rest at the start" is c₁ = c₀ and "at rest at the end" is
//! c_{m−2} = c_{m−1}, per DOF: linear equalities the keyframe fit imposes and both SQPs keep as
//! tied pairs of x (the step QPs' equality rows). Only the velocity is held: the acceleration
//! stays free, so a motion can push off at its start or be caught at its end (holding θ″ too
//! would tie three control points at each end, leaving a 6-point kick two free values per DOF).
//!
//! Why the kick wants it: with a free end the height objective (eq 39) is served best by a leg
//! still rising at t_f, so the optimized kick ended mid-swing at its peak; at rest at the end the
//! leg has to be stopped by the body's muscles within t_f, as a real kick is.

use serde::{Deserialize, Serialize};

use crate::motion::SplineMotion;

/// Which ends of the motion are at rest.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AtRest {
    /// Every DOF's velocity is zero at t = 0.
    pub start: bool,
    /// Every DOF's velocity is zero at t = t_f.
    pub end: bool,
}

impl AtRest {
    /// Neither end at rest.
    pub fn is_free(&self) -> bool {
        !self.start && !self.end
    }

    /// "starts at rest", "ends at rest", "starts and ends at rest", or `None` when free.
    pub fn describe(&self) -> Option<&'static str> {
        match (self.start, self.end) {
            (true, true) => Some("starts and ends at rest"),
            (true, false) => Some("starts at rest"),
            (false, true) => Some("ends at rest"),
            (false, false) => None,
        }
    }

    /// The pairs (anchor, follower) of control-point indices within one DOF that are equal: the
    /// anchor is the end's control point (the posture there), the follower its neighbour.
    pub fn pairs(&self, control_points: usize) -> Vec<(usize, usize)> {
        let m = control_points;
        let mut pairs = Vec::with_capacity(2);
        if self.start {
            pairs.push((0, 1));
        }
        if self.end {
            pairs.push((m - 1, m - 2));
        }
        pairs
    }

    /// Whether `keyframes` keyframes and these conditions fit a spline of `control_points` per
    /// DOF (each is one equality of the fit); the error says what does not fit.
    pub fn check_room(&self, keyframes: usize, control_points: usize) -> Result<(), String> {
        let conditions = self.pairs(control_points).len();
        if keyframes + conditions > control_points {
            return Err(format!(
                "{keyframes} keyframes and {conditions} rest conditions but only {control_points} control points \
                 per DOF: raise the control points"
            ));
        }
        Ok(())
    }

    /// The tied pairs (anchor, follower) of the optimization vector x = (control points
    /// DOF-major, t_f) of a motion with `dofs` DOFs and `control_points` per DOF (≥ 4, so the
    /// pairs are disjoint).
    pub fn ties(&self, dofs: usize, control_points: usize) -> Vec<(usize, usize)> {
        let pairs = self.pairs(control_points);
        (0..dofs)
            .flat_map(|d| {
                pairs
                    .iter()
                    .map(move |&(i, j)| (d * control_points + i, d * control_points + j))
            })
            .collect()
    }

    /// Puts `motion` at rest where asked, keeping its end postures: each follower takes its
    /// anchor's value (c₁ := c₀, c_{m−2} := c_{m−1} per DOF).
    pub fn apply(&self, motion: &mut SplineMotion) {
        let m = motion.control_points;
        let pairs = self.pairs(m);
        for d in 0..motion.dofs {
            let c = &mut motion.control[d * m..(d + 1) * m];
            for &(anchor, follower) in &pairs {
                c[follower] = c[anchor];
            }
        }
    }

    /// Whether `motion` satisfies the conditions (to `tolerance` in each control point).
    pub fn holds(&self, motion: &SplineMotion, tolerance: f64) -> bool {
        let m = motion.control_points;
        let pairs = self.pairs(m);
        (0..motion.dofs).all(|d| {
            let c = &motion.control[d * m..(d + 1) * m];
            pairs.iter().all(|&(i, j)| (c[i] - c[j]).abs() <= tolerance)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_motion_put_at_rest_has_zero_velocity_at_that_end_and_keeps_its_end_postures() {
        let mut motion = SplineMotion {
            control_points: 6,
            dofs: 2,
            control: vec![0.0, 0.3, 0.9, 1.2, 1.4, 1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5],
            t_f: 0.8,
        };
        let rest = AtRest { start: true, end: true };
        assert!(!rest.holds(&motion, 1e-12));
        rest.apply(&mut motion);
        assert!(rest.holds(&motion, 0.0));
        let basis = motion.basis();
        let (mut q, mut qd, mut qdd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        for (u, want) in [(0.0, [0.0, -1.0]), (1.0, [1.5, 1.5])] {
            motion.evaluate(&basis, u, &mut q, &mut qd, &mut qdd);
            for d in 0..2 {
                assert!((q[d] - want[d]).abs() < 1e-12, "posture at u = {u}");
                assert!(qd[d].abs() < 1e-12, "velocity at u = {u}: {}", qd[d]);
            }
        }
        // Inside the motion it still moves.
        motion.evaluate(&basis, 0.5, &mut q, &mut qd, &mut qdd);
        assert!(qd[0] > 0.5 && qd[1] > 0.5);
    }

    #[test]
    fn ties_pair_the_ends_of_every_dof_in_x() {
        let rest = AtRest {
            start: false,
            end: true,
        };
        assert_eq!(rest.ties(2, 5), vec![(4, 3), (9, 8)]);
        let both = AtRest { start: true, end: true };
        assert_eq!(both.ties(1, 4), vec![(0, 1), (3, 2)]);
        assert!(AtRest::default().ties(3, 6).is_empty());
    }
}
