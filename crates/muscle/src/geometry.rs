//! Musculotendon geometry: world positions of path points, musculotendon length l^mt(q),
//! lengthening speed, and moment arms r = −∂l^mt/∂q for every muscle and coordinate it crosses.
//!
//! Moment arms are analytic. For a path p₀…pₙ with unit segment directions uⱼ, the length
//! changes by `δl = Σⱼ gⱼ·δpⱼ` with `gⱼ = uⱼ₋₁ − uⱼ` (the unit-tension force the path exerts
//! on point j, negated). A coordinate moves the points on the bodies below its joint rigidly,
//! `∂p/∂q = v₀ + ω × p` (its twist), so `∂l/∂q = Σⱼ∈subtree (v₀·gⱼ + ω·(pⱼ × gⱼ))`, plus
//! `gⱼ·R ∂loc/∂q` for moving path points that follow the coordinate, plus the chain rule through
//! coordinate couplers. Conditional points enter only inside their ranges.

use glam::DVec3;
use sinew_core::Model;
use sinew_core::kinematics::{KinematicsData, update_kinematics};
use sinew_core::model::{PathPoint, PathPointKind};

/// The most path points a muscle may have.
pub const MAX_PATH_POINTS: usize = 64;

/// One coordinate a muscle crosses, with how it reaches the path.
#[derive(Clone, Debug)]
struct Crossing {
    /// The reported (independent) coordinate.
    coordinate: usize,
    /// Contributions: (coordinate whose twist moves the points, bit mask of the path points it
    /// moves, the coupler giving d q_source / d q_coordinate, if any).
    sources: Vec<(usize, u64, Option<usize>)>,
}

/// What is precomputed per muscle.
#[derive(Clone, Debug)]
struct MusclePlan {
    crossings: Vec<Crossing>,
    /// Indices of the moving path points.
    moving: Vec<usize>,
    /// Offset of this muscle's first moment arm in the flat moment-arm array.
    offset: usize,
}

/// Per-model precomputation for [`MuscleGeometry::update`]: which coordinates each muscle
/// crosses and which of its points each coordinate moves. Immutable after construction.
#[derive(Clone, Debug)]
pub struct GeometryPlan {
    muscles: Vec<MusclePlan>,
    n_moment_arms: usize,
    /// For each model coordinate, the muscles that cross it (ascending).
    crossing: Vec<Vec<usize>>,
}

impl GeometryPlan {
    /// Builds the plan. Fails when a muscle has more than [`MAX_PATH_POINTS`] points.
    pub fn new(model: &Model) -> Result<Self, String> {
        let mut muscles = Vec::with_capacity(model.muscles.len());
        let mut offset = 0;
        let independent = model.independent_coordinates();
        for m in &model.muscles {
            if m.path.len() > MAX_PATH_POINTS {
                return Err(format!(
                    "muscle '{}' has {} path points; at most {MAX_PATH_POINTS} are supported",
                    m.name,
                    m.path.len()
                ));
            }
            // Bit mask of the points moved by coordinate c (through its joint's subtree).
            let mask_of = |c: usize| -> u64 {
                let child = model.joints[model.coordinates[c].joint].child;
                let mut mask = 0u64;
                for (j, p) in m.path.iter().enumerate() {
                    if model.is_in_subtree(child, p.body) {
                        mask |= 1 << j;
                    }
                }
                mask
            };
            let all: u64 = if m.path.len() == 64 {
                u64::MAX
            } else {
                (1u64 << m.path.len()) - 1
            };
            let moves_points = |c: usize| {
                m.path.iter().any(|p| match &p.kind {
                    PathPointKind::Moving { components } => components.iter().flatten().any(|(ci, _)| *ci == c),
                    _ => false,
                })
            };
            let mut crossings = Vec::new();
            for &c in &independent {
                let mut sources = Vec::new();
                let own = mask_of(c);
                if (own != 0 && own != all) || moves_points(c) {
                    sources.push((c, own, None));
                }
                for (ki, k) in model.couplers.iter().enumerate() {
                    if k.independent == c {
                        let dm = mask_of(k.dependent);
                        if (dm != 0 && dm != all) || moves_points(k.dependent) {
                            sources.push((k.dependent, dm, Some(ki)));
                        }
                    }
                }
                if !sources.is_empty() {
                    crossings.push(Crossing { coordinate: c, sources });
                }
            }
            let n = crossings.len();
            let moving = (0..m.path.len())
                .filter(|&j| matches!(m.path[j].kind, PathPointKind::Moving { .. }))
                .collect();
            muscles.push(MusclePlan {
                crossings,
                moving,
                offset,
            });
            offset += n;
        }
        let mut crossing = vec![Vec::new(); model.coordinates.len()];
        for (mi, mp) in muscles.iter().enumerate() {
            for c in &mp.crossings {
                crossing[c.coordinate].push(mi);
            }
        }
        Ok(Self {
            muscles,
            n_moment_arms: offset,
            crossing,
        })
    }

    /// The coordinates muscle `m` crosses, in model order.
    pub fn crossed_coordinates(&self, m: usize) -> impl Iterator<Item = usize> + '_ {
        self.muscles[m].crossings.iter().map(|c| c.coordinate)
    }

    /// The muscles that cross coordinate `c` (ascending; empty for a dependent coordinate or one
    /// out of range): the only muscles whose lengths and moment arms change when `c` alone
    /// changes — the others' paths move rigidly.
    pub fn muscles_crossing(&self, c: usize) -> &[usize] {
        self.crossing.get(c).map_or(&[], |m| m.as_slice())
    }

    /// Number of (muscle, crossed coordinate) pairs.
    pub fn n_moment_arms(&self) -> usize {
        self.n_moment_arms
    }
}

/// Workspace and results of the geometry of every muscle at one pose.
#[derive(Clone, Debug)]
pub struct MuscleGeometry {
    /// Body poses and coordinate twists at the pose.
    pub kinematics: KinematicsData,
    /// l^mt of each muscle (m).
    pub lengths: Vec<f64>,
    /// Moment arms, flat: muscle m's crossings start at its plan offset.
    moment_arms: Vec<f64>,
    /// Scratch: path point positions in ground and whether they are active.
    points: Vec<DVec3>,
    active: Vec<bool>,
    /// Scratch: gⱼ for each point.
    tension: Vec<DVec3>,
    /// Scratch: d(location)/dq of each component of a moving point (body frame).
    moving_slope: Vec<DVec3>,
}

impl MuscleGeometry {
    /// A workspace for `model` (allocates once).
    pub fn new(model: &Model, plan: &GeometryPlan) -> Self {
        Self {
            kinematics: KinematicsData::new(model),
            lengths: vec![0.0; model.muscles.len()],
            moment_arms: vec![0.0; plan.n_moment_arms],
            points: vec![DVec3::ZERO; MAX_PATH_POINTS],
            active: vec![false; MAX_PATH_POINTS],
            tension: vec![DVec3::ZERO; MAX_PATH_POINTS],
            moving_slope: vec![DVec3::ZERO; MAX_PATH_POINTS],
        }
    }

    /// Computes every length and moment arm at coordinates `q` (one value per model
    /// coordinate). Allocates nothing.
    pub fn update(&mut self, model: &Model, plan: &GeometryPlan, q: &[f64]) {
        update_kinematics(model, &mut self.kinematics, q);
        for mi in 0..model.muscles.len() {
            self.update_muscle(model, plan, mi);
        }
    }

    /// [`Self::update`] for the listed muscles only: the others' lengths and moment arms keep
    /// their values (right when `q` differs from their pose only in coordinates they do not
    /// cross, see [`GeometryPlan::muscles_crossing`]). Indices out of range are skipped.
    pub fn update_muscles(&mut self, model: &Model, plan: &GeometryPlan, q: &[f64], muscles: &[usize]) {
        update_kinematics(model, &mut self.kinematics, q);
        for &mi in muscles {
            if mi < model.muscles.len() {
                self.update_muscle(model, plan, mi);
            }
        }
    }

    /// Length and moment arms of muscle `mi` from the kinematics in `self.kinematics`.
    fn update_muscle(&mut self, model: &Model, plan: &GeometryPlan, mi: usize) {
        let kin = &self.kinematics;
        let muscle = &model.muscles[mi];
        let n = muscle.path.len();
        // Positions and active set.
        for (j, p) in muscle.path.iter().enumerate() {
            let (local, active) = point_in_body(p, &kin.q, &mut self.moving_slope[j]);
            self.points[j] = kin.point(p.body, local);
            self.active[j] = active;
            self.tension[j] = DVec3::ZERO;
        }
        // Length and gⱼ = uⱼ₋₁ − uⱼ over the active points.
        let mut length = 0.0;
        let mut prev: Option<usize> = None;
        for j in 0..n {
            if !self.active[j] {
                continue;
            }
            if let Some(i) = prev {
                let seg = self.points[j] - self.points[i];
                let l = seg.length();
                length += l;
                if l > 0.0 {
                    let u = seg / l;
                    self.tension[j] += u;
                    self.tension[i] -= u;
                }
            }
            prev = Some(j);
        }
        self.lengths[mi] = length;
        // Moment arms.
        let mp = &plan.muscles[mi];
        for (ci, crossing) in mp.crossings.iter().enumerate() {
            let mut dl_dq = 0.0;
            for &(source, mask, coupler) in &crossing.sources {
                let (w, v0) = kin.coordinate_twist[source];
                let mut d = 0.0;
                let mut bits = mask;
                while bits != 0 {
                    let j = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    if self.active[j] {
                        let g = self.tension[j];
                        d += v0.dot(g) + w.dot(self.points[j].cross(g));
                    }
                }
                // Moving points that follow the source coordinate.
                for &j in &mp.moving {
                    let p = &muscle.path[j];
                    if let PathPointKind::Moving { components } = &p.kind {
                        let rotation = kin.body_pose[p.body].rotation;
                        for (k, comp) in components.iter().enumerate() {
                            if let Some((c, _)) = comp
                                && *c == source
                            {
                                d += self.moving_slope[j][k] * self.tension[j].dot(rotation.col(k));
                            }
                        }
                    }
                }
                let factor = match coupler {
                    None => 1.0,
                    Some(k) => {
                        let cp = &model.couplers[k];
                        cp.scale * cp.function.evaluate(kin.q[cp.independent]).1
                    }
                };
                dl_dq += factor * d;
            }
            self.moment_arms[mp.offset + ci] = -dl_dq;
        }
    }

    /// Moment arm of muscle `m` about coordinate `c` (m, or dimensionless for translations):
    /// `−∂l^mt/∂q_c`, zero when the muscle does not cross it.
    pub fn moment_arm(&self, plan: &GeometryPlan, m: usize, c: usize) -> f64 {
        let mp = &plan.muscles[m];
        mp.crossings
            .iter()
            .position(|x| x.coordinate == c)
            .map_or(0.0, |k| self.moment_arms[mp.offset + k])
    }

    /// Muscle `m`'s moment arms, one per coordinate of `plan.crossed_coordinates(m)`.
    pub fn moment_arms_of(&self, plan: &GeometryPlan, m: usize) -> &[f64] {
        let mp = &plan.muscles[m];
        &self.moment_arms[mp.offset..mp.offset + mp.crossings.len()]
    }

    /// Lengthening speed of muscle `m` for coordinate speeds `qdot` (positive = lengthening):
    /// `dl/dt = −Σ r_c q̇_c`.
    pub fn lengthening_speed(&self, plan: &GeometryPlan, m: usize, qdot: &[f64]) -> f64 {
        let mp = &plan.muscles[m];
        mp.crossings
            .iter()
            .enumerate()
            .map(|(k, x)| -self.moment_arms[mp.offset + k] * qdot[x.coordinate])
            .sum()
    }

    /// Ground positions of muscle `m`'s active path points, in path order (for drawing).
    pub fn path_points(&self, model: &Model, m: usize, out: &mut Vec<DVec3>) {
        out.clear();
        let kin = &self.kinematics;
        let mut slope = DVec3::ZERO;
        for p in &model.muscles[m].path {
            let (local, active) = point_in_body(p, &kin.q, &mut slope);
            if active {
                out.push(kin.point(p.body, local));
            }
        }
    }
}

/// A path point's location in its body frame at coordinates `q` and whether it is on the path;
/// for a moving point, `slope` receives d(location)/dq per component (zero otherwise).
#[inline]
fn point_in_body(p: &PathPoint, q: &[f64], slope: &mut DVec3) -> (DVec3, bool) {
    *slope = DVec3::ZERO;
    match &p.kind {
        PathPointKind::Fixed => (p.location, true),
        PathPointKind::Conditional { coordinate, range } => {
            let v = q[*coordinate];
            (p.location, v >= range[0] && v <= range[1])
        }
        PathPointKind::Moving { components } => {
            let mut location = p.location;
            for (k, component) in components.iter().enumerate() {
                if let Some((c, f)) = component {
                    let (v, d, _) = f.evaluate(q[*c]);
                    location[k] = v;
                    slope[k] = d;
                }
            }
            (location, true)
        }
    }
}
