//! Spatial (6-D) vectors and inertias, all expressed in ground coordinates about the ground
//! origin (Featherstone's algebra in a single fixed frame, as Pinocchio's world-frame variants).
//!
//! A motion vector `(ω, v)` holds the angular velocity and the velocity of the body point that
//! is momentarily at the ground origin; a force vector `(n, f)` holds the moment about the ground
//! origin and the force. Their pairing `m · f = ω·n + v·f` is power.

use glam::{DMat3, DVec3};

/// A spatial motion vector (velocity, acceleration or a motion-subspace column).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Angular part.
    pub angular: DVec3,
    /// Linear part: velocity of the point at the ground origin.
    pub linear: DVec3,
}

/// A spatial force vector (wrench).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    /// Moment about the ground origin.
    pub moment: DVec3,
    /// Force.
    pub force: DVec3,
}

impl Motion {
    /// Zero motion.
    pub const ZERO: Motion = Motion {
        angular: DVec3::ZERO,
        linear: DVec3::ZERO,
    };

    /// From parts.
    #[inline]
    pub fn new(angular: DVec3, linear: DVec3) -> Self {
        Self { angular, linear }
    }

    /// A motion given in a frame with rotation `r` and origin `o` (in ground), about that
    /// frame's origin, re-expressed in ground about the ground origin.
    #[inline]
    pub fn from_frame(r: DMat3, o: DVec3, angular: DVec3, linear: DVec3) -> Self {
        let w = r * angular;
        Self {
            angular: w,
            linear: r * linear + o.cross(w),
        }
    }

    /// Velocity (or acceleration-field value) of the body point at `p`: `v + ω × p`.
    #[inline]
    pub fn at_point(&self, p: DVec3) -> DVec3 {
        self.linear + self.angular.cross(p)
    }

    /// Motion cross product `self ×ₘ m`.
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            angular: self.angular.cross(m.angular),
            linear: self.angular.cross(m.linear) + self.linear.cross(m.angular),
        }
    }

    /// Force cross product `self ×* f`.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            moment: self.angular.cross(f.moment) + self.linear.cross(f.force),
            force: self.angular.cross(f.force),
        }
    }

    /// Power pairing with a force.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.angular.dot(f.moment) + self.linear.dot(f.force)
    }

    /// `self · s`.
    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion {
            angular: self.angular * s,
            linear: self.linear * s,
        }
    }

    /// `self + other`.
    #[inline]
    pub fn add(&self, other: &Motion) -> Motion {
        Motion {
            angular: self.angular + other.angular,
            linear: self.linear + other.linear,
        }
    }

    /// As `[ω, v]`.
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.angular.x,
            self.angular.y,
            self.angular.z,
            self.linear.x,
            self.linear.y,
            self.linear.z,
        ]
    }
}

impl Force {
    /// Zero force.
    pub const ZERO: Force = Force {
        moment: DVec3::ZERO,
        force: DVec3::ZERO,
    };

    /// A force `force` acting at point `p` with an added free moment `torque`.
    #[inline]
    pub fn at_point(p: DVec3, force: DVec3, torque: DVec3) -> Self {
        Self {
            moment: p.cross(force) + torque,
            force,
        }
    }

    /// Moment about the point `p`.
    #[inline]
    pub fn moment_about(&self, p: DVec3) -> DVec3 {
        self.moment - p.cross(self.force)
    }

    /// `self + other`.
    #[inline]
    pub fn add(&self, other: &Force) -> Force {
        Force {
            moment: self.moment + other.moment,
            force: self.force + other.force,
        }
    }

    /// `self − other`.
    #[inline]
    pub fn sub(&self, other: &Force) -> Force {
        Force {
            moment: self.moment - other.moment,
            force: self.force - other.force,
        }
    }

    /// As `[n, f]`.
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.moment.x,
            self.moment.y,
            self.moment.z,
            self.force.x,
            self.force.y,
            self.force.z,
        ]
    }
}

/// A rigid body's spatial inertia about the ground origin in ground axes: mass `m`, first
/// moment `h = m c` (c the centre of mass) and rotational inertia `I_O` about the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialInertia {
    /// Mass.
    pub mass: f64,
    /// First mass moment `m c`.
    pub first_moment: DVec3,
    /// Rotational inertia about the ground origin.
    pub rotational: DMat3,
}

impl Default for SpatialInertia {
    fn default() -> Self {
        Self::ZERO
    }
}

/// `[p]ₓ [p]ₓᵀ = |p|² E − p pᵀ` (the parallel-axis term per unit mass).
#[inline]
pub fn parallel_axis(p: DVec3) -> DMat3 {
    let d = p.length_squared();
    DMat3::from_diagonal(DVec3::splat(d)) - outer(p, p)
}

/// `a bᵀ`.
#[inline]
pub fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

impl SpatialInertia {
    /// No mass.
    pub const ZERO: SpatialInertia = SpatialInertia {
        mass: 0.0,
        first_moment: DVec3::ZERO,
        rotational: DMat3::ZERO,
    };

    /// From mass, centre of mass `c` (ground) and inertia about the centre `i_com` (ground axes).
    #[inline]
    pub fn from_com(mass: f64, c: DVec3, i_com: DMat3) -> Self {
        Self {
            mass,
            first_moment: c * mass,
            rotational: i_com + parallel_axis(c) * mass,
        }
    }

    /// `I v`: the momentum of a body moving with `v`.
    #[inline]
    pub fn apply(&self, v: &Motion) -> Force {
        Force {
            moment: self.rotational * v.angular + self.first_moment.cross(v.linear),
            force: v.linear * self.mass - self.first_moment.cross(v.angular),
        }
    }

    /// `self + other` (inertias of rigidly joined bodies add).
    #[inline]
    pub fn add(&self, other: &SpatialInertia) -> SpatialInertia {
        SpatialInertia {
            mass: self.mass + other.mass,
            first_moment: self.first_moment + other.first_moment,
            rotational: self.rotational + other.rotational,
        }
    }

    /// As a 6×6 matrix acting on `[ω, v]` and giving `[n, f]`.
    pub fn to_matrix(&self) -> nalgebra::Matrix6<f64> {
        let mut m = nalgebra::Matrix6::zeros();
        let h = self.first_moment;
        let hx = [[0.0, -h.z, h.y], [h.z, 0.0, -h.x], [-h.y, h.x, 0.0]];
        for r in 0..3 {
            for c in 0..3 {
                m[(r, c)] = self.rotational.col(c)[r];
                m[(r, c + 3)] = hx[r][c];
                m[(r + 3, c)] = -hx[r][c];
            }
            m[(r + 3, r + 3)] = self.mass;
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn momentum_matches_particle_sum() {
        // Two point masses rigidly joined: momentum from the spatial inertia equals the sum of
        // m v and r × m v of each particle.
        let (m1, p1) = (2.0, DVec3::new(0.3, -0.2, 0.5));
        let (m2, p2) = (0.7, DVec3::new(-0.4, 0.1, 0.2));
        let inertia = SpatialInertia::from_com(m1, p1, DMat3::ZERO).add(&SpatialInertia::from_com(m2, p2, DMat3::ZERO));
        let v = Motion::new(DVec3::new(0.2, -1.0, 0.4), DVec3::new(0.5, 0.3, -0.7));
        let h = inertia.apply(&v);
        let mut expected = Force::ZERO;
        for (m, p) in [(m1, p1), (m2, p2)] {
            let vp = v.at_point(p);
            expected = expected.add(&Force::at_point(p, vp * m, DVec3::ZERO));
        }
        assert!((h.moment - expected.moment).length() < 1e-14);
        assert!((h.force - expected.force).length() < 1e-14);
        // The matrix form agrees.
        let mv = inertia.to_matrix() * nalgebra::Vector6::from_row_slice(&v.to_array());
        for k in 0..6 {
            assert!((mv[k] - h.to_array()[k]).abs() < 1e-14);
        }
    }

    #[test]
    fn cross_products_are_duals() {
        // (v ×* f) · m = −f · (v ×ₘ m) for all v, m, f.
        let v = Motion::new(DVec3::new(0.1, 0.2, -0.3), DVec3::new(1.0, -0.5, 0.25));
        let m = Motion::new(DVec3::new(-0.7, 0.4, 0.9), DVec3::new(0.3, 0.8, -0.1));
        let f = Force {
            moment: DVec3::new(0.5, -0.2, 0.1),
            force: DVec3::new(-1.0, 2.0, 0.3),
        };
        let lhs = m.dot(&v.cross_force(&f));
        let rhs = -v.cross_motion(&m).dot(&f);
        assert!((lhs - rhs).abs() < 1e-14);
    }
}
