//! Static optimization against OpenSim 4.6's StaticOptimization (`use_muscle_physiology=false`,
//! activation bounds [0.01, 1]) on 5 frames of subject01's walk: from OpenSim's own torques and
//! moment arms (tests/data/reference/static_optimization), the objective Σ a² is within 0.1% of
//! OpenSim's (or lower: its IPOPT stops at tol 1e-4), every force within 4 N, and R F = τ to
//! 1e-6. Plus blocks, infeasible frames, unmet torques and bad input on small cases.

use std::collections::BTreeMap;
use std::path::Path;

use clarabel::solver::SolverStatus;
use sinew_optim::static_optimization::{CrossingPattern, SoError, SoOptions, SoStatus, StaticOptimization};

mod common {
    pub mod plain_so;
}
use common::plain_so::plain_so;

struct Row {
    coordinate: String,
    tau: f64,
    muscle: String,
    arm: f64,
    f0: f64,
    force: f64,
}

/// The reference rows grouped by frame time (as written in the file).
fn reference() -> BTreeMap<String, Vec<Row>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/reference/static_optimization/subject01_so_komura_pointwise.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (ct, cc, ctau, cm, ca, cf0, cf) = (
        col("time"),
        col("coordinate"),
        col("tau_ID_Nm"),
        col("muscle"),
        col("moment_arm_m"),
        col("Fmax_N"),
        col("so_force_N"),
    );
    let mut frames: BTreeMap<String, Vec<Row>> = BTreeMap::new();
    for l in lines {
        let v: Vec<&str> = l.split(',').collect();
        frames.entry(v[ct].to_string()).or_default().push(Row {
            coordinate: v[cc].to_string(),
            tau: v[ctau].parse().unwrap(),
            muscle: v[cm].to_string(),
            arm: v[ca].parse().unwrap(),
            f0: v[cf0].parse().unwrap(),
            force: v[cf].parse().unwrap(),
        });
    }
    frames
}

/// One frame's problem: muscles, DOFs, pattern, arms, τ, F0 and OpenSim's forces.
struct Frame {
    muscles: Vec<String>,
    pattern: CrossingPattern,
    arms: Vec<Vec<f64>>,
    tau: Vec<f64>,
    f0: Vec<f64>,
    opensim: Vec<f64>,
}

fn frame(rows: &[Row]) -> Frame {
    let mut muscles: Vec<String> = Vec::new();
    let mut dofs: Vec<String> = Vec::new();
    for r in rows {
        if !muscles.contains(&r.muscle) {
            muscles.push(r.muscle.clone());
        }
        if !dofs.contains(&r.coordinate) {
            dofs.push(r.coordinate.clone());
        }
    }
    let mut muscles_of_dof = vec![Vec::new(); dofs.len()];
    let mut arms = vec![Vec::new(); dofs.len()];
    let mut tau = vec![0.0; dofs.len()];
    let mut f0 = vec![0.0; muscles.len()];
    let mut opensim = vec![0.0; muscles.len()];
    for r in rows {
        let d = dofs.iter().position(|x| *x == r.coordinate).unwrap();
        let m = muscles.iter().position(|x| *x == r.muscle).unwrap();
        muscles_of_dof[d].push(m);
        arms[d].push(r.arm);
        tau[d] = r.tau;
        f0[m] = r.f0;
        opensim[m] = r.force;
    }
    Frame {
        pattern: CrossingPattern {
            n_muscles: muscles.len(),
            muscles_of_dof,
        },
        muscles,
        arms,
        tau,
        f0,
        opensim,
    }
}

#[test]
fn the_reference_frames_match_opensims_static_optimization() {
    let frames = reference();
    assert_eq!(frames.len(), 5);
    let (mut worst_force, mut worst_rel, mut worst_eq) = (0.0f64, f64::NEG_INFINITY, 0.0f64);
    for (time, rows) in &frames {
        let fr = frame(rows);
        let mut so = StaticOptimization::new(fr.pattern.clone(), &fr.f0, SoOptions::default()).unwrap();
        let blocks: Vec<(usize, usize)> = so.blocks().map(|(m, d)| (m.len(), d.len())).collect();
        assert_eq!(blocks.len(), 3, "right leg, left leg, trunk: {blocks:?}");
        let sol = so.solve(&fr.tau, &fr.arms).unwrap().clone();
        assert!(sol.is_solved(), "t = {time}: {:?}", sol.status);
        let opensim_objective: f64 = fr.opensim.iter().zip(&fr.f0).map(|(f, f0)| (f / f0).powi(2)).sum();
        let rel = (sol.objective - opensim_objective) / opensim_objective;
        assert!(
            rel < 1e-3,
            "t = {time}: objective {} vs OpenSim's {opensim_objective} ({:+.4}%)",
            sol.objective,
            100.0 * rel
        );
        assert!(
            rel > -1e-3,
            "t = {time}: objective {:+.4}% below OpenSim's: suspicious",
            100.0 * rel
        );
        worst_rel = worst_rel.max(rel);
        for (m, name) in fr.muscles.iter().enumerate() {
            let a = sol.activations[m];
            assert!(
                (0.01 - 1e-7..=1.0 + 1e-7).contains(&a),
                "t = {time}, {name}: activation {a}"
            );
            let e = (sol.forces[m] - fr.opensim[m]).abs();
            assert!(
                e < 4.0,
                "t = {time}, {name}: force {} vs OpenSim's {}",
                sol.forces[m],
                fr.opensim[m]
            );
            worst_force = worst_force.max(e);
        }
        for (d, ms) in fr.pattern.muscles_of_dof.iter().enumerate() {
            let rf: f64 = ms.iter().zip(&fr.arms[d]).map(|(&m, r)| r * sol.forces[m]).sum();
            let e = (rf - fr.tau[d]).abs();
            assert!(e < 1e-6, "t = {time}, DOF {d}: R F − τ = {e}");
            worst_eq = worst_eq.max(e);
        }
    }
    eprintln!(
        "vs OpenSim: objective at most {:+.4}% (negative: Sinew's lower), |ΔF| ≤ {worst_force:.3} N, |R F − τ| ≤ {worst_eq:.2e}",
        100.0 * worst_rel
    );
}

#[test]
fn one_solver_updated_in_place_gives_each_frames_own_solution() {
    let frames = reference();
    // The union of every frame's pattern; pairs a frame lacks get a zero moment arm.
    let all: Vec<Frame> = frames.values().map(|r| frame(r)).collect();
    let muscles = all[0].muscles.clone();
    let mut dofs: Vec<String> = Vec::new();
    let mut pairs: Vec<(String, String)> = Vec::new();
    for rows in frames.values() {
        for r in rows {
            if !dofs.contains(&r.coordinate) {
                dofs.push(r.coordinate.clone());
            }
            if !pairs.contains(&(r.coordinate.clone(), r.muscle.clone())) {
                pairs.push((r.coordinate.clone(), r.muscle.clone()));
            }
            assert!(muscles.contains(&r.muscle), "every frame has the same muscles");
        }
    }
    let muscles_of_dof: Vec<Vec<usize>> = dofs
        .iter()
        .map(|d| {
            pairs
                .iter()
                .filter(|(c, _)| c == d)
                .map(|(_, m)| muscles.iter().position(|x| x == m).unwrap())
                .collect()
        })
        .collect();
    let pattern = CrossingPattern {
        n_muscles: muscles.len(),
        muscles_of_dof: muscles_of_dof.clone(),
    };
    let mut so = StaticOptimization::new(pattern, &all[0].f0, SoOptions::default()).unwrap();
    for (fr, rows) in all.iter().zip(frames.values()) {
        let mut tau = vec![0.0; dofs.len()];
        let arms: Vec<Vec<f64>> = dofs
            .iter()
            .zip(&muscles_of_dof)
            .map(|(d, ms)| {
                ms.iter()
                    .map(|&m| {
                        rows.iter()
                            .find(|r| r.coordinate == *d && r.muscle == muscles[m])
                            .map_or(0.0, |r| r.arm)
                    })
                    .collect()
            })
            .collect();
        for r in rows {
            tau[dofs.iter().position(|d| *d == r.coordinate).unwrap()] = r.tau;
        }
        let shared = so.solve(&tau, &arms).unwrap().clone();
        let mut own = StaticOptimization::new(fr.pattern.clone(), &fr.f0, SoOptions::default()).unwrap();
        let own = own.solve(&fr.tau, &fr.arms).unwrap();
        for (m, name) in fr.muscles.iter().enumerate() {
            let k = muscles.iter().position(|x| x == name).unwrap();
            assert!(
                (shared.forces[k] - own.forces[m]).abs() < 1e-4,
                "{name}: {} vs {}",
                shared.forces[k],
                own.forces[m]
            );
        }
    }
}

/// Two DOFs crossed by muscles {0, 1} and {2}, a third DOF crossed by none.
fn small() -> (CrossingPattern, Vec<f64>) {
    (
        CrossingPattern {
            n_muscles: 4,
            muscles_of_dof: vec![vec![0, 1], vec![2], vec![]],
        },
        vec![1000.0, 500.0, 800.0, 300.0],
    )
}

#[test]
fn blocks_unmet_torques_and_idle_muscles() {
    let (pattern, f0) = small();
    let mut so = StaticOptimization::new(pattern, &f0, SoOptions::default()).unwrap();
    let blocks: Vec<(Vec<usize>, Vec<usize>)> = so.blocks().map(|(m, d)| (m.to_vec(), d.to_vec())).collect();
    assert_eq!(blocks, vec![(vec![0, 1], vec![0]), (vec![2], vec![1])]);
    assert_eq!(so.uncrossed_dofs(), &[2]);
    let arms = vec![vec![0.05, 0.02], vec![-0.03], vec![]];
    let s = so.solve(&[20.0, -6.0, 7.5], &arms).unwrap().clone();
    assert!(s.is_solved());
    // DOF 1: one muscle, x = 6 / (0.03 · 800) = 0.25.
    assert!((s.activations[2] - 0.25).abs() < 1e-7, "{:?}", s.activations);
    // DOF 0: min x0² + x1² s.t. 50 x0 + 10 x1 = 20 → x ∝ (50, 10): x0 = 20·50/2600.
    assert!((s.activations[0] - 20.0 * 50.0 / 2600.0).abs() < 1e-7);
    assert!((s.activations[1] - 20.0 * 10.0 / 2600.0).abs() < 1e-7);
    // Muscle 3 crosses nothing: it idles at the lower bound.
    assert!((s.activations[3] - 0.01).abs() < 1e-12 && (s.forces[3] - 3.0).abs() < 1e-9);
    assert_eq!(s.unmet, vec![(2, 7.5)]);
}

#[test]
fn a_torque_beyond_the_muscles_is_an_infeasible_status_and_the_next_frame_solves() {
    let (pattern, f0) = small();
    let mut so = StaticOptimization::new(pattern, &f0, SoOptions::default()).unwrap();
    let arms = vec![vec![0.05, 0.02], vec![-0.03], vec![]];
    // DOF 1 can make at most 0.03·800 = 24 N·m (negative sign): ask 30.
    let s = so.solve(&[20.0, -30.0, 0.0], &arms).unwrap().clone();
    assert_eq!(s.status, SoStatus::Infeasible { dofs: vec![1] });
    assert!(s.activations[2].is_nan() && s.forces[2].is_nan());
    assert!(s.activations[0].is_finite(), "the other block still solves");
    // The wrong sign: only a positive torque is possible at DOF 1? No: the arm is negative, so a
    // positive torque is impossible.
    let s = so.solve(&[20.0, 1.0, 0.0], &arms).unwrap().clone();
    assert!(matches!(s.status, SoStatus::Infeasible { .. }));
    let s = so.solve(&[20.0, -6.0, 0.0], &arms).unwrap();
    assert!(s.is_solved());
    assert!((s.activations[2] - 0.25).abs() < 1e-7);
}

#[test]
fn an_active_upper_bound_is_met_and_the_next_frame_drops_it() {
    let (pattern, f0) = small();
    let mut so = StaticOptimization::new(pattern, &f0, SoOptions::default()).unwrap();
    let arms = vec![vec![0.05, 0.02], vec![-0.03], vec![]];
    // DOF 0: 50 x0 + 10 x1 = 55. Without the upper bound x ∝ (50, 10) would give x0 = 1.058;
    // with it x0 = 1 and x1 = 0.5 (KKT: λ = 0.1, the bound's multiplier 50λ − 2 = 3 ≥ 0).
    let s = so.solve(&[55.0, -6.0, 0.0], &arms).unwrap().clone();
    assert!(s.is_solved(), "{:?}", s.status);
    assert!((s.activations[0] - 1.0).abs() < 1e-7, "{:?}", s.activations);
    assert!((s.activations[1] - 0.5).abs() < 1e-6, "{:?}", s.activations);
    assert!((s.objective - (1.0 + 0.25 + 0.0625)).abs() < 1e-6, "{}", s.objective);
    // The next frame's optimum is inside the bounds again.
    let s = so.solve(&[20.0, -6.0, 0.0], &arms).unwrap();
    assert!((s.activations[0] - 20.0 * 50.0 / 2600.0).abs() < 1e-7);
    assert!((s.activations[1] - 20.0 * 10.0 / 2600.0).abs() < 1e-7);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let (pattern, f0) = small();
    let bad = |p: CrossingPattern, f0: &[f64], o: SoOptions| StaticOptimization::new(p, f0, o).err();
    assert!(matches!(
        bad(pattern.clone(), &f0[..3], SoOptions::default()),
        Some(SoError::BadInput(_))
    ));
    assert!(bad(pattern.clone(), &[1000.0, 0.0, 800.0, 300.0], SoOptions::default()).is_some());
    assert!(bad(pattern.clone(), &[1000.0, f64::NAN, 800.0, 300.0], SoOptions::default()).is_some());
    let o = |lo, hi| SoOptions {
        activation_min: lo,
        activation_max: hi,
    };
    assert!(bad(pattern.clone(), &f0, o(0.5, 0.5)).is_some());
    assert!(bad(pattern.clone(), &f0, o(-0.1, 1.0)).is_some());
    assert!(bad(pattern.clone(), &f0, o(f64::NAN, 1.0)).is_some());
    let wrong = CrossingPattern {
        n_muscles: 4,
        muscles_of_dof: vec![vec![0, 7]],
    };
    assert!(bad(wrong, &f0, SoOptions::default()).is_some());
    let twice = CrossingPattern {
        n_muscles: 4,
        muscles_of_dof: vec![vec![0, 0]],
    };
    assert!(bad(twice, &f0, SoOptions::default()).is_some());
    let mut so = StaticOptimization::new(pattern, &f0, SoOptions::default()).unwrap();
    let arms = vec![vec![0.05, 0.02], vec![-0.03], vec![]];
    assert!(so.solve(&[1.0, 1.0], &arms).is_err());
    assert!(so.solve(&[1.0, -1.0, 0.0], &arms[..2]).is_err());
    assert!(so.solve(&[1.0, -1.0, 0.0], &[vec![0.05], vec![-0.03], vec![]]).is_err());
    assert!(so.solve(&[f64::NAN, -1.0, 0.0], &arms).is_err());
    assert!(
        so.solve(&[1.0, -1.0, 0.0], &[vec![0.05, f64::INFINITY], vec![-0.03], vec![]])
            .is_err()
    );
    // Still usable afterwards.
    assert!(so.solve(&[1.0, -1.0, 0.0], &arms).unwrap().is_solved());
}

/// A badly scaled block (F0 up to 1.3e6 N, moment arms from 8e-6 to 0.04 m) on which Clarabel
/// without iterative refinement cannot settle (it neither solves nor proves infeasibility): the
/// block is solved again with refinement, and the verdict is that of one plain Clarabel QP with its default settings.
#[test]
fn a_frame_the_unrefined_pass_cannot_settle_is_solved_again_with_refinement() {
    let f0 = [
        1152384.4783824198,
        495024.83620357834,
        1262821.8708540746,
        1090242.7813794133,
        296866.4486807026,
        202734.6911672733,
        915834.163486999,
    ];
    let pattern = CrossingPattern {
        n_muscles: 7,
        muscles_of_dof: vec![vec![0, 1, 2, 3, 5], vec![0, 2, 4, 5, 6], vec![0, 1, 5, 6]],
    };
    let arms = vec![
        vec![
            0.03670351554977229,
            -0.0005289795316970374,
            -7.787327336050758e-6,
            1.6363484012916303e-5,
            0.022473961395716523,
        ],
        vec![
            0.00993183420817132,
            0.007674515027640425,
            -9.759721406447183e-5,
            2.9818807323132948e-5,
            -0.01278698616768564,
        ],
        vec![
            0.0003098522091376527,
            0.0027992003364810435,
            0.005735569517112969,
            0.00015120319558339175,
        ],
    ];
    let tau = [-0.018279999999999963, -1.69288, 2.67413];
    let mut so = StaticOptimization::new(pattern.clone(), &f0, SoOptions::default()).unwrap();
    let status = so.solve(&tau, &arms).unwrap().status.clone();
    assert_eq!(so.refined_blocks(), 1, "the block took the refined pass");
    let reference = plain_so(&pattern.muscles_of_dof, &f0, &tau, &arms, SoOptions::default())
        .solution
        .status;
    assert_eq!(reference, SolverStatus::PrimalInfeasible);
    assert_eq!(status, SoStatus::Infeasible { dofs: vec![0, 1, 2] });
    // A well-scaled frame is solved at once, without the refined pass.
    let (small_pattern, small_f0) = small();
    let mut so = StaticOptimization::new(small_pattern, &small_f0, SoOptions::default()).unwrap();
    let s = so
        .solve(&[20.0, -6.0, 7.5], &[vec![0.05, 0.02], vec![-0.03], vec![]])
        .unwrap()
        .clone();
    assert!(s.is_solved() && so.refined_blocks() == 0);
}
