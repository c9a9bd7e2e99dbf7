//! The incremental RNEA reuses the last pass where q and v leave it unchanged; its torques and
//! every body's velocity and acceleration must equal the full RNEA's bit for bit, along the
//! sequences of one-coordinate changes that finite differences make, after several coordinates
//! change at once, and after other algorithms (CRBA, ABA, positions-only kinematics) have used
//! the workspace in between.

#[path = "support/humanoid.rs"]
mod humanoid;
#[path = "support/states.rs"]
mod states;

use sinew_dynamics::aba::aba;
use sinew_dynamics::crba::crba;
use sinew_dynamics::forward_kinematics::forward_kinematics_positions;
use sinew_dynamics::spatial::Motion;
use sinew_dynamics::{DynamicsData, ExternalForce, MultibodyModel, rnea, rnea_incremental};
use states::{Lcg, random_state, trees};

fn bits(m: &[Motion]) -> Vec<u64> {
    m.iter().flat_map(|x| x.to_array()).map(f64::to_bits).collect()
}

/// The incremental pass in `inc` against a full pass in a fresh workspace, bit for bit.
fn assert_same(tree: &MultibodyModel, inc: &mut DynamicsData, q: &[f64], v: &[f64], a: &[f64], what: &str) {
    let loads = [ExternalForce {
        body: tree.bodies.len() - 1,
        point: glam::DVec3::new(0.1, -0.9, 0.05),
        force: glam::DVec3::new(20.0, 600.0, -15.0),
        torque: glam::DVec3::new(1.0, -2.0, 3.0),
    }];
    let mut full = DynamicsData::new(tree);
    let expected: Vec<u64> = rnea(tree, &mut full, q, v, a, &loads)
        .iter()
        .map(|t| t.to_bits())
        .collect();
    let got: Vec<u64> = rnea_incremental(tree, inc, q, v, a, &loads)
        .iter()
        .map(|t| t.to_bits())
        .collect();
    assert_eq!(got, expected, "{what}: torques differ from the full RNEA");
    assert_eq!(bits(&inc.velocity), bits(&full.velocity), "{what}: velocities differ");
    assert_eq!(
        bits(&inc.acceleration),
        bits(&full.acceleration),
        "{what}: accelerations differ"
    );
    assert_eq!(bits(&inc.subspace), bits(&full.subspace), "{what}: subspaces differ");
    let poses = |d: &DynamicsData| -> Vec<u64> {
        d.body_origin
            .iter()
            .flat_map(|o| o.to_array())
            .chain(d.body_rotation.iter().flat_map(|r| r.to_cols_array()))
            .map(f64::to_bits)
            .collect()
    };
    assert_eq!(poses(inc), poses(&full), "{what}: poses differ");
}

#[test]
fn one_coordinate_changes_give_the_full_result_bit_for_bit() {
    let mut rng = Lcg(17);
    for (name, tree) in trees() {
        let mut data = DynamicsData::new(&tree);
        let (q, v, a) = random_state(&tree, &mut rng);
        assert_same(&tree, &mut data, &q, &v, &a, &format!("{name}, first call"));
        // Finite differences: each coordinate, speed and acceleration in turn, restored after.
        let h = 1e-6;
        for c in 0..tree.nq {
            let mut qp = q.clone();
            qp[c] += h;
            assert_same(&tree, &mut data, &qp, &v, &a, &format!("{name}, q[{c}] changed"));
        }
        for c in 0..tree.nv {
            let (mut vp, mut ap) = (v.clone(), a.clone());
            vp[c] += h;
            assert_same(&tree, &mut data, &q, &vp, &a, &format!("{name}, v[{c}] changed"));
            ap[c] += h;
            assert_same(&tree, &mut data, &q, &v, &ap, &format!("{name}, a[{c}] changed"));
        }
        // Back at the base state, then several coordinates at once.
        assert_same(&tree, &mut data, &q, &v, &a, &format!("{name}, back"));
        let (mut q2, mut v2, a2) = (q.clone(), v.clone(), a.clone());
        for _ in 0..3 {
            let c = (rng.uniform(0.0, tree.nv as f64) as usize).min(tree.nv - 1);
            v2[c] = rng.uniform(-2.0, 2.0);
        }
        let last = tree.bodies.last().unwrap();
        if last.joint.nq() > 0 {
            q2[last.idx_q] += 0.3;
        }
        assert_same(&tree, &mut data, &q2, &v2, &a2, &format!("{name}, several changes"));
    }
}

#[test]
fn other_algorithms_in_between_do_not_leave_stale_reuse() {
    let mut rng = Lcg(5);
    for (name, tree) in trees() {
        let mut data = DynamicsData::new(&tree);
        let (q, v, a) = random_state(&tree, &mut rng);
        let (q2, v2, a2) = random_state(&tree, &mut rng);
        rnea_incremental(&tree, &mut data, &q, &v, &a, &[]);
        // Positions only at another q: the poses change, the velocities do not follow.
        forward_kinematics_positions(&tree, &mut data, &q2);
        assert_same(
            &tree,
            &mut data,
            &q,
            &v,
            &a,
            &format!("{name}, after positions-only kinematics"),
        );
        crba(&tree, &mut data, &q2);
        assert_same(&tree, &mut data, &q, &v, &a, &format!("{name}, after CRBA"));
        let tau = vec![0.5; tree.nv];
        aba(&tree, &mut data, &q2, &v2, &tau, &[]).unwrap();
        assert_same(&tree, &mut data, &q, &v2, &a2, &format!("{name}, after ABA"));
    }
}
