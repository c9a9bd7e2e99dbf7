//! Composite-rigid-body algorithm: the joint-space inertia matrix M(q).

use crate::data::DynamicsData;
use crate::forward_kinematics::forward_kinematics_positions;
use crate::multibody::MultibodyModel;

/// Fills `data.mass_matrix` (symmetric, both triangles) at `q`. Allocates nothing.
pub fn crba<'d>(model: &MultibodyModel, data: &'d mut DynamicsData, q: &[f64]) -> &'d nalgebra::DMatrix<f64> {
    forward_kinematics_positions(model, data, q);
    let nb = model.bodies.len();
    data.composite.copy_from_slice(&data.inertia);
    for i in (0..nb).rev() {
        if let Some(p) = model.bodies[i].parent {
            let ci = data.composite[i];
            data.composite[p] = data.composite[p].add(&ci);
        }
    }
    for i in (0..nb).rev() {
        let body = &model.bodies[i];
        for k in 0..body.joint.nv() {
            let col = body.idx_v + k;
            let f = data.composite[i].apply(&data.subspace[col]);
            // This body's own columns and every ancestor's.
            let mut j = Some(i);
            while let Some(b) = j {
                let bb = &model.bodies[b];
                for l in 0..bb.joint.nv() {
                    let row = bb.idx_v + l;
                    let m = data.subspace[row].dot(&f);
                    data.mass_matrix[(row, col)] = m;
                    data.mass_matrix[(col, row)] = m;
                }
                j = bb.parent;
            }
        }
    }
    &data.mass_matrix
}
