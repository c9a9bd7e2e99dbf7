//! `evaluate_samples_below`, the line searches' test "is max K ≤ threshold?", against the full
//! sequential evaluation on the shipped projects (the kick, stand-up and gait sketches and the
//! repaired kick). It first screens every sample's muscle-free part of K (balance, torque-driven
//! excess, planted feet) and then runs the sequential pass that stops at the first Kᵢ above the
//! threshold: whatever the path, its answer must be exactly `max K ≤ threshold`, and an accepted
//! motion's samples must be bit for bit those of the full pass.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sinew_core::default_model::default_model;
use sinew_optim::feasibility::{Evaluation, FeasibilityProblem};
use sinew_optim::motion::SplineMotion;
use sinew_optim::project::Project;
use sinew_optim::repair::repair;
use sinew_optim::sample::SampleWorkspace;

fn check(name: &str, problem: &FeasibilityProblem, motion: &SplineMotion) {
    let full = problem.evaluate_once(motion).unwrap();
    let ks: Vec<f64> = full.samples.iter().map(|s| s.k).collect();
    let max_k = ks.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // The muscle-free part of each Kᵢ, and the largest: thresholds just under it are rejected
    // by the screen, thresholds between it and max K by the sequential pass.
    let free: Vec<f64> = full.samples.iter().map(|s| s.balance * s.balance + s.planted).collect();
    let max_free = free.iter().copied().fold(0.0, f64::max);
    let mut thresholds: Vec<f64> = ks.clone();
    thresholds.extend([
        max_k,
        max_k * (1.0 - 1e-12),
        0.5 * (max_free + max_k),
        max_free * (1.0 - 1e-9),
        0.0,
    ]);
    let mut out = Evaluation::default();
    let (mut screened, mut sequential) = (0, 0);
    for &t in &thresholds {
        // A fresh workspace, as `evaluate_once` takes: the Clarabel QPs updated in place keep
        // state from solve to solve that moves K in its last bits (3e-15 relative seen).
        let mut ws = SampleWorkspace::new(&problem.body);
        let below = problem
            .evaluate_samples_below(motion, &mut ws, false, t, &mut out)
            .unwrap();
        assert_eq!(below, max_k <= t, "{name}: threshold {t}, max K {max_k}");
        if below {
            assert_eq!(out.samples.len(), ks.len(), "{name}: every sample evaluated");
            for (i, (a, b)) in out.samples.iter().zip(&full.samples).enumerate() {
                assert_eq!(a.k.to_bits(), b.k.to_bits(), "{name}: sample {i} K {} vs {}", a.k, b.k);
                assert_eq!(
                    a.zmp_distance.to_bits(),
                    b.zmp_distance.to_bits(),
                    "{name}: sample {i} ZMP"
                );
            }
        } else if out.samples.is_empty() {
            screened += 1;
        } else {
            // The sequential pass stopped at the first sample above the threshold.
            let last = out.samples.len() - 1;
            assert!(
                out.samples[last].k > t,
                "{name}: stopped at sample {last} with K ≤ threshold"
            );
            assert!(
                ks[..last].iter().all(|&k| k <= t),
                "{name}: an earlier sample was above {t}"
            );
            sequential += 1;
        }
    }
    eprintln!(
        "{name}: max K {max_k:.4}, muscle-free part ≤ {max_free:.4}; {screened} rejections by the screen, {sequential} by the sequential pass"
    );
    if max_free > 0.0 {
        assert!(
            screened > 0,
            "{name}: the screen never rejected (threshold just under {max_free})"
        );
    }
    if max_k > max_free * (1.0 + 1e-9) {
        assert!(sequential > 0, "{name}: the sequential pass never rejected");
    }
}

#[test]
fn the_line_search_test_is_exactly_max_k_below_the_threshold() {
    for (name, project) in [
        ("kick", Project::kick().unwrap()),
        ("standup", Project::standup().unwrap()),
        ("gait", Project::gait().unwrap()),
    ] {
        let (problem, sketch) = project.to_problem(default_model()).unwrap();
        check(name, &problem, &sketch);
        if name == "kick" {
            let settings = project.repair_settings();
            let repaired = repair(&problem, &sketch, &settings, Arc::new(AtomicBool::new(false)), |_| {}).unwrap();
            assert!(repaired.feasible);
            check("repaired kick", &problem, &repaired.motion);
        }
    }
}
