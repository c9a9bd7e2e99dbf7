//! Point Jacobians: how a point fixed on a body moves with each velocity coordinate.

use glam::DVec3;

use crate::data::DynamicsData;
use crate::multibody::MultibodyModel;

/// Fills `out[k] = ∂ṗ/∂v_k` (ground) for the point `local` of body `b`, for every velocity
/// coordinate `k` (zero for joints not between the body and ground). Needs poses and
/// subspaces from a kinematics pass. `out` must have `model.nv` entries.
pub fn point_jacobian(model: &MultibodyModel, data: &DynamicsData, b: usize, local: DVec3, out: &mut [DVec3]) {
    out.fill(DVec3::ZERO);
    let p = data.point(b, local);
    let mut j = Some(b);
    while let Some(i) = j {
        let body = &model.bodies[i];
        for k in 0..body.joint.nv() {
            let col = body.idx_v + k;
            out[col] = data.subspace[col].at_point(p);
        }
        j = body.parent;
    }
}
