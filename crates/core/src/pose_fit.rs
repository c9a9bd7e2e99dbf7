//! Fitting the model's degrees of freedom to an imported skeleton's motion, frame by frame: a
//! bounded damped least-squares (Levenberg–Marquardt) fit of joint positions and segment
//! orientations, never a copy of Euler angles (the two skeletons' rest poses and joint axes
//! differ).
//!
//! # What is matched
//!
//! The skeleton is mapped onto the model's segments by [`crate::skeleton_map`]. Each mapped
//! segment's *landmark* is the centre of the joint that moves it (the hip for `femur_r`, the knee
//! for `tibia_r`, …); the source joint's origin is the same anatomical point. Per frame the fit
//! minimizes a sum of squared residuals, all in metres:
//!
//! - **root**: the midpoint of the two hip centres against the source's, scaled and re-oriented
//!   (below): this places the pelvis (its translation DOFs);
//! - **bones**: for the hip line (left hip to right hip), both thighs (hip to knee), shanks (knee
//!   to ankle), upper arms (shoulder to elbow) and forearms (elbow to wrist), the model's bone
//!   vector `v` against the source bone's direction `d`: `v − |v| d`, the error of the distal
//!   joint's position given the proximal one. Directions, not positions, because the two bodies'
//!   proportions differ (CMU subject 12's shank is 1.35 times its thigh, gait2392's 1.09): a
//!   model pinned to the source's joint positions would bend its knees to make up the length;
//! - **orientations**: every mapped segment's rotation against the source joint's, turned by the
//!   segment's rest offset (below), weighted by [`FitOptions::orientation_lever`] (0.1 m per rad):
//!   they give what positions cannot (the pelvis tilt, the trunk and head, the feet and hands,
//!   a limb's twist) and are otherwise outweighed by the bones.
//!
//! The per-frame **RMS error** ([`FrameFit::rms`]) is the root mean square of the root and bone
//! residual vectors (metres): how far the model's joints are from where the source's pose puts
//! them on the model's body.
//!
//! # Scale, up axis, heading and placement
//!
//! The source is first turned Y-up ([`UpAxis`], detected or given), then about the vertical so
//! that its facing in the first frame (forward = up × the left-to-right hip line) is the model's
//! +X. Positions are multiplied by the scale: given (`--scale`, or the mapping file's), else the
//! model's leg length over the source's (hip to knee to ankle; so the motion is retargeted to the
//! model's body: strides and heights scale with the legs, and the file's unit, reported by
//! [`crate::skeleton_map::measure_source`], cancels). The motion is then moved horizontally so
//! that the first frame's hip midpoint is above the model's default one (centred instead when
//! that would take the pelvis outside its translation ranges), and vertically so that the feet
//! stand on the floor (y = 0): first so that the lowest the ankles get over the clip (with the
//! model's leg lengths along the source's leg directions) is the model's standing ankle height,
//! then, after a first pass over the frames, so that a still foot stands on it: the median, over
//! the frames where a sole is still (its centre slower than 0.2 m/s horizontally), of its
//! lowest point (the model's sole polygons) is 0 (when no sole is ever still: the 25th
//! percentile of every frame's lowest sole point). Not the lowest point of all: that is usually
//! a toe dipping below the floor at toe-off (the model's foot is rigid, a real one bends at the
//! toes) or a heel at heel strike. A `native` mapping (Sinew's own export) is already in the
//! model's frame and size: nothing is turned, scaled or moved.
//!
//! # Rest offsets
//!
//! A segment's orientation is only comparable after the constant rotation between the source
//! joint's frame and the model's body frame is known. It is measured on the **rest pose**: the
//! model is fitted to the source's rest pose by positions alone (root and bones, with the source
//! turned to face +X), with the pelvis rotations and the trunk and neck DOFs held at their
//! defaults (a rest pose stands upright) and a weak pull (1e-3 m per rad) of every other DOF
//! toward its default for what positions leave open (a straight limb's twist, the ankles and
//! wrists). Each mapped segment's offset `C = (A₀ S₀)ᵀ M₀` (source rest rotation `S₀`, its
//! re-orientation `A₀`, the model segment's rotation `M₀` in the fitted rest pose) then makes the
//! frame target `A S C`.
//!
//! The limbs' offsets are then re-measured on the fitted motion (the rotation mean over the
//! frames of `(A S)ᵀ M` for the thighs, shanks, feet, upper arms, forearms and hands), and every
//! frame is fitted again from its first-pass solution: a straight limb's twist is not seen in a
//! rest pose, and a T-pose's arm twist need not be the model's, while over a motion the bent
//! joints show it. The pelvis, chest and head keep their rest offsets (a rest pose stands
//! upright). The orientation weight is lower for the limbs (thighs and shanks 0.25, feet 0.5,
//! arms and hands 0.1 of the lever): the model's legs and arms have fewer DOFs than a capture's
//! (no forearm pronation, no subtalar joint), and their positions already say most.
//!
//! # Solver
//!
//! Levenberg–Marquardt on the model's independent, unlocked coordinates with analytic
//! Jacobians (the coordinates' twists from [`crate::kinematics`], the SO(3) left-Jacobian
//! inverse for orientations), the damping `λ·diag(JᵀJ)`; bounds by projection: each trial step
//! is clamped to the coordinates' ranges, and a coordinate at a bound whose gradient points
//! outward is held for the iteration. Each frame starts from the previous frame's solution; the
//! first from the better of the rest fit and the default pose, both placed at the first root
//! target.

use glam::{DMat3, DQuat, DVec3};

use crate::kinematics::{KinematicsData, update_kinematics};
use crate::model::{AxisKind, Model, MotionType};
use crate::skeleton_animation::{SkeletonAnimation, SkeletonFrame};
use crate::skeleton_map::{SLOTS, SkeletonMapping, SourceSize, UpAxis, detect_up, measure_source};

/// The default weight of orientation residuals (m per rad).
pub const ORIENTATION_LEVER: f64 = 0.1;
/// Per slot ([`SLOTS`] order), a factor on the orientation weight.
const ORIENTATION_FACTORS: [f64; 15] = [
    1.0, 0.25, 0.25, 0.5, 0.25, 0.25, 0.5, 1.0, 1.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
];
/// The segments whose orientation offsets are re-measured on the motion (see the module doc).
const LIMB_SLOTS: [&str; 12] = [
    "femur_r",
    "tibia_r",
    "foot_r",
    "femur_l",
    "tibia_l",
    "foot_l",
    "upper_arm_r",
    "forearm_r",
    "hand_r",
    "upper_arm_l",
    "forearm_l",
    "hand_l",
];
/// Which percentile of the frames' lowest sole points is the floor when no sole is ever still.
const FLOOR_PERCENTILE: f64 = 0.25;
/// A sole whose centre moves slower than this horizontally is still (m/s).
const STILL_SPEED: f64 = 0.2;
/// The pull of the rest fit toward the default pose (m per rad or per m).
const REST_REGULARIZATION: f64 = 1e-3;
/// The bones matched by direction (parent slot, child slot); the hip line first.
const BONES: [(&str, &str); 9] = [
    ("femur_l", "femur_r"),
    ("femur_r", "tibia_r"),
    ("tibia_r", "foot_r"),
    ("femur_l", "tibia_l"),
    ("tibia_l", "foot_l"),
    ("upper_arm_r", "forearm_r"),
    ("forearm_r", "hand_r"),
    ("upper_arm_l", "forearm_l"),
    ("forearm_l", "hand_l"),
];

/// How [`fit_motion`] fits.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// The factor from the file's units to the model's metres; `None`: the mapping file's, else
    /// automatic (see the module doc).
    pub scale: Option<f64>,
    /// The source's up axis; `None`: the mapping file's, else detected.
    pub up: Option<UpAxis>,
    /// Weight of the orientation residuals (m per rad).
    pub orientation_lever: f64,
    /// Levenberg–Marquardt iterations per frame (the first frame gets four times as many).
    pub max_iterations: usize,
    /// A frame is done when no coordinate moves more than this (rad or m).
    pub step_tolerance: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            scale: None,
            up: None,
            orientation_lever: ORIENTATION_LEVER,
            max_iterations: 50,
            step_tolerance: 1e-11,
        }
    }
}

/// How well one frame was fitted.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameFit {
    /// RMS of the root and bone residual vectors (m).
    pub rms: f64,
    /// The largest of them (m).
    pub max_error: f64,
    /// RMS of the orientation errors (rad); 0 when none is matched.
    pub orientation_rms: f64,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
}

/// A fitted motion.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionFit {
    /// Frame times (s), the source's.
    pub times: Vec<f64>,
    /// Per frame, every model coordinate (model order; radians and metres; couplers applied).
    pub frames: Vec<Vec<f64>>,
    /// Per frame, the fit's errors.
    pub fits: Vec<FrameFit>,
    /// The model fitted to the source's rest pose (see the module doc).
    pub rest: Vec<f64>,
    /// How well the rest pose was fitted.
    pub rest_fit: FrameFit,
    /// The model coordinates that were fitted (independent and unlocked).
    pub dofs: Vec<usize>,
    /// The factor applied to the file's positions.
    pub scale: f64,
    /// Whether it was computed (model leg length over the source's).
    pub automatic_scale: bool,
    /// The source's up axis.
    pub up: UpAxis,
    /// Whether it was detected.
    pub detected_up: bool,
    /// The source's sizes in its units, and the unit they suggest.
    pub size: SourceSize,
    /// The turn about the vertical applied to the source (rad).
    pub heading: f64,
    /// What the user should know.
    pub notes: Vec<String>,
}

impl MotionFit {
    /// The largest per-frame RMS error (m).
    pub fn max_rms(&self) -> f64 {
        self.fits.iter().map(|f| f.rms).fold(0.0, f64::max)
    }

    /// The mean per-frame RMS error (m).
    pub fn mean_rms(&self) -> f64 {
        if self.fits.is_empty() {
            return 0.0;
        }
        self.fits.iter().map(|f| f.rms).sum::<f64>() / self.fits.len() as f64
    }
}

/// Source-to-model placement: `p_model = scale · rotation · p_source + offset`.
#[derive(Clone, Copy, Debug)]
struct Placement {
    rotation: DMat3,
    scale: f64,
    offset: DVec3,
}

impl Placement {
    fn point(&self, p: DVec3) -> DVec3 {
        self.scale * (self.rotation * p) + self.offset
    }
}

/// One frame's targets.
#[derive(Clone, Debug, Default)]
struct Targets {
    root: DVec3,
    /// Unit directions per matched bone (`None`: the source bone has no length this frame).
    bones: Vec<Option<DVec3>>,
    /// Target rotations per matched orientation (empty: none are matched).
    orientations: Vec<DMat3>,
}

/// The model side of the fit and its scratch space.
struct Fitter<'a> {
    model: &'a Model,
    data: KinematicsData,
    /// Fitted coordinates.
    dofs: Vec<usize>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Per DOF: the coordinates it moves (itself and coupled ones) with `∂q_c/∂dof` at the pose.
    moved: Vec<Vec<(usize, f64)>>,
    /// `moves[c][b]`: coordinate c moves body b.
    moves: Vec<Vec<bool>>,
    /// Per body, its landmark in the body frame.
    landmark: Vec<DVec3>,
    /// The two hips' bodies (right, left).
    hips: (usize, usize),
    /// Matched bones: parent and child body, source parent and child joint.
    bones: Vec<(usize, usize, usize, usize)>,
    /// Matched orientations: body, source joint, weight factor.
    orientations: Vec<(usize, usize, f64)>,
    orientation_lever: f64,
    /// Regularization toward a pose (rest fit only).
    regularize: Option<(Vec<f64>, f64)>,
    /// Scratch: residuals and Jacobian (row-major, `dofs.len()` columns).
    r: Vec<f64>,
    jac: Vec<f64>,
    /// Number of position residual vectors (root and bones) at the front of `r`.
    position_rows: usize,
    /// Number of orientation residual vectors after them.
    orientation_rows: usize,
}

/// `[v]×`.
fn skew(v: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, v.z, -v.y),
        DVec3::new(-v.z, 0.0, v.x),
        DVec3::new(v.y, -v.x, 0.0),
    )
}

/// The rotation vector of `m` (a rotation matrix).
fn rotation_log(m: &DMat3) -> DVec3 {
    let mut q = DQuat::from_mat3(m);
    if q.w < 0.0 {
        q = -q;
    }
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-300 {
        return DVec3::ZERO;
    }
    let angle = 2.0 * s.atan2(q.w);
    v * (angle / s)
}

/// The inverse of SO(3)'s left Jacobian at `phi`.
fn left_jacobian_inverse(phi: DVec3) -> DMat3 {
    let theta = phi.length();
    let k = skew(phi);
    let c = if theta < 1e-4 {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        let d = 2.0 * theta * theta.sin();
        if d.abs() < 1e-9 {
            1.0 / 12.0
        } else {
            1.0 / (theta * theta) - (1.0 + theta.cos()) / d
        }
    };
    DMat3::IDENTITY - 0.5 * k + c * (k * k)
}

/// Solves `a x = b` for a symmetric positive definite `a` (n × n, row-major) in place (`a`
/// becomes its factor, `b` the solution); false when `a` is not positive definite.
fn cholesky_solve(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    if !crate::dense_cholesky::factor_in_place(a, n) {
        return false;
    }
    crate::dense_cholesky::solve_in_place(a, b, n);
    true
}

impl<'a> Fitter<'a> {
    fn new(model: &'a Model, hips: (usize, usize), orientation_lever: f64) -> Self {
        let nc = model.coordinates.len();
        let nb = model.bodies.len();
        let dofs: Vec<usize> = (0..nc)
            .filter(|&c| !model.is_dependent(c) && !model.coordinates[c].locked)
            .collect();
        let lower = dofs.iter().map(|&c| model.coordinates[c].range[0]).collect();
        let upper = dofs.iter().map(|&c| model.coordinates[c].range[1]).collect();
        let moves = (0..nc)
            .map(|c| {
                let joint = model.coordinates[c].joint;
                let child = model.joints[joint].child;
                (0..nb).map(|b| model.is_in_subtree(child, b)).collect()
            })
            .collect();
        let landmark = model.joints.iter().map(|j| j.child_frame.translation).collect();
        Self {
            model,
            data: KinematicsData::new(model),
            moved: vec![Vec::new(); dofs.len()],
            dofs,
            lower,
            upper,
            moves,
            landmark,
            hips,
            bones: Vec::new(),
            orientations: Vec::new(),
            orientation_lever,
            regularize: None,
            r: Vec::new(),
            jac: Vec::new(),
            position_rows: 0,
            orientation_rows: 0,
        }
    }

    fn landmark_at(&self, b: usize) -> DVec3 {
        self.data.point(b, self.landmark[b])
    }

    /// Poses for the full coordinates `q` (couplers applied in place).
    fn pose(&mut self, q: &mut [f64]) {
        self.model.apply_couplers(q);
        update_kinematics(self.model, &mut self.data, q);
    }

    /// ∂x/∂dof for a point `x` (ground) fixed on body `b`, into `out`.
    fn point_jacobian(&self, b: usize, x: DVec3, out: &mut [DVec3]) {
        for (k, moved) in self.moved.iter().enumerate() {
            let mut d = DVec3::ZERO;
            for &(c, f) in moved {
                if self.moves[c][b] {
                    let (w, v) = self.data.coordinate_twist[c];
                    d += f * (v + w.cross(x));
                }
            }
            out[k] = d;
        }
    }

    /// Angular velocity of body `b` per dof, into `out`.
    fn angular_jacobian(&self, b: usize, out: &mut [DVec3]) {
        for (k, moved) in self.moved.iter().enumerate() {
            let mut d = DVec3::ZERO;
            for &(c, f) in moved {
                if self.moves[c][b] {
                    d += f * self.data.coordinate_twist[c].0;
                }
            }
            out[k] = d;
        }
    }

    /// Residuals (and, with `jacobian`, their Jacobian) at the full coordinates `q`; returns the
    /// sum of squares.
    fn evaluate(&mut self, q: &mut [f64], targets: &Targets, jacobian: bool) -> f64 {
        self.pose(q);
        let n = self.dofs.len();
        if jacobian {
            for (k, &c) in self.dofs.iter().enumerate() {
                let mut list = vec![(c, 1.0)];
                for coupler in &self.model.couplers {
                    if coupler.independent == c {
                        let (_, slope, _) = coupler.function.evaluate(q[c]);
                        list.push((coupler.dependent, coupler.scale * slope));
                    }
                }
                self.moved[k] = list;
            }
        }
        self.r.clear();
        self.jac.clear();
        let mut ja = vec![DVec3::ZERO; n];
        let mut jb = vec![DVec3::ZERO; n];
        let push3 = |r: &mut Vec<f64>, jac: &mut Vec<f64>, v: DVec3, rows: Option<&[DVec3]>| {
            r.extend_from_slice(&v.to_array());
            if let Some(rows) = rows {
                for axis in 0..3 {
                    jac.extend(rows.iter().map(|d| d[axis]));
                }
            }
        };
        // Root: the hip midpoint.
        let (hr, hl) = self.hips;
        let (xr, xl) = (self.landmark_at(hr), self.landmark_at(hl));
        let root = 0.5 * (xr + xl) - targets.root;
        if jacobian {
            self.point_jacobian(hr, xr, &mut ja);
            self.point_jacobian(hl, xl, &mut jb);
            for k in 0..n {
                ja[k] = 0.5 * (ja[k] + jb[k]);
            }
        }
        push3(&mut self.r, &mut self.jac, root, jacobian.then_some(&ja[..]));
        let mut position_rows = 1;
        // Bones: v − |v| d.
        for i in 0..self.bones.len() {
            let Some(d) = targets.bones.get(i).copied().flatten() else {
                continue;
            };
            let (p, c, _, _) = self.bones[i];
            let (xp, xc) = (self.landmark_at(p), self.landmark_at(c));
            let v = xc - xp;
            let len = v.length();
            let res = v - len * d;
            if jacobian {
                self.point_jacobian(c, xc, &mut ja);
                self.point_jacobian(p, xp, &mut jb);
                let u = if len > 1e-12 { v / len } else { DVec3::ZERO };
                for k in 0..n {
                    let dv = ja[k] - jb[k];
                    ja[k] = dv - u.dot(dv) * d;
                }
            }
            push3(&mut self.r, &mut self.jac, res, jacobian.then_some(&ja[..]));
            position_rows += 1;
        }
        self.position_rows = position_rows;
        // Orientations.
        for (i, target) in targets.orientations.iter().enumerate() {
            let (b, _, factor) = self.orientations[i];
            let w = self.orientation_lever * factor;
            let phi = rotation_log(&(self.data.body_pose[b].rotation * target.transpose()));
            if jacobian {
                self.angular_jacobian(b, &mut ja);
                let jl = left_jacobian_inverse(phi);
                for d in ja.iter_mut() {
                    *d = w * (jl * *d);
                }
            }
            push3(&mut self.r, &mut self.jac, w * phi, jacobian.then_some(&ja[..]));
        }
        self.orientation_rows = targets.orientations.len();
        // Regularization.
        if let Some((pose, weight)) = &self.regularize {
            for (k, &c) in self.dofs.iter().enumerate() {
                self.r.push(weight * (q[c] - pose[c]));
                if jacobian {
                    self.jac.extend((0..n).map(|j| if j == k { *weight } else { 0.0 }));
                }
            }
        }
        self.r.iter().map(|v| v * v).sum()
    }

    /// The errors of the last evaluation.
    fn errors(&self, iterations: usize) -> FrameFit {
        let pos = &self.r[..3 * self.position_rows];
        let mut sum = 0.0;
        let mut max: f64 = 0.0;
        for v in pos.chunks(3) {
            let e = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            sum += e;
            max = max.max(e.sqrt());
        }
        let orientation_rows = self.orientation_rows;
        let mut osum = 0.0;
        for (v, &(_, _, factor)) in self.r[pos.len()..pos.len() + 3 * orientation_rows]
            .chunks(3)
            .zip(&self.orientations)
        {
            let w = self.orientation_lever * factor;
            if w > 0.0 {
                osum += (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) / (w * w);
            }
        }
        FrameFit {
            rms: (sum / self.position_rows.max(1) as f64).sqrt(),
            max_error: max,
            orientation_rms: if orientation_rows > 0 {
                (osum / orientation_rows as f64).sqrt()
            } else {
                0.0
            },
            iterations,
        }
    }

    /// Bounded Levenberg–Marquardt from `q` (full coordinates, updated in place); DOFs with
    /// `free[k]` false are held.
    fn solve(
        &mut self,
        q: &mut Vec<f64>,
        targets: &Targets,
        free: &[bool],
        max_iterations: usize,
        tol: f64,
    ) -> (f64, FrameFit) {
        let n = self.dofs.len();
        for (k, &c) in self.dofs.iter().enumerate() {
            q[c] = q[c].clamp(self.lower[k], self.upper[k]);
        }
        let mut cost = self.evaluate(q, targets, true);
        let mut lambda = 1e-3;
        let mut iterations = 0;
        let mut trial = q.clone();
        let mut index = Vec::with_capacity(n);
        let mut a = Vec::with_capacity(n * n);
        let mut b = Vec::with_capacity(n);
        while iterations < max_iterations {
            iterations += 1;
            let m = self.r.len();
            let mut g = vec![0.0; n];
            let mut h = vec![0.0; n * n];
            for row in 0..m {
                let jr = &self.jac[row * n..(row + 1) * n];
                let rv = self.r[row];
                for i in 0..n {
                    let ji = jr[i];
                    if ji == 0.0 {
                        continue;
                    }
                    g[i] += ji * rv;
                    for j in i..n {
                        h[i * n + j] += ji * jr[j];
                    }
                }
            }
            index.clear();
            for (k, &c) in self.dofs.iter().enumerate() {
                let at_lower = q[c] <= self.lower[k] && g[k] > 0.0;
                let at_upper = q[c] >= self.upper[k] && g[k] < 0.0;
                if free[k] && !at_lower && !at_upper && h[k * n + k] > 0.0 {
                    index.push(k);
                }
            }
            if index.is_empty() {
                break;
            }
            let ns = index.len();
            let mut accepted = false;
            let mut step = 0.0f64;
            let mut new_cost = cost;
            while lambda < 1e12 {
                a.clear();
                a.resize(ns * ns, 0.0);
                b.clear();
                for (i, &ki) in index.iter().enumerate() {
                    b.push(-g[ki]);
                    for (j, &kj) in index.iter().enumerate() {
                        let (lo, hi) = if ki <= kj { (ki, kj) } else { (kj, ki) };
                        a[i * ns + j] = h[lo * n + hi];
                    }
                    a[i * ns + i] += lambda * h[ki * n + ki].max(1e-12);
                }
                if !cholesky_solve(&mut a, &mut b, ns) {
                    lambda *= 10.0;
                    continue;
                }
                trial.copy_from_slice(q);
                step = 0.0;
                for (i, &k) in index.iter().enumerate() {
                    let c = self.dofs[k];
                    let v = (q[c] + b[i]).clamp(self.lower[k], self.upper[k]);
                    step = step.max((v - q[c]).abs());
                    trial[c] = v;
                }
                new_cost = self.evaluate(&mut trial, targets, false);
                if new_cost.is_finite() && new_cost <= cost {
                    accepted = true;
                    break;
                }
                lambda *= 10.0;
            }
            if !accepted {
                break;
            }
            std::mem::swap(q, &mut trial);
            lambda = (lambda * 0.3).max(1e-12);
            let done = step < tol || cost - new_cost <= 1e-30;
            cost = self.evaluate(q, targets, true);
            if done {
                break;
            }
        }
        // Leave the residuals of q (the loop may end after a rejected trial).
        let cost = self.evaluate(q, targets, false);
        (cost, self.errors(iterations))
    }
}

/// The heading turn about +Y that takes the facing of `right` (a left-to-right vector, Y up) to
/// +X; 0 when it has no horizontal part.
fn heading_to_x(right: DVec3) -> f64 {
    let forward = DVec3::Y.cross(right);
    let h = DVec3::new(forward.x, 0.0, forward.z);
    if h.length() < 1e-12 {
        return 0.0;
    }
    h.z.atan2(h.x)
}

/// The rotation taking the source's up axis to +Y.
fn up_rotation(up: UpAxis) -> DMat3 {
    match up {
        UpAxis::Y => DMat3::IDENTITY,
        UpAxis::Z => DMat3::from_rotation_x(-std::f64::consts::FRAC_PI_2),
    }
}

/// The model at its default pose, as the placement needs it.
struct ModelRest {
    hip_mid: DVec3,
    /// Pelvis (root body) origin minus the hip midpoint.
    pelvis_from_hips: DVec3,
    /// Thigh and shank lengths, right then left.
    legs: [(f64, f64); 2],
    /// The lower ankle centre's height.
    ankle_height: f64,
}

/// Fits the model to every frame of `anim` mapped by `mapping` (see the module doc).
/// `progress(done, total)` is called after each frame. Errors: the model lacks a required
/// segment, the source's legs have no length, or its up axis cannot be told.
pub fn fit_motion(
    model: &Model,
    anim: &SkeletonAnimation,
    mapping: &SkeletonMapping,
    options: &FitOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<MotionFit, String> {
    let source = &anim.source;
    if anim.frames.is_empty() || anim.frames.len() != anim.times.len() {
        return Err(format!("{source}: the skeleton has no frames"));
    }
    let nj = anim.joints.len();
    if anim.rest.position.len() != nj
        || anim.rest.rotation.len() != nj
        || anim
            .frames
            .iter()
            .any(|f| f.position.len() != nj || f.rotation.len() != nj)
    {
        return Err(format!("{source}: frames do not have one pose per joint"));
    }
    if mapping.joints.iter().flatten().any(|&j| j >= nj) {
        return Err(format!(
            "{source}: the mapping names a joint the skeleton does not have"
        ));
    }
    let finite =
        |f: &SkeletonFrame| f.position.iter().all(|p| p.is_finite()) && f.rotation.iter().all(|r| r.is_finite());
    if !finite(&anim.rest) || !anim.frames.iter().all(finite) {
        return Err(format!("{source}: a joint pose is not finite"));
    }
    let mut notes = Vec::new();
    // Model bodies per slot.
    let body: Vec<Option<usize>> = SLOTS.iter().map(|s| model.body_index(s)).collect();
    let slot_body = |name: &str| SLOTS.iter().position(|s| *s == name).and_then(|i| body[i]);
    let mut leg_bodies = [(0, 0, 0); 2];
    for (i, side) in ["r", "l"].iter().enumerate() {
        let part = |segment: &str| {
            let name = format!("{segment}_{side}");
            slot_body(&name).ok_or_else(|| {
                format!("the model has no segment '{name}': skeletons are mapped onto the default model's segments")
            })
        };
        leg_bodies[i] = (part("femur")?, part("tibia")?, part("foot")?);
    }
    if slot_body("pelvis").is_none() {
        return Err("the model has no segment 'pelvis': skeletons are mapped onto the default model's segments".into());
    }
    let hips = (leg_bodies[0].0, leg_bodies[1].0);
    let (sr, sl) = (
        mapping.joint("femur_r").ok_or("the mapping has no right hip")?,
        mapping.joint("femur_l").ok_or("the mapping has no left hip")?,
    );
    let lever = if options.orientation_lever.is_finite() && options.orientation_lever >= 0.0 {
        options.orientation_lever
    } else {
        ORIENTATION_LEVER
    };
    let mut fitter = Fitter::new(model, hips, lever);
    // Bones both skeletons have, with a source length at rest.
    for (p, c) in BONES {
        let (Some(bp), Some(bc)) = (slot_body(p), slot_body(c)) else {
            continue;
        };
        let (Some(jp), Some(jc)) = (mapping.joint(p), mapping.joint(c)) else {
            continue;
        };
        if (anim.rest.position[jc] - anim.rest.position[jp]).length() <= 0.0 {
            notes.push(format!(
                "joints {} and {} coincide in the rest pose: the {p}–{c} bone is not matched",
                anim.joints[jp].name, anim.joints[jc].name
            ));
            continue;
        }
        fitter.bones.push((bp, bc, jp, jc));
    }
    let orientations: Vec<(usize, usize, f64)> = (0..SLOTS.len())
        .filter_map(|i| Some((body[i]?, mapping.joints[i]?, ORIENTATION_FACTORS[i])))
        .collect();
    let unmapped = mapping.unmapped();
    if !unmapped.is_empty() {
        notes.push(format!(
            "not mapped: {} (their degrees of freedom stay near the rest pose's)",
            unmapped.join(", ")
        ));
    }

    // The model at its default pose.
    let defaults = model.default_coordinates();
    let model_rest = {
        let mut q = defaults.clone();
        fitter.pose(&mut q);
        let hip_mid = 0.5 * (fitter.landmark_at(hips.0) + fitter.landmark_at(hips.1));
        let root = model.joints.iter().position(|j| j.parent.is_none()).unwrap_or(0);
        let leg = |(h, k, a): (usize, usize, usize)| {
            (
                (fitter.landmark_at(k) - fitter.landmark_at(h)).length(),
                (fitter.landmark_at(a) - fitter.landmark_at(k)).length(),
            )
        };
        ModelRest {
            hip_mid,
            pelvis_from_hips: fitter.data.body_pose[root].translation - hip_mid,
            legs: [leg(leg_bodies[0]), leg(leg_bodies[1])],
            ankle_height: fitter
                .landmark_at(leg_bodies[0].2)
                .y
                .min(fitter.landmark_at(leg_bodies[1].2).y),
        }
    };
    let model_leg = 0.5 * model_rest.legs.iter().map(|(t, s)| t + s).sum::<f64>();

    // Up axis, size, scale.
    let (up, detected_up) = match options.up.or(mapping.up) {
        Some(u) => (u, false),
        None if mapping.native => (UpAxis::Y, false),
        None => (detect_up(anim, mapping).map_err(|e| format!("{source}: {e}"))?, true),
    };
    let size = measure_source(anim, mapping, up).map_err(|e| format!("{source}: {e}"))?;
    let (scale, automatic_scale) = match options.scale.or(mapping.scale) {
        Some(s) if s.is_finite() && s > 0.0 => (s, false),
        Some(s) => return Err(format!("the scale {s} is not a positive number")),
        None if mapping.native => (1.0, false),
        None => (model_leg / size.leg_length, true),
    };
    let hip_height_m = size.hip_height * size.unit.metres;
    if !mapping.native && !(0.4..=1.4).contains(&hip_height_m) {
        notes.push(format!(
            "the hip height is {:.3} units, {hip_height_m:.2} m in {}: an unusual size; check --scale",
            size.hip_height, size.unit.name
        ));
    }
    let u_rot = up_rotation(up);
    let hip_line = |frame: &SkeletonFrame| u_rot * (frame.position[sr] - frame.position[sl]);

    // Rest fit (positions only), then the rest offsets.
    let rest_rotation = if mapping.native {
        DMat3::IDENTITY
    } else {
        DMat3::from_rotation_y(heading_to_x(hip_line(&anim.rest))) * u_rot
    };
    let mut rest_placement = Placement {
        rotation: rest_rotation,
        scale,
        offset: DVec3::ZERO,
    };
    if !mapping.native {
        let mid = 0.5 * (anim.rest.position[sr] + anim.rest.position[sl]);
        rest_placement.offset = model_rest.hip_mid - rest_placement.point(mid);
    }
    let rest_targets = targets_for(&fitter, &anim.rest, &rest_placement, (sr, sl), &[]);
    let rest_free: Vec<bool> = fitter
        .dofs
        .iter()
        .map(|&c| {
            let coordinate = &model.coordinates[c];
            let joint = &model.joints[coordinate.joint];
            let trunk = slot_body("chest") == Some(joint.child) || slot_body("head") == Some(joint.child);
            let pelvis_rotation = joint.parent.is_none() && coordinate.motion_type == MotionType::Rotational;
            !(trunk || pelvis_rotation)
        })
        .collect();
    let first_iterations = options.max_iterations.saturating_mul(4).max(1);
    fitter.regularize = Some((defaults.clone(), REST_REGULARIZATION));
    let mut rest = place_root(&mut fitter, &defaults, rest_targets.root);
    let (_, rest_fit) = fitter.solve(
        &mut rest,
        &rest_targets,
        &rest_free,
        first_iterations,
        options.step_tolerance,
    );
    fitter.regularize = None;
    fitter.pose(&mut rest);
    let offsets: Vec<DMat3> = orientations
        .iter()
        .map(|&(b, j, _)| {
            let source_rotation = rest_rotation * DMat3::from_quat(anim.rest.rotation[j].normalize());
            source_rotation.transpose() * fitter.data.body_pose[b].rotation
        })
        .collect();
    fitter.orientations = orientations;

    // Placement of the motion.
    let heading = if mapping.native {
        0.0
    } else {
        heading_to_x(hip_line(&anim.frames[0]))
    };
    let mut placement = Placement {
        rotation: DMat3::from_rotation_y(heading) * u_rot,
        scale,
        offset: DVec3::ZERO,
    };
    if mapping.native {
        placement.rotation = DMat3::IDENTITY;
    } else {
        placement.offset = motion_offset(model, anim, mapping, &placement, &model_rest, (sr, sl), &mut notes);
    }

    // Frames, each from the one before; then again with the limbs' offsets re-measured.
    let free = vec![true; fitter.dofs.len()];
    let total = anim.frames.len();
    let passes = if mapping.native { 1 } else { 2 };
    let mut frames: Vec<Vec<f64>> = Vec::with_capacity(total);
    let mut fits = Vec::with_capacity(total);
    let mut offsets = offsets;
    for pass in 0..passes {
        if pass == 1 {
            offsets = limb_offsets(&mut fitter, anim, &placement, &frames, &offsets);
            if let Some(h) = floor_level(&mut fitter, &anim.times, &frames) {
                placement.offset.y -= h;
            }
            fits.clear();
        }
        let mut q = rest.clone();
        for (i, frame) in anim.frames.iter().enumerate() {
            let targets = targets_for(&fitter, frame, &placement, (sr, sl), &offsets);
            if pass == 1 {
                q.clone_from(&frames[i]);
                let (_, fit) = fitter.solve(
                    &mut q,
                    &targets,
                    &free,
                    options.max_iterations.max(1),
                    options.step_tolerance,
                );
                fits.push(fit);
                frames[i].clone_from(&q);
            } else if i == 0 {
                let mut best: Option<(f64, Vec<f64>, FrameFit)> = None;
                for start in [&rest, &defaults] {
                    let mut candidate = place_root(&mut fitter, start, targets.root);
                    let (cost, fit) = fitter.solve(
                        &mut candidate,
                        &targets,
                        &free,
                        first_iterations,
                        options.step_tolerance,
                    );
                    if best.as_ref().is_none_or(|(c, _, _)| cost < *c) {
                        best = Some((cost, candidate, fit));
                    }
                }
                if let Some((_, candidate, fit)) = best {
                    q = candidate;
                    fits.push(fit);
                }
                frames.push(q.clone());
            } else {
                let (_, fit) = fitter.solve(
                    &mut q,
                    &targets,
                    &free,
                    options.max_iterations.max(1),
                    options.step_tolerance,
                );
                fits.push(fit);
                frames.push(q.clone());
            }
            progress(pass * total + i + 1, passes * total);
        }
    }
    for f in &mut frames {
        model.apply_couplers(f);
    }
    Ok(MotionFit {
        times: anim.times.clone(),
        frames,
        fits,
        rest,
        rest_fit,
        dofs: fitter.dofs.clone(),
        scale,
        automatic_scale,
        up,
        detected_up,
        size,
        heading,
        notes,
    })
}

/// The offset that places the motion (see the module doc): the first frame's hip midpoint above
/// the model's default one (or the path centred on it where the pelvis ranges need that), and
/// the lowest ankle of the clip at the model's standing ankle height.
fn motion_offset(
    model: &Model,
    anim: &SkeletonAnimation,
    mapping: &SkeletonMapping,
    placement: &Placement,
    model_rest: &ModelRest,
    (sr, sl): (usize, usize),
    notes: &mut Vec<String>,
) -> DVec3 {
    let mid = |f: &SkeletonFrame| placement.point(0.5 * (f.position[sr] + f.position[sl]));
    let first = mid(&anim.frames[0]);
    let target = model_rest.hip_mid;
    let mut offset = DVec3::new(target.x - first.x, 0.0, target.z - first.z);
    let (lo, hi) = anim
        .frames
        .iter()
        .map(mid)
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p), hi.max(p))
        });
    let root = model.joints.iter().position(|j| j.parent.is_none());
    for axis in [0, 2] {
        let range = root.and_then(|r| {
            let joint = &model.joints[r];
            let t = joint
                .axes
                .iter()
                .filter(|a| a.kind == AxisKind::Translation)
                .find(|a| (joint.parent_frame.rotation * a.axis)[axis].abs() > 0.99)?;
            Some(model.coordinates[t.coordinate?].range)
        });
        let Some([rlo, rhi]) = range else { continue };
        let shift = offset[axis] + model_rest.pelvis_from_hips[axis];
        if lo[axis] + shift < rlo || hi[axis] + shift > rhi {
            offset[axis] = target[axis] - 0.5 * (lo[axis] + hi[axis]);
            notes.push(format!(
                "the path spans {:.2} m along {}: it is centred to stay within the pelvis translation range",
                hi[axis] - lo[axis],
                ["x", "y", "z"][axis]
            ));
        }
    }
    let legs: Vec<(usize, usize, usize)> = ["r", "l"]
        .iter()
        .filter_map(|side| {
            Some((
                mapping.joint(&format!("femur_{side}"))?,
                mapping.joint(&format!("tibia_{side}"))?,
                mapping.joint(&format!("foot_{side}"))?,
            ))
        })
        .collect();
    let mut lowest = f64::INFINITY;
    for f in &anim.frames {
        let root_height = mid(f).y;
        for (&(h, k, a), &(thigh, shank)) in legs.iter().zip(&model_rest.legs) {
            let dir =
                |from: usize, to: usize| (placement.rotation * (f.position[to] - f.position[from])).normalize_or_zero();
            lowest = lowest.min(root_height + thigh * dir(h, k).y + shank * dir(k, a).y);
        }
    }
    if lowest.is_finite() {
        offset.y = model_rest.ankle_height - lowest;
    }
    offset
}

/// The limbs' orientation offsets re-measured on a fitted motion: for each limb segment (the
/// [`LIMB_SLOTS`]), the rotation mean over the frames of `(A S)ᵀ M`, the offset that best explains
/// the fitted segment rotations `M` by the source's `S`; the others are kept.
fn limb_offsets(
    fitter: &mut Fitter,
    anim: &SkeletonAnimation,
    placement: &Placement,
    frames: &[Vec<f64>],
    offsets: &[DMat3],
) -> Vec<DMat3> {
    let mut sums = vec![glam::DVec4::ZERO; offsets.len()];
    let reference: Vec<DQuat> = offsets.iter().map(|c| DQuat::from_mat3(c).normalize()).collect();
    for (f, q) in anim.frames.iter().zip(frames) {
        let mut q = q.clone();
        fitter.pose(&mut q);
        for (o, &(b, j, _)) in fitter.orientations.iter().enumerate() {
            let source = placement.rotation * DMat3::from_quat(f.rotation[j].normalize());
            let mut r = DQuat::from_mat3(&(source.transpose() * fitter.data.body_pose[b].rotation)).normalize();
            if r.dot(reference[o]) < 0.0 {
                r = -r;
            }
            sums[o] += glam::DVec4::new(r.x, r.y, r.z, r.w);
        }
    }
    fitter
        .orientations
        .iter()
        .enumerate()
        .map(|(o, &(b, _, _))| {
            let limb = LIMB_SLOTS.iter().any(|s| fitter.model.body_index(s) == Some(b));
            let v = sums[o];
            if limb && v.length() > 0.0 {
                DMat3::from_quat(DQuat::from_xyzw(v.x, v.y, v.z, v.w).normalize())
            } else {
                offsets[o]
            }
        })
        .collect()
}

/// The height of the floor the fitted `frames` (at `times`) stand on: the median lowest sole
/// point (the model's sole polygons) over the frames where that sole is still (its centre moves
/// slower than [`STILL_SPEED`] horizontally), a foot flat in mid-stance; the [`FLOOR_PERCENTILE`]
/// of every frame's lowest sole point when no sole is ever still. `None` when the model has no
/// soles.
fn floor_level(fitter: &mut Fitter, times: &[f64], frames: &[Vec<f64>]) -> Option<f64> {
    let model = fitter.model;
    let n = frames.len();
    if model.soles.is_empty() || n == 0 || times.len() != n {
        return None;
    }
    // Per frame and sole: the lowest point and the centre.
    let mut low = vec![Vec::with_capacity(model.soles.len()); n];
    let mut centre = vec![Vec::with_capacity(model.soles.len()); n];
    for (f, q) in frames.iter().enumerate() {
        let mut q = q.clone();
        fitter.pose(&mut q);
        for sole in &model.soles {
            let points: Vec<DVec3> = sole.polygon.iter().map(|v| fitter.data.point(sole.body, *v)).collect();
            low[f].push(points.iter().map(|p| p.y).fold(f64::INFINITY, f64::min));
            centre[f].push(points.iter().copied().sum::<DVec3>() / points.len().max(1) as f64);
        }
    }
    let mut still = Vec::new();
    for (f, lows) in low.iter().enumerate() {
        let (a, b) = (f.saturating_sub(1), (f + 1).min(n - 1));
        let dt = times[b] - times[a];
        for (k, &h) in lows.iter().enumerate() {
            let d = centre[b][k] - centre[a][k];
            if dt > 0.0 && d.x.hypot(d.z) / dt < STILL_SPEED && h.is_finite() {
                still.push(h);
            }
        }
    }
    let mut values = if still.is_empty() {
        low.iter()
            .map(|l| l.iter().copied().fold(f64::INFINITY, f64::min))
            .filter(|h| h.is_finite())
            .collect()
    } else {
        still.clone()
    };
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let p = if still.is_empty() { FLOOR_PERCENTILE } else { 0.5 };
    let k = ((values.len() - 1) as f64 * p).round() as usize;
    Some(values[k.min(values.len() - 1)])
}

/// `start` with the root translation moved so that the hip midpoint is at `target` (the
/// rotations unchanged).
fn place_root(fitter: &mut Fitter, start: &[f64], target: DVec3) -> Vec<f64> {
    let mut q = start.to_vec();
    let model = fitter.model;
    let Some(root) = model.joints.iter().position(|j| j.parent.is_none()) else {
        return q;
    };
    let joint = &model.joints[root];
    // The root's translation axes are fixed in its parent frame, which is fixed in ground.
    let world = joint.parent_frame.rotation;
    for _ in 0..2 {
        fitter.pose(&mut q);
        let (hr, hl) = fitter.hips;
        let shift = target - 0.5 * (fitter.landmark_at(hr) + fitter.landmark_at(hl));
        for axis in joint.axes.iter().filter(|a| a.kind == AxisKind::Translation) {
            let Some(c) = axis.coordinate else { continue };
            let (_, slope, _) = axis.function.evaluate(q[c]);
            if slope.abs() > 1e-12 {
                let range = model.coordinates[c].range;
                q[c] = (q[c] + (world * axis.axis).dot(shift) / slope).clamp(range[0], range[1]);
            }
        }
    }
    fitter.pose(&mut q);
    q
}

/// The targets of `frame` under `placement` (`offsets`: the rest offsets of the matched
/// orientations; empty for none).
fn targets_for(
    fitter: &Fitter,
    frame: &SkeletonFrame,
    placement: &Placement,
    (sr, sl): (usize, usize),
    offsets: &[DMat3],
) -> Targets {
    let root = placement.point(0.5 * (frame.position[sr] + frame.position[sl]));
    let bones = fitter
        .bones
        .iter()
        .map(|&(_, _, jp, jc)| {
            let d = placement.rotation * (frame.position[jc] - frame.position[jp]);
            let len = d.length();
            (len > 0.0 && len.is_finite()).then(|| d / len)
        })
        .collect();
    let orientations = if offsets.is_empty() {
        Vec::new()
    } else {
        fitter
            .orientations
            .iter()
            .zip(offsets)
            .map(|(&(_, j, _), c)| placement.rotation * DMat3::from_quat(frame.rotation[j].normalize()) * *c)
            .collect()
    };
    Targets {
        root,
        bones,
        orientations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_log_and_jacobian_match_finite_differences() {
        let phi = DVec3::new(0.3, -0.5, 0.9);
        let r = DMat3::from_axis_angle(phi.normalize(), phi.length());
        assert!((rotation_log(&r) - phi).length() < 1e-12);
        assert_eq!(rotation_log(&DMat3::IDENTITY), DVec3::ZERO);
        // d log(exp([w t]×) R) / dt at 0 is J_l⁻¹(φ) w.
        let w = DVec3::new(-0.2, 0.7, 0.4);
        let h = 1e-6;
        let plus = rotation_log(&(DMat3::from_axis_angle(w.normalize(), w.length() * h) * r));
        let minus = rotation_log(&(DMat3::from_axis_angle(w.normalize(), -w.length() * h) * r));
        let fd = (plus - minus) / (2.0 * h);
        assert!(
            (fd - left_jacobian_inverse(phi) * w).length() < 1e-8,
            "{fd} vs {}",
            left_jacobian_inverse(phi) * w
        );
    }

    #[test]
    fn cholesky_solves_and_refuses_indefinite() {
        let mut a = vec![4.0, 2.0, 2.0, 3.0];
        let mut b = vec![2.0, 1.0];
        assert!(cholesky_solve(&mut a, &mut b, 2));
        assert!((b[0] - 0.5).abs() < 1e-15 && b[1].abs() < 1e-15);
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        let mut b = vec![1.0, 1.0];
        assert!(!cholesky_solve(&mut a, &mut b, 2));
    }

    #[test]
    fn heading_turns_the_facing_to_x() {
        // Right along +Z faces +X already.
        assert!(heading_to_x(DVec3::Z).abs() < 1e-15);
        // Right along −X faces +Z (the CMU walk): a turn taking +Z to +X.
        let h = heading_to_x(-DVec3::X);
        let forward = DMat3::from_rotation_y(h) * DVec3::Z;
        assert!((forward - DVec3::X).length() < 1e-12, "{forward}");
    }
}
