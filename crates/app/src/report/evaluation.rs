//! The one evaluation of a project's motion that the K, force and ZMP figures and the index
//! draw on: K, the ZMP and the centre of mass at each of the n_s samples, and the muscle forces
//! and f^max there, from the optim crate's feasibility evaluation (with forward repetition of
//! the fibre lengths, exactly as `sinew repair` evaluates the motion). Also the support polygon
//! of each contact phase: the convex hull of the supporting soles' planted vertices.

use glam::DVec2;
use sinew_core::Model;
use sinew_optim::contact::Stance;
use sinew_optim::feasibility::{Evaluation, FeasibilityProblem};
use sinew_optim::project::Project;
use sinew_optim::sample::SampleWorkspace;

/// One contact phase as the ZMP figure draws it.
#[derive(Clone, Debug, PartialEq)]
pub struct SupportPhase {
    /// Start (u).
    pub start: f64,
    /// End (u).
    pub end: f64,
    /// Feet on the ground.
    pub stance: Stance,
    /// The support polygon on the floor, (x, z) in metres (see [`convex_hull`]); empty in
    /// flight.
    pub outline: Vec<DVec2>,
}

/// The motion's evaluation at its samples.
#[derive(Clone, Debug)]
pub struct MotionReport {
    /// t_f (s).
    pub t_f: f64,
    /// ε (N²·m²).
    pub epsilon: f64,
    /// Sample times (s): u·t_f.
    pub times: Vec<f64>,
    /// Kᵢ (N²·m²).
    pub k: Vec<f64>,
    /// The ZMP on the floor, (x, z) m, where the ground is pressed.
    pub zmp: Vec<Option<DVec2>>,
    /// Signed distance of the ZMP from the support polygon's boundary (m, negative inside).
    pub zmp_distance: Vec<f64>,
    /// The centre of mass projected on the floor, (x, z) m.
    pub com: Vec<DVec2>,
    /// The contact phase of each sample (index into `phases`).
    pub phase_of_sample: Vec<usize>,
    /// The contact phases.
    pub phases: Vec<SupportPhase>,
    /// Muscle forces f (N) per sample, model muscle order.
    pub forces: Vec<Vec<f64>>,
    /// f^max (N) per sample, model muscle order (0 for a removed muscle).
    pub max_forces: Vec<Vec<f64>>,
}

impl MotionReport {
    /// max Kᵢ.
    pub fn max_k(&self) -> f64 {
        self.k.iter().copied().fold(0.0, f64::max)
    }

    /// Whether max K ≤ ε.
    pub fn feasible(&self) -> bool {
        self.max_k() <= self.epsilon
    }

    /// The number of samples.
    pub fn n_samples(&self) -> usize {
        self.k.len()
    }

    /// The number of samples with a ZMP (the ground pressed).
    pub fn n_zmp(&self) -> usize {
        self.zmp.iter().flatten().count()
    }

    /// How far (m) each sample's ZMP outside its support polygon lies, for those outside.
    pub fn zmp_outside(&self) -> Vec<f64> {
        self.zmp
            .iter()
            .zip(&self.zmp_distance)
            .filter(|(z, d)| z.is_some() && **d > 0.0)
            .map(|(_, d)| *d)
            .collect()
    }

    /// "all N samples inside the support polygon", or "n of N samples outside the support
    /// polygon, by at most d mm".
    pub fn zmp_summary(&self) -> String {
        let outside = self.zmp_outside();
        if outside.is_empty() {
            format!("all {} samples inside the support polygon", self.n_zmp())
        } else {
            format!(
                "{} of {} samples outside the support polygon, by at most {:.1} mm",
                outside.len(),
                self.n_zmp(),
                1000.0 * outside.iter().copied().fold(0.0, f64::max)
            )
        }
    }
}

/// Evaluates the project's motion on `model` (its strength edits and planted feet included).
pub fn evaluate(project: &Project, model: &Model) -> Result<MotionReport, String> {
    let (problem, motion) = project.to_problem(model.clone())?;
    let mut ws = SampleWorkspace::new(&problem.body);
    let mut eval = Evaluation::default();
    problem.evaluate_samples(&motion, &mut ws, true, &mut eval)?;
    let n = problem.n_samples;
    let u: Vec<f64> = (0..n).map(|i| problem.sample_u(i)).collect();
    let phase_of = |u: f64| {
        let phases = &problem.schedule.phases;
        phases
            .iter()
            .position(|p| u >= p.start && u < p.end)
            .unwrap_or(phases.len() - 1)
    };
    Ok(MotionReport {
        t_f: motion.t_f,
        epsilon: project.solver.epsilon,
        times: u.iter().map(|u| u * motion.t_f).collect(),
        k: eval.samples.iter().map(|s| s.k).collect(),
        zmp: eval
            .samples
            .iter()
            .map(|s| s.zmp.map(|p| DVec2::new(p.x, p.z)))
            .collect(),
        zmp_distance: eval.samples.iter().map(|s| s.zmp_distance).collect(),
        com: eval.samples.iter().map(|s| DVec2::new(s.com.x, s.com.z)).collect(),
        phase_of_sample: u.iter().map(|&u| phase_of(u)).collect(),
        phases: support_phases(&problem),
        forces: eval.bases.iter().map(|b| b.forces().to_vec()).collect(),
        max_forces: eval.bases.iter().map(|b| b.max_forces().to_vec()).collect(),
    })
}

/// Each contact phase with the hull of its supporting feet's planted sole vertices.
pub fn support_phases(problem: &FeasibilityProblem) -> Vec<SupportPhase> {
    problem
        .schedule
        .phases
        .iter()
        .zip(&problem.planted)
        .map(|(phase, planted)| {
            let mut points = Vec::new();
            for (on, feet) in [
                (phase.stance.left(), &planted.left),
                (phase.stance.right(), &planted.right),
            ] {
                if on {
                    points.extend(feet.iter().map(|p| DVec2::new(p.x, p.z)));
                }
            }
            SupportPhase {
                start: phase.start,
                end: phase.end,
                stance: phase.stance,
                outline: convex_hull(points),
            }
        })
        .collect()
}

/// The convex hull of `points` (Andrew's monotone chain), counter-clockwise with the first
/// coordinate as the abscissa; collinear and repeated points are dropped.
pub fn convex_hull(mut points: Vec<DVec2>) -> Vec<DVec2> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    let chain = |ordered: &mut dyn Iterator<Item = DVec2>| {
        let mut chain: Vec<DVec2> = Vec::with_capacity(points.len());
        for p in ordered {
            while chain.len() >= 2 && cross(chain[chain.len() - 2], chain[chain.len() - 1], p) <= 0.0 {
                chain.pop();
            }
            chain.push(p);
        }
        // The last point starts the other chain.
        chain.pop();
        chain
    };
    let mut hull = chain(&mut points.iter().copied());
    hull.extend(chain(&mut points.iter().rev().copied()));
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_inner_and_collinear_points() {
        let pts = [
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (0.5, 0.5),
            (0.5, 0.0),
            (1.0, 1.0),
        ]
        .map(|(x, y)| DVec2::new(x, y))
        .to_vec();
        let hull = convex_hull(pts);
        assert_eq!(hull.len(), 4, "{hull:?}");
        // Counter-clockwise: positive signed area (shoelace).
        let area: f64 = (0..4)
            .map(|i| {
                let (a, b) = (hull[i], hull[(i + 1) % 4]);
                a.x * b.y - b.x * a.y
            })
            .sum::<f64>()
            / 2.0;
        assert!((area - 1.0).abs() < 1e-12, "area {area}");
    }
}
