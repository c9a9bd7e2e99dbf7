//! What is under the pointer in the viewport: a ray from the camera through the pointer against
//! the capsules the scene draws. Each capsule is treated as the tapered capsule it is drawn as,
//! with the radius taken at the segment point closest to the ray; the nearest hit along the ray
//! wins. f32, like the instances.

use glam::{DVec3, Vec3};
use sinew_core::Model;
use sinew_core::model::{Coordinate, MotionType};

use super::forces::{AT_MAX_SHARE, ForcesAt};
use super::scene::Instance;

/// What a drawn capsule shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pick {
    /// Muscle m (model order).
    Muscle(usize),
    /// The segment drawn on body b.
    Segment(usize),
    /// The joint whose child is body b.
    Joint(usize),
    /// The τ_ext arrow of model coordinate c.
    TauExt(usize),
    /// The centre of mass or its floor projection.
    CenterOfMass,
    /// The zero-moment point.
    Zmp,
    /// The support polygon.
    Support,
}

/// The nearest capsule hit by the ray from `origin` along the unit vector `direction`: its
/// index and the distance along the ray.
pub fn pick(instances: &[Instance], origin: Vec3, direction: Vec3) -> Option<(usize, f32)> {
    let mut best: Option<(usize, f32)> = None;
    for (i, inst) in instances.iter().enumerate() {
        if let Some(t) = hit(inst, origin, direction)
            && best.is_none_or(|(_, b)| t < b)
        {
            best = Some((i, t));
        }
    }
    best
}

/// Where along the ray it passes within the capsule's radius (at the closest approach), if it
/// does and in front of the origin.
fn hit(inst: &Instance, origin: Vec3, direction: Vec3) -> Option<f32> {
    let a = Vec3::new(inst.a[0], inst.a[1], inst.a[2]);
    let b = Vec3::new(inst.b[0], inst.b[1], inst.b[2]);
    let (ra, rb) = (inst.a[3], inst.b[3]);
    let u = b - a;
    let w = origin - a;
    let (uu, ud, uw, dw) = (u.dot(u), u.dot(direction), u.dot(w), direction.dot(w));
    // Closest points of the ray origin + t·direction and the segment a + s·u (s in [0, 1]).
    let denom = uu - ud * ud;
    let mut s = if uu > 1e-12 && denom > 1e-12 * uu {
        ((uw - ud * dw) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = ud * s - dw;
    if t < 0.0 {
        t = 0.0;
    }
    if uu > 1e-12 {
        s = ((w + t * direction).dot(u) / uu).clamp(0.0, 1.0);
        t = (ud * s - dw).max(0.0);
    }
    let on_ray = origin + t * direction;
    let on_axis = a + s * u;
    let r = ra + (rb - ra) * s;
    let miss = on_ray.distance(on_axis);
    (r > 0.0 && miss <= r && t.is_finite()).then(|| (t - (r * r - miss * miss).max(0.0).sqrt()).max(0.0))
}

/// The unit of a coordinate's generalized force: N along a translation, N·m otherwise.
pub fn force_unit(coordinate: &Coordinate) -> &'static str {
    if coordinate.motion_type == MotionType::Translational {
        "N"
    } else {
        "N·m"
    }
}

/// What the viewport says about a picked thing: its name and its values at the playhead (`q`:
/// every model coordinate; `forces`: the muscle forces there, when computed; `com`: the centre
/// of mass). Indices out of range (a stale pick after the model changed) say so.
pub fn describe(pick: Pick, model: &Model, q: &[f64], forces: Option<&ForcesAt>, com: DVec3) -> String {
    let coordinate_values = |joint: usize| -> String {
        model
            .coordinates
            .iter()
            .enumerate()
            .filter(|(_, c)| c.joint == joint)
            .filter_map(|(i, c)| {
                let v = *q.get(i)?;
                Some(match c.motion_type {
                    MotionType::Translational => format!("{} {v:.3} m", c.name),
                    _ => format!("{} {:.1}°", c.name, v.to_degrees()),
                })
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    match pick {
        Pick::Muscle(m) => {
            let Some(muscle) = model.muscles.get(m) else {
                return format!("muscle #{m} (not in this model)");
            };
            match forces.and_then(|f| Some((*f.force.get(m)?, *f.max.get(m)?))) {
                Some((f, max)) if max > 0.0 => format!(
                    "muscle {}: f = {f:.1} N, f^max = {max:.1} N ({:.0} % of f^max{}), F0 = {:.0} N",
                    muscle.name,
                    100.0 * f / max,
                    if f >= AT_MAX_SHARE * max { ", at f^max" } else { "" },
                    muscle.max_isometric_force
                ),
                Some((f, _)) => format!("muscle {}: f = {f:.1} N, f^max = 0 (removed or slack)", muscle.name),
                None => format!("muscle {}: forces not computed yet", muscle.name),
            }
        }
        Pick::Segment(b) => match model.bodies.get(b) {
            Some(body) => {
                let joint = model.joints.iter().position(|j| j.child == b);
                let values = joint.map(coordinate_values).unwrap_or_default();
                if values.is_empty() {
                    format!("segment {} ({:.2} kg)", body.name, body.mass)
                } else {
                    format!("segment {} ({:.2} kg): {values}", body.name, body.mass)
                }
            }
            None => format!("segment #{b} (not in this model)"),
        },
        Pick::Joint(b) => match model.joints.iter().position(|j| j.child == b) {
            Some(j) => {
                let values = coordinate_values(j);
                format!(
                    "joint {}: {}",
                    model.joints[j].name,
                    if values.is_empty() { "fixed".into() } else { values }
                )
            }
            None => format!("joint of body #{b} (not in this model)"),
        },
        Pick::TauExt(c) => match (model.coordinates.get(c), forces.and_then(|f| f.tau_ext.get(c))) {
            (Some(coordinate), Some(t)) => {
                let unit = force_unit(coordinate);
                format!(
                    "τ_ext at {}: {t:+.2} {unit} that the muscles cannot supply",
                    coordinate.name
                )
            }
            _ => format!("τ_ext of coordinate #{c}"),
        },
        Pick::CenterOfMass => format!("centre of mass ({:.3}, {:.3}, {:.3}) m", com.x, com.y, com.z),
        Pick::Zmp => match forces.and_then(|f| f.zmp) {
            Some(z) => format!("ZMP (x, z) = ({:.3}, {:.3}) m", z.x, z.z),
            None => "ZMP".into(),
        },
        Pick::Support => "support polygon: the convex hull of the supporting soles".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn capsule(a: Vec3, b: Vec3, r: f32) -> Instance {
        Instance {
            a: [a.x, a.y, a.z, r],
            b: [b.x, b.y, b.z, r],
            color: [0.0; 4],
        }
    }

    #[test]
    fn the_nearest_capsule_along_the_ray_is_picked() {
        // Two vertical capsules on the z axis, at z = 0 and z = −1; the eye at z = 5.
        let near = capsule(Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.0, 1.0, 0.0), 0.1);
        let far = capsule(Vec3::new(0.0, -1.0, -1.0), Vec3::new(0.0, 1.0, -1.0), 0.3);
        let eye = Vec3::new(0.0, 0.5, 5.0);
        let (i, t) = pick(&[far, near], eye, -Vec3::Z).expect("a hit");
        assert_eq!(i, 1, "the near capsule hides the far one");
        assert!(
            (t - 4.9).abs() < 1e-4,
            "enters the near capsule's surface at t = 4.9: {t}"
        );
        // Offset sideways by 0.2: past the near one's radius, inside the far one's.
        let (i, t) = pick(&[far, near], eye + Vec3::X * 0.2, -Vec3::Z).expect("a hit");
        assert_eq!(i, 0);
        let expected = 6.0 - (0.09f32 - 0.04).sqrt();
        assert!((t - expected).abs() < 1e-4, "{t} vs {expected}");
        // Beyond both, or looking away: nothing.
        assert!(pick(&[far, near], eye + Vec3::X * 0.4, -Vec3::Z).is_none());
        assert!(pick(&[far, near], eye, Vec3::Z).is_none());
        // Above the capsules' ends the hemispherical caps still count, then nothing.
        assert!(pick(&[near], Vec3::new(0.0, 1.05, 5.0), -Vec3::Z).is_some());
        assert!(pick(&[near], Vec3::new(0.0, 1.15, 5.0), -Vec3::Z).is_none());
    }

    #[test]
    fn a_tapered_capsule_is_picked_within_its_local_radius() {
        // A cone-like capsule along x from radius 0.2 at x = 0 to 0 at x = 1, seen from above.
        let cone = Instance {
            a: [0.0, 0.0, 0.0, 0.2],
            b: [1.0, 0.0, 0.0, 0.0],
            color: [0.0; 4],
        };
        let down = -Vec3::Y;
        assert!(
            pick(&[cone], Vec3::new(0.25, 3.0, 0.12), down).is_some(),
            "r(0.25) = 0.15"
        );
        assert!(
            pick(&[cone], Vec3::new(0.75, 3.0, 0.12), down).is_none(),
            "r(0.75) = 0.05"
        );
        // A sphere (a == b).
        let ball = capsule(Vec3::ZERO, Vec3::ZERO, 0.5);
        let (_, t) = pick(&[ball], Vec3::new(0.0, 0.0, 2.0), -Vec3::Z).expect("the sphere");
        assert!((t - 1.5).abs() < 1e-5);
    }

    #[test]
    fn a_description_names_the_thing_and_gives_its_values_at_the_playhead() {
        let state = super::super::app::AppState::kick().expect("the kick");
        let model = state.problem.body.model.clone();
        let mut q = model.default_coordinates();
        let hip = model
            .coordinates
            .iter()
            .position(|c| c.name == "hip_flexion_r")
            .expect("a right hip");
        q[hip] = 30f64.to_radians();
        let m = model
            .muscles
            .iter()
            .position(|m| m.name == "rect_fem_r")
            .expect("rect_fem_r");
        let n = model.muscles.len();
        let mut forces = ForcesAt {
            force: vec![0.0; n],
            max: vec![1.0; n],
            tau_ext: vec![0.0; model.coordinates.len()],
            ..ForcesAt::default()
        };
        forces.force[m] = 250.0;
        forces.max[m] = 1000.0;
        let text = describe(Pick::Muscle(m), &model, &q, Some(&forces), DVec3::ZERO);
        assert!(
            text.contains("rect_fem_r") && text.contains("f = 250.0 N") && text.contains("(25 % of f^max)"),
            "{text}"
        );
        assert!(!text.contains("at f^max"), "{text}");
        forces.force[m] = 990.0;
        let text = describe(Pick::Muscle(m), &model, &q, Some(&forces), DVec3::ZERO);
        assert!(text.contains("at f^max"), "{text}");
        assert!(describe(Pick::Muscle(m), &model, &q, None, DVec3::ZERO).contains("not computed"));

        let femur = model.bodies.iter().position(|b| b.name == "femur_r").expect("femur_r");
        let text = describe(Pick::Segment(femur), &model, &q, Some(&forces), DVec3::ZERO);
        assert!(
            text.contains("femur_r") && text.contains("hip_flexion_r 30.0°"),
            "{text}"
        );
        let text = describe(Pick::Joint(femur), &model, &q, Some(&forces), DVec3::ZERO);
        assert!(text.contains("hip_flexion_r 30.0°"), "{text}");

        forces.tau_ext[hip] = -12.5;
        let text = describe(Pick::TauExt(hip), &model, &q, Some(&forces), DVec3::ZERO);
        assert!(text.contains("hip_flexion_r") && text.contains("-12.50 N·m"), "{text}");

        assert!(describe(Pick::Muscle(n + 3), &model, &q, Some(&forces), DVec3::ZERO).contains("not in this model"));
        assert!(describe(Pick::Segment(usize::MAX), &model, &q, None, DVec3::ZERO).contains("not in this model"));
    }
}
