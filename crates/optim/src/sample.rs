//! Per-sample physics (DESIGN §4, paper §§5, 7): from q, q̇, q̈ at one sample, the ground
//! wrench, ZMP and balance term s (eq 16), the foot loads (the double-support split of §5.2),
//! joint torques with the feet loaded, muscle force limits from Hill equilibrium (eqs 5–7),
//! the feasibility QP (eqs 26–27) and the infeasibility K = |τ_ext|² + s² (eq 28).
//!
//! Degrees of freedom fall in four kinds: the floating base (its rows vanish when the feet carry
//! the ground wrench; without support the wrench is counted in s), muscle-driven (crossed by
//! a muscle: the QP), torque-driven (a coordinate `strength`: τ_ext is the excess over it) and
//! unactuated (all of their torque is τ_ext). A supporting foot must stay where the user
//! planted it: each coordinate of each sole vertex may drift up to a tolerance
//! ([`PLANTED_TOLERANCE`], 2 mm) from its planted place, and what drifts beyond it, weighted by
//! body weight, is added to K (Sinew's choice for the planted-foot constraint, DESIGN §3):
//! K = |τ_ext|² + s² + W² Σ max(0, |δ| − tol)².
//!
//! Why a tolerance: without one (W² |δ|² added to K whole) the slip spent K's budget — at
//! ε = 1 N²·m² and W ≈ 740 N one sole vertex drifting 1 mm already costs half of it — so
//! torque and balance had to fit in what the feet left over, and a B-spline per coordinate
//! cannot hold a sole exactly still while the pelvis moves: the half gait cycle stalled at
//! max K ≈ 16, all of it slip (≈ 3 mm at the worst coordinate, no torque beyond the muscles),
//! and the optimized kick reached 1.01 m. With 2 mm per coordinate the gait repaired to max K
//! 0.79 and the kick reached 1.36 m (with the step QP of then; the README has today's
//! figures). 2 mm is about a hundredth of a sole's length: foot skate too small to see.

use glam::DVec3;
use sinew_core::Model;
use sinew_dynamics::balance::{SupportPolygon, balance_term, foot_loads, ground_wrench, inverse_distance_weights, zmp};
use sinew_dynamics::center_of_mass::center_of_mass;
use sinew_dynamics::{DynamicsData, ExternalForce, MultibodyModel, rnea_incremental, rnea_with_external};
use sinew_muscle::edits::MuscleEdits;
use sinew_muscle::limits::{ForceLimits, HillModel};
use sinew_muscle::{GeometryPlan, MuscleGeometry};

use crate::contact::Stance;
use crate::force_sharing::{CrossingPattern, Feasibility};

/// Weight of the effort term that makes the QP's forces unique.
pub const EFFORT_WEIGHT: f64 = 1e-6;

/// Default planted-foot tolerance (m): how far each coordinate of a planted sole vertex may
/// drift before the drift counts in K (see the module's documentation).
pub const PLANTED_TOLERANCE: f64 = 2e-3;

/// Everything about the body that the samples share (immutable).
#[derive(Clone)]
pub struct BodySetup {
    /// The musculoskeletal model.
    pub model: Model,
    /// Its rigid-body tree.
    pub tree: MultibodyModel,
    /// Its muscle geometry plan.
    pub plan: GeometryPlan,
    /// Its Hill muscles.
    pub hill: HillModel,
    /// Strength edits (scaled or removed muscles).
    pub edits: MuscleEdits,
    /// Fatigue factor f^N per muscle (eq 21, multiplies f^ce; 1 = fresh), copied into the force
    /// limits of every sample.
    pub fatigue: Vec<f64>,
    /// Model coordinates of the floating base (the root joint).
    pub root_dofs: Vec<usize>,
    /// Model coordinates crossed by muscles (the QP's rows), in model order.
    pub muscle_dofs: Vec<usize>,
    /// Model coordinates driven by ideal torques, with their strength.
    pub torque_dofs: Vec<(usize, f64)>,
    /// Model coordinates with no actuator at all.
    pub unactuated_dofs: Vec<usize>,
    /// The QP's crossing pattern (rows = `muscle_dofs`).
    pub pattern: CrossingPattern,
    /// Index into `model.soles` of the left and right soles.
    pub soles: (usize, usize),
    /// Body weight m·g (N).
    pub weight: f64,
    /// How far (m) each coordinate of a planted sole vertex may drift from its planted place
    /// before the drift counts in K ([`PLANTED_TOLERANCE`] unless changed).
    pub planted_tolerance: f64,
}

impl BodySetup {
    /// Sets up `model` with `edits`. Needs a left and a right sole (bodies named `*_l`/`*_r`).
    pub fn new(model: Model, edits: MuscleEdits) -> Result<Self, String> {
        let tree = MultibodyModel::from_model(&model).map_err(|e| e.to_string())?;
        let plan = GeometryPlan::new(&model)?;
        let hill = HillModel::new(&model).map_err(|e| e.to_string())?;
        let root_joints: Vec<usize> = (0..model.joints.len())
            .filter(|&j| model.joints[j].parent.is_none())
            .collect();
        let n = model.coordinates.len();
        let root_dofs: Vec<usize> = (0..n)
            .filter(|&c| root_joints.contains(&model.coordinates[c].joint))
            .collect();
        let mut crossed = vec![Vec::new(); n];
        for m in 0..model.muscles.len() {
            for c in plan.crossed_coordinates(m) {
                crossed[c].push(m);
            }
        }
        let mut muscle_dofs = Vec::new();
        let mut torque_dofs = Vec::new();
        let mut unactuated_dofs = Vec::new();
        for (c, muscles) in crossed.iter().enumerate() {
            if root_dofs.contains(&c) || model.is_dependent(c) {
                continue;
            }
            if !muscles.is_empty() {
                muscle_dofs.push(c);
            } else if let Some(s) = model.coordinates[c].strength {
                torque_dofs.push((c, s));
            } else {
                unactuated_dofs.push(c);
            }
        }
        let pattern = CrossingPattern {
            n_muscles: model.muscles.len(),
            muscles_of_dof: muscle_dofs.iter().map(|&c| crossed[c].clone()).collect(),
        };
        let sole_of = |suffix: &str| {
            model
                .soles
                .iter()
                .position(|s| model.bodies[s.body].name.ends_with(suffix))
        };
        let soles = match (sole_of("_l"), sole_of("_r")) {
            (Some(l), Some(r)) => (l, r),
            _ => return Err("the model needs a left and a right sole (bodies ending in _l and _r)".into()),
        };
        let weight = tree.total_mass() * model.gravity.length();
        Ok(Self {
            fatigue: vec![1.0; model.muscles.len()],
            model,
            tree,
            plan,
            hill,
            edits,
            root_dofs,
            muscle_dofs,
            torque_dofs,
            unactuated_dofs,
            pattern,
            soles,
            weight,
            planted_tolerance: PLANTED_TOLERANCE,
        })
    }
}

/// Where the feet were planted: ground positions of each sole's vertices (on the floor).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlantedFeet {
    /// Left sole vertices.
    pub left: Vec<DVec3>,
    /// Right sole vertices.
    pub right: Vec<DVec3>,
}

/// The outcome of one sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SampleResult {
    /// K = |τ_ext|² + s² + planted-foot term (N²·m²).
    pub k: f64,
    /// |τ_ext|² over muscle-, torque-driven and unactuated DOFs.
    pub tau_ext_squared: f64,
    /// The balance term s (N·m).
    pub balance: f64,
    /// The planted-foot term (N²·m²).
    pub planted: f64,
    /// The ZMP, if the ground is pressed.
    pub zmp: Option<DVec3>,
    /// Signed distance of the ZMP from the support polygon's boundary (m, negative inside).
    pub zmp_distance: f64,
    /// The centre of mass.
    pub com: DVec3,
}

/// The parts of a sample computed before the QP (cheap: dynamics, geometry, force limits).
#[derive(Clone, Debug, Default)]
pub struct SampleTerms {
    /// Torques of the muscle-driven DOFs (QP rows).
    pub tau_rows: Vec<f64>,
    /// Moment arms per QP row, in the pattern's muscle order.
    pub arms: Vec<Vec<f64>>,
    /// Everything of K that is not the QP: torque-driven excess², unactuated τ², s², planted.
    pub other: f64,
    /// τ_ext² of the torque-driven and unactuated DOFs.
    pub torque_driven_squared: f64,
    /// s.
    pub balance: f64,
    /// The planted-foot term.
    pub planted: f64,
    /// ZMP.
    pub zmp: Option<DVec3>,
    /// Signed distance (m) of the ZMP from the support polygon's boundary (negative inside);
    /// [`NO_ZMP_DISTANCE`] without support or without a ZMP.
    pub zmp_distance: f64,
    /// Centre of mass.
    pub com: DVec3,
    /// Planted-foot residuals: for each supporting foot (left then right), each sole vertex's
    /// displacement from where it was planted, x y z (m); zero for a foot in the air. Fixed
    /// length: 3 × (left vertices + right vertices).
    pub planted_residual: Vec<f64>,
}

/// The ZMP distance reported when there is no support or no ZMP.
pub const NO_ZMP_DISTANCE: f64 = 1.0;

/// Reusable per-thread scratch for samples.
pub struct SampleWorkspace {
    /// Rigid-body workspace.
    pub dynamics: DynamicsData,
    /// Muscle geometry at the sample.
    pub geometry: MuscleGeometry,
    /// Force limits and the forward-repeated fibre lengths.
    pub limits: ForceLimits,
    /// The feasibility QP.
    pub qp: Feasibility,
    /// The pre-QP terms.
    pub terms: SampleTerms,
    /// Solved muscle forces (N).
    pub forces: Vec<f64>,
    /// τ_ext per model coordinate (zero for the floating base).
    pub tau_ext: Vec<f64>,
    /// The generalized forces with the feet loaded.
    pub tau: Vec<f64>,
    /// F0 per muscle.
    pub f0: Vec<f64>,
    polygon: SupportPolygon,
    foot: SupportPolygon,
    loads: Vec<ExternalForce>,
    pose: PoseParts,
    /// Extra workspaces for the other threads of the parallel gradients.
    pub(crate) helpers: Vec<SampleWorkspace>,
    /// Perturbed copies of q, q̇, q̈ for the gradients (reused, never reallocated).
    pub(crate) perturbed: [Vec<f64>; 3],
    /// The face-cut gradients' scratch (reused): Rᵀn per muscle; per cut, its value at the base
    /// sample and its q̇ derivative.
    pub(crate) cut_buffers: [Vec<f64>; 4],
}

impl SampleWorkspace {
    /// A workspace for `setup`.
    pub fn new(setup: &BodySetup) -> Self {
        let f0 = setup.model.muscles.iter().map(|m| m.max_isometric_force).collect();
        Self {
            dynamics: DynamicsData::new(&setup.tree),
            geometry: MuscleGeometry::new(&setup.model, &setup.plan),
            limits: ForceLimits::new(&setup.hill),
            qp: Feasibility::new(setup.pattern.clone(), EFFORT_WEIGHT),
            terms: SampleTerms {
                tau_rows: vec![0.0; setup.muscle_dofs.len()],
                arms: setup
                    .pattern
                    .muscles_of_dof
                    .iter()
                    .map(|ms| vec![0.0; ms.len()])
                    .collect(),
                ..Default::default()
            },
            forces: vec![0.0; setup.model.muscles.len()],
            tau_ext: vec![0.0; setup.model.coordinates.len()],
            tau: vec![0.0; setup.model.coordinates.len()],
            f0,
            polygon: SupportPolygon::with_capacity(16),
            foot: SupportPolygon::with_capacity(8),
            loads: Vec::with_capacity(2),
            pose: PoseParts::default(),
            helpers: Vec::new(),
            perturbed: std::array::from_fn(|_| vec![0.0; setup.model.coordinates.len()]),
            cut_buffers: [vec![0.0; setup.model.muscles.len()], Vec::new(), Vec::new(), Vec::new()],
        }
    }
}

/// The parts of a sample's dynamics that depend on q alone (kept in the workspace so that the
/// gradients' q̇ and q̈ directions can skip them).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PoseParts {
    com: DVec3,
    n_support: usize,
    weights: (f64, f64),
    planted_term: f64,
}

/// The dynamics part of a sample: ground wrench, s, planted feet, foot loads, the torques with
/// the feet loaded, and the torque-driven/unactuated terms.
#[allow(clippy::too_many_arguments)]
pub fn prepare_dynamics(
    setup: &BodySetup,
    ws: &mut SampleWorkspace,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    stance: Stance,
    planted: &PlantedFeet,
) {
    let model = &setup.model;
    let tree = &setup.tree;
    rnea_incremental(tree, &mut ws.dynamics, q, qd, qdd, &[]);
    let com = center_of_mass(tree, &ws.dynamics);
    let (left, right) = (&model.soles[setup.soles.0], &model.soles[setup.soles.1]);
    let mut supporting: [&sinew_core::model::Sole; 2] = [left, right];
    let n_support = match (stance.left(), stance.right()) {
        (true, true) => 2,
        (true, false) => 1,
        (false, true) => {
            supporting[0] = right;
            1
        }
        (false, false) => 0,
    };
    ws.polygon.update(&ws.dynamics, &supporting[..n_support]);
    let mut planted_error = 0.0;
    let n_residual = 3 * (left.polygon.len() + right.polygon.len());
    ws.terms.planted_residual.resize(n_residual, 0.0);
    ws.terms.planted_residual.fill(0.0);
    let mut slot = 0;
    for (on, sole, reference) in [
        (stance.left(), left, &planted.left),
        (stance.right(), right, &planted.right),
    ] {
        for (k, v) in sole.polygon.iter().enumerate() {
            if on && let Some(r) = reference.get(k) {
                let delta = (ws.dynamics.point(sole.body, *v) - *r).to_array();
                let beyond = |c: f64| (c.abs() - setup.planted_tolerance).max(0.0);
                planted_error += delta.iter().map(|&c| beyond(c).powi(2)).sum::<f64>();
                ws.terms.planted_residual[slot..slot + 3].copy_from_slice(&delta);
            }
            slot += 3;
        }
    }
    let weights = if stance == Stance::Both {
        ws.foot.update(&ws.dynamics, &[left]);
        let lc = ws.foot.centroid();
        ws.foot.update(&ws.dynamics, &[right]);
        let rc = ws.foot.centroid();
        inverse_distance_weights(com, lc, rc)
    } else {
        (0.0, 0.0)
    };
    ws.pose = PoseParts {
        com,
        n_support,
        weights,
        planted_term: setup.weight * setup.weight * planted_error,
    };
    finish_dynamics(setup, ws, stance);
}

/// [`prepare_dynamics`] at the q and stance of the workspace's last `prepare_dynamics` with
/// other rates q̇, q̈: the q-only parts (centre of mass, support polygon, planted feet, the
/// double-support split) are reused.
pub(crate) fn prepare_dynamics_rates(
    setup: &BodySetup,
    ws: &mut SampleWorkspace,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    stance: Stance,
) {
    rnea_incremental(&setup.tree, &mut ws.dynamics, q, qd, qdd, &[]);
    finish_dynamics(setup, ws, stance);
}

/// The rate-dependent rest of a sample's dynamics, after the unloaded RNEA pass, with the
/// q-only parts in `ws.pose`.
fn finish_dynamics(setup: &BodySetup, ws: &mut SampleWorkspace, stance: Stance) {
    let model = &setup.model;
    let tree = &setup.tree;
    let pose = ws.pose;
    let wrench = ground_wrench(tree, &ws.dynamics);
    let balance = balance_term(&wrench, &ws.polygon, pose.com, pose.n_support > 0);
    let (left, right) = (&model.soles[setup.soles.0], &model.soles[setup.soles.1]);
    foot_loads(
        &wrench,
        left.body,
        right.body,
        stance.support(),
        pose.weights,
        &mut ws.loads,
    );
    // Without support the floating-base rows are the unsupplied wrench, counted in s.
    let tau = rnea_with_external(tree, &mut ws.dynamics, &ws.loads);
    ws.tau.copy_from_slice(tau);
    for (row, &c) in setup.muscle_dofs.iter().enumerate() {
        ws.terms.tau_rows[row] = ws.tau[c];
    }
    let mut torque_driven = 0.0;
    ws.tau_ext.fill(0.0);
    for &(c, strength) in &setup.torque_dofs {
        let t = ws.tau[c];
        let excess = (t.abs() - strength).max(0.0) * t.signum();
        ws.tau_ext[c] = excess;
        torque_driven += excess * excess;
    }
    for &c in &setup.unactuated_dofs {
        ws.tau_ext[c] = ws.tau[c];
        torque_driven += ws.tau[c] * ws.tau[c];
    }
    let t = &mut ws.terms;
    t.torque_driven_squared = torque_driven;
    t.balance = balance;
    t.planted = pose.planted_term;
    t.other = torque_driven + balance * balance + pose.planted_term;
    t.zmp = zmp(&wrench);
    t.zmp_distance = match (pose.n_support, t.zmp) {
        (0, _) | (_, None) => NO_ZMP_DISTANCE,
        (_, Some(p)) => ws.polygon.signed_distance(glam::DVec2::new(p.x, p.z)),
    };
    t.com = pose.com;
}

/// The muscle part of a sample: geometry, moment arms of the QP rows, force limits (eqs 5–7)
/// from the workspace's previous fibre lengths and `dt` (None: static).
pub fn prepare_muscles(setup: &BodySetup, ws: &mut SampleWorkspace, q: &[f64], dt: Option<f64>) -> Result<(), String> {
    ws.geometry.update(&setup.model, &setup.plan, q);
    ws.limits.fatigue.copy_from_slice(&setup.fatigue);
    ws.limits
        .compute(&setup.hill, &ws.geometry.lengths, dt, &setup.edits)
        .map_err(|e| e.to_string())?;
    for (row, &c) in setup.muscle_dofs.iter().enumerate() {
        for (k, &m) in setup.pattern.muscles_of_dof[row].iter().enumerate() {
            ws.terms.arms[row][k] = ws.geometry.moment_arm(&setup.plan, m, c);
        }
    }
    Ok(())
}

/// [`prepare_muscles`] for a pose that differs from the workspace's last prepared one in
/// coordinate `c` alone: only the muscles crossing `c` are recomputed (geometry, limits and
/// their moment-arm slots); the others' paths move rigidly, so their lengths, arms and limits
/// stay what the workspace holds.
pub(crate) fn prepare_muscles_crossing(
    setup: &BodySetup,
    ws: &mut SampleWorkspace,
    q: &[f64],
    dt: Option<f64>,
    c: usize,
) -> Result<(), String> {
    let muscles = setup.plan.muscles_crossing(c);
    ws.geometry.update_muscles(&setup.model, &setup.plan, q, muscles);
    ws.limits.fatigue.copy_from_slice(&setup.fatigue);
    ws.limits
        .compute_muscles(&setup.hill, &ws.geometry.lengths, dt, &setup.edits, muscles)
        .map_err(|e| e.to_string())?;
    for (row, &rc) in setup.muscle_dofs.iter().enumerate() {
        for (k, &m) in setup.pattern.muscles_of_dof[row].iter().enumerate() {
            if muscles.binary_search(&m).is_ok() {
                ws.terms.arms[row][k] = ws.geometry.moment_arm(&setup.plan, m, rc);
            }
        }
    }
    Ok(())
}

/// Solves the feasibility QP on the prepared terms and assembles K.
pub fn solve_sample(setup: &BodySetup, ws: &mut SampleWorkspace) -> Result<SampleResult, String> {
    let solution = ws
        .qp
        .solve(
            &ws.terms.tau_rows,
            &ws.terms.arms,
            &ws.f0,
            &ws.limits.min,
            &ws.limits.max,
        )
        .map_err(|e| e.to_string())?;
    ws.forces.copy_from_slice(&solution.forces);
    for (row, &c) in setup.muscle_dofs.iter().enumerate() {
        ws.tau_ext[c] = solution.tau_ext[row];
    }
    let t = &ws.terms;
    let tau_ext_squared = solution.tau_ext_squared + t.torque_driven_squared;
    Ok(SampleResult {
        k: solution.tau_ext_squared + t.other,
        tau_ext_squared,
        balance: t.balance,
        planted: t.planted,
        zmp: t.zmp,
        zmp_distance: t.zmp_distance,
        com: t.com,
    })
}

/// Evaluates one sample (q, q̇, q̈ as full model coordinate vectors). Uses `ws.limits`'
/// previous fibre lengths and does not advance them (see [`accept_sample`]).
#[allow(clippy::too_many_arguments)]
pub fn evaluate_sample(
    setup: &BodySetup,
    ws: &mut SampleWorkspace,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    stance: Stance,
    dt: Option<f64>,
    planted: &PlantedFeet,
) -> Result<SampleResult, String> {
    prepare_dynamics(setup, ws, q, qd, qdd, stance, planted);
    prepare_muscles(setup, ws, q, dt)?;
    solve_sample(setup, ws)
}

/// Forward repetition (paper §5.3): the fibre lengths of the forces just solved become the
/// previous fibre lengths of the next sample.
pub fn accept_sample(setup: &BodySetup, ws: &mut SampleWorkspace) -> Result<(), String> {
    ws.limits
        .accept_forces(&setup.hill, &ws.geometry.lengths, &ws.forces, &setup.edits)
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use sinew_core::default_model::default_model;

    /// K's planted part: zero while every coordinate of every planted vertex is within the
    /// tolerance, W² Σ (|δ| − tol)² beyond it, and the residuals are the raw drifts either way.
    #[test]
    fn the_planted_part_counts_only_the_drift_beyond_the_tolerance() {
        let model = default_model();
        let edits = MuscleEdits::for_model(&model);
        let mut setup = BodySetup::new(model, edits).unwrap();
        let mut ws = SampleWorkspace::new(&setup);
        let q = setup.model.default_coordinates();
        let zeros = vec![0.0; q.len()];
        let none = PlantedFeet {
            left: Vec::new(),
            right: Vec::new(),
        };
        prepare_dynamics(&setup, &mut ws, &q, &zeros, &zeros, Stance::Both, &none);
        let here = |s: usize, ws: &SampleWorkspace| -> Vec<DVec3> {
            let sole = &setup.model.soles[s];
            sole.polygon.iter().map(|v| ws.dynamics.point(sole.body, *v)).collect()
        };
        let (left, right) = (here(setup.soles.0, &ws), here(setup.soles.1, &ws));
        let n_vertices = (left.len() + right.len()) as f64;
        assert!(n_vertices >= 6.0, "soles with vertices");
        let tol = setup.planted_tolerance;
        assert_eq!(tol, PLANTED_TOLERANCE);
        // Planted 0.75 tol away in x and −0.5 tol in z: within the tolerance.
        let shift = |by: DVec3| PlantedFeet {
            left: left.iter().map(|p| *p + by).collect(),
            right: right.iter().map(|p| *p + by).collect(),
        };
        let inside = DVec3::new(0.75 * tol, 0.0, -0.5 * tol);
        prepare_dynamics(&setup, &mut ws, &q, &zeros, &zeros, Stance::Both, &shift(inside));
        assert_eq!(ws.terms.planted, 0.0);
        for r in ws.terms.planted_residual.chunks(3) {
            assert!((r[0] + 0.75 * tol).abs() < 1e-12 && r[1].abs() < 1e-12 && (r[2] - 0.5 * tol).abs() < 1e-12);
        }
        // 3 tol in x, 1.5 tol in y: (2 tol)² + (0.5 tol)² beyond it per vertex.
        let beyond = DVec3::new(3.0 * tol, 1.5 * tol, 0.0);
        prepare_dynamics(&setup, &mut ws, &q, &zeros, &zeros, Stance::Both, &shift(beyond));
        let w2 = setup.weight * setup.weight;
        let expected = w2 * n_vertices * (4.0 + 0.25) * tol * tol;
        assert!(
            (ws.terms.planted - expected).abs() < 1e-9 * expected,
            "{} vs {expected}",
            ws.terms.planted
        );
        // Only the stance feet count: on the left foot alone, only its vertices.
        prepare_dynamics(&setup, &mut ws, &q, &zeros, &zeros, Stance::Left, &shift(beyond));
        let expected_left = w2 * left.len() as f64 * 4.25 * tol * tol;
        assert!((ws.terms.planted - expected_left).abs() < 1e-9 * expected_left);
        // Tolerance zero: the whole drift.
        setup.planted_tolerance = 0.0;
        prepare_dynamics(&setup, &mut ws, &q, &zeros, &zeros, Stance::Both, &shift(inside));
        let whole = w2 * n_vertices * inside.length_squared();
        assert!((ws.terms.planted - whole).abs() < 1e-9 * whole);
    }
}
