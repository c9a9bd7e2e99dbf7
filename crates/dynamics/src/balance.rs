//! Balance (paper §5.2, §5.4; DESIGN §4): the ground wrench a motion requires, its zero-moment
//! point, the support polygon of the supporting soles, the balance term `s` (eq 16), and the
//! double-support split of the ground wrench between the feet.
//!
//! The floor is the plane y = 0 with y up (OpenSim's convention). The ground wrench is what
//! the floating-base joint would have to transmit: with force `f` and moment `n` about the
//! ground origin, the ZMP `p = (pₓ, 0, p_z)` is where `n = p × f + (0, n_free, 0)`, so
//! `pₓ = n_z / f_y` and `p_z = −nₓ / f_y` (derived from τ = r × f; the paper's eqs 14–15,
//! written about the centre of mass, carry sign slips — quiet standing puts this ZMP under the
//! centre of mass, which the tests check).

use glam::{DVec2, DVec3};
use sinew_core::model::Sole;

use crate::data::DynamicsData;
use crate::multibody::MultibodyModel;
use crate::rnea::ExternalForce;
use crate::spatial::Force;

/// Smallest vertical ground force (N) for which a ZMP is defined.
pub const MIN_VERTICAL_FORCE: f64 = 1e-6;

/// Which feet carry the body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Support {
    /// Flight: no foot on the ground.
    None,
    /// The left sole only.
    Left,
    /// The right sole only.
    Right,
    /// Both soles.
    Both,
}

/// The wrench (about the ground origin) the ground must supply, after an RNEA pass without
/// external forces: the total force transmitted by the joints of the root bodies.
pub fn ground_wrench(model: &MultibodyModel, data: &DynamicsData) -> Force {
    let mut w = Force::ZERO;
    for (i, b) in model.bodies.iter().enumerate() {
        if b.parent.is_none() {
            w = w.add(&data.joint_force[i]);
        }
    }
    w
}

/// The zero-moment point on the floor for a ground wrench, or `None` when the vertical force
/// does not press on the floor.
pub fn zmp(wrench: &Force) -> Option<DVec3> {
    let fy = wrench.force.y;
    if fy <= MIN_VERTICAL_FORCE {
        return None;
    }
    Some(DVec3::new(wrench.moment.z / fy, 0.0, -wrench.moment.x / fy))
}

/// Reusable workspace for the support polygon.
#[derive(Clone, Debug, Default)]
pub struct SupportPolygon {
    /// Vertices (x, z) on the floor, counter-clockwise seen from above, convex.
    pub vertices: Vec<DVec2>,
    scratch: Vec<DVec2>,
}

fn cross(o: DVec2, a: DVec2, b: DVec2) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

impl SupportPolygon {
    /// An empty polygon with room for `capacity` vertices.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            vertices: Vec::with_capacity(capacity),
            scratch: Vec::with_capacity(capacity),
        }
    }

    /// The convex hull of the floor projections (x, z) of the given soles' vertices at the
    /// current poses in `data` (Andrew's monotone chain; no allocation once warmed up).
    pub fn update(&mut self, data: &DynamicsData, soles: &[&Sole]) {
        self.scratch.clear();
        for s in soles {
            for v in &s.polygon {
                let p = data.point(s.body, *v);
                self.scratch.push(DVec2::new(p.x, p.z));
            }
        }
        self.scratch
            .sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        self.scratch.dedup();
        self.vertices.clear();
        let pts = &self.scratch;
        if pts.len() < 3 {
            self.vertices.extend_from_slice(pts);
            return;
        }
        // Lower hull then upper hull; in the (x, z) plane seen from above (+y), counter-clockwise
        // in (x, z) coordinates.
        for &p in pts.iter() {
            while self.vertices.len() >= 2
                && cross(
                    self.vertices[self.vertices.len() - 2],
                    self.vertices[self.vertices.len() - 1],
                    p,
                ) <= 0.0
            {
                self.vertices.pop();
            }
            self.vertices.push(p);
        }
        let lower = self.vertices.len() + 1;
        for &p in pts.iter().rev().skip(1) {
            while self.vertices.len() >= lower
                && cross(
                    self.vertices[self.vertices.len() - 2],
                    self.vertices[self.vertices.len() - 1],
                    p,
                ) <= 0.0
            {
                self.vertices.pop();
            }
            self.vertices.push(p);
        }
        self.vertices.pop();
    }

    /// Horizontal distance (m) from floor point `p` (x, z) to the polygon; 0 inside or on it.
    /// An empty polygon is infinitely far.
    pub fn distance(&self, p: DVec2) -> f64 {
        let v = &self.vertices;
        match v.len() {
            0 => f64::INFINITY,
            1 => (p - v[0]).length(),
            2 => segment_distance(p, v[0], v[1]),
            n => {
                let inside = (0..n).all(|i| cross(v[i], v[(i + 1) % n], p) >= 0.0);
                if inside {
                    0.0
                } else {
                    (0..n)
                        .map(|i| segment_distance(p, v[i], v[(i + 1) % n]))
                        .fold(f64::INFINITY, f64::min)
                }
            }
        }
    }

    /// Signed horizontal distance (m) from floor point `p` to the polygon's boundary: negative
    /// inside (minus the distance to the nearest edge), positive outside. Unlike
    /// [`SupportPolygon::distance`] it changes inside the polygon too, so an optimizer sees how
    /// close the ZMP is to leaving. An empty polygon is infinitely far.
    pub fn signed_distance(&self, p: DVec2) -> f64 {
        let v = &self.vertices;
        let n = v.len();
        if n < 3 {
            return self.distance(p);
        }
        let outside = self.distance(p);
        if outside > 0.0 {
            return outside;
        }
        -(0..n)
            .map(|i| segment_distance(p, v[i], v[(i + 1) % n]))
            .fold(f64::INFINITY, f64::min)
    }

    /// The polygon's centroid (area-weighted), or the mean of the vertices when degenerate.
    pub fn centroid(&self) -> DVec2 {
        let v = &self.vertices;
        let n = v.len();
        let mut area = 0.0;
        let mut c = DVec2::ZERO;
        for i in 0..n {
            let (a, b) = (v[i], v[(i + 1) % n]);
            let w = a.x * b.y - b.x * a.y;
            area += w;
            c += (a + b) * w;
        }
        if area.abs() > 1e-12 {
            c / (3.0 * area)
        } else if n > 0 {
            v.iter().copied().sum::<DVec2>() / n as f64
        } else {
            DVec2::ZERO
        }
    }
}

fn segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).length()
}

/// Where the horizontal ground force starts to count in [`balance_term`]: beyond this many
/// times the vertical force. The paper's `s` ignores friction (the feet supply any horizontal
/// force while they press on the floor); a ratio keeps that for every motion that presses
/// (walking needs under 0.5, the repaired examples under 0.5) and makes the horizontal force
/// count continuously as the vertical force vanishes, instead of at once. It is no friction
/// model: a physical friction cone (μ ≈ 1) changed the repair's path from the gait sketch, whose
/// first iterates ask for horizontal forces beyond the vertical, and its result (max K 60
/// against ≤ 1).
pub const HORIZONTAL_FORCE_RATIO: f64 = 10.0;

/// The balance term `s` of eq 16: what of the ground wrench the supporting feet cannot supply,
/// in N·m (forces count times 1 m). With support:
///
/// `s = min_{c ∈ polygon} |n_h(c)| + max(0, |f_h| − ρ·max(f_y, 0)) + max(0, −f_y)`,
///
/// with `n_h(c)` the horizontal moment about floor point c and ρ = [`HORIZONTAL_FORCE_RATIO`].
/// For `f_y > 0` the first term is the paper's `f_y · dist(ZMP, polygon)` (0 inside), since
/// `|n_h(c)| = |f_y| · |ZMP − c|`. Without support: the horizontal moment about the centre of
/// mass's floor projection plus the force magnitude — nothing of the wrench can be supplied.
///
/// Sinew's departure from eq 16 as written (`f_y · dist` alone, whatever the vertical force):
/// that has no value once the ground would have to pull (no ZMP), and the earlier choice there,
/// the unsupported formula, jumped as `f_y` crossed 0: the horizontal force, supplied free at
/// any `f_y > 0`, counted whole below it. On a captured walk the repair stopped at that jump (a
/// stance sample in free fall, s 1.7 → 64 N·m over a step of 10⁻⁶ in x). Now the horizontal
/// force's share grows continuously as `f_y` falls below `|f_h|/ρ`, and the moment term is
/// continuous through `f_y = 0`, where it is `|n_h|` from either side.
pub fn balance_term(wrench: &Force, polygon: &SupportPolygon, com: DVec3, supported: bool) -> f64 {
    let f = wrench.force;
    if !supported || polygon.vertices.is_empty() {
        let m = wrench.moment_about(DVec3::new(com.x, 0.0, com.z));
        return (m.x * m.x + m.z * m.z).sqrt() + f.length();
    }
    let fy = f.y;
    let moment = if fy.abs() > MIN_VERTICAL_FORCE {
        let n = wrench.moment;
        fy.abs() * polygon.distance(DVec2::new(n.z / fy, -n.x / fy))
    } else {
        // |n_h(c)| changes by at most |f_y| times the polygon's size between its points.
        let c = polygon.vertices[0];
        let m = wrench.moment_about(DVec3::new(c.x, 0.0, c.y));
        (m.x * m.x + m.z * m.z).sqrt()
    };
    let horizontal = (f.x * f.x + f.z * f.z).sqrt();
    moment + (horizontal - HORIZONTAL_FORCE_RATIO * fy.max(0.0)).max(0.0) + (-fy).max(0.0)
}

/// Weights of the paper's double-support rule (§5.2): each foot carries a share proportional to
/// the inverse of its horizontal distance from the centre of mass's floor projection (the
/// distance to the foot's sole centroid). A foot under the centre of mass takes everything.
pub fn inverse_distance_weights(com: DVec3, left_centroid: DVec2, right_centroid: DVec2) -> (f64, f64) {
    let c = DVec2::new(com.x, com.z);
    let (dl, dr) = ((left_centroid - c).length(), (right_centroid - c).length());
    if dl < 1e-12 {
        return (1.0, 0.0);
    }
    if dr < 1e-12 {
        return (0.0, 1.0);
    }
    let (il, ir) = (1.0 / dl, 1.0 / dr);
    (il / (il + ir), ir / (il + ir))
}

/// The ground wrench as foot loads: all of it on the single supporting foot, or split between
/// both feet by `weights` (left, right). Each share is applied to its foot body as the same
/// spatial wrench scaled (so the loads sum exactly to the required wrench).
pub fn foot_loads(
    wrench: &Force,
    left: usize,
    right: usize,
    support: Support,
    weights: (f64, f64),
    out: &mut Vec<ExternalForce>,
) {
    out.clear();
    let share = |body: usize, w: f64| ExternalForce {
        body,
        point: DVec3::ZERO,
        force: wrench.force * w,
        torque: wrench.moment * w,
    };
    match support {
        Support::None => {}
        Support::Left => out.push(share(left, 1.0)),
        Support::Right => out.push(share(right, 1.0)),
        Support::Both => {
            out.push(share(left, weights.0));
            out.push(share(right, weights.1));
        }
    }
}
