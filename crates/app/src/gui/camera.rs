//! The viewport's orbit camera: it circles a target point (left drag), slides it in the view
//! plane (right or middle drag, or shift + left drag) and moves toward or away from it (scroll,
//! pinch). Y is up, as in the model. f32 throughout: the camera only serves the drawing.

use eframe::egui;
use glam::{Mat4, Vec3};

/// Radians of orbit per dragged point.
const ORBIT_SPEED: f32 = 0.008;
/// Pitch stays short of the poles so that "up" stays defined.
const PITCH_LIMIT: f32 = 1.45;
/// How much room framing leaves around the box (1 = touching the edges).
const FRAME_MARGIN: f32 = 1.02;
/// Distance limits (m).
const MIN_DISTANCE: f32 = 0.3;
const MAX_DISTANCE: f32 = 40.0;

/// An orbit camera (right-handed, y up).
#[derive(Clone, Debug, PartialEq)]
pub struct OrbitCamera {
    /// The point looked at (m).
    pub target: Vec3,
    /// Angle about the vertical axis (rad); 0 looks from +z toward −z.
    pub yaw: f32,
    /// Elevation (rad), positive from above.
    pub pitch: f32,
    /// Distance from the target (m).
    pub distance: f32,
    /// Vertical field of view (rad).
    pub fov_y: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: Vec3::new(0.0, 0.9, 0.0),
            yaw: 0.55,
            pitch: 0.18,
            distance: 3.5,
            fov_y: 32f32.to_radians(),
        }
    }
}

impl OrbitCamera {
    /// Keeps the direction and fits the box `[min, max]` in view, looking at its centre: the
    /// distance is the least at which every corner projects inside the frustum (with a margin).
    pub fn frame(&mut self, min: Vec3, max: Vec3, aspect: f32) {
        if !(min.is_finite() && max.is_finite()) || min.cmpgt(max).any() {
            return;
        }
        let aspect = if aspect.is_finite() && aspect > 0.1 {
            aspect
        } else {
            1.0
        };
        let center = 0.5 * (min + max);
        let toward = self.direction();
        let right = (-toward).cross(Vec3::Y).normalize_or_zero();
        let up = right.cross(-toward).normalize_or_zero();
        let tan_v = (0.5 * self.fov_y).tan() / FRAME_MARGIN;
        let tan_h = tan_v * aspect;
        let mut distance: f32 = MIN_DISTANCE;
        for corner in 0..8 {
            let p = Vec3::new(
                if corner & 1 == 0 { min.x } else { max.x },
                if corner & 2 == 0 { min.y } else { max.y },
                if corner & 4 == 0 { min.z } else { max.z },
            ) - center;
            let (x, y, z) = (p.dot(right), p.dot(up), p.dot(toward));
            distance = distance.max(z + (x.abs() / tan_h).max(y.abs() / tan_v));
        }
        self.target = center;
        self.distance = distance.clamp(MIN_DISTANCE, MAX_DISTANCE);
    }

    /// Unit vector from the target toward the eye.
    pub fn direction(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Vec3::new(sy * cp, sp, cy * cp)
    }

    /// The eye position.
    pub fn eye(&self) -> Vec3 {
        self.target + self.distance * self.direction()
    }

    /// World → view.
    pub fn view(&self) -> Mat4 {
        Mat4::look_at_rh(self.eye(), self.target, Vec3::Y)
    }

    /// View → clip (wgpu's 0..1 depth) for a viewport of aspect ratio `aspect`.
    pub fn projection(&self, aspect: f32) -> Mat4 {
        let aspect = if aspect.is_finite() && aspect > 1e-3 {
            aspect
        } else {
            1.0
        };
        let near = (self.distance * 0.02).clamp(0.01, 0.5);
        let far = self.distance * 20.0 + 20.0;
        Mat4::perspective_rh(self.fov_y, aspect, near, far)
    }

    /// World → clip.
    pub fn view_projection(&self, aspect: f32) -> Mat4 {
        self.projection(aspect) * self.view()
    }

    /// The ray through normalized device coordinates (`ndc_x`, `ndc_y`) (−1..1, y up) of a
    /// viewport of aspect ratio `aspect`: its start on the near plane and its unit direction.
    pub fn ray(&self, ndc_x: f32, ndc_y: f32, aspect: f32) -> (Vec3, Vec3) {
        let inverse = self.view_projection(aspect).inverse();
        let near = inverse.project_point3(Vec3::new(ndc_x, ndc_y, 0.0));
        let far = inverse.project_point3(Vec3::new(ndc_x, ndc_y, 1.0));
        (near, (far - near).normalize_or_zero())
    }

    /// Orbits by a pointer drag of `delta` points.
    pub fn orbit(&mut self, delta: egui::Vec2) {
        if !(delta.x.is_finite() && delta.y.is_finite()) {
            return;
        }
        self.yaw -= delta.x * ORBIT_SPEED;
        self.yaw = self.yaw.rem_euclid(std::f32::consts::TAU);
        self.pitch = (self.pitch + delta.y * ORBIT_SPEED).clamp(-PITCH_LIMIT, PITCH_LIMIT);
    }

    /// Slides the target so that the scene follows a pointer drag of `delta` points in a
    /// viewport `viewport_height` points high.
    pub fn pan(&mut self, delta: egui::Vec2, viewport_height: f32) {
        if !(delta.x.is_finite() && delta.y.is_finite()) || viewport_height <= 0.0 {
            return;
        }
        let metres_per_point = 2.0 * self.distance * (0.5 * self.fov_y).tan() / viewport_height;
        let forward = -self.direction();
        let right = forward.cross(Vec3::Y).normalize_or_zero();
        let up = right.cross(forward).normalize_or_zero();
        self.target += (-delta.x * right + delta.y * up) * metres_per_point;
    }

    /// Moves toward (factor < 1) or away from (factor > 1) the target.
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance * factor).clamp(MIN_DISTANCE, MAX_DISTANCE);
        }
    }

    /// Applies the pointer input that `response` (the viewport's) received this frame; returns
    /// whether the camera moved.
    pub fn handle_input(&mut self, ui: &egui::Ui, response: &egui::Response) -> bool {
        let before = self.clone();
        let shift = ui.input(|i| i.modifiers.shift);
        if response.dragged_by(egui::PointerButton::Primary) && !shift {
            self.orbit(response.drag_delta());
        }
        if response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle)
            || (response.dragged_by(egui::PointerButton::Primary) && shift)
        {
            self.pan(response.drag_delta(), response.rect.height());
        }
        if response.hovered() {
            let (scroll, pinch) = ui.input(|i| (i.smooth_scroll_delta.y, i.zoom_delta()));
            if scroll != 0.0 {
                self.zoom((-scroll * 0.002).exp());
            }
            if pinch != 1.0 {
                self.zoom(1.0 / pinch);
            }
        }
        *self != before
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ray_through_a_projected_point_passes_through_it() {
        let camera = OrbitCamera {
            target: Vec3::new(0.3, 1.0, -0.2),
            yaw: -0.7,
            pitch: 0.35,
            distance: 2.5,
            ..OrbitCamera::default()
        };
        let aspect = 1.6;
        let (origin, direction) = camera.ray(0.0, 0.0, aspect);
        assert!(
            direction.dot(-camera.direction()) > 1.0 - 1e-5,
            "the centre ray looks at the target"
        );
        let along = (camera.target - origin).dot(direction);
        assert!((origin + along * direction).distance(camera.target) < 1e-4);
        for p in [Vec3::new(0.5, 0.2, 0.4), Vec3::new(-0.4, 1.7, -0.6)] {
            let clip = camera.view_projection(aspect) * p.extend(1.0);
            let (x, y) = (clip.x / clip.w, clip.y / clip.w);
            let (o, d) = camera.ray(x, y, aspect);
            let t = (p - o).dot(d);
            assert!(t > 0.0, "{p} in front of the near plane");
            assert!((o + t * d).distance(p) < 1e-4, "{p}: {}", (o + t * d).distance(p));
        }
    }

    #[test]
    fn framing_keeps_the_box_in_view() {
        let (min, max) = (Vec3::new(-0.3, 0.0, -0.3), Vec3::new(0.6, 1.8, 0.4));
        let mut camera = OrbitCamera::default();
        camera.frame(min, max, 1.6);
        let vp = camera.view_projection(1.6);
        for corner in 0..8 {
            let p = Vec3::new(
                if corner & 1 == 0 { min.x } else { max.x },
                if corner & 2 == 0 { min.y } else { max.y },
                if corner & 4 == 0 { min.z } else { max.z },
            );
            let clip = vp * p.extend(1.0);
            let ndc = clip.truncate() / clip.w;
            assert!(ndc.x.abs() <= 1.0 && ndc.y.abs() <= 1.0, "corner {p} at {ndc}");
            assert!((0.0..=1.0).contains(&ndc.z), "depth {ndc}");
        }
    }

    #[test]
    fn orbit_pan_zoom_stay_finite_and_bounded() {
        let mut camera = OrbitCamera::default();
        camera.orbit(egui::vec2(1e6, 1e6));
        assert!(camera.pitch <= PITCH_LIMIT);
        camera.orbit(egui::vec2(f32::NAN, 0.0));
        camera.zoom(0.0);
        camera.zoom(1e9);
        assert_eq!(camera.distance, MAX_DISTANCE);
        let before = camera.target;
        camera.pan(egui::vec2(10.0, 0.0), 0.0);
        assert_eq!(camera.target, before);
        camera.pan(egui::vec2(10.0, -5.0), 600.0);
        assert!(camera.target.is_finite() && camera.target != before);
        assert!(camera.view_projection(1.5).is_finite());
    }
}
