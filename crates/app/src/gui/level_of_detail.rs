//! Which capsules the viewport draws with its fine mesh and which with its coarse one, by how
//! many pixels their radius covers on screen.
//!
//! Most of the scene is muscle: 86 paths of several capsules each, a centimetre or so thick, a
//! few pixels on screen at the default zoom. On a software rasterizer each triangle costs its
//! setup and binning however few pixels it covers, so the fine mesh's 196 triangles a capsule
//! took ~10 ms of a 40 ms frame (lavapipe, 1280×800) for detail nobody could see; the coarse
//! mesh has 48. Zoomed in, the same muscles take the fine mesh again.

use glam::Vec3;

use super::scene::Instance;

/// A capsule whose radius covers fewer pixels than this is drawn with the coarse mesh.
pub const COARSE_BELOW_PX: f32 = 4.0;

/// Writes `instances` into `ordered`, those to draw finely first (in their order, then the coarse
/// ones in theirs), and returns how many are fine. `eye` is the camera position, `focal_px` the
/// pixels per unit of tangent at the view's centre (viewport height / (2 tan(fov_y / 2))).
pub fn order_by_detail(instances: &[Instance], eye: Vec3, focal_px: f32, ordered: &mut Vec<Instance>) -> usize {
    ordered.clear();
    ordered.reserve(instances.len());
    let fine = |c: &Instance| projected_radius_px(c, eye, focal_px) >= COARSE_BELOW_PX;
    ordered.extend(instances.iter().filter(|c| fine(c)));
    let count = ordered.len();
    ordered.extend(instances.iter().filter(|c| !fine(c)));
    count
}

/// The larger end radius of `capsule` in pixels, at its point nearest the eye.
pub fn projected_radius_px(capsule: &Instance, eye: Vec3, focal_px: f32) -> f32 {
    let a = Vec3::new(capsule.a[0], capsule.a[1], capsule.a[2]);
    let b = Vec3::new(capsule.b[0], capsule.b[1], capsule.b[2]);
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 {
        ((eye - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let distance = eye.distance(a + t * ab).max(1e-3);
    capsule.a[3].max(capsule.b[3]) * focal_px / distance
}

#[cfg(test)]
mod tests {
    use super::*;

    fn capsule(a: [f32; 3], b: [f32; 3], radius: f32) -> Instance {
        Instance {
            a: [a[0], a[1], a[2], radius],
            b: [b[0], b[1], b[2], radius],
            color: [0.5, 0.5, 0.5, 0.0],
        }
    }

    #[test]
    fn projected_radius_falls_with_distance_from_the_nearest_point() {
        // A segment along x at distance 2 from the eye at its middle: 1 cm covers 5 px at a
        // focal length of 1000 px, whatever the segment's length.
        let eye = Vec3::new(0.0, 0.0, 2.0);
        let long = capsule([-3.0, 0.0, 0.0], [3.0, 0.0, 0.0], 0.01);
        assert!((projected_radius_px(&long, eye, 1000.0) - 5.0).abs() < 1e-4);
        // Seen end-on, the nearer end counts: 1 m nearer, twice the pixels.
        let end_on = capsule([0.0, 0.0, 1.0], [0.0, 0.0, -5.0], 0.01);
        assert!((projected_radius_px(&end_on, eye, 1000.0) - 10.0).abs() < 1e-4);
        // A sphere (a == b) at 4 m.
        let sphere = capsule([0.0, 0.0, -2.0], [0.0, 0.0, -2.0], 0.02);
        assert!((projected_radius_px(&sphere, eye, 1000.0) - 5.0).abs() < 1e-4);
    }

    #[test]
    fn thin_and_distant_capsules_go_coarse_keeping_their_order() {
        let eye = Vec3::new(0.0, 1.0, 3.5);
        let focal = 1000.0;
        let scene = [
            capsule([0.0, 1.0, 0.0], [0.0, 0.5, 0.0], 0.04),     // a bone: 11 px
            capsule([0.1, 1.0, 0.0], [0.1, 0.5, 0.0], 0.008),    // a muscle: 2.3 px
            capsule([0.0, 1.0, 2.5], [0.0, 0.5, 2.5], 0.008),    // the same muscle 1 m from the eye
            capsule([0.0, 1.0, -30.0], [0.0, 0.5, -30.0], 0.04), // a bone far away: 1.2 px
            capsule([-0.1, 1.0, 0.0], [-0.1, 0.5, 0.0], 0.035),  // another bone: 10 px
        ];
        let mut ordered = Vec::new();
        let fine = order_by_detail(&scene, eye, focal, &mut ordered);
        assert_eq!(fine, 3);
        assert_eq!(ordered, vec![scene[0], scene[2], scene[4], scene[1], scene[3]]);
        // Every capsule is drawn exactly once, and the split is by the threshold.
        for (i, c) in ordered.iter().enumerate() {
            assert_eq!(projected_radius_px(c, eye, focal) >= COARSE_BELOW_PX, i < fine);
        }
    }
}
