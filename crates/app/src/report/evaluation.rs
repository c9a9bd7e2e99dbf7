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

/// One sample's K split into its parts (N²·m²): K = torque + balance + planted.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KParts {
    /// |τ_ext|²: torque no muscle (or joint strength) can give.
    pub torque: f64,
    /// s²: the ZMP outside the support polygon (eq 16).
    pub balance: f64,
    /// The planted-foot term: the body weight squared times the supporting sole vertices'
    /// summed squared slips beyond the planted-foot tolerance (per coordinate).
    pub planted: f64,
}

impl KParts {
    /// The part names, in field order.
    pub const NAMES: [&'static str; 3] = [
        "torques beyond strength (τ_ext²)",
        "balance (s²)",
        "planted-foot slip beyond tolerance",
    ];
    /// Short names, for legends.
    pub const SHORT_NAMES: [&'static str; 3] = ["|τ_ext|²", "s² (balance)", "foot slip"];

    /// The parts in field order.
    pub fn values(&self) -> [f64; 3] {
        [self.torque, self.balance, self.planted]
    }

    /// The name of the largest part.
    pub fn largest(&self) -> &'static str {
        let v = self.values();
        let i = (0..3).fold(0, |best, i| if v[i] > v[best] { i } else { best });
        Self::NAMES[i]
    }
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
    /// Kᵢ's parts (N²·m²; they add up to Kᵢ): torques beyond what the muscles and the joints'
    /// strengths produce (|τ_ext|²), balance (s²), planted-foot slip.
    pub k_parts: Vec<KParts>,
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
    /// The sample of the largest K (None without samples).
    pub fn worst_sample(&self) -> Option<usize> {
        (0..self.k.len()).reduce(|best, i| if self.k[i] > self.k[best] { i } else { best })
    }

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
        k_parts: eval
            .samples
            .iter()
            .map(|s| KParts {
                torque: s.tau_ext_squared,
                balance: s.balance * s.balance,
                planted: s.planted,
            })
            .collect(),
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
    fn k_parts_add_up_to_k_and_name_the_sketched_kicks_trouble() {
        let project = Project::kick().unwrap();
        let model = sinew_core::default_model::default_model();
        let report = evaluate(&project, &model).unwrap();
        assert_eq!(report.k_parts.len(), report.k.len());
        for (k, parts) in report.k.iter().zip(&report.k_parts) {
            let sum: f64 = parts.values().iter().sum();
            assert!(
                (sum - k).abs() <= 1e-9 * (1.0 + k),
                "parts {parts:?} add to {sum}, K = {k}"
            );
            assert!(parts.values().iter().all(|v| *v >= 0.0));
        }
        // The sketch's end posture (hip flexed 85°, knee straight) asks more torque than the
        // muscles give and is off balance on the left foot, which stays where it was planted:
        // its largest K (≈ 10⁴) is mostly torque, with a balance part and no slip.
        let worst = report.worst_sample().unwrap();
        let parts = report.k_parts[worst];
        assert!(report.k[worst] > 1000.0, "{}", report.k[worst]);
        assert_eq!(parts.largest(), KParts::NAMES[0], "{parts:?}");
        assert!(parts.balance > 100.0 && parts.planted < 1e-9, "{parts:?}");
    }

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
