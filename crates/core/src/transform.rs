//! Rigid transforms (rotation + translation) in f64, and OpenSim's frame-fixed X-Y-Z angles.

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

/// A rigid transform `X_AB`: the pose of frame B in frame A. A point `p_B` expressed in B is
/// `rotation * p_B + translation` in A.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Rotation matrix whose columns are B's axes expressed in A.
    pub rotation: DMat3,
    /// Position of B's origin expressed in A.
    pub translation: DVec3,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    /// The identity transform.
    pub const IDENTITY: Transform = Transform {
        rotation: DMat3::IDENTITY,
        translation: DVec3::ZERO,
    };

    /// A transform from its parts.
    pub fn new(rotation: DMat3, translation: DVec3) -> Self {
        Self { rotation, translation }
    }

    /// A pure translation.
    pub fn from_translation(translation: DVec3) -> Self {
        Self {
            rotation: DMat3::IDENTITY,
            translation,
        }
    }

    /// OpenSim's offset-frame convention: `orientation` holds frame-fixed (body-fixed)
    /// X-Y-Z rotation angles, so `R = Rx(a) * Ry(b) * Rz(c)`.
    pub fn from_xyz_body_fixed(orientation: DVec3, translation: DVec3) -> Self {
        Self {
            rotation: rotation_xyz_body_fixed(orientation),
            translation,
        }
    }

    /// `self * other`: if self is `X_AB` and other is `X_BC`, the result is `X_AC`.
    #[inline]
    pub fn compose(&self, other: &Transform) -> Transform {
        Transform {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The inverse transform (`X_BA` from `X_AB`).
    #[inline]
    pub fn inverse(&self) -> Transform {
        let rt = self.rotation.transpose();
        Transform {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Maps a point expressed in B to A.
    #[inline]
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    /// Maps a free vector expressed in B to A.
    #[inline]
    pub fn transform_vector(&self, v: DVec3) -> DVec3 {
        self.rotation * v
    }

    /// True when this is exactly the identity.
    pub fn is_identity(&self) -> bool {
        *self == Self::IDENTITY
    }

    /// True when both parts are finite.
    pub fn is_finite(&self) -> bool {
        self.rotation.is_finite() && self.translation.is_finite()
    }
}

/// Rotation by `angle` (rad) about the unit vector `axis` (Rodrigues).
#[inline]
pub fn rotation_about(axis: DVec3, angle: f64) -> DMat3 {
    DMat3::from_axis_angle(axis, angle)
}

/// `Rx(a) * Ry(b) * Rz(c)` for angles `(a, b, c)`.
pub fn rotation_xyz_body_fixed(angles: DVec3) -> DMat3 {
    DMat3::from_rotation_x(angles.x) * DMat3::from_rotation_y(angles.y) * DMat3::from_rotation_z(angles.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_and_inverse_round_trip() {
        let a = Transform::from_xyz_body_fixed(DVec3::new(0.3, -0.2, 1.1), DVec3::new(1.0, 2.0, -0.5));
        let b = Transform::from_xyz_body_fixed(DVec3::new(-0.7, 0.4, 0.05), DVec3::new(-0.3, 0.1, 0.9));
        let ab = a.compose(&b);
        let back = ab.compose(&b.inverse());
        assert!(
            (back.rotation - a.rotation)
                .abs()
                .to_cols_array()
                .iter()
                .cloned()
                .fold(0.0, f64::max)
                < 1e-14
        );
        assert!((back.translation - a.translation).abs().max_element() < 1e-14);
        let p = DVec3::new(0.2, -0.4, 0.6);
        let q = ab.transform_point(p);
        let direct = a.transform_point(b.transform_point(p));
        assert!((q - direct).length() < 1e-14);
    }

    #[test]
    fn body_fixed_xyz_is_successive_rotations() {
        let r = rotation_xyz_body_fixed(DVec3::new(
            std::f64::consts::FRAC_PI_2,
            std::f64::consts::FRAC_PI_2,
            0.0,
        ));
        let expected =
            DMat3::from_rotation_x(std::f64::consts::FRAC_PI_2) * DMat3::from_rotation_y(std::f64::consts::FRAC_PI_2);
        assert!((r - expected).abs().to_cols_array().iter().cloned().fold(0.0, f64::max) < 1e-15);
        // Body-fixed x then y: the body x axis is first turned to -z by Ry, then to +y by Rx.
        assert!((r * DVec3::X - DVec3::Y).length() < 1e-15);
    }
}
