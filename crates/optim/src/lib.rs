//! Sinew's optimization layer: motions as B-spline trajectories (and, to come, per-sample force
//! sharing, the infeasibility K and the SQP feasibility repair).

pub mod bspline;
pub mod force_sharing;
pub mod motion;
