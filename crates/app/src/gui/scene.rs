//! What the viewport draws, built from the model's pose: bones as the model's own meshes where
//! it has them (the poses of their bodies; [`super::bone_meshes`]), else as capsules between
//! joint centres (thin ivory bones where muscles attach, segments of the body's volume in slate
//! elsewhere),
//! muscles as generalized cylinders along their path points (a chain of tapered capsules whose
//! radius comes from the PCSA, coloured by f/f^max on viridis, a red rim at f^max), the centre of
//! mass with its projection on the floor, the ZMP and the support polygon. Physics in f64; the
//! instances are f32.

use bytemuck::{Pod, Zeroable};
use glam::{DVec3, Vec3};
use sinew_core::Model;
use sinew_core::kinematics::center_of_mass;
use sinew_muscle::pcsa::{pcsa, rendering_radius};
use sinew_muscle::{GeometryPlan, MuscleGeometry};
use sinew_optim::feasibility::FeasibilityProblem;
use sinew_optim::motion::SplineMotion;

use super::colormap::{linear, viridis};
use super::forces::ForcesAt;
use super::picking::Pick;

/// One capsule: from `a` to `b` (xyz, m) with radius `a[3]` at `a` and `b[3]` at `b`; `color` is
/// linear RGB with `color[3]` the highlight (0: none, 1: the red rim of a muscle at f^max). A
/// sphere is a capsule with `a == b`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Instance {
    /// Start point and its radius.
    pub a: [f32; 4],
    /// End point and its radius.
    pub b: [f32; 4],
    /// Linear RGB and highlight.
    pub color: [f32; 4],
}

impl Instance {
    fn capsule(a: DVec3, ra: f64, b: DVec3, rb: f64, color: [f32; 3], highlight: f32) -> Self {
        let a = a.as_vec3();
        let b = b.as_vec3();
        Self {
            a: [a.x, a.y, a.z, ra as f32],
            b: [b.x, b.y, b.z, rb as f32],
            color: [color[0], color[1], color[2], highlight],
        }
    }

    fn finite(&self) -> bool {
        self.a.iter().chain(&self.b).chain(&self.color).all(|v| v.is_finite())
    }
}

/// A body's pose for the renderer: the rows of its 3×4 body-to-world matrix.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BonePose {
    /// Row x: the x components of the body's axes, then of its origin.
    pub x: [f32; 4],
    /// Row y.
    pub y: [f32; 4],
    /// Row z.
    pub z: [f32; 4],
}

/// What to draw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SceneOptions {
    /// Muscles.
    pub muscles: bool,
    /// Bones and segments.
    pub bones: bool,
    /// Bones from the model's meshes where it has them (else all as capsules).
    pub bone_meshes: bool,
    /// COM, ZMP and support polygon.
    pub markers: bool,
    /// τ_ext at the joints as arrows.
    pub torques: bool,
}

impl Default for SceneOptions {
    fn default() -> Self {
        Self {
            muscles: true,
            bones: true,
            bone_meshes: true,
            markers: true,
            torques: true,
        }
    }
}

/// Colours (sRGB; converted to linear when drawn).
/// Bones (capsules and meshes).
pub const BONE: [f32; 3] = [0.90, 0.87, 0.80];
const JOINT: [f32; 3] = [0.78, 0.75, 0.69];
const SEGMENT: [f32; 3] = [0.66, 0.69, 0.74];
const REMOVED_MUSCLE: [f32; 3] = [0.45, 0.45, 0.48];
const UNKNOWN_MUSCLE: [f32; 3] = [0.62, 0.42, 0.42];
const COM: [f32; 3] = [1.00, 0.55, 0.10];
const ZMP: [f32; 3] = [0.90, 0.12, 0.20];
const SUPPORT: [f32; 3] = [0.95, 0.95, 0.98];
/// τ_ext arrows.
pub const TAU_EXT: [f32; 3] = [0.80, 0.16, 0.78];

/// Length of a τ_ext arrow per N·m (or per N along a translation) (m).
pub const ARROW_METRES_PER_UNIT: f64 = 0.005;
/// τ_ext below this (N·m or N) draws no arrow.
pub const ARROW_MIN_TAU: f64 = 0.5;
/// The longest arrow (m); larger τ_ext are drawn at this length.
pub const ARROW_MAX_LENGTH: f64 = 0.6;

/// Radius of the thin bones where muscles attach (m).
const BONE_RADIUS: f64 = 0.014;
/// Density used for the volume of segments without muscles (kg/m³: water).
const DENSITY: f64 = 1000.0;
/// Height of floor markers above the floor (m), against z-fighting with the grid.
const FLOOR_LIFT: f64 = 0.002;

/// A capsule between two points fixed in bodies.
#[derive(Clone, Debug)]
struct Segment {
    /// The body it is drawn for (what picking names).
    body: usize,
    from: (usize, DVec3),
    to: (usize, DVec3),
    radius: (f64, f64),
    color: [f32; 3],
}

/// The left and right soles: body and vertices (body frame).
#[derive(Clone, Debug, Default)]
struct SoleShape {
    body: usize,
    vertices: Vec<DVec3>,
}

/// The instances of one frame, with the quantities the panels show.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Every capsule: the first [`Scene::pick_only`] are the bones of bodies drawn by their
    /// meshes, kept for picking and not drawn; the rest are drawn.
    pub instances: Vec<Instance>,
    /// How many of `instances`, from the start, are for picking only.
    pub pick_only: usize,
    /// Every body's pose (when bones are shown by meshes; else empty).
    pub bone_poses: Vec<BonePose>,
    /// What each instance shows (same length and order as `instances`).
    pub labels: Vec<Pick>,
    /// The centre of mass (m).
    pub com: DVec3,
    /// Lower corner of the drawn instances' bounding box (m).
    pub min: Vec3,
    /// Upper corner.
    pub max: Vec3,
}

/// Builds [`Scene`]s for one model (the parts that do not change with the pose are worked out
/// once).
pub struct SceneBuilder {
    segments: Vec<Segment>,
    joints: Vec<(usize, f64)>,
    soles: [SoleShape; 2],
    /// Per muscle: PCSA (m², with the strength edits), optimal fibre length (m), removed.
    muscles: Vec<(f64, f64, bool)>,
    geometry: MuscleGeometry,
    points: Vec<DVec3>,
    hull: Vec<(f64, f64)>,
    /// Per body: drawn by its meshes (see [`SceneBuilder::set_meshed_bodies`]).
    meshed: Vec<bool>,
    scene: Scene,
}

impl SceneBuilder {
    /// Works out the bones, segments and muscle radii of `problem`'s body.
    pub fn new(problem: &FeasibilityProblem) -> Self {
        let body = &problem.body;
        let model = &body.model;
        let n_bodies = model.bodies.len();
        let mut children = vec![Vec::new(); n_bodies];
        for joint in &model.joints {
            if let Some(p) = joint.parent
                && p < n_bodies
                && joint.child < n_bodies
            {
                children[p].push(joint.child);
            }
        }
        let mut has_muscles = vec![false; n_bodies];
        for m in &model.muscles {
            for p in &m.path {
                if p.body < n_bodies {
                    has_muscles[p.body] = true;
                }
            }
        }
        let soles: Vec<(usize, &sinew_core::model::Sole)> = model.soles.iter().enumerate().collect();
        let sole_of = |b: usize| soles.iter().find(|(_, s)| s.body == b).map(|(_, s)| *s);
        let mut segments = Vec::new();
        let mut joints = Vec::new();
        for b in 0..n_bodies {
            let mass = model.bodies[b].mass;
            let massless = !mass.is_finite() || mass <= 1e-6;
            let muscled = has_muscles[b];
            let kids: Vec<usize> = children[b]
                .iter()
                .copied()
                .filter(|&c| model.bodies[c].mass > 1e-6)
                .collect();
            if massless {
                // A massless body (the patella) is a small bone nodule.
                joints.push((b, 0.6 * BONE_RADIUS * 1.8));
                continue;
            }
            if model.joints.iter().any(|j| j.child == b && j.parent.is_some()) {
                joints.push((b, if muscled { 1.7 * BONE_RADIUS } else { 1.25 * BONE_RADIUS }));
            }
            if let Some(sole) = sole_of(b) {
                segments.extend(foot_segments(b, &sole.polygon, muscled));
                continue;
            }
            let mc = model.bodies[b].mass_center;
            // The child whose joint lies along the mass centre carries the segment's volume.
            let main = kids
                .iter()
                .copied()
                .map(|c| (c, child_origin(model, c)))
                .max_by(|(_, p), (_, q)| {
                    let score = |v: DVec3| v.normalize_or_zero().dot(mc.normalize_or_zero());
                    score(*p).total_cmp(&score(*q))
                })
                .filter(|_| mc.length() > 1e-4 || kids.len() == 1);
            for &c in &kids {
                let to = child_origin(model, c);
                let radius = if muscled || Some(c) != main.map(|m| m.0) {
                    if muscled { BONE_RADIUS } else { 0.6 * BONE_RADIUS }
                } else {
                    volume_radius(mass, to.length())
                };
                segments.push(Segment {
                    body: b,
                    from: (b, DVec3::ZERO),
                    to: (c, DVec3::ZERO),
                    radius: (radius, radius),
                    color: if muscled { BONE } else { SEGMENT },
                });
            }
            if kids.is_empty() {
                // A leaf (head, hand): a capsule of its volume from the joint through twice its
                // mass centre.
                let end = 2.0 * mc;
                if end.length() > 1e-4 {
                    let r = volume_radius(mass, end.length());
                    segments.push(Segment {
                        body: b,
                        from: (b, DVec3::ZERO),
                        to: (b, end),
                        radius: (0.8 * r, r),
                        color: if muscled { BONE } else { SEGMENT },
                    });
                }
            }
            if muscled && kids.len() > 1 {
                // A bony ring between the children's joints (the pelvis between the hips).
                for (i, &c) in kids.iter().enumerate() {
                    for &d in &kids[i + 1..] {
                        let (p, q) = (child_origin(model, c), child_origin(model, d));
                        if (p.y - q.y).abs() < 0.02 {
                            segments.push(Segment {
                                body: b,
                                from: (c, DVec3::ZERO),
                                to: (d, DVec3::ZERO),
                                radius: (BONE_RADIUS, BONE_RADIUS),
                                color: BONE,
                            });
                        }
                    }
                }
            }
        }
        let sole_shape = |index: usize| SoleShape {
            body: model.soles[index].body,
            vertices: model.soles[index].polygon.clone(),
        };
        let muscles = model
            .muscles
            .iter()
            .enumerate()
            .map(|(m, muscle)| {
                let factor = body.edits.factor(m);
                (
                    pcsa(muscle, factor),
                    muscle.optimal_fiber_length,
                    body.edits.is_removed(m) || !muscle.enabled,
                )
            })
            .collect();
        Self {
            segments,
            joints,
            soles: [sole_shape(body.soles.0), sole_shape(body.soles.1)],
            muscles,
            geometry: MuscleGeometry::new(model, &body.plan),
            points: Vec::with_capacity(16),
            hull: Vec::with_capacity(16),
            meshed: Vec::new(),
            scene: Scene::default(),
        }
    }

    /// Marks the bodies that the renderer draws from meshes (`meshed[b]`): with
    /// [`SceneOptions::bone_meshes`] their bone capsules are kept for picking only.
    pub fn set_meshed_bodies(&mut self, meshed: &[bool]) {
        self.meshed.clear();
        self.meshed.extend_from_slice(meshed);
    }

    /// The scene at coordinates `q` (every model coordinate), with the muscles coloured by
    /// `forces` (grey when None), the feet in `support` (left, right) supporting the body.
    pub fn build(
        &mut self,
        model: &Model,
        plan: &GeometryPlan,
        q: &[f64],
        forces: Option<&ForcesAt>,
        support: (bool, bool),
        options: SceneOptions,
    ) -> &Scene {
        self.geometry.update(model, plan, q);
        let kin = &self.geometry.kinematics;
        let scene = &mut self.scene;
        scene.instances.clear();
        scene.labels.clear();
        scene.bone_poses.clear();
        scene.com = center_of_mass(model, kin);
        let by_mesh = |b: usize| options.bones && options.bone_meshes && self.meshed.get(b).copied().unwrap_or(false);
        if options.bones && options.bone_meshes && self.meshed.iter().any(|&m| m) {
            scene.bone_poses.extend(kin.body_pose.iter().map(|x| {
                let r = x.rotation.as_mat3();
                let t = x.translation.as_vec3();
                let pose = BonePose {
                    x: [r.x_axis.x, r.y_axis.x, r.z_axis.x, t.x],
                    y: [r.x_axis.y, r.y_axis.y, r.z_axis.y, t.y],
                    z: [r.x_axis.z, r.y_axis.z, r.z_axis.z, t.z],
                };
                // A diverged pose collapses its body's meshes to nothing.
                let finite = pose.x.iter().chain(&pose.y).chain(&pose.z).all(|v| v.is_finite());
                if finite { pose } else { BonePose::default() }
            }));
        }
        // The meshed bodies' capsules first: picked, not drawn.
        let order = self
            .segments
            .iter()
            .filter(|s| by_mesh(s.body))
            .chain(self.segments.iter().filter(|s| !by_mesh(s.body)));
        let mut pick_only = 0;
        if options.bones {
            for s in order {
                pick_only += usize::from(by_mesh(s.body));
                let a = kin.point(s.from.0, s.from.1);
                let b = kin.point(s.to.0, s.to.1);
                scene
                    .instances
                    .push(Instance::capsule(a, s.radius.0, b, s.radius.1, linear(s.color), 0.0));
                scene.labels.push(Pick::Segment(s.body));
            }
            for &(b, r) in &self.joints {
                let p = kin.point(b, DVec3::ZERO);
                scene.instances.push(Instance::capsule(p, r, p, r, linear(JOINT), 0.0));
                scene.labels.push(Pick::Joint(b));
            }
        }
        if options.muscles {
            for (m, &(area, optimal, removed)) in self.muscles.iter().enumerate() {
                self.geometry.path_points(model, m, &mut self.points);
                if self.points.len() < 2 {
                    continue;
                }
                let length: f64 = self.points.windows(2).map(|w| w[0].distance(w[1])).sum();
                let (color, highlight, radius) = if removed {
                    (REMOVED_MUSCLE, 0.0, 0.003)
                } else {
                    let r = rendering_radius(area, optimal, length);
                    match forces {
                        Some(f) if m < f.share.len() => {
                            let at_max = f.at_max.get(m).copied().unwrap_or(false);
                            (viridis(f.share[m]), if at_max { 1.0 } else { 0.0 }, r)
                        }
                        _ => (UNKNOWN_MUSCLE, 0.0, r),
                    }
                };
                let color = linear(color);
                // A fusiform belly: thinnest at the ends, the mean radius the PCSA's.
                let profile = |s: f64| radius * 1.25 * (0.45 + 0.55 * (std::f64::consts::PI * s).sin());
                let mut walked = 0.0;
                for w in self.points.windows(2) {
                    let l = w[0].distance(w[1]);
                    let (s0, s1) = if length > 0.0 {
                        (walked / length, (walked + l) / length)
                    } else {
                        (0.0, 1.0)
                    };
                    walked += l;
                    scene.instances.push(Instance::capsule(
                        w[0],
                        profile(s0),
                        w[1],
                        profile(s1),
                        color,
                        highlight,
                    ));
                }
                scene.labels.resize(scene.instances.len(), Pick::Muscle(m));
            }
        }
        if options.markers {
            let com = scene.com;
            let ground = DVec3::new(com.x, FLOOR_LIFT, com.z);
            let c = linear(COM);
            scene.instances.push(Instance::capsule(com, 0.035, com, 0.035, c, 0.0));
            scene
                .instances
                .push(Instance::capsule(com, 0.004, ground, 0.004, c, 0.0));
            scene.instances.push(Instance::capsule(
                ground,
                0.03,
                ground + DVec3::new(0.0, 0.001, 0.0),
                0.03,
                c,
                0.0,
            ));
            scene.labels.resize(scene.instances.len(), Pick::CenterOfMass);
            if let Some(zmp) = forces.and_then(|f| f.zmp) {
                let z = DVec3::new(zmp.x, FLOOR_LIFT, zmp.z);
                if z.is_finite() {
                    scene.instances.push(Instance::capsule(
                        z,
                        0.028,
                        z + DVec3::new(0.0, 0.012, 0.0),
                        0.028,
                        linear(ZMP),
                        0.0,
                    ));
                    scene.labels.push(Pick::Zmp);
                }
            }
            // The support polygon: the convex hull of the supporting soles on the floor.
            self.hull.clear();
            for (on, sole) in [(support.0, &self.soles[0]), (support.1, &self.soles[1])] {
                if on {
                    for v in &sole.vertices {
                        let p = kin.point(sole.body, *v);
                        self.hull.push((p.x, p.z));
                    }
                }
            }
            convex_hull(&mut self.hull);
            let n = self.hull.len();
            if n >= 2 {
                let s = linear(SUPPORT);
                for i in 0..n {
                    let (p, q) = (self.hull[i], self.hull[(i + 1) % n]);
                    scene.instances.push(Instance::capsule(
                        DVec3::new(p.0, FLOOR_LIFT, p.1),
                        0.005,
                        DVec3::new(q.0, FLOOR_LIFT, q.1),
                        0.005,
                        s,
                        0.0,
                    ));
                }
                scene.labels.resize(scene.instances.len(), Pick::Support);
            }
        }
        if options.torques
            && let Some(tau) = forces.map(|f| &f.tau_ext)
        {
            for (c, &t) in tau.iter().enumerate().take(model.coordinates.len()) {
                if !(t.is_finite() && t.abs() >= ARROW_MIN_TAU) {
                    continue;
                }
                let Some(joint) = model.joints.get(model.coordinates[c].joint) else {
                    continue;
                };
                let (w, v) = kin.coordinate_twist[c];
                // A rotation's torque points along its axis (right-hand rule); a translation's
                // force along its direction.
                let axis = if w.length_squared() > 1e-18 { w } else { v };
                let Some(axis) = axis.try_normalize() else {
                    continue;
                };
                let at = kin.point(joint.child, joint.child_frame.translation);
                let length = (t.abs() * ARROW_METRES_PER_UNIT).min(ARROW_MAX_LENGTH);
                push_arrow(&mut scene.instances, at, axis * t.signum(), length, linear(TAU_EXT));
                scene.labels.resize(scene.instances.len(), Pick::TauExt(c));
            }
        }
        // Nothing that is not finite reaches the GPU (a diverged pose draws nothing of it).
        debug_assert_eq!(scene.instances.len(), scene.labels.len());
        let mut kept = 0;
        scene.pick_only = 0;
        for i in 0..scene.instances.len() {
            if scene.instances[i].finite() {
                scene.instances.swap(kept, i);
                scene.labels.swap(kept, i);
                kept += 1;
                scene.pick_only += usize::from(i < pick_only);
            }
        }
        scene.instances.truncate(kept);
        scene.labels.truncate(kept);
        let (mut min, mut max) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for i in &scene.instances {
            for e in [i.a, i.b] {
                let p = Vec3::new(e[0], e[1], e[2]);
                min = min.min(p - Vec3::splat(e[3]));
                max = max.max(p + Vec3::splat(e[3]));
            }
        }
        if scene.instances.is_empty() {
            (min, max) = (Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 1.8, 0.5));
        }
        scene.min = min;
        scene.max = max;
        &self.scene
    }

    /// The scene last built.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The bounding box of the whole motion (at 16 times), for framing the camera.
    pub fn motion_bounds(&mut self, problem: &FeasibilityProblem, motion: &SplineMotion) -> (Vec3, Vec3) {
        let model = &problem.body.model;
        let mut q = model.default_coordinates();
        let (mut min, mut max) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for i in 0..16 {
            let t = motion.t_f * i as f64 / 15.0;
            coordinates_at(problem, motion, t, &mut q);
            let s = self.build(
                model,
                &problem.body.plan,
                &q,
                None,
                (false, false),
                SceneOptions::default(),
            );
            min = min.min(s.min);
            max = max.max(s.max);
        }
        // The floor under the figure belongs in the picture.
        min.y = min.y.min(0.0);
        (min, max)
    }
}

/// An arrow from `from` along the unit vector `direction`, `length` long: a shaft and a tapered
/// head.
fn push_arrow(instances: &mut Vec<Instance>, from: DVec3, direction: DVec3, length: f64, color: [f32; 3]) {
    let head = (0.35 * length).min(0.045);
    let head_radius = 0.4 * head;
    let neck = from + direction * (length - head);
    instances.push(Instance::capsule(
        from,
        0.35 * head_radius,
        neck,
        0.35 * head_radius,
        color,
        0.0,
    ));
    instances.push(Instance::capsule(
        neck,
        head_radius,
        from + direction * length,
        0.0,
        color,
        0.0,
    ));
}

/// Where child `c`'s joint sits in its parent's frame at the default pose (for choosing the main
/// axis of a segment and its length).
fn child_origin(model: &Model, c: usize) -> DVec3 {
    model
        .joints
        .iter()
        .find(|j| j.child == c)
        .map_or(DVec3::ZERO, |j| j.parent_frame.translation)
}

/// The radius of a cylinder of `length` holding `mass` at [`DENSITY`], kept to a third of the
/// length (so short segments stay capsules, not balls).
fn volume_radius(mass: f64, length: f64) -> f64 {
    if !(length > 1e-4 && mass > 0.0) {
        return BONE_RADIUS;
    }
    let r = 0.75 * (mass / DENSITY / (std::f64::consts::PI * length)).sqrt();
    r.clamp(BONE_RADIUS, length / 3.0)
}

/// A foot from its sole: ankle to heel, ankle to ball, heel to ball, ball to toe, lifted a little
/// above the sole.
fn foot_segments(b: usize, polygon: &[DVec3], muscled: bool) -> Vec<Segment> {
    if polygon.len() < 3 {
        return Vec::new();
    }
    let lift = DVec3::new(0.0, 0.022, 0.0);
    let min_x = polygon.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
    let heel_points: Vec<DVec3> = polygon.iter().copied().filter(|p| p.x < min_x + 0.01).collect();
    let heel = heel_points.iter().copied().sum::<DVec3>() / heel_points.len().max(1) as f64 + lift;
    let toe = polygon
        .iter()
        .copied()
        .max_by(|p, q| p.x.total_cmp(&q.x))
        .unwrap_or(DVec3::ZERO)
        + lift;
    let ball = heel.lerp(toe, 0.72);
    let color = if muscled { BONE } else { SEGMENT };
    let r = BONE_RADIUS;
    let seg = |from: DVec3, to: DVec3, ra: f64, rb: f64| Segment {
        body: b,
        from: (b, from),
        to: (b, to),
        radius: (ra, rb),
        color,
    };
    vec![
        seg(DVec3::ZERO, heel, r, 1.2 * r),
        seg(DVec3::ZERO, ball, r, 0.9 * r),
        seg(heel, ball, 1.2 * r, 0.9 * r),
        seg(ball, toe, 0.9 * r, 0.7 * r),
    ]
}

/// Replaces `points` by their convex hull, counter-clockwise (Andrew's monotone chain).
fn convex_hull(points: &mut Vec<(f64, f64)>) {
    points.retain(|p| p.0.is_finite() && p.1.is_finite());
    points.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    points.dedup();
    if points.len() < 3 {
        return;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0);
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(2 * points.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(points.iter())
        } else {
            Box::new(points.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    *points = hull;
}

/// Every model coordinate at time `t` (s) of `motion`: the motion's DOFs from the spline, the
/// others at their defaults. `q` is resized to the model's coordinates.
pub fn coordinates_at(problem: &FeasibilityProblem, motion: &SplineMotion, t: f64, q: &mut Vec<f64>) {
    let model = &problem.body.model;
    q.clear();
    q.extend(model.default_coordinates());
    if motion.dofs != problem.dofs.len()
        || motion.control_points < 4
        || motion.control.len() != motion.dofs * motion.control_points
        || motion.t_f.is_nan()
        || motion.t_f <= 0.0
    {
        return;
    }
    let u = if t.is_finite() {
        (t / motion.t_f).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let n = motion.dofs;
    let (mut mq, mut mqd, mut mqdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    motion.evaluate(&motion.basis(), u, &mut mq, &mut mqd, &mut mqdd);
    for (d, &c) in problem.dofs.iter().enumerate() {
        if c < q.len() && mq[d].is_finite() {
            q[c] = mq[d];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_an_inner_point() {
        let mut pts = vec![
            (0.0, 0.0),
            (1.0, 0.0),
            (0.5, 0.5),
            (1.0, 1.0),
            (0.0, 1.0),
            (f64::NAN, 0.0),
        ];
        convex_hull(&mut pts);
        assert_eq!(pts.len(), 4, "{pts:?}");
        assert!(!pts.contains(&(0.5, 0.5)));
    }

    /// The instances a τ_ext vector draws at the default pose, with the arrows on or off and
    /// nothing else drawn.
    fn arrow_instances(
        builder: &mut SceneBuilder,
        problem: &FeasibilityProblem,
        tau: &[f64],
        torques: bool,
    ) -> Vec<Instance> {
        let model = &problem.body.model;
        let q = model.default_coordinates();
        let forces = ForcesAt {
            tau_ext: tau.to_vec(),
            ..ForcesAt::default()
        };
        let only = SceneOptions {
            muscles: false,
            bones: false,
            bone_meshes: false,
            markers: false,
            torques,
        };
        builder
            .build(model, &problem.body.plan, &q, Some(&forces), (true, false), only)
            .instances
            .clone()
    }

    #[test]
    fn tau_ext_arrows_point_along_the_joint_axis_with_a_length_proportional_to_the_torque() {
        let problem = super::super::app::AppState::kick().expect("the kick").problem;
        let model = &problem.body.model;
        let mut builder = SceneBuilder::new(&problem);
        let n = model.coordinates.len();
        let knee = model
            .coordinates
            .iter()
            .position(|c| c.name == "knee_angle_r")
            .expect("a right knee");
        assert!(arrow_instances(&mut builder, &problem, &vec![0.0; n], true).is_empty());
        let mut tau = vec![0.0; n];
        tau[knee] = 0.4 * ARROW_MIN_TAU;
        assert!(
            arrow_instances(&mut builder, &problem, &tau, true).is_empty(),
            "below the threshold"
        );

        // Where the knee is and which way its axis points, from the kinematics.
        let q = model.default_coordinates();
        let mut kin = sinew_core::kinematics::KinematicsData::new(model);
        sinew_core::kinematics::update_kinematics(model, &mut kin, &q);
        let joint = &model.joints[model.coordinates[knee].joint];
        let centre = kin.point(joint.child, joint.child_frame.translation);
        let axis = kin.coordinate_twist[knee].0.normalize();
        // The knee flexes about a (nearly) mediolateral axis.
        assert!(axis.z.abs() > 0.9, "knee axis {axis}");

        for t in [20.0, -20.0, 1000.0] {
            tau[knee] = t;
            let arrow = arrow_instances(&mut builder, &problem, &tau, true);
            assert_eq!(arrow.len(), 2, "a shaft and a head for τ = {t}");
            let start = DVec3::new(arrow[0].a[0] as f64, arrow[0].a[1] as f64, arrow[0].a[2] as f64);
            let tip = DVec3::new(arrow[1].b[0] as f64, arrow[1].b[1] as f64, arrow[1].b[2] as f64);
            assert!(
                start.distance(centre) < 1e-6,
                "the arrow starts at the knee: {start} vs {centre}"
            );
            let expected = (t.abs() * ARROW_METRES_PER_UNIT).min(ARROW_MAX_LENGTH);
            let d = tip - start;
            assert!(
                (d.length() - expected).abs() < 1e-5,
                "τ = {t}: length {} vs {expected}",
                d.length()
            );
            assert!(
                d.normalize().dot(axis * t.signum()) > 1.0 - 1e-6,
                "τ = {t}: along the torque"
            );
            assert_eq!(arrow[1].b[3], 0.0, "the head tapers to a point");
        }
        // Switched off, nothing.
        assert!(arrow_instances(&mut builder, &problem, &tau, false).is_empty());
    }
}
